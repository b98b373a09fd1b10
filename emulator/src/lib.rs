//! The PUMA 560 plant as a process of the trio: the physics of the [`plant`] crate on the wall
//! clock (or in lockstep with the controller), publishing states and taking commands over
//! iceoryx2; and the model query tool. Binary `puma-plant` (`run`, `model`).
//!
//! - [`node`], the emulator's loop: I/O around [`plant::drive`] (which decides acceptance,
//!   the grace window, the brake, the e-stop and the limits): the output latch, the wire,
//!   the lockstep wait;
//! - [`process`], `puma-plant run`: its options, the checkpoint taken over, the report;
//! - [`checkpoint`], the arm's state and the e-stop latch kept for a restarted emulator;
//! - [`estop`], the e-stop port, on a thread of its own;
//! - [`model_tool`], `puma-plant model`, JSON lines in and out.

#![warn(missing_docs)]

pub mod checkpoint;
pub mod estop;
pub mod model_tool;
pub mod node;
pub mod process;

pub use node::{Emulator, EmulatorError, EmulatorReport, EmulatorSettings};
