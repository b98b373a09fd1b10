//! Closed-form inverse kinematics of the wrist centre, all four branches.
//!
//! The arm plane (turned by `q1`) holds a planar two-link arm: the upper arm `a2`, and the
//! forearm from elbow to wrist centre, of length `L3 = hypot(a3, d4)` at the fixed angle
//! `phi = atan2(d4, a3)` from link 3's x axis. With `beta = q3 + phi` the wrist centre is
//! `(r, h) = a2 (c2, s2) + L3 (cos(q2 + beta), sin(q2 + beta))`.
//!
//! Branches, defined geometrically:
//! - **right arm**: the wrist centre is in front of the shoulder in the arm plane (`r > 0`),
//!   as in the zero pose (which Paul calls "righty"); **left arm**: behind it (`r < 0`);
//! - **elbow up**: the elbow lies above the line from the shoulder to the wrist centre.
//!
//! Angles come back in the representative that contains the PUMA's joint-limit window:
//! `q1` in (-pi, pi], `q2` in [-pi/2, 3 pi/2), `q3 = beta - phi` in [-pi - phi, pi - phi].

use crate::Vector3;
use crate::dh::ArmGeometry;
use crate::error::{KinematicsError, check_finite};
use crate::forward::ArmState;
use crate::math::{acos, atan2, cos, hypot, sin, sqrt};
use core::f64::consts::{FRAC_PI_2, PI, TAU};

/// Which side of the shoulder the wrist centre is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ArmBranch {
    /// Wrist centre behind the shoulder in the arm plane (`r < 0`).
    Left,
    /// Wrist centre in front of the shoulder in the arm plane (`r > 0`).
    Right,
}

/// Whether the elbow is above or below the shoulder-to-wrist line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ElbowBranch {
    /// Elbow above the line from shoulder to wrist centre.
    Up,
    /// Elbow below it.
    Down,
}

/// One of the four inverse-kinematics solutions. The default is left arm, elbow up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct IkBranch {
    /// Left or right arm.
    pub arm: ArmBranch,
    /// Elbow up or down.
    pub elbow: ElbowBranch,
}

impl IkBranch {
    /// Left arm, elbow up: the default branch.
    pub const LEFT_UP: Self = Self { arm: ArmBranch::Left, elbow: ElbowBranch::Up };
    /// All four branches.
    pub const ALL: [Self; 4] = [
        Self::LEFT_UP,
        Self { arm: ArmBranch::Left, elbow: ElbowBranch::Down },
        Self { arm: ArmBranch::Right, elbow: ElbowBranch::Up },
        Self { arm: ArmBranch::Right, elbow: ElbowBranch::Down },
    ];
}

impl Default for IkBranch {
    fn default() -> Self {
        Self::LEFT_UP
    }
}

impl ArmGeometry {
    /// Forearm length from elbow to wrist centre, and its angle from link 3's x axis.
    fn forearm(&self) -> (f64, f64) {
        (hypot(self.a3_m, self.d4_m), atan2(self.d4_m, self.a3_m))
    }

    /// Joint angles that put the wrist centre at `x` (m, shoulder frame) on `branch`.
    pub fn inverse(&self, x: &Vector3, branch: IkBranch) -> Result<Vector3, KinematicsError> {
        check_finite("position", x.as_slice())?;
        let ArmGeometry { a2_m: a2, d3_m: d3, .. } = *self;
        let (l3, phi) = self.forearm();
        let radial = hypot(x.x, x.y);
        let reach_sq = radial * radial - d3 * d3;
        let r_abs = sqrt(reach_sq.max(0.0));
        let r = match branch.arm {
            ArmBranch::Right => r_abs,
            ArmBranch::Left => -r_abs,
        };
        let elbow_cos = (r * r + x.z * x.z - a2 * a2 - l3 * l3) / (2.0 * a2 * l3);
        if reach_sq < 0.0 || elbow_cos.abs() > 1.0 {
            return Err(KinematicsError::Unreachable { radial_m: radial, d3_m: d3, elbow_cos });
        }
        // Elbow above the shoulder-wrist line means sin(beta) < 0 for a right arm and > 0 for
        // a left arm (the cross product of wrist and elbow directions is -a2 L3 sin(beta)).
        let beta_sign = match (branch.arm, branch.elbow) {
            (ArmBranch::Right, ElbowBranch::Up) | (ArmBranch::Left, ElbowBranch::Down) => -1.0,
            (ArmBranch::Right, ElbowBranch::Down) | (ArmBranch::Left, ElbowBranch::Up) => 1.0,
        };
        let beta = beta_sign * acos(elbow_cos);
        let q1 = wrap_pi(atan2(x.y, x.x) - atan2(-d3, r));
        let q2 = wrap_pi(atan2(x.z, r) - atan2(l3 * sin(beta), a2 + l3 * cos(beta)));
        let q2 = if q2 < -FRAC_PI_2 { q2 + TAU } else { q2 };
        Ok(Vector3::new(q1, q2, beta - phi))
    }

    /// The branch that the configuration `q` lies on.
    pub fn branch_of(&self, q: &Vector3) -> Result<IkBranch, KinematicsError> {
        let state: ArmState = self.at(q)?;
        let (_, phi) = self.forearm();
        let arm = if state.reach() >= 0.0 { ArmBranch::Right } else { ArmBranch::Left };
        let sin_beta = sin(q[2] + phi);
        let elbow_up = match arm {
            ArmBranch::Right => sin_beta < 0.0,
            ArmBranch::Left => sin_beta > 0.0,
        };
        let elbow = if elbow_up { ElbowBranch::Up } else { ElbowBranch::Down };
        Ok(IkBranch { arm, elbow })
    }
}

/// `angle` wrapped into (-pi, pi].
fn wrap_pi(angle: f64) -> f64 {
    let r = angle % TAU;
    let w = if r < 0.0 { r + TAU } else { r };
    if w > PI { w - TAU } else { w }
}
