//! The direct adaptive fuzzy controller of the paper (Adaptive Fuzzy Control of Puma Robot
//! Manipulator in Task Space with Unknown Dynamic and Uncertain Kinematic), made precise:
//!
//! - [`fuzzy`], the nine-rule fuzzy system of one joint (eqs. 4-5, Table 1);
//! - [`lyapunov`], `P` and `p_n` from `k1`, `k2`, `Q` (eqs. 10, 15);
//! - [`adaptation`], the update laws (eqs. 18 and 37) and options beyond the paper;
//! - [`reference`], the joint trajectory and the circle (eq. 21);
//! - [`controller`], configure once, then `step` every period.
//!
//! It depends on the kinematics only, never on the plant's dynamics: the paper's "unknown
//! dynamics" is a fact of the crate graph.

#![warn(missing_docs)]

pub mod adaptation;
pub mod controller;
mod error;
pub mod fuzzy;
pub mod lyapunov;
pub mod reference;
pub mod runner;
pub mod setup;

pub use adaptation::{AdaptationOptions, Law};
pub use controller::{Controller, ControllerConfig, ControllerInput, ControllerOutput, Reading, StepFlags};
pub use error::ControllerError;
pub use lyapunov::Lyapunov;
pub use reference::{CirclePhase, RefPoint, Reference};
