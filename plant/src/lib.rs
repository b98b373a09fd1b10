//! The PUMA 560 plant: rigid-body dynamics of the first three joints with the wrist locked,
//! gears, friction and DC motors, integrated on a fixed tick, plus the model query tool.
//!
//! - [`params`], the robot's inertial and drive parameters (from `params/puma560_params.json`);
//! - [`dynamics`], Newton-Euler inverse dynamics, mass matrix, forward dynamics, energy;
//! - [`friction`], viscous and smoothed asymmetric Coulomb friction;
//! - [`motor`], voltage-driven DC motors and ideal torque drives;
//! - [`integrator`], classical Runge-Kutta (RK4);
//! - [`noise`], seeded measurement noise on the published `x` and `q` (off by default);
//! - [`plant`], the emulator, one control period per [`Plant::tick`];
//! - [`model_tool`], `puma-plant model`, JSON lines in and out.

#![warn(missing_docs)]

pub mod disturbance;
pub mod dynamics;
pub mod emulator;
mod error;
pub mod friction;
pub mod integrator;
pub mod model_tool;
pub mod motor;
pub mod noise;
pub mod params;
pub mod plant;

pub use disturbance::{Disturbance, DisturbanceKind};
pub use dynamics::Dynamics;
pub use error::PlantError;
pub use motor::{Actuator, EffortKind, MotorConstants};
pub use plant::{Plant, PlantConfig, PlantSample};
