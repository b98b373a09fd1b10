//! The PUMA 560 plant as a process of the trio: the physics of the [`plant`] crate on the wall
//! clock (or in lockstep with the controller), publishing states and taking commands over
//! iceoryx2; and the model query tool. Binary `puma-plant` (`run`, `model`).
//!
//! - [`node`], the emulator's loop: the output latch, command loss counted as a drive counts
//!   it, the grace window, lockstep;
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
