//! Forward kinematics of the wrist centre, its Jacobian, and the Jacobian's time derivative,
//! in closed form.
//!
//! With `r = a2 c2 + a3 c23 - d4 s23` (reach in the arm plane) and
//! `h = a2 s2 + a3 s23 + d4 c23` (height), the wrist centre is
//! `X = [c1 r + s1 d3, s1 r - c1 d3, h]`: the arm plane turned by `q1`, offset sideways by `d3`.

use crate::dh::ArmGeometry;
use crate::error::{KinematicsError, check_finite};
use crate::math::sin_cos;
use crate::{Matrix3, Vector3};

/// The trigonometry of one joint configuration, computed once and shared by the position, the
/// Jacobian and its derivative.
#[derive(Debug, Clone, Copy)]
pub struct ArmState {
    s1: f64,
    c1: f64,
    d3: f64,
    /// Reach in the arm plane.
    r: f64,
    /// Height of the wrist centre above the shoulder.
    h: f64,
    /// `dr/dq3`.
    r3: f64,
    /// `dh/dq3`.
    h3: f64,
}

impl ArmGeometry {
    /// The configuration `q` of this arm, ready for position and Jacobian queries.
    pub fn at(&self, q: &Vector3) -> Result<ArmState, KinematicsError> {
        check_finite("q", q.as_slice())?;
        Ok(self.at_unchecked(q))
    }

    /// As [`ArmGeometry::at`], for a `q` the caller has already checked to be finite.
    /// A non-finite `q` gives non-finite outputs, never a panic.
    pub fn at_unchecked(&self, q: &Vector3) -> ArmState {
        let (s1, c1) = sin_cos(q[0]);
        let (s2, c2) = sin_cos(q[1]);
        let (s23, c23) = sin_cos(q[1] + q[2]);
        let ArmGeometry { a2_m: a2, a3_m: a3, d3_m: d3, d4_m: d4 } = *self;
        ArmState {
            s1,
            c1,
            d3,
            r: a2 * c2 + a3 * c23 - d4 * s23,
            h: a2 * s2 + a3 * s23 + d4 * c23,
            r3: -a3 * s23 - d4 * c23,
            h3: a3 * c23 - d4 * s23,
        }
    }

    /// Wrist-centre position (m, shoulder frame).
    pub fn forward(&self, q: &Vector3) -> Result<Vector3, KinematicsError> {
        Ok(self.at(q)?.position())
    }

    /// Positional Jacobian `dX/dq` (m/rad).
    pub fn jacobian(&self, q: &Vector3) -> Result<Matrix3, KinematicsError> {
        Ok(self.at(q)?.jacobian())
    }
}

impl ArmState {
    /// Wrist-centre position `X = h(q)` (paper eq. 2).
    pub fn position(&self) -> Vector3 {
        Vector3::new(self.c1 * self.r + self.s1 * self.d3, self.s1 * self.r - self.c1 * self.d3, self.h)
    }

    /// Positional Jacobian, `Xdot = J qd` (paper eq. 3).
    pub fn jacobian(&self) -> Matrix3 {
        let Self { s1, c1, d3, r, h, r3, h3 } = *self;
        // Column 1: the whole arm turning about the waist. Column 2: dr/dq2 = -h, dh/dq2 = r.
        Matrix3::new(
            -s1 * r + c1 * d3,
            -c1 * h,
            c1 * r3, //
            c1 * r + s1 * d3,
            -s1 * h,
            s1 * r3, //
            0.0,
            r,
            h3,
        )
    }

    /// Wrist-centre velocity `J qd` (m/s).
    pub fn velocity(&self, qd: &Vector3) -> Vector3 {
        self.jacobian() * qd
    }

    /// Time derivative of the Jacobian along the joint velocity `qd` (paper eq. 22).
    pub fn jacobian_dot(&self, qd: &Vector3) -> Matrix3 {
        let Self { s1, c1, d3, r, h, r3, h3 } = *self;
        let w1 = qd[0];
        let w23 = qd[1] + qd[2];
        let rd = -h * qd[1] + r3 * qd[2];
        let hd = r * qd[1] + h3 * qd[2];
        let r3d = -h3 * w23;
        let h3d = r3 * w23;
        Matrix3::new(
            -c1 * w1 * r - s1 * rd - s1 * w1 * d3,
            s1 * w1 * h - c1 * hd,
            -s1 * w1 * r3 + c1 * r3d,
            -s1 * w1 * r + c1 * rd + c1 * w1 * d3,
            -c1 * w1 * h - s1 * hd,
            c1 * w1 * r3 + s1 * r3d,
            0.0,
            rd,
            h3d,
        )
    }

    /// Reach of the wrist centre in the arm plane (m): positive in front of the shoulder
    /// (right-arm configurations), negative behind it (left-arm).
    pub fn reach(&self) -> f64 {
        self.r
    }
}
