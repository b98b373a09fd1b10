//! The direct adaptive fuzzy controller of the paper (Adaptive Fuzzy Control of Puma Robot
//! Manipulator in Task Space with Unknown Dynamic and Uncertain Kinematic), as a core that
//! any real-time loop can embed: `no_std`, no `alloc`, no system calls.
//!
//! - [`fuzzy`], the nine-rule fuzzy system of one joint (eqs. 4-5, Table 1);
//! - [`lyapunov`], `P` and `p_n` from `k1`, `k2`, `Q` (eqs. 10, 15);
//! - [`adaptation`], the update laws (eqs. 18 and 37) and options beyond the paper;
//! - [`reference`], the joint trajectory and the circle (eq. 21), for hosts that want them;
//! - [`config`], the one configuration, validated once, with the paper's presets;
//! - [`controller`], the lifecycle: [`Controller::new`] (configure, may fail), then
//!   [`Controller::step`] every period (never fails, never allocates), with
//!   [`Controller::reset`], [`Controller::snapshot`] and [`Controller::restore`], and
//!   [`Controller::change`] of the [`live`] settings between steps;
//! - [`estimator`], beyond the paper: the arm's lengths learned online (a gradient law with
//!   projection on the wrist centre, linear in the lengths);
//! - [`link`], the pure logic of a controller's link to its plant (acquire, lock, stale, lost,
//!   re-acquire), with no I/O and no clock: times and samples in, commands out.
//!
//! It depends on the kinematics only, never on the plant's dynamics: the paper's "unknown
//! dynamics" is a fact of the crate graph.
//!
//! See [`Controller`] for the lifecycle in code.

#![no_std]
#![warn(missing_docs)]

pub mod adaptation;
pub mod config;
pub mod controller;
mod error;
pub mod estimator;
pub mod fuzzy;
pub mod link;
pub mod live;
pub mod lyapunov;
mod math;
pub mod reference;

pub use adaptation::{AdaptationOptions, Law};
pub use config::{Config, ParseReadingError, Reading};
pub use controller::{Controller, Flags, Input, Output, SampleClock, Snapshot};
pub use error::{ConfigError, RestoreError};
pub use estimator::{EstimatorConfig, EstimatorKind};
pub use kinematics::{Matrix3, Vector3};
pub use live::Change;
pub use lyapunov::Lyapunov;
pub use reference::{CirclePhase, RefPoint, Reference};
