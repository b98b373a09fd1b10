//! The controller's lifecycle: configure once ([`Controller::new`]), then [`Controller::step`]
//! every period; [`Controller::reset`], [`Controller::snapshot`] and [`Controller::restore`]
//! for a bumpless hand-over and for learning that survives a restart.
//!
//! Per step:
//! 1. the errors: joint space `e = q_d - q`; task space `E = X_d - X`, mapped to the joints
//!    through the controller's own (possibly wrong) Jacobian, `e = Jhat^-1 E`,
//!    `edot = Jhat^-1 Edot` (the `Jdot` term dropped), where `X` is measured (`sensor`
//!    reading) or computed from `q` with the wrong model (`model` reading);
//! 2. per joint, `u_i = theta_i^T eps(e_i, edot_i)` (eq. 4);
//! 3. the adaptation law of [`crate::adaptation`], integrated over the measured `dt`.
//!
//! With a kinematic estimator ([`crate::estimator`]) the model's lengths are updated first,
//! from the measured `X` and `q`, and step 1 uses the new model.
//!
//! `step` never allocates, never panics, makes no system call and runs in bounded time (no
//! loop depends on the data). A non-finite input, a stale one (`dt <= 0`), or a Jacobian that
//! cannot be inverted holds the previous effort, skips the adaptation, and says so in
//! [`Output::flags`].

use crate::adaptation::{self, AdaptationOptions, Law};
use crate::config::{Config, Reading};
use crate::error::{ConfigError, RestoreError};
use crate::estimator::{Estimator, EstimatorKind};
use crate::fuzzy::{self, RULES, Theta};
use crate::lyapunov::Lyapunov;
use crate::reference::RefPoint;
use kinematics::{ArmGeometry, LengthFactors, Matrix3, Vector3};

/// What the host gives the controller each period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Input {
    /// Measured time since the sample of the previous step (s); the nominal period when there
    /// was none. `dt <= 0` (the same sample again) or non-finite: a stale input, held.
    pub dt_s: f64,
    /// The reference: joint angles (rad) for the joint law, the wrist-centre position (m) for
    /// the task-space laws; with its velocity. The acceleration is not used by the paper's law.
    pub reference: RefPoint,
    /// Measured joint angles (rad).
    pub q: Vector3,
    /// Measured joint speeds (rad/s).
    pub qd: Vector3,
    /// Measured wrist-centre position (m); used by the task-space laws under `sensor` only.
    pub x: Vector3,
    /// Measured wrist-centre velocity (m/s); likewise.
    pub xd: Vector3,
    /// Hold the adaptation of each joint this period: the plant says the joint is not
    /// following the commands (braked, or without commands), so its error is not the
    /// controller's to learn from. Without this, a braked arm winds the rule centres up without
    /// bound. Brakes act per joint, and so does this.
    pub hold_adaptation: [bool; 3],
}

/// The measured `dt` of successive samples, as [`Input::dt_s`] wants it: the time since the
/// previous sample, and the nominal period for the first one, which has nothing to measure
/// from. The offline simulator, the link and a host loop all take it from here, so that they
/// integrate the same steps.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SampleClock {
    last_s: Option<f64>,
}

impl SampleClock {
    /// A clock that has seen no sample.
    pub const fn new() -> Self {
        Self { last_s: None }
    }

    /// The `dt` of the sample at `sample_s`, which becomes the previous one.
    pub fn dt(&mut self, sample_s: f64, nominal_s: f64) -> f64 {
        let dt = self.last_s.map_or(nominal_s, |last| sample_s - last);
        self.last_s = Some(sample_s);
        dt
    }

    /// Forgets the previous sample: the next one starts a new stream (a restarted plant).
    pub fn restart(&mut self) {
        self.last_s = None;
    }

    /// The time of the previous sample, if any.
    pub fn last_s(&self) -> Option<f64> {
        self.last_s
    }
}

/// What happened in a step: a bit set, so that C hosts read the same word.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct Flags(pub u32);

impl Flags {
    /// A measured value or the reference was NaN or infinite: effort held.
    pub const NON_FINITE_INPUT: u32 = 1 << 0;
    /// `Jhat` could not be inverted: effort held.
    pub const SINGULAR_JACOBIAN: u32 = 1 << 1;
    /// `dt <= 0` or non-finite, a sample already used: effort held.
    pub const STALE_INPUT: u32 = 1 << 2;
    /// `dt` was longer than `max_dt_s`; the adaptation integrated `max_dt_s`.
    pub const DT_CLAMPED: u32 = 1 << 3;
    /// The host asked to hold the adaptation of a joint or more; the effort was computed.
    pub const ADAPTATION_HELD: u32 = 1 << 4;
    /// The kinematic estimator updated the model's lengths this step (it was on and the arm
    /// moved; see [`crate::estimator`]).
    pub const ESTIMATE_UPDATED: u32 = 1 << 5;
    /// The effort was clamped to the drives' limit (`effort_limit`) on some joint.
    pub const EFFORT_CLAMPED: u32 = 1 << 6;
    /// Anti-windup (`anti_windup`) held the adaptation of a joint or more: its effort was at
    /// the limit and the adaptation would have pushed it further out.
    pub const WINDUP_HELD: u32 = 1 << 7;
    /// The flags that mean the effort is the previous one.
    pub const HELD: u32 = Self::NON_FINITE_INPUT | Self::SINGULAR_JACOBIAN | Self::STALE_INPUT;

    /// Whether the effort was held instead of computed.
    pub fn held(self) -> bool {
        self.0 & Self::HELD != 0
    }

    /// Whether every bit of `flag` is set.
    pub fn contains(self, flag: u32) -> bool {
        self.0 & flag == flag
    }
}

/// What the controller produces each period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Output {
    /// Command per joint (V or N m, joint sense).
    pub effort: Vector3,
    /// The position `X` the controller used (task space; its model's under `model`).
    pub x_used: Vector3,
    /// Task-space error `E = X_d - X` in the controller's coordinates (zero in joint space).
    pub task_error: Vector3,
    /// Joint error fed to the fuzzy systems (rad).
    pub e: Vector3,
    /// Joint error rate fed to the fuzzy systems (rad/s).
    pub edot: Vector3,
    /// The factors (a2, a3, d3, d4) of the model this step used: the estimate with an
    /// estimator, the configured `dh_factors` without.
    pub factors: [f64; 4],
    /// What happened.
    pub flags: Flags,
}

/// Format version of [`Snapshot`]; bumped when its meaning changes. 2: the model's factors.
pub const SNAPSHOT_VERSION: u32 = 2;

/// The learned state of a controller: enough to resume it elsewhere or after a restart.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize), serde(deny_unknown_fields))]
pub struct Snapshot {
    /// [`SNAPSHOT_VERSION`] when taken.
    pub version: u32,
    /// The law of the controller it was taken from.
    pub law: Law,
    /// Rule centres of the three joints.
    pub theta: [Theta; 3],
    /// Steps taken.
    pub cycles: u64,
    /// The last effort (V or N m): a restored controller holds it until its first step.
    pub last_effort: [f64; 3],
    /// The model's factors (a2, a3, d3, d4): what an estimator has learned. Absent from a
    /// version-1 file, which is then refused for its version.
    #[cfg_attr(feature = "serde", serde(default = "unknown_factors"))]
    pub dh_factors: [f64; 4],
}

#[cfg(feature = "serde")]
fn unknown_factors() -> [f64; 4] {
    [f64::NAN; 4]
}

/// The controller: configure with [`Controller::new`], then [`Controller::step`] every period.
///
/// ```
/// use afc::{Config, Controller, Input};
/// use afc::reference::Reference;
/// use kinematics::{ArmGeometry, IkBranch};
///
/// // Configure once, off the real-time path: every range check and the Lyapunov solve.
/// let mut controller = Controller::new(Config::paper_d()).expect("the paper's preset is valid");
/// let circle = Reference::paper_circle();
/// // The arm at rest on the circle's start.
/// let q = ArmGeometry::PUMA560.inverse(&circle.at(0.0).pos, IkBranch::LEFT_UP).unwrap();
/// let x = ArmGeometry::PUMA560.forward(&q).unwrap();
/// // Then once per period: the measured dt, the caller's reference, the measured state.
/// let input = Input { dt_s: 1e-3, reference: circle.at(0.001), q, x, ..Input::default() };
/// let output = controller.step(&input);
/// assert!(!output.flags.held());
/// assert!(output.effort.iter().all(|v| v.is_finite()));
/// // The learned state, for a bumpless hand-over or a restart.
/// let saved = controller.snapshot();
/// controller.reset();
/// controller.restore(&saved).expect("same law, finite values");
/// assert_eq!(controller.snapshot(), saved);
/// ```
#[derive(Debug, Clone)]
pub struct Controller {
    config: Config,
    model: ArmGeometry,
    lyapunov: Lyapunov,
    options: AdaptationOptions,
    theta0: Theta,
    theta: [Theta; 3],
    cycles: u64,
    last_effort: Vector3,
    estimator: Estimator,
}

impl Controller {
    /// Configure: checks every setting, solves `P`, builds the kinematic model. Off the
    /// real-time path; the only place a configuration can fail.
    pub fn new(config: Config) -> Result<Self, ConfigError> {
        config.validate()?;
        let lyapunov = Lyapunov::solve(config.k1, config.k2, config.q)?;
        let model = ArmGeometry::PUMA560.scaled(LengthFactors::from_array(config.dh_factors))?;
        let theta0 = fuzzy::theta0().map(|t| t * config.theta0_scale);
        Ok(Self {
            model,
            lyapunov,
            options: AdaptationOptions {
                projection_bound: config.projection_bound,
                sigma: config.sigma,
                dead_zone: config.dead_zone,
            },
            theta0,
            theta: [theta0; 3],
            cycles: 0,
            last_effort: Vector3::zeros(),
            estimator: Estimator::new(config.estimator, config.dh_factors),
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The solved Lyapunov equation (`P`, `p_n`).
    pub fn lyapunov(&self) -> &Lyapunov {
        &self.lyapunov
    }

    /// The controller's own kinematic model (with an estimator, the current estimate).
    pub fn model(&self) -> &ArmGeometry {
        &self.model
    }

    /// The factors (a2, a3, d3, d4) of the model: the estimate, or the configured ones.
    pub fn factors(&self) -> [f64; 4] {
        self.estimator.factors()
    }

    fn estimating(&self) -> bool {
        self.config.estimator.kind != EstimatorKind::Off
    }

    /// The current rule centres of each joint.
    pub fn theta(&self) -> &[Theta; 3] {
        &self.theta
    }

    /// The initial rule centres (Table 1 times `theta0_scale`), the same for every joint.
    pub fn theta0(&self) -> &Theta {
        &self.theta0
    }

    /// Steps taken.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    /// Back to the configured start: `theta0`, no steps, zero effort, the configured model.
    pub fn reset(&mut self) {
        self.theta = [self.theta0; 3];
        self.cycles = 0;
        self.last_effort = Vector3::zeros();
        self.estimator.set_factors(self.config.dh_factors);
        self.model = self.estimator.model();
    }

    /// The learned state, to restore here or in another controller of the same law.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            version: SNAPSHOT_VERSION,
            law: self.config.law,
            theta: self.theta,
            cycles: self.cycles,
            last_effort: self.last_effort.into(),
            dh_factors: self.estimator.factors(),
        }
    }

    /// Resumes from a snapshot; refuses one of another version or law, or with a non-finite
    /// value, and then changes nothing. With an estimator the model resumes from the
    /// snapshot's factors (which must lie in its box), as the prior of a new fit; without one
    /// the configured model stays, the snapshot's factors being those of its own configuration.
    pub fn restore(&mut self, snapshot: &Snapshot) -> Result<(), RestoreError> {
        if snapshot.version != SNAPSHOT_VERSION {
            return Err(RestoreError::Version { found: snapshot.version, expected: SNAPSHOT_VERSION });
        }
        if snapshot.law != self.config.law {
            return Err(RestoreError::Law { found: snapshot.law, expected: self.config.law });
        }
        for (joint, theta) in snapshot.theta.iter().enumerate() {
            if let Some(index) = theta.iter().position(|t| !t.is_finite()) {
                return Err(RestoreError::NonFinite { joint, index });
            }
        }
        if let Some(joint) = snapshot.last_effort.iter().position(|v| !v.is_finite()) {
            return Err(RestoreError::NonFinite { joint, index: RULES });
        }
        if let Some(joint) = snapshot.dh_factors.iter().position(|v| !v.is_finite()) {
            return Err(RestoreError::NonFinite { joint, index: RULES + 1 });
        }
        let [lo, hi] = self.config.estimator.factor_box;
        if self.estimating()
            && let Some((index, &value)) =
                snapshot.dh_factors.iter().enumerate().find(|(_, f)| !(lo..=hi).contains(*f))
        {
            return Err(RestoreError::FactorOutsideBox { index, value });
        }
        self.theta = snapshot.theta;
        self.cycles = snapshot.cycles;
        self.last_effort = Vector3::from(snapshot.last_effort);
        if self.estimating() {
            self.estimator.set_factors(snapshot.dh_factors);
            self.model = self.estimator.model();
        }
        Ok(())
    }

    /// Changes live settings ([`crate::live`]) between two steps: the configuration it makes
    /// is checked as [`Self::new`] checks one and `P` solved again, then taken whole; refused,
    /// nothing changes. The learned state (rule centres, model, steps) is kept. Never
    /// allocates: a real-time loop may call it between cycles.
    pub fn change(&mut self, change: &crate::live::Change) -> Result<(), ConfigError> {
        let config = change.applied_to(&self.config);
        config.validate()?;
        let lyapunov = Lyapunov::solve(config.k1, config.k2, config.q)?;
        self.config = config;
        self.lyapunov = lyapunov;
        Ok(())
    }

    /// The task-space law's errors: `E` and `Edot` in task space, taken to the joints through
    /// `Jhat^-1` into `out`, and the scalar each joint's adaptation follows (`Jhat^T (E p12 +
    /// Edot p22)` for the improved law, `e p12 + edot p22` otherwise); `None`, flagged, for a
    /// singular Jacobian.
    fn task_space_errors(&self, input: &Input, p12: f64, p22: f64, out: &mut Output) -> Option<Vector3> {
        let reference = &input.reference;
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
            out.flags.0 |= Flags::SINGULAR_JACOBIAN;
            return None;
        };
        out.e = e;
        out.edot = edot;
        Some(match self.config.law {
            Law::Improved => j_hat.transpose() * (big_e * p12 + big_edot * p22),
            _ => e * p12 + edot * p22,
        })
    }

    /// One control period. Never allocates, never panics.
    pub fn step(&mut self, input: &Input) -> Output {
        self.cycles += 1;
        let mut out =
            Output { effort: self.last_effort, factors: self.estimator.factors(), ..Default::default() };
        let task_space = self.config.law.is_task_space();
        let finite = |v: &Vector3| v.iter().all(|x| x.is_finite());
        if !(input.dt_s.is_finite() && input.dt_s > 0.0) {
            out.flags.0 |= Flags::STALE_INPUT;
            return out;
        }
        let measured_x = task_space && self.config.reading == Reading::Sensor;
        if ![input.reference.pos, input.reference.vel, input.q, input.qd].iter().all(finite)
            || (measured_x && !(finite(&input.x) && finite(&input.xd)))
        {
            out.flags.0 |= Flags::NON_FINITE_INPUT;
            return out;
        }
        let dt = if input.dt_s > self.config.max_dt_s {
            out.flags.0 |= Flags::DT_CLAMPED;
            self.config.max_dt_s
        } else {
            input.dt_s
        };
        // The lengths first, so that this step's Jhat (and the model reading's X) come from
        // the newest estimate.
        if task_space && self.estimating() && self.estimator.update(&input.q, &input.qd, &input.x) {
            self.model = self.estimator.model();
            out.factors = self.estimator.factors();
            out.flags.0 |= Flags::ESTIMATE_UPDATED;
        }
        let reference = &input.reference;
        let [p12, p22] = self.lyapunov.p_n();
        // The per-joint errors and the scalar each joint's adaptation follows.
        let w: Vector3 = if task_space {
            match self.task_space_errors(input, p12, p22, &mut out) {
                Some(w) => w,
                None => return out,
            }
        } else {
            out.e = reference.pos - input.q;
            out.edot = reference.vel - input.qd;
            out.e * p12 + out.edot * p22
        };
        if input.hold_adaptation.iter().any(|&h| h) {
            out.flags.0 |= Flags::ADAPTATION_HELD;
        }
        let adapting = w.norm() >= self.options.dead_zone;
        for i in 0..3 {
            let eps = fuzzy::firing(out.e[i], out.edot[i], self.config.a_rad, self.config.b_rad_s);
            out.effort[i] = fuzzy::output(&self.theta[i], &eps);
            // The effort is a convex combination of the centres, and each moves by `gamma w_i
            // eps_k`: the adaptation moves the effort the way `w_i` points.
            let winding_up = self.config.anti_windup
                && self.config.effort_limit.is_some_and(|l| out.effort[i].abs() >= l[i])
                && out.effort[i] * w[i] > 0.0;
            if winding_up {
                out.flags.0 |= Flags::WINDUP_HELD;
            }
            if self.config.adapt[i] && adapting && !input.hold_adaptation[i] && !winding_up {
                adaptation::update(
                    &mut self.theta[i],
                    &self.theta0,
                    &eps,
                    w[i],
                    self.config.gamma,
                    dt,
                    &self.options,
                );
            }
        }
        if let Some(limit) = self.config.effort_limit {
            for (u, l) in out.effort.iter_mut().zip(limit) {
                if u.abs() > l {
                    *u = u.clamp(-l, l);
                    out.flags.0 |= Flags::EFFORT_CLAMPED;
                }
            }
        }
        self.last_effort = out.effort;
        out
    }
}
