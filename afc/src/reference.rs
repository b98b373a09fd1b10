//! Reference trajectories a host may use or replace with its own: the joint-space trajectory
//! of simulation A and the task-space circle of simulations B-D (paper eq. 21), each with
//! velocity and acceleration. Field names are a scenario file's `[reference]` keys.

use crate::error::ConfigError;
use crate::math::{exp, sin_cos};
use kinematics::Vector3;

/// Position, velocity and acceleration of a reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RefPoint {
    /// Position (rad or m).
    pub pos: Vector3,
    /// Velocity (rad/s or m/s).
    pub vel: Vector3,
    /// Acceleration (rad/s^2 or m/s^2).
    pub acc: Vector3,
}

/// How the circle's phase starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize), serde(rename_all = "snake_case"))]
pub enum CirclePhase {
    /// The paper's `phi = omega t`: from rest to full speed in no time at `t = 0`.
    Paper,
    /// `phi = omega (t - tau (1 - exp(-t / tau)))`: the same circle, reached without the jump
    /// (the speed rises as `1 - exp(-t / tau)`).
    Smoothed,
}

/// A reference trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Deserialize, serde::Serialize),
    serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")
)]
pub enum Reference {
    /// Joint space: `q_d = q0 + A (1 - cos(pi t / T)) / 2`, from rest at `q0` to `q0 + A` in `T`.
    JointCosine {
        /// Start `q0` (rad).
        q0_rad: [f64; 3],
        /// Amplitude `A` (rad).
        amplitude_rad: [f64; 3],
        /// Half period `T` (s): the time from `q0` to `q0 + A`.
        half_period_s: f64,
    },
    /// Task space: `x = cx + R sin(phi)`, `y = cy + R cos(phi)`, `z = cz` (paper eq. 21 with
    /// `R = 0.203`, centre `(0, 0, 0.4013)`, `omega = pi`).
    Circle {
        /// Centre (m, shoulder frame).
        center_m: [f64; 3],
        /// Radius `R` (m).
        radius_m: f64,
        /// Angular rate `omega` at full speed (rad/s).
        rate_rad_s: f64,
        /// How the phase starts.
        phase: CirclePhase,
        /// `tau` of the smoothed phase (s); unused by the paper's phase.
        smoothing_tau_s: f64,
    },
}

impl Reference {
    /// The paper's circle (eq. 21) with its phase `pi t`.
    pub const fn paper_circle() -> Self {
        Self::Circle {
            center_m: [0.0, 0.0, 0.4013],
            radius_m: 0.203,
            rate_rad_s: core::f64::consts::PI,
            phase: CirclePhase::Paper,
            smoothing_tau_s: 1.0,
        }
    }

    /// Simulation A's joint trajectory: from `(0, 0.5, -1)` by `(0.5, 0, 0.5)` rad in 2.5 s.
    pub const fn paper_joint() -> Self {
        Self::JointCosine { q0_rad: [0.0, 0.5, -1.0], amplitude_rad: [0.5, 0.0, 0.5], half_period_s: 2.5 }
    }

    /// Whether the reference is in task space (metres) rather than joint space (radians).
    pub fn is_task_space(&self) -> bool {
        matches!(self, Self::Circle { .. })
    }

    /// Every range check of a reference; the key names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let check = |key, value: f64, ok: bool, expected| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(ConfigError::OutOfRange { key, value, expected })
            }
        };
        let finite =
            |key, values: &[f64]| values.iter().try_for_each(|&v| check(key, v, true, "finite numbers"));
        match *self {
            Self::JointCosine { q0_rad, amplitude_rad, half_period_s } => {
                finite("q0_rad", &q0_rad)?;
                finite("amplitude_rad", &amplitude_rad)?;
                check("half_period_s", half_period_s, half_period_s > 0.0, "a finite number > 0")
            }
            Self::Circle { center_m, radius_m, rate_rad_s, smoothing_tau_s, .. } => {
                finite("center_m", &center_m)?;
                check("radius_m", radius_m, radius_m > 0.0, "a finite number > 0")?;
                finite("rate_rad_s", &[rate_rad_s])?;
                check("smoothing_tau_s", smoothing_tau_s, smoothing_tau_s > 0.0, "a finite number > 0")
            }
        }
    }

    /// The reference at time `t_s`.
    pub fn at(&self, t_s: f64) -> RefPoint {
        match *self {
            Self::JointCosine { q0_rad, amplitude_rad, half_period_s: t_half } => {
                let (q0, amplitude) = (Vector3::from(q0_rad), Vector3::from(amplitude_rad));
                let w = core::f64::consts::PI / t_half;
                let (s, c) = sin_cos(w * t_s);
                RefPoint {
                    pos: q0 + amplitude * (0.5 * (1.0 - c)),
                    vel: amplitude * (0.5 * w * s),
                    acc: amplitude * (0.5 * w * w * c),
                }
            }
            Self::Circle { center_m, radius_m: r, rate_rad_s: w, phase, smoothing_tau_s: tau_s } => {
                let (phi, dphi, ddphi) = match phase {
                    CirclePhase::Paper => (w * t_s, w, 0.0),
                    CirclePhase::Smoothed => {
                        let decay = exp(-t_s / tau_s);
                        (w * (t_s - tau_s * (1.0 - decay)), w * (1.0 - decay), w * decay / tau_s)
                    }
                };
                let (s, c) = sin_cos(phi);
                RefPoint {
                    pos: Vector3::from(center_m) + Vector3::new(r * s, r * c, 0.0),
                    vel: Vector3::new(r * c, -r * s, 0.0) * dphi,
                    acc: Vector3::new(r * c, -r * s, 0.0) * ddphi
                        + Vector3::new(-r * s, -r * c, 0.0) * (dphi * dphi),
                }
            }
        }
    }
}
