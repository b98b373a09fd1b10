//! Kinematics of the PUMA 560 arm: the first three joints (waist, shoulder, elbow) and the
//! wrist centre as the end point.
//!
//! Standard (distal) Denavit-Hartenberg, `A_j = Rz(q_j) Tz(d_j) Tx(a_j) Rx(alpha_j)`, with the
//! parameters of `params/puma560_params.json` (Corke's Robotics Toolbox PUMA 560). The base
//! frame sits at the shoulder (`d1 = 0`, the MATLAB toolbox convention): task-space `z` is
//! measured from the shoulder axis, and the pedestal height [`PEDESTAL_M`] is a constant offset
//! that is documented, not modelled. The end point is the wrist centre, `T3 * [0, 0, d4]`.
//!
//! `no_std` and allocation-free: the trigonometry goes through `libm`, so a host and a
//! microcontroller compute the same bits.
//!
//! This crate is all the controller may know about the robot. The dynamics live in the
//! `plant` crate, which the controller does not depend on.

#![no_std]
#![warn(missing_docs)]

mod math;

mod dh;
mod error;
mod forward;
mod inverse;

pub use dh::{ArmGeometry, DhLink, LengthFactors, PEDESTAL_M, PUMA560_DH, dh_transform};
pub use error::KinematicsError;
pub use forward::ArmState;
pub use inverse::{ArmBranch, ElbowBranch, IkBranch};

/// A 3-vector of joint or task-space quantities (rad, rad/s, m, m/s, ...).
pub type Vector3 = nalgebra::Vector3<f64>;
/// A 3x3 matrix (Jacobians, rotations, inertias).
pub type Matrix3 = nalgebra::Matrix3<f64>;
