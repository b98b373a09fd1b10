//! The wire contract of the process trio, shared by the plant, the controller and the monitor.
//!
//! - [`payload`], the `#[repr(C)]` zero-copy samples, fixed-size arrays only, each with its
//!   schema version in its iceoryx2 type name: a peer built with another schema is refused
//!   when it opens the service (iceoryx2 compares type names and layouts);
//! - [`estop`], an e-stop request and the plant's answer;
//! - [`root`], the private directory every resource of a trio lives in, checked before use;
//! - [`channels`], the service names under a namespace (`<ns>/state`, `<ns>/command`,
//!   `<ns>/telemetry`, and the lockstep events) and the helpers that open them with explicit
//!   limits: one publisher per channel, so a second plant or controller on the same namespace
//!   is refused with a clear message.
//!
//! All timestamps are CLOCK_MONOTONIC nanoseconds: one clock for every process on a machine.

#![warn(missing_docs)]

pub mod channels;
pub mod estop;
pub mod payload;
pub mod root;

pub use channels::{Channels, Role, WireError, cleanup_dead_nodes};
pub use payload::{
    CommandMode, CommandV1, EffortKindWire, EstopAckV1, EstopAction, EstopSource, EstopV1, StateV1,
    TelemetryV2, faults,
};
