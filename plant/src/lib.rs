//! The PUMA 560 plant: rigid-body dynamics of the first three joints with the wrist locked,
//! gears, friction and DC motors, integrated on a fixed tick. The physics only: the process
//! that runs it in the trio (`puma-plant`) is the `emulator` crate.
//!
//! - [`params`], the robot's inertial and drive parameters (from `params/puma560_params.json`);
//! - [`dynamics`], Newton-Euler inverse dynamics, mass matrix, forward dynamics, energy;
//! - [`friction`], viscous and smoothed asymmetric Coulomb friction;
//! - [`motor`], voltage-driven DC motors and ideal torque drives;
//! - [`integrator`], explicit Runge-Kutta methods (RK4, and fifth and sixth orders);
//! - [`noise`], seeded measurement noise on the published `x` and `q` (off by default);
//! - [`plant`], the simulated arm ([`Plant`]), one control period per [`Plant::tick`];
//! - [`drive`], the drive's link to its controller: acceptance, the grace window, the brake and
//!   the e-stop and the joint limits, as pure logic (no clock, no I/O);

#![warn(missing_docs)]

pub mod disturbance;
pub mod drive;
pub mod dynamics;
mod error;
pub mod friction;
pub mod integrator;
pub mod motor;
pub mod noise;
pub mod params;
pub mod plant;

pub use disturbance::{Disturbance, DisturbanceKind};
pub use drive::{DriveLink, DriveSettings, JointLimits, LimitTrips};
pub use dynamics::Dynamics;
pub use error::PlantError;
pub use motor::{Actuator, EffortKind, MotorConstants};
pub use plant::{Integrator, LimitsConfig, Plant, PlantConfig, PlantSample, joint_mask};
