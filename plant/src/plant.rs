//! The PUMA 560 emulator: arm dynamics, drives, end stops, a brake and disturbances,
//! advanced one control period at a time.
//!
//! Each [`Plant::tick`] latches the command at the drives' latch and holds it until the next
//! (zero-order hold), and integrates the 9-state system `[q, qd, i]` ([`Integrator`]): by
//! default in one explicit Runge-Kutta step from latch to latch, read at the tick's end; or in
//! two steps split at the latch; or with RK4 over `substeps` equal sub-steps. End
//! stops are inelastic: a joint that passes its limit is put back on it and its outward speed
//! is dropped. The brake holds the chosen joints still (their acceleration is constrained to
//! zero; the others move as the constrained system does). The configuration is checked once,
//! in [`Plant::new`]; `tick` never allocates and never panics.

use crate::disturbance::{self, Disturbance, DisturbanceKind};
use crate::drive::JointLimits;
use crate::dynamics::{Angles, Dynamics, Method};
use crate::error::PlantError;
use crate::friction::{DEFAULT_SMOOTHING_RAD_S, Friction};
use crate::integrator::{
    DP5, RK6, TSIT5, erk_stages_from, erk_step, erk_step_from, rk4_step, rk4_step_from, tsit5_dense,
};
use crate::motor::{
    Actuator, DEFAULT_MOTOR_TORQUE_LIMIT_NM, EffortKind, MotorConstants, inductance_voltage, joint_torque,
};
use crate::noise::SensorNoise;
use crate::params::{DRIVES, JOINT_LIMITS_RAD, RATED_PAYLOAD_KG};
use kinematics::{ArmGeometry, Vector3};
use nalgebra::SVector;

/// Most disturbances a plant can carry.
pub const MAX_DISTURBANCES: usize = 8;

/// The emulator's state vector: `q` (rad), `qd` (rad/s), armature current (A, joint sense).
type State = SVector<f64, 9>;

/// Everything that defines a plant run: a scenario file's `[plant]` section (the start `q0`
/// and the period are set by the scenario, not written in it). Checked once, by [`Plant::new`].
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    /// How the joints are driven (and so the unit of the commands).
    pub actuation: EffortKind,
    /// The grid the latch is placed on (`latch_substeps` of `substeps` into the tick); with
    /// [`Integrator::Rk4`], also its equal sub-steps.
    pub substeps: u32,
    /// How a tick is integrated: `"tsit5"` (the default: one step from latch to latch),
    /// `"rk4_dp5"` or `"rk4_rk6"` (split at the latch), or `"rk4"` (`substeps` equal RK4
    /// steps, every earlier result); see [`Integrator`].
    #[serde(default)]
    pub integrator: Integrator,
    /// The forward dynamics' model: `"closed_form"` (default, generated, fast) or `"rne"`
    /// (the Newton-Euler recursion, the reference). Both are the same arm to 1e-12.
    #[serde(default)]
    pub dynamics: Method,
    /// The drives' output latch, in sub-steps into the tick (`L = latch_substeps * T /
    /// substeps`): a tick integrates `[kT, kT + L)` with the command in force and latches the
    /// new one for `[kT + L, (k+1)T)`, as a drive with a configured output shift does (EtherCAT
    /// distributed clocks). `substeps` (L = T) applies a command one whole period after the
    /// state it answers; 0 is the offline ideal of no dead time, which no real-time plant can
    /// give (it refuses it). Default 1: one sub-step, 250 us at 1 kHz and 4 sub-steps.
    #[serde(default = "default_latch_substeps")]
    pub latch_substeps: u32,
    /// End stops on, per joint, at the joint limits of `params/puma560_params.json`; off lets
    /// the joint turn without end.
    pub end_stops: [bool; 3],
    /// Coulomb-friction smoothing speed (rad/s), see [`crate::friction`].
    pub coulomb_smoothing_rad_s: f64,
    /// Motor-side torque limit of the ideal torque drives (N m); the joint-side limit is
    /// `|G|` times this. Unused by voltage drives.
    pub torque_limit_motor_nm: f64,
    /// The armature constants of every motor (assumptions, see [`crate::motor`]).
    pub motor: MotorConstants,
    /// Scenario disturbances (`[[plant.disturbance]]`).
    #[serde(default, rename = "disturbance")]
    pub disturbances: heapless::Vec<Disturbance, MAX_DISTURBANCES>,
    /// Measurement noise on the published `x` and `q` (`[plant.noise]`); none by default.
    #[serde(default)]
    pub noise: SensorNoise,
    /// The limits the drive enforces (`[plant.limits]`); the arm's by default.
    #[serde(default)]
    pub limits: LimitsConfig,
    /// A payload picked up at the wrist (kg), a point mass; none by default. Beyond the rated
    /// [`RATED_PAYLOAD_KG`] the plant says so ([`PlantConfig::beyond_rated_payload`]); one
    /// the drives cannot hold against gravity is refused.
    #[serde(default)]
    pub payload_kg: f64,
    /// Where the payload sits: from the wrist centre, in link 3's frame (m).
    #[serde(default)]
    pub payload_offset_m: [f64; 3],
    /// When the payload is picked up (plant time, s): at the first tick that starts at or
    /// after it; 0 carries it from the start.
    #[serde(default)]
    pub payload_at_s: f64,
    /// Viscous and Coulomb friction together times this: one factor for all joints, or one
    /// per joint (default 1).
    #[serde(default)]
    pub friction_scale: FrictionScale,
    /// Control period: the length of one tick (s).
    #[serde(skip, default = "default_period_s")]
    pub period_s: f64,
    /// Initial joint angles (rad).
    #[serde(skip)]
    pub q0: Vector3,
    /// Initial joint speeds (rad/s).
    #[serde(skip)]
    pub qd0: Vector3,
}

/// `plant.friction_scale`: one factor for every joint, or one per joint.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(untagged)]
pub enum FrictionScale {
    /// The same factor on every joint.
    All(f64),
    /// A factor per joint.
    PerJoint([f64; 3]),
}

impl Default for FrictionScale {
    fn default() -> Self {
        Self::All(1.0)
    }
}

impl FrictionScale {
    /// The factor of each joint.
    pub fn factors(self) -> [f64; 3] {
        match self {
            Self::All(f) => [f; 3],
            Self::PerJoint(f) => f,
        }
    }
}

/// The largest payload a scenario may give (kg): four times the rated one.
pub const MAX_PAYLOAD_KG: f64 = 4.0 * RATED_PAYLOAD_KG;

/// The soft position limits by default: this far inside each end stop (1 degree), so that
/// the drive stops a joint before it reaches the stop. Not more: a controller that takes
/// over a braked arm in scenario D (`tests/tests/faults.rs`) drives joint 3 to 2.5 degrees
/// from its stop (0.741 of 0.785 rad, measured 2026-12-18), and must not trip.
pub const SOFT_LIMIT_MARGIN_RAD: f64 = 1.0 * core::f64::consts::PI / 180.0;

/// `[plant.limits]`: the limits the drive enforces, narrower than the arm's if given. Beyond
/// them the drive brakes and reports a `limit` fault naming the joint ([`crate::drive`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsConfig {
    /// Whether the drive enforces them (default true). Off only to reproduce a run without
    /// limits, such as the paper's simulations, whose unstable cases grow without bound
    /// where a drive would have stopped the arm.
    #[serde(default = "enforced")]
    pub enforce: bool,
    /// Soft position limits `[lowest, highest]` per joint (rad), inside the defaults: the end
    /// stops less [`SOFT_LIMIT_MARGIN_RAD`] (none on a joint whose end stops are off).
    #[serde(default)]
    pub q_rad: Option<[[f64; 2]; 3]>,
    /// Speed limits per joint (rad/s), at most the defaults: each motor's no-load speed at
    /// the joint, `v_max / (Kb |G|)` (5.3, 3.1 and 6.2 rad/s).
    #[serde(default)]
    pub qd_rad_s: Option<[f64; 3]>,
}

fn enforced() -> bool {
    true
}

impl Default for LimitsConfig {
    fn default() -> Self {
        Self { enforce: true, q_rad: None, qd_rad_s: None }
    }
}

/// How a tick is integrated (`plant.integrator`). The error and the speed of each, measured
/// on the scenarios against a converged reference, are in `docs/model.md` ("Accuracy budget").
///
/// The right-hand side is not smooth at the latch (the command steps there), so a step must
/// end on it. The split schemes integrate the two segments of a tick, `[0, L)` and `[L, T)`,
/// in one step each: RK4 for a segment of at most a quarter period, the higher-order method
/// for a longer one. The default goes further: the command is constant from one latch to the
/// next, so it takes one step over that whole period and reads the tick's end off the step's
/// continuous extension. What bounds a longer step is two stiff modes, the Coulomb smoothing's
/// slope near zero speed over the joint's inertia (about -800 1/s on joint 3) and the armature
/// (`-R/L` = -500 1/s), and a joint crossing the smoothing's zone fast (a joint starting from
/// rest), where the friction turns within a fraction of a millisecond: such a segment is
/// refined into shorter steps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Classical RK4 over `substeps` equal sub-steps, the latch on a sub-step boundary: 16
    /// right-hand sides a tick at 4 sub-steps. Every result made before the split schemes
    /// existed used it, and it reproduces them exactly.
    Rk4,
    /// Split at the latch; a long segment by Dormand and Prince's fifth-order method (its
    /// fifth-order solution, 6 stages): 10 right-hand sides a tick at the default latch. The
    /// default before [`Integrator::Tsit5`].
    Rk4Dp5,
    /// Split at the latch; a long segment by Butcher's sixth-order method of 7 stages: 11
    /// right-hand sides a tick at the default latch.
    Rk4Rk6,
    /// The default. One step of Tsitouras' fifth-order method from this tick's latch to the
    /// next's, over which the command is constant; the state at the tick's end from the
    /// method's continuous extension (fourth order), and the next tick starts at its latch
    /// from the step's end. With voltage drives the command enters only the armature's rate,
    /// so the rate at the step's end serves the next step's first stage: 6 right-hand sides a
    /// tick. Where one step cannot stand (the external torque changes at the tick's edge, a
    /// joint may cross the Coulomb smoothing, an end stop is reached, the brake changes) the
    /// tick is split at the latch, as [`Integrator::Rk4Dp5`] with Tsitouras' method (a refined
    /// segment in its steps of a quarter period). With the latch at a tick's edge
    /// (`latch_substeps` 0 or `substeps`) a tick is one segment, as in the split schemes.
    #[default]
    Tsit5,
}

impl Integrator {
    /// The name a scenario file gives it (`plant.integrator`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Rk4 => "rk4",
            Self::Rk4Dp5 => "rk4_dp5",
            Self::Rk4Rk6 => "rk4_rk6",
            Self::Tsit5 => "tsit5",
        }
    }
}

fn default_period_s() -> f64 {
    1e-3
}

fn default_latch_substeps() -> u32 {
    1
}

impl PlantConfig {
    /// The PUMA 560 driven by voltage (the paper's robot), 1 kHz, the default integrator with
    /// the latch at a quarter period, every end stop on, starting at rest at `q0`.
    pub fn puma560_voltage(q0: Vector3) -> Self {
        Self {
            actuation: EffortKind::Voltage,
            substeps: 4,
            integrator: Integrator::default(),
            dynamics: Method::ClosedForm,
            latch_substeps: default_latch_substeps(),
            end_stops: [true; 3],
            coulomb_smoothing_rad_s: DEFAULT_SMOOTHING_RAD_S,
            torque_limit_motor_nm: DEFAULT_MOTOR_TORQUE_LIMIT_NM,
            motor: MotorConstants::ASSUMED,
            disturbances: heapless::Vec::new(),
            noise: SensorNoise::OFF,
            limits: LimitsConfig::default(),
            payload_kg: 0.0,
            payload_offset_m: [0.0; 3],
            payload_at_s: 0.0,
            friction_scale: FrictionScale::default(),
            period_s: default_period_s(),
            q0,
            qd0: Vector3::zeros(),
        }
    }

    /// As [`PlantConfig::puma560_voltage`], with ideal torque drives at their default limits.
    pub fn puma560_torque(q0: Vector3) -> Self {
        Self { actuation: EffortKind::Torque, ..Self::puma560_voltage(q0) }
    }

    /// Adds a disturbance; fails when the fixed list is full.
    pub fn add_disturbance(&mut self, d: Disturbance) -> Result<(), PlantError> {
        self.disturbances
            .push(d)
            .map_err(|_| PlantError::CapacityExceeded { what: "disturbances", capacity: MAX_DISTURBANCES })
    }

    /// The drive of each joint.
    pub fn actuators(&self) -> [Actuator; 3] {
        core::array::from_fn(|j| match self.actuation {
            EffortKind::Voltage => Actuator::Voltage(self.motor),
            EffortKind::Torque => {
                Actuator::torque(self.torque_limit_motor_nm, DRIVES[j].gear_ratio, self.motor)
            }
        })
    }

    /// The end stops `[low, high]` (rad) of each joint, `None` where off.
    pub fn end_stop_limits(&self) -> [Option<[f64; 2]>; 3] {
        core::array::from_fn(|j| self.end_stops[j].then_some(JOINT_LIMITS_RAD[j]))
    }

    /// The widest limits the drive may enforce: soft limits [`SOFT_LIMIT_MARGIN_RAD`] inside
    /// the end stops that are on (unbounded where they are off), speeds at each motor's
    /// no-load speed at the joint.
    pub fn default_joint_limits(&self) -> JointLimits {
        let stops = self.end_stop_limits();
        JointLimits {
            q_rad: core::array::from_fn(|j| match stops[j] {
                Some([lo, hi]) => [lo + SOFT_LIMIT_MARGIN_RAD, hi - SOFT_LIMIT_MARGIN_RAD],
                None => [f64::NEG_INFINITY, f64::INFINITY],
            }),
            qd_rad_s: core::array::from_fn(|j| {
                self.motor.v_max_volts / (self.motor.kb_v_s_per_rad * DRIVES[j].gear_ratio.abs())
            }),
        }
    }

    /// The limits the drive enforces, `None` if `[plant.limits] enforce = false`.
    pub fn enforced_limits(&self) -> Option<JointLimits> {
        self.limits.enforce.then(|| self.joint_limits())
    }

    /// The limits of the drive: `[plant.limits]` where given, else the defaults.
    pub fn joint_limits(&self) -> JointLimits {
        let d = self.default_joint_limits();
        JointLimits {
            q_rad: self.limits.q_rad.unwrap_or(d.q_rad),
            qd_rad_s: self.limits.qd_rad_s.unwrap_or(d.qd_rad_s),
        }
    }

    /// Checks `[plant.limits]`: inside the defaults, ordered, and the start inside them.
    fn validate_limits(&self) -> Result<(), PlantError> {
        const Q: [&str; 3] = ["limits.q_rad (joint 1)", "limits.q_rad (joint 2)", "limits.q_rad (joint 3)"];
        const QD: [&str; 3] =
            ["limits.qd_rad_s (joint 1)", "limits.qd_rad_s (joint 2)", "limits.qd_rad_s (joint 3)"];
        let (d, l) = (self.default_joint_limits(), self.joint_limits());
        for j in 0..3 {
            let ([lo, hi], [dlo, dhi]) = (l.q_rad[j], d.q_rad[j]);
            let bad = |value| PlantError::Config {
                key: Q[j],
                value,
                expected: "lowest < highest, inside the default soft limits (1 degree inside the end stops)",
            };
            if lo.is_nan() || lo < dlo {
                return Err(bad(lo));
            }
            if hi.is_nan() || hi > dhi || hi <= lo {
                return Err(bad(hi));
            }
            let q = self.q0[j];
            if !(lo..=hi).contains(&q) {
                return Err(PlantError::Config {
                    key: "q0",
                    value: q,
                    expected: "inside the soft limits ([plant.limits] q_rad)",
                });
            }
            let v = l.qd_rad_s[j];
            if v.is_nan() || v <= 0.0 || v > d.qd_rad_s[j] {
                return Err(PlantError::Config {
                    key: QD[j],
                    value: v,
                    expected: "> 0 and at most the motor's no-load speed at the joint",
                });
            }
        }
        Ok(())
    }

    /// Whether the payload is beyond the PUMA 560's rated [`RATED_PAYLOAD_KG`]: allowed (up to
    /// what the drives hold), and said by the tools that run it.
    pub fn beyond_rated_payload(&self) -> bool {
        self.payload_kg > RATED_PAYLOAD_KG
    }

    /// The largest share of a drive's holding torque that gravity takes with the payload, over
    /// the joint ranges of joints 2 and 3: above 1, the drives cannot hold the arm where
    /// gravity pulls hardest. The holding torque is the stall torque at `v_max` for a voltage
    /// drive, the limit for a torque drive. A 3-degree grid (4 600 poses, about 1 ms): gravity
    /// is a sum of sines of the angles, so its maximum is at most 1 - cos(1.5 deg) = 0.03 %
    /// above the grid's.
    pub fn gravity_share(&self) -> f64 {
        let loaded = Dynamics::puma560_with_payload(self.payload_kg, self.payload_offset_m);
        let hold: [f64; 3] = core::array::from_fn(|j| match self.actuators()[j] {
            Actuator::Voltage(m) => {
                crate::motor::joint_torque(&m, DRIVES[j].gear_ratio.abs(), m.v_max_volts / m.resistance_ohm)
            }
            Actuator::Torque { limit_nm, .. } => limit_nm,
        });
        let steps = |[lo, hi]: [f64; 2]| {
            let n = (((hi - lo).to_degrees() / 3.0).ceil() as usize).max(1);
            (0..=n).map(move |k| lo + (hi - lo) * k as f64 / n as f64)
        };
        let mut share = 0.0f64;
        for q2 in steps(JOINT_LIMITS_RAD[1]) {
            for q3 in steps(JOINT_LIMITS_RAD[2]) {
                let Ok(g) = loaded.gravity_torque(&Vector3::new(0.0, q2, q3)) else { return f64::INFINITY };
                share = share.max((g[1] / hold[1]).abs()).max((g[2] / hold[2]).abs());
            }
        }
        share
    }

    fn validate_payload(&self) -> Result<(), PlantError> {
        let range = |key, value: f64, ok: bool, expected| {
            if ok { Ok(()) } else { Err(PlantError::Config { key, value, expected }) }
        };
        let m = self.payload_kg;
        range("payload_kg", m, m.is_finite() && (0.0..=MAX_PAYLOAD_KG).contains(&m), "0 to 10 kg")?;
        let t = self.payload_at_s;
        range("payload_at_s", t, t.is_finite() && t >= 0.0, "finite and >= 0")?;
        if let Some(o) = self.payload_offset_m.iter().find(|o| !(o.is_finite() && o.abs() <= 0.5)) {
            return Err(PlantError::Config {
                key: "payload_offset_m",
                value: *o,
                expected: "finite, within 0.5 m",
            });
        }
        if let Some(f) =
            self.friction_scale.factors().iter().find(|f| !(f.is_finite() && (0.0..=10.0).contains(*f)))
        {
            return Err(PlantError::Config { key: "friction_scale", value: *f, expected: "0 to 10" });
        }
        if m > 0.0 {
            let share = self.gravity_share();
            range(
                "payload_kg",
                m,
                share <= 1.0,
                "a payload the drives can hold against gravity everywhere in the joint ranges",
            )?;
        }
        Ok(())
    }

    /// Every range check of the plant, in one place; [`Plant::new`] calls it.
    pub fn validate(&self) -> Result<(), PlantError> {
        let range = |key, value: f64, ok: bool, expected| {
            if ok { Ok(()) } else { Err(PlantError::Config { key, value, expected }) }
        };
        range(
            "period_s",
            self.period_s,
            self.period_s.is_finite() && self.period_s > 0.0 && self.period_s <= 1.0,
            "0 < period <= 1 s",
        )?;
        let n = f64::from(self.substeps);
        range("substeps", n, (1..=1000).contains(&self.substeps), "1 to 1000")?;
        let l = f64::from(self.latch_substeps);
        range("latch_substeps", l, self.latch_substeps <= self.substeps, "0 to substeps")?;
        let v = self.coulomb_smoothing_rad_s;
        range("coulomb_smoothing_rad_s", v, v.is_finite() && v > 0.0, "finite and > 0")?;
        let t = self.torque_limit_motor_nm;
        range("torque_limit_motor_nm", t, t.is_finite() && t > 0.0, "finite and > 0")?;
        for a in &self.actuators() {
            a.validate()?;
        }
        for (j, stop) in self.end_stop_limits().iter().enumerate() {
            if let Some([lo, hi]) = *stop {
                let q = self.q0[j];
                range("q0", q, (lo..=hi).contains(&q), "inside the joint's end stops")?;
            }
        }
        for (key, v) in [("q0", &self.q0), ("qd0", &self.qd0)] {
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(PlantError::Config { key, value: *x, expected: "finite" });
            }
        }
        self.validate_limits()?;
        let n = &self.noise;
        range(
            "noise.position_m",
            n.position_m,
            n.position_m.is_finite() && (0.0..=0.1).contains(&n.position_m),
            "0 to 0.1 m",
        )?;
        range(
            "noise.angle_rad",
            n.angle_rad,
            n.angle_rad.is_finite() && (0.0..=0.1).contains(&n.angle_rad),
            "0 to 0.1 rad",
        )?;
        self.validate_payload()?;
        for d in &self.disturbances {
            range(
                "disturbance.start_s",
                d.start_s,
                d.start_s.is_finite() && d.end_s.is_finite() && d.start_s < d.end_s,
                "finite, start < end",
            )?;
            if let Some(a) = d.amplitude.iter().find(|a| !a.is_finite()) {
                return Err(PlantError::Config {
                    key: "disturbance.amplitude",
                    value: *a,
                    expected: "finite",
                });
            }
        }
        Ok(())
    }
}

#[cfg(feature = "scenario")]
impl scenario::PlantSection for PlantConfig {
    fn check(&mut self, q0: Vector3) -> Result<(), scenario::SectionError> {
        self.q0 = q0;
        self.validate().map_err(|e| match e {
            PlantError::Config { key, value, expected } => scenario::SectionError {
                key: key.to_owned(),
                value: format!("{value}"),
                expected: expected.to_owned(),
            },
            other => scenario::SectionError { key: "".into(), value: "".into(), expected: other.to_string() },
        })
    }
    fn effort_limit(&self) -> Option<[f64; 3]> {
        // As the other processes' view has it: voltage drives only.
        (self.actuation == EffortKind::Voltage).then_some([self.motor.v_max_volts; 3])
    }
    fn joint_limits(&self) -> Option<scenario::PathLimits> {
        let l = self.enforced_limits()?;
        Some(scenario::PathLimits { q_rad: l.q_rad, qd_rad_s: l.qd_rad_s })
    }
    fn pick_up(&self) -> Option<scenario::PickUp> {
        (self.payload_kg > 0.0)
            .then_some(scenario::PickUp { mass_kg: self.payload_kg, at_s: self.payload_at_s })
    }
    fn actuation(&self) -> scenario::Actuation {
        match self.actuation {
            EffortKind::Voltage => scenario::Actuation::Voltage,
            EffortKind::Torque => scenario::Actuation::Torque,
        }
    }
}

/// The most ticks a resumed plant may have run: 2^40, 35 years at 1 kHz.
pub const MAX_RESUME_TICKS: u64 = 1 << 40;

/// Per-joint flags as a bit mask: bit `j` for joint `j + 1` (the wire's and the C ABI's form).
pub fn joint_mask(joints: [bool; 3]) -> u32 {
    joints.iter().enumerate().map(|(j, &b)| u32::from(b) << j).sum()
}

/// What the plant's sensors and drives show after a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantSample {
    /// Plant time (s).
    pub time_s: f64,
    /// True joint angles (rad).
    pub q: Vector3,
    /// Joint angles as the encoders report them: `q` plus any position disturbance and the
    /// angle noise (rad).
    pub q_measured: Vector3,
    /// Joint speeds (rad/s).
    pub qd: Vector3,
    /// True wrist-centre position (m, shoulder frame), from the true kinematics of `q`.
    pub x: Vector3,
    /// The wrist-centre position as the sensor measures it: `x` plus the position noise.
    pub x_measured: Vector3,
    /// True wrist-centre velocity (m/s).
    pub xd: Vector3,
    /// Armature current, motor side (A).
    pub motor_current_a: Vector3,
    /// Applied armature voltage, motor side (V); zero for torque drives.
    pub motor_voltage_v: Vector3,
    /// Torque the drive applies at the joint (N m), before friction.
    pub joint_torque_nm: Vector3,
    /// The command latched in the tick that ended here, after the drive's saturation (joint
    /// sense, V or N m): in force from the latch on, until the next tick's latch.
    pub applied_effort: Vector3,
    /// The command in force was clamped at the drive's limit.
    pub saturated: [bool; 3],
    /// The joint sits on an end stop.
    pub at_end_stop: [bool; 3],
    /// The joint is held by the brake.
    pub braked: [bool; 3],
}

/// The refined step of a split scheme where a joint crosses the Coulomb smoothing fast: RK4 at
/// an eighth of a period, half [`Integrator::Rk4`]'s default sub-step, so that these events
/// cost a split scheme less error than they cost RK4 at 4 sub-steps.
const REFINED_STEPS_PER_PERIOD: f64 = 8.0;

/// [`Integrator::Tsit5`]'s refined step: its own method at a quarter of a period (closer to the
/// exact path than RK4 at an eighth, for three quarters of the right-hand sides).
const TSIT5_REFINED_STEPS_PER_PERIOD: f64 = 4.0;

/// The emulated arm.
#[derive(Debug, Clone)]
pub struct Plant {
    config: PlantConfig,
    actuators: [Actuator; 3],
    end_stops: [Option<[f64; 2]>; 3],
    dynamics: Dynamics,
    geometry: ArmGeometry,
    gear_abs: Vector3,
    gear_sign: Vector3,
    /// `1 / L` of each voltage drive's armature (1/H), zero for torque drives.
    inverse_inductance: Vector3,
    x: State,
    time_s: f64,
    ticks: u64,
    brake: [bool; 3],
    applied: Vector3,
    saturated: [bool; 3],
    at_end_stop: [bool; 3],
    /// [`Integrator::Tsit5`]: where the tick before ended its step, at this tick's latch.
    ahead: Option<Ahead>,
    /// The scenario's payload, if any.
    payload: Option<Payload>,
    /// The arm carries it.
    carrying: bool,
}

/// A payload picked up during the run (`plant.payload_*`): the arm's dynamics without and with
/// it, both made once, so that the pick-up in the loop is a copy.
#[derive(Debug, Clone, Copy)]
struct Payload {
    /// The first tick that carries it.
    tick: u64,
    loaded: Dynamics,
    empty: Dynamics,
}

/// The end of a latch-to-latch step ([`Integrator::Tsit5`]), the next tick's start.
#[derive(Debug, Clone, Copy)]
struct Ahead {
    /// The state at the latch.
    x: State,
    /// Its rate under the command latched before it, with the external torque `push`.
    rate: State,
    push: Vector3,
}

impl Plant {
    /// A plant from a checked configuration.
    pub fn new(config: PlantConfig) -> Result<Self, PlantError> {
        config.validate()?;
        let friction = Friction::from_drives(&DRIVES, config.coulomb_smoothing_rad_s)
            .scaled(config.friction_scale.factors());
        let dynamics = Dynamics::puma560().with_friction(friction).with_method(config.dynamics)?;
        let payload = if config.payload_kg > 0.0 {
            let loaded = Dynamics::puma560_with_payload(config.payload_kg, config.payload_offset_m)
                .with_friction(friction)
                .with_method(config.dynamics)?;
            // The first tick that starts at or after the pick-up (to a part in 1e9 of a period).
            let tick = (config.payload_at_s / config.period_s - 1e-9).ceil().max(0.0) as u64;
            Some(Payload { tick, loaded, empty: dynamics })
        } else {
            None
        };
        let actuators = config.actuators();
        let mut x = State::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&config.q0);
        x.fixed_rows_mut::<3>(3).copy_from(&config.qd0);
        Ok(Self {
            actuators,
            end_stops: config.end_stop_limits(),
            dynamics,
            geometry: ArmGeometry::PUMA560,
            gear_abs: Vector3::from_fn(|j, _| DRIVES[j].gear_ratio.abs()),
            gear_sign: Vector3::from_fn(|j, _| DRIVES[j].gear_ratio.signum()),
            inverse_inductance: Vector3::from_fn(|j, _| match actuators[j] {
                Actuator::Voltage(m) => 1.0 / m.inductance_h,
                Actuator::Torque { .. } => 0.0,
            }),
            x,
            time_s: 0.0,
            ticks: 0,
            brake: [false; 3],
            applied: Vector3::zeros(),
            saturated: [false; 3],
            at_end_stop: [false; 3],
            ahead: None,
            payload,
            carrying: false,
            config,
        })
        .map(|mut plant| {
            plant.pick_up_when_due();
            plant
        })
    }

    /// The arm with or without the payload, as the tick count says (see [`Payload`]).
    fn pick_up_when_due(&mut self) {
        let Some(p) = self.payload else { return };
        let carrying = self.ticks >= p.tick;
        if carrying != self.carrying {
            self.carrying = carrying;
            self.dynamics = if carrying { p.loaded } else { p.empty };
            // The step carried over was computed for the other arm.
            self.ahead = None;
        }
    }

    /// Whether the arm carries the scenario's payload now.
    pub fn carrying(&self) -> bool {
        self.carrying
    }

    /// The configuration this plant was built from.
    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    /// The dynamics model in use.
    pub fn dynamics(&self) -> &Dynamics {
        &self.dynamics
    }

    /// Plant time (s).
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Ticks taken since the start.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The unit of each joint's command.
    pub fn effort_kinds(&self) -> [EffortKind; 3] {
        self.actuators.map(|a| a.kind())
    }

    /// The drive of each joint.
    pub fn actuators(&self) -> &[Actuator; 3] {
        &self.actuators
    }

    /// Engages (true) or releases (false) the brake on each joint. Engaging stops the joint
    /// at once, as a holding brake does.
    pub fn set_brake(&mut self, held: [bool; 3]) {
        if held != self.brake {
            self.ahead = None;
        }
        for (j, &h) in held.iter().enumerate() {
            if h {
                self.x[3 + j] = 0.0;
            }
        }
        self.brake = held;
    }

    /// Whether each joint is braked.
    pub fn brake(&self) -> [bool; 3] {
        self.brake
    }

    /// Resumes the arm where a previous run of its software left it: at joint angles `q` and
    /// plant time `time_s` after `ticks` ticks, standing, with every brake engaged and no
    /// current, as the arm stood while its software was down (a real arm's brakes hold it when
    /// its drives lose power). What it is given comes from a file, so it is checked as any
    /// input: `q` finite and inside the end stops that are on, `ticks` at most
    /// [`MAX_RESUME_TICKS`], `time_s` that many periods (to a period). Anything else is
    /// refused, naming the value, and nothing changes.
    pub fn resume(&mut self, q: Vector3, time_s: f64, ticks: u64) -> Result<(), PlantError> {
        if let Some(j) = q.iter().position(|v| !v.is_finite()) {
            return Err(PlantError::NonFinite { what: "q", joint: j + 1, value: q[j] });
        }
        const KEYS: [&str; 3] = ["resume q1", "resume q2", "resume q3"];
        for (j, stop) in self.config.end_stop_limits().iter().enumerate() {
            if let Some([lo, hi]) = *stop
                && !(lo..=hi).contains(&q[j])
            {
                return Err(PlantError::Config {
                    key: KEYS[j],
                    value: q[j],
                    expected: "inside the joint's end stops",
                });
            }
        }
        if ticks > MAX_RESUME_TICKS {
            return Err(PlantError::Config {
                key: "resume ticks",
                value: ticks as f64,
                expected: "at most 2^40 (35 years at 1 kHz)",
            });
        }
        let period = self.config.period_s;
        if !(time_s.is_finite() && (time_s - ticks as f64 * period).abs() <= period) {
            return Err(PlantError::Config {
                key: "resume time_s",
                value: time_s,
                expected: "finite, and ticks times the period (to a period)",
            });
        }
        self.x = State::zeros();
        self.ahead = None;
        self.x.fixed_rows_mut::<3>(0).copy_from(&q);
        self.time_s = time_s;
        self.ticks = ticks;
        self.pick_up_when_due();
        self.applied = Vector3::zeros();
        self.set_brake([true; 3]);
        Ok(())
    }

    /// Advances one period: the command in force until the latch (`latch_substeps` into the
    /// tick), then `effort` (V or N m per joint, joint sense), which stays in force until the
    /// next tick's latch. A non-finite effort is rejected and nothing changes; so is a step
    /// whose integration diverges.
    pub fn tick(&mut self, effort: &Vector3) -> Result<PlantSample, PlantError> {
        if let Some(j) = effort.iter().position(|e| !e.is_finite()) {
            return Err(PlantError::NonFinite { what: "effort", joint: j + 1, value: effort[j] });
        }
        self.pick_up_when_due();
        let held = (self.applied, self.saturated);
        let mut latched = (Vector3::zeros(), [false; 3]);
        for j in 0..3 {
            (latched.0[j], latched.1[j]) = self.actuators[j].saturate(effort[j]);
        }
        let mut x = self.x;
        if let Err(e) = self.integrate(&mut x, latched) {
            (self.applied, self.saturated) = held;
            return Err(e);
        }
        // L = T: the new command is latched at the tick's end.
        (self.applied, self.saturated) = latched;
        if x.iter().any(|v| !v.is_finite()) {
            (self.applied, self.saturated) = held;
            self.ahead = None;
            return Err(PlantError::Diverged { time_s: self.time_s });
        }
        // An ideal torque drive has no electrical state: record the current it takes.
        for j in 0..3 {
            if let Actuator::Torque { motor, .. } = self.actuators[j] {
                x[6 + j] = self.applied[j] / (self.gear_abs[j] * motor.km_nm_per_a);
            }
        }
        self.x = x;
        self.ticks += 1;
        self.time_s = self.time_after(self.ticks);
        Ok(self.sample())
    }

    /// Integrates `x` over the tick, latching `latched` at the latch. On an error the caller
    /// puts the held command back.
    fn integrate(&mut self, x: &mut State, latched: (Vector3, [bool; 3])) -> Result<(), PlantError> {
        let (period, n, latch) = (self.config.period_s, self.config.substeps, self.config.latch_substeps);
        if self.config.integrator == Integrator::Rk4 {
            let h = period / f64::from(n);
            for k in 0..n {
                if k == latch {
                    (self.applied, self.saturated) = latched;
                }
                self.step(x, self.time_s + f64::from(k) * h, h, false)?;
            }
            return Ok(());
        }
        let l = period * f64::from(latch) / f64::from(n);
        if self.config.integrator == Integrator::Tsit5 && 0 < latch && latch < n {
            return self.latch_to_latch(x, latched, l);
        }
        if latch > 0 {
            self.segment(x, self.time_s, l)?;
        }
        (self.applied, self.saturated) = latched;
        if latch < n {
            self.segment(x, self.time_s + l, period - l)?;
        }
        Ok(())
    }

    /// Plant time after `ticks` ticks (s).
    fn time_after(&self, ticks: u64) -> f64 {
        ticks as f64 * self.config.period_s
    }

    /// [`Integrator::Tsit5`]'s tick: to the latch (where the tick before ended its step, or a
    /// segment), then one step to the next tick's latch, read at the tick's end.
    fn latch_to_latch(
        &mut self,
        x: &mut State,
        latched: (Vector3, [bool; 3]),
        l: f64,
    ) -> Result<(), PlantError> {
        let period = self.config.period_s;
        // The tick's end as the next tick reckons its start.
        let (t_latch, t_end) = (self.time_s + l, self.time_after(self.ticks + 1));
        let ahead = self.ahead.take();
        match ahead {
            Some(a) => *x = a.x,
            None => self.segment(x, self.time_s, l)?,
        }
        (self.applied, self.saturated) = latched;
        let push = self.push_at(t_latch);
        if push != self.push_at(t_end) {
            return self.segment(x, t_latch, period - l);
        }
        let base = Angles::at(&Vector3::new(x[0], x[1], x[2]));
        let k1 = match ahead {
            // The arm's rates do not depend on a voltage command: only the armature's change.
            Some(Ahead { mut rate, push: held, .. })
                if held == push && self.actuators.iter().all(|a| matches!(a, Actuator::Voltage(_))) =>
            {
                rate.fixed_rows_mut::<3>(6).copy_from(&self.armature_rate(x));
                rate
            }
            _ => self.rate(x, &push, &base)?,
        };
        if self.crosses_smoothing(x, &k1, period) {
            return self.segment(x, t_latch, period - l);
        }
        let rate = |s: &State| self.rate(s, &push, &base);
        let (x1, k) = erk_stages_from(&TSIT5, x, &k1, period, rate)?;
        let k7 = self.rate(&x1, &push, &base)?;
        let at_tick_end = tsit5_dense(x, &k, &k7, period, 1.0 - l / period);
        let on_a_stop =
            |s: &State| (0..3).any(|j| self.end_stops[j].is_some_and(|[lo, hi]| s[j] <= lo || s[j] >= hi));
        if on_a_stop(&at_tick_end) || on_a_stop(&x1) || x1.iter().any(|v| !v.is_finite()) {
            return self.segment(x, t_latch, period - l);
        }
        self.at_end_stop = [false; 3];
        *x = at_tick_end;
        self.ahead = Some(Ahead { x: x1, rate: k7, push });
        Ok(())
    }

    /// One step over `[t, t + h)` under the command in force, RK4 or (`tsit5`) Tsitouras'
    /// method, then the end stops.
    fn step(&mut self, x: &mut State, t: f64, h: f64, tsit5: bool) -> Result<(), PlantError> {
        let push = self.push_at(t);
        // Every stage lies within a few milliradians of the step's start: its sines and
        // cosines come from the start's by angle addition.
        let base = Angles::at(&Vector3::new(x[0], x[1], x[2]));
        let rate = |s: &State| self.rate(s, &push, &base);
        *x = if tsit5 { erk_step(&TSIT5, x, h, rate)? } else { rk4_step(x, h, rate)? };
        self.apply_end_stops(x);
        Ok(())
    }

    /// One segment `[t, t + h)` of a split scheme, between the tick's edges and the latch: one
    /// step, RK4 for a segment of at most a quarter period and the scheme's higher-order method
    /// for a longer one; or, if a joint's speed may cross the Coulomb smoothing's zone within
    /// the segment and fast ([`Plant::crosses_smoothing`]), RK4 steps of at most an eighth of a
    /// period ([`Integrator::Tsit5`]: its own steps of at most a quarter).
    fn segment(&mut self, x: &mut State, t: f64, h: f64) -> Result<(), PlantError> {
        let push = self.push_at(t);
        let base = Angles::at(&Vector3::new(x[0], x[1], x[2]));
        // Every explicit method's first stage is the rate at the start: evaluated once, it
        // decides the refinement and starts the step.
        let k1 = self.rate(x, &push, &base)?;
        let period = self.config.period_s;
        if self.crosses_smoothing(x, &k1, h) {
            let tsit5 = self.config.integrator == Integrator::Tsit5;
            let per_period = if tsit5 { TSIT5_REFINED_STEPS_PER_PERIOD } else { REFINED_STEPS_PER_PERIOD };
            let steps = (h * per_period / period).ceil().max(1.0);
            let hs = h / steps;
            let rate = |s: &State| self.rate(s, &push, &base);
            *x = if tsit5 {
                erk_step_from(&TSIT5, x, &k1, hs, rate)?
            } else {
                rk4_step_from(x, &k1, hs, rate)?
            };
            self.apply_end_stops(x);
            for k in 1..steps as u32 {
                self.step(x, t + f64::from(k) * hs, hs, tsit5)?;
            }
            return Ok(());
        }
        let rate = |s: &State| self.rate(s, &push, &base);
        *x = match self.config.integrator {
            _ if h <= 0.25 * period => rk4_step_from(x, &k1, h, rate)?,
            Integrator::Rk4Dp5 => erk_step_from(&DP5, x, &k1, h, rate)?,
            Integrator::Tsit5 => erk_step_from(&TSIT5, x, &k1, h, rate)?,
            Integrator::Rk4Rk6 => erk_step_from(&RK6, x, &k1, h, rate)?,
            Integrator::Rk4 => rk4_step_from(x, &k1, h, rate)?,
        };
        self.apply_end_stops(x);
        Ok(())
    }

    /// Whether a joint, from speed `qd` at acceleration `qdd` (the first stage `k1`), may
    /// enter the Coulomb smoothing's zone (`|qd| < 20 v_eps`, where `tanh(qd / v_eps)` is not
    /// yet 1 to the last bit) within `h`, and cross it fast: the speed changes by more than a
    /// tenth of `v_eps` in the step. There the friction torque turns within a fraction of a
    /// millisecond, which a long step cannot follow. A joint that rests or moves slowly inside
    /// the zone (scenario D's joints 2 and 3, always there) needs no refinement.
    fn crosses_smoothing(&self, x: &State, k1: &State, h: f64) -> bool {
        let eps = self.config.coulomb_smoothing_rad_s;
        (0..3).any(|j| {
            let (speed, change) = (x[3 + j].abs(), k1[3 + j].abs() * h);
            change > 0.1 * eps && speed < 20.0 * eps + change
        })
    }

    /// The external joint torque of the disturbances active at `t` (held over a step).
    fn push_at(&self, t: f64) -> Vector3 {
        Vector3::from(disturbance::total(&self.config.disturbances, DisturbanceKind::JointTorque, t))
    }

    /// The armature currents' rate at `s` under the held command (zero for torque drives).
    fn armature_rate(&self, s: &State) -> Vector3 {
        Vector3::from_fn(|j, _| match &self.actuators[j] {
            Actuator::Voltage(m) => {
                inductance_voltage(m, self.gear_abs[j], self.applied[j], s[6 + j], s[3 + j])
                    * self.inverse_inductance[j]
            }
            Actuator::Torque { .. } => 0.0,
        })
    }

    /// The state derivative at `s` under the held command, with the external torque `push`.
    /// Inlined: returned through memory, its result cost the default's tick about 6 % (a stall
    /// reloading what was just stored). Inlined everywhere the split schemes' ticks grow about
    /// 7 % slower, which leaves `tsit5` 5 % faster (measured 2026-12-15, docs/model.md); the
    /// same arithmetic, the same bits.
    #[inline(always)]
    fn rate(&self, s: &State, push: &Vector3, base: &Angles) -> Result<State, PlantError> {
        let q: Vector3 = s.fixed_rows::<3>(0).into();
        let qd: Vector3 = s.fixed_rows::<3>(3).into();
        let mut tau = *push;
        for j in 0..3 {
            tau[j] += match &self.actuators[j] {
                Actuator::Voltage(m) => joint_torque(m, self.gear_abs[j], s[6 + j]),
                Actuator::Torque { .. } => self.applied[j],
            };
        }
        let di = self.armature_rate(s);
        let qdd = self.dynamics.forward_near_unchecked(base, &q, &qd, &tau, self.brake)?;
        let mut rate = State::zeros();
        rate.fixed_rows_mut::<3>(0).copy_from(&qd);
        rate.fixed_rows_mut::<3>(3).copy_from(&qdd);
        rate.fixed_rows_mut::<3>(6).copy_from(&di);
        Ok(rate)
    }

    fn apply_end_stops(&mut self, x: &mut State) {
        for j in 0..3 {
            self.at_end_stop[j] = false;
            if let Some([lo, hi]) = self.end_stops[j] {
                if x[j] <= lo {
                    x[j] = lo;
                    x[3 + j] = x[3 + j].max(0.0);
                    self.at_end_stop[j] = true;
                } else if x[j] >= hi {
                    x[j] = hi;
                    x[3 + j] = x[3 + j].min(0.0);
                    self.at_end_stop[j] = true;
                }
            }
        }
    }

    /// What the sensors show now.
    pub fn sample(&self) -> PlantSample {
        let q: Vector3 = self.x.fixed_rows::<3>(0).into();
        let qd: Vector3 = self.x.fixed_rows::<3>(3).into();
        let i: Vector3 = self.x.fixed_rows::<3>(6).into();
        let arm = self.geometry.at_unchecked(&q);
        let offset = Vector3::from(disturbance::total(
            &self.config.disturbances,
            DisturbanceKind::MeasuredPosition,
            self.time_s,
        ));
        let mut voltage = Vector3::zeros();
        let mut torque = Vector3::zeros();
        for j in 0..3 {
            match &self.actuators[j] {
                Actuator::Voltage(m) => {
                    voltage[j] = self.gear_sign[j] * self.applied[j];
                    torque[j] = joint_torque(m, self.gear_abs[j], i[j]);
                }
                Actuator::Torque { .. } => torque[j] = self.applied[j],
            }
        }
        let x = arm.position();
        let (mut x_measured, mut q_measured) = (x, q + offset);
        // Only a noise asked for is added: adding 0.0 would turn a -0.0 into 0.0.
        let noise = &self.config.noise;
        if noise.position_m > 0.0 || noise.angle_rad > 0.0 {
            let (dx, dq) = noise.at(self.ticks);
            if noise.position_m > 0.0 {
                x_measured += Vector3::from(dx);
            }
            if noise.angle_rad > 0.0 {
                q_measured += Vector3::from(dq);
            }
        }
        PlantSample {
            time_s: self.time_s,
            q,
            q_measured,
            qd,
            x,
            x_measured,
            xd: arm.velocity(&qd),
            motor_current_a: i.component_mul(&self.gear_sign),
            motor_voltage_v: voltage,
            joint_torque_nm: torque,
            applied_effort: self.applied,
            saturated: self.saturated,
            at_end_stop: self.at_end_stop,
            braked: self.brake,
        }
    }
}
