//! Reference trajectories: the joint-space trajectory of simulation A and the task-space circle
//! of simulations B-D (paper eq. 21), each with velocity and acceleration.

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
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CirclePhase {
    /// The paper's `phi = omega t`: from rest to full speed in no time at `t = 0`.
    Paper,
    /// `phi = omega (t - tau (1 - exp(-t / tau)))`: the same circle, reached without the jump
    /// (the speed rises as `1 - exp(-t / tau)`).
    Smoothed {
        /// Time constant `tau` (s).
        tau_s: f64,
    },
}

/// A reference trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reference {
    /// Joint space: `q_d = q0 + A (1 - cos(pi t / T)) / 2`, from rest at `q0` to `q0 + A` in `T`.
    JointCosine {
        /// Start (rad).
        q0: Vector3,
        /// Amplitude `A` (rad).
        amplitude: Vector3,
        /// Half period `T` (s): the time from `q0` to `q0 + A`.
        half_period_s: f64,
    },
    /// Task space: `x = cx + R sin(phi)`, `y = cy + R cos(phi)`, `z = cz` (paper eq. 21 with
    /// `R = 0.203`, centre `(0, 0, 0.4013)`, `omega = pi`).
    Circle {
        /// Centre (m, shoulder frame).
        center: Vector3,
        /// Radius `R` (m).
        radius_m: f64,
        /// Angular rate `omega` at full speed (rad/s).
        rate_rad_s: f64,
        /// How the phase starts.
        phase: CirclePhase,
    },
}

impl Reference {
    /// Whether the reference is in task space (metres) rather than joint space (radians).
    pub fn is_task_space(&self) -> bool {
        matches!(self, Self::Circle { .. })
    }

    /// The reference at time `t_s`.
    pub fn at(&self, t_s: f64) -> RefPoint {
        match *self {
            Self::JointCosine { q0, amplitude, half_period_s: t_half } => {
                let w = std::f64::consts::PI / t_half;
                let (s, c) = (w * t_s).sin_cos();
                RefPoint {
                    pos: q0 + amplitude * (0.5 * (1.0 - c)),
                    vel: amplitude * (0.5 * w * s),
                    acc: amplitude * (0.5 * w * w * c),
                }
            }
            Self::Circle { center, radius_m: r, rate_rad_s: w, phase } => {
                let (phi, dphi, ddphi) = match phase {
                    CirclePhase::Paper => (w * t_s, w, 0.0),
                    CirclePhase::Smoothed { tau_s } => {
                        let decay = (-t_s / tau_s).exp();
                        (w * (t_s - tau_s * (1.0 - decay)), w * (1.0 - decay), w * decay / tau_s)
                    }
                };
                let (s, c) = phi.sin_cos();
                RefPoint {
                    pos: center + Vector3::new(r * s, r * c, 0.0),
                    vel: Vector3::new(r * c, -r * s, 0.0) * dphi,
                    acc: Vector3::new(r * c, -r * s, 0.0) * ddphi
                        + Vector3::new(-r * s, -r * c, 0.0) * (dphi * dphi),
                }
            }
        }
    }
}
