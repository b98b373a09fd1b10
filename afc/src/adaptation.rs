//! The adaptation laws (paper eqs. 18 and 37), integrated by forward Euler at the control period.
//!
//! Each law drives joint `i`'s rule centres along its own firing strengths:
//! `theta_i' = gamma * w_i * eps(z_i)`, with the scalar `w_i`
//!
//! - joint space and task space through the inverse Jacobian (eq. 18, sections 4.1-4.2):
//!   `w_i = p12 e_i + p22 edot_i`, on the joint errors (for the task-space law,
//!   `e = Jhat^-1 E`);
//! - the improved law (eq. 37, dimensions made consistent): `s = p12 E + p22 Edot` in task
//!   space and `w = Jhat^T s`.
//!
//! Options beyond the paper, all off when reproducing it: a box projection `|theta| <= bound`,
//! sigma-modification (a leak `-sigma (theta - theta0)`), and a dead zone that stops adaptation
//! while the error signal `|w|` (Euclidean over the joints) is below a threshold.

use crate::fuzzy::{Firing, Theta};

/// Which update law drives the rule centres.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize), serde(rename_all = "snake_case"))]
#[repr(u32)]
pub enum Law {
    /// Joint space, eq. (18).
    Joint,
    /// Task space through the inverse Jacobian (sections 4.1-4.2), eq. (18) on `Jhat^-1 E`.
    InverseJacobian,
    /// The improved task-space law, eq. (37): `w = Jhat^T (p12 E + p22 Edot)`.
    Improved,
}

impl Law {
    /// Whether the law works in task space (its reference is a wrist-centre position).
    pub fn is_task_space(self) -> bool {
        self != Self::Joint
    }

    /// The name used in scenario files and summaries.
    pub fn name(self) -> &'static str {
        match self {
            Self::Joint => "joint",
            Self::InverseJacobian => "inverse_jacobian",
            Self::Improved => "improved",
        }
    }
}

/// Robustness options of the update (all off by default).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AdaptationOptions {
    /// Box projection: every centre is kept in `[-bound, bound]`. With the bound at the drive
    /// limit, `|u| <= bound` always (u is a convex combination of the centres).
    pub projection_bound: Option<f64>,
    /// Sigma-modification leak rate (1/s); 0 is off.
    pub sigma: f64,
    /// Dead zone on `|w|`; 0 is off.
    pub dead_zone: f64,
}

/// One forward-Euler step of `theta_i' = gamma w_i eps_i - sigma (theta_i - theta0_i)` for one joint.
pub fn update(
    theta: &mut Theta,
    theta0: &Theta,
    eps: &Firing,
    w: f64,
    gamma: f64,
    dt: f64,
    options: &AdaptationOptions,
) {
    for ((t, t0), e) in theta.iter_mut().zip(theta0).zip(eps) {
        *t += dt * (gamma * w * e - options.sigma * (*t - t0));
        if let Some(bound) = options.projection_bound {
            *t = t.clamp(-bound, bound);
        }
    }
}
