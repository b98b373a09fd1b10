//! The trio's controller node: the [`afc`] core in a fixed-rate 1 kHz loop over iceoryx2.
//!
//! A thin layer. The controller is `afc::Controller`; the loop's logic (acquire, lock, stale,
//! lost, re-acquire, bad samples, holding the adaptation while the plant is braked) is
//! `afc::link::Link`, pure and unit-tested; the wire contract is the `wire` crate. What is
//! left here is I/O: draining the state subscriber, sleeping to absolute deadlines, publishing
//! commands and telemetry, and mapping between the wire's payloads and the core's types.

#![warn(missing_docs)]

pub mod node;
pub mod process;
pub mod restore;

pub use node::{Node, NodeError, NodeReport, NodeSettings, WakeOn};
