//! The direct adaptive fuzzy controller: configure once, then [`Controller::step`] every period.
//!
//! Per period:
//! 1. the reference at the plant time of the sample (so that skipped periods do not shift the
//!    trajectory);
//! 2. the errors: joint space `e = q_d - q`; task space `E = X_d - X`, mapped to the joints
//!    through the controller's own (possibly wrong) Jacobian, `e = Jhat^-1 E`,
//!    `edot = Jhat^-1 Edot` (the `Jdot` term dropped), where `X` is measured (`sensor`
//!    reading) or computed from `q` with the wrong model (`model` reading);
//! 3. per joint, `u_i = theta_i^T eps(e_i, edot_i)` (eq. 4);
//! 4. the adaptation law of [`crate::adaptation`].
//!
//! `step` never allocates and never panics. A non-finite input, or a Jacobian that cannot be
//! inverted, holds the previous command, skips the adaptation, and raises a flag.

use crate::adaptation::{self, AdaptationOptions, Law};
use crate::error::ControllerError;
use crate::fuzzy::{self, Theta};
use crate::lyapunov::Lyapunov;
use crate::reference::{RefPoint, Reference};
use kinematics::{ArmGeometry, LengthFactors, Matrix3, Vector3};

/// Where the task-space position `X` comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reading {
    /// Measured directly (a camera or a laser tracker): the true position.
    Sensor,
    /// Computed from the measured joint angles through the controller's own kinematic model.
    Model,
}

/// Everything the controller is configured with.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerConfig {
    /// Control period (s).
    pub period_s: f64,
    /// Update law (and with it, joint or task space).
    pub law: Law,
    /// Where `X` comes from (task-space laws only).
    pub reading: Reading,
    /// Half-width `a` of the error partition (rad).
    pub a_rad: f64,
    /// Half-width `b` of the error-rate partition (rad/s).
    pub b_rad_s: f64,
    /// `k1`, `k2` and `Q`, solved for `P`.
    pub lyapunov: Lyapunov,
    /// Adaptation gain `gamma`.
    pub gamma: f64,
    /// Initial rule centres per joint.
    pub theta0: [Theta; 3],
    /// Which joints adapt (a joint that does not keeps `theta0`, like simulation A's joint 2).
    pub adapt: [bool; 3],
    /// The controller's DH length factors (1 = the true robot).
    pub dh_factors: LengthFactors,
    /// The reference trajectory.
    pub reference: Reference,
    /// Options beyond the paper.
    pub options: AdaptationOptions,
}

impl ControllerConfig {
    fn validate(&self) -> Result<(), ControllerError> {
        let positive = |key: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(ControllerError::OutOfRange { key, value, expected: "finite and > 0" })
            }
        };
        positive("period_s", self.period_s)?;
        positive("a_rad", self.a_rad)?;
        positive("b_rad_s", self.b_rad_s)?;
        if !(self.gamma.is_finite() && self.gamma >= 0.0) {
            return Err(ControllerError::OutOfRange {
                key: "gamma",
                value: self.gamma,
                expected: "finite and >= 0",
            });
        }
        if let Some(t) = self.theta0.iter().flatten().find(|t| !t.is_finite()) {
            return Err(ControllerError::OutOfRange { key: "theta0", value: *t, expected: "finite" });
        }
        let o = &self.options;
        if let Some(b) = o.projection_bound {
            positive("projection_bound", b)?;
        }
        if !(o.sigma.is_finite() && o.sigma >= 0.0) {
            return Err(ControllerError::OutOfRange {
                key: "sigma",
                value: o.sigma,
                expected: "finite and >= 0",
            });
        }
        if !(o.dead_zone.is_finite() && o.dead_zone >= 0.0) {
            return Err(ControllerError::OutOfRange {
                key: "dead_zone",
                value: o.dead_zone,
                expected: "finite and >= 0",
            });
        }
        if self.reference.is_task_space() == (self.law == Law::Joint) {
            return Err(ControllerError::OutOfRange {
                key: "law",
                value: f64::NAN,
                expected: "the joint law with a joint-space reference, a task-space law with the circle",
            });
        }
        Ok(())
    }
}

/// What the controller reads each period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerInput {
    /// Plant time of the sample (s): the reference is evaluated there.
    pub time_s: f64,
    /// Measured joint angles (rad).
    pub q: Vector3,
    /// Measured joint speeds (rad/s).
    pub qd: Vector3,
    /// Measured wrist-centre position (m); used under the `sensor` reading only.
    pub x: Vector3,
    /// Measured wrist-centre velocity (m/s); used under the `sensor` reading only.
    pub xd: Vector3,
    /// Hold the adaptation this period: the plant reports that it is not following the
    /// commands (braked, or without commands), so the error is not the controller's to learn
    /// from. Without this, a braked arm winds the rule centres up without bound.
    pub hold_adaptation: bool,
}

/// Why a period's output is a held one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepFlags {
    /// An input was NaN or infinite.
    pub non_finite_input: bool,
    /// `Jhat` could not be inverted.
    pub singular_jacobian: bool,
}

impl StepFlags {
    /// Whether the output was held instead of computed.
    pub fn held(&self) -> bool {
        self.non_finite_input || self.singular_jacobian
    }
}

/// What the controller produces each period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerOutput {
    /// Plant time of the sample this period answered (s).
    pub time_s: f64,
    /// Command per joint (V or N m, joint sense).
    pub effort: Vector3,
    /// The reference (joint or task space).
    pub reference: RefPoint,
    /// The position `X` the controller used (task space; its model's under `model`).
    pub x_used: Vector3,
    /// Task-space error `E = X_d - X` in the controller's coordinates (zero in joint space).
    pub task_error: Vector3,
    /// Joint error fed to the fuzzy systems (rad).
    pub e: Vector3,
    /// Joint error rate fed to the fuzzy systems (rad/s).
    pub edot: Vector3,
    /// What went wrong, if anything.
    pub flags: StepFlags,
}

/// The controller.
#[derive(Debug, Clone)]
pub struct Controller {
    config: ControllerConfig,
    model: ArmGeometry,
    p_n: [f64; 2],
    theta: [Theta; 3],
    cycles: u64,
    last_effort: Vector3,
}

impl Controller {
    /// Checks the configuration and builds the controller.
    pub fn new(config: ControllerConfig) -> Result<Self, ControllerError> {
        config.validate()?;
        let model = ArmGeometry::PUMA560.scaled(config.dh_factors)?;
        Ok(Self {
            model,
            p_n: config.lyapunov.p_n(),
            theta: config.theta0,
            cycles: 0,
            last_effort: Vector3::zeros(),
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The controller's own kinematic model.
    pub fn model(&self) -> &ArmGeometry {
        &self.model
    }

    /// The current rule centres of each joint.
    pub fn theta(&self) -> &[Theta; 3] {
        &self.theta
    }

    /// Periods stepped so far.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    /// One control period.
    pub fn step(&mut self, input: &ControllerInput) -> ControllerOutput {
        let time_s = input.time_s;
        self.cycles += 1;
        let mut out = ControllerOutput { time_s, effort: self.last_effort, ..Default::default() };
        if !time_s.is_finite() {
            out.flags.non_finite_input = true;
            return out;
        }
        let reference = self.config.reference.at(time_s);
        out.reference = reference;
        let finite = [input.q, input.qd].iter().all(|v| v.iter().all(|x| x.is_finite()))
            && (self.config.reading == Reading::Model
                || [input.x, input.xd].iter().all(|v| v.iter().all(|x| x.is_finite())));
        if !finite {
            out.flags.non_finite_input = true;
            return out;
        }
        let [p12, p22] = self.p_n;
        // The per-joint errors and the scalar each joint's adaptation follows.
        let w: Vector3;
        if self.config.law == Law::Joint {
            out.e = reference.pos - input.q;
            out.edot = reference.vel - input.qd;
            w = out.e * p12 + out.edot * p22;
        } else {
            let arm = self.model.at_unchecked(&input.q);
            let j_hat: Matrix3 = arm.jacobian();
            let (x, xd) = match self.config.reading {
                Reading::Sensor => (input.x, input.xd),
                Reading::Model => (arm.position(), j_hat * input.qd),
            };
            out.x_used = x;
            let big_e = reference.pos - x;
            let big_edot = reference.vel - xd;
            out.task_error = big_e;
            // `solve` is `None` for a singular Jacobian; a nearly singular one can still
            // overflow, which counts as singular too.
            let lu = j_hat.lu();
            let solved = lu
                .solve(&big_e)
                .zip(lu.solve(&big_edot))
                .filter(|(e, edot)| e.iter().chain(edot.iter()).all(|x| x.is_finite()));
            let Some((e, edot)) = solved else {
                out.flags.singular_jacobian = true;
                return out;
            };
            out.e = e;
            out.edot = edot;
            w = match self.config.law {
                Law::Improved => j_hat.transpose() * (big_e * p12 + big_edot * p22),
                _ => e * p12 + edot * p22,
            };
        }
        let adapting = !input.hold_adaptation && w.norm() >= self.config.options.dead_zone;
        for i in 0..3 {
            let eps = fuzzy::firing(out.e[i], out.edot[i], self.config.a_rad, self.config.b_rad_s);
            out.effort[i] = fuzzy::output(&self.theta[i], &eps);
            if self.config.adapt[i] && adapting {
                adaptation::update(
                    &mut self.theta[i],
                    &self.config.theta0[i],
                    &eps,
                    w[i],
                    self.config.gamma,
                    self.config.period_s,
                    &self.config.options,
                );
            }
        }
        self.last_effort = out.effort;
        out
    }
}
