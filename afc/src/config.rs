//! The controller's one configuration: what a scenario file's `[controller]` section holds,
//! what a host fills in, validated once by [`crate::Controller::new`].
//!
//! Presets reproduce the paper's runs ([`Config::paper_a`] to [`Config::paper_d`]); the
//! `with_*` methods build on them.

use crate::adaptation::Law;
use crate::estimator::{EstimatorConfig, EstimatorKind};

/// Where the task-space position `X` comes from (the two readings the paper does not separate).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize), serde(rename_all = "snake_case"))]
#[repr(u32)]
pub enum Reading {
    /// Measured directly (a camera or a laser tracker): the true position.
    Sensor,
    /// Computed from the measured joint angles through the controller's own kinematic model.
    Model,
}

impl Reading {
    /// The name used in scenario files and summaries.
    pub fn name(self) -> &'static str {
        match self {
            Self::Sensor => "sensor",
            Self::Model => "model",
        }
    }
}

impl core::str::FromStr for Reading {
    type Err = ParseReadingError;

    /// `sensor` or `model`, as on the command line.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "sensor" => Ok(Self::Sensor),
            "model" => Ok(Self::Model),
            _ => Err(ParseReadingError),
        }
    }
}

/// A reading named neither `sensor` nor `model`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("expected sensor or model")]
pub struct ParseReadingError;

/// Everything the controller is configured with. Field names are the scenario file's keys.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize), serde(deny_unknown_fields))]
pub struct Config {
    /// Update law (and with it, joint or task space).
    pub law: Law,
    /// Where `X` comes from (task-space laws only).
    pub reading: Reading,
    /// Half-width `a` of the error partition N/Z/P (rad).
    pub a_rad: f64,
    /// Half-width `b` of the error-rate partition (rad/s).
    pub b_rad_s: f64,
    /// `k1` of `Lambda = [[0, 1], [-k2, -k1]]` (1/s).
    pub k1: f64,
    /// `k2` (1/s^2).
    pub k2: f64,
    /// `Q` of `Lambda^T P + P Lambda = -Q`, symmetric positive definite.
    pub q: [[f64; 2]; 2],
    /// Adaptation gain `gamma` (only `gamma * Q` shapes the adaptation).
    pub gamma: f64,
    /// Factor on Table 1's initial rule centres `[-12 -9 -6 -3 0 3 6 9 12]`.
    pub theta0_scale: f64,
    /// Which joints adapt (a joint that does not keeps `theta0`, like simulation A's joint 2).
    pub adapt: [bool; 3],
    /// The controller's DH length factors (a2, a3, d3, d4); 1 is the true robot, 1.5 the
    /// paper's "50 % uncertainty".
    pub dh_factors: [f64; 4],
    /// Box projection `|theta| <= bound` (beyond the paper; none by default).
    #[cfg_attr(feature = "serde", serde(default))]
    pub projection_bound: Option<f64>,
    /// Sigma-modification leak rate (1/s; beyond the paper; 0 is off).
    #[cfg_attr(feature = "serde", serde(default))]
    pub sigma: f64,
    /// Dead zone on the adaptation signal `|w|` (beyond the paper; 0 is off).
    #[cfg_attr(feature = "serde", serde(default))]
    pub dead_zone: f64,
    /// The drives' limit per joint (V or N m): the effort is clamped to it, and the step flags
    /// [`crate::Flags::EFFORT_CLAMPED`]. `None`: unclamped, the paper's law as written. A
    /// scenario sets it to its drives' limit unless it gives one.
    #[cfg_attr(feature = "serde", serde(default))]
    pub effort_limit: Option<[f64; 3]>,
    /// Beyond the paper: anti-windup by conditional integration. A joint's rule centres hold
    /// while its effort is at `effort_limit` and the adaptation would push it further out
    /// (the sign of `w_i` is the sign of the adaptation's change of the effort); off by
    /// default. A drive held at its limit cannot remove the error the law integrates, and the
    /// centres it winds up keep the drive there after the error has turned. Needs
    /// `effort_limit`.
    #[cfg_attr(feature = "serde", serde(default))]
    pub anti_windup: bool,
    /// Nominal control period (s): the `dt` a host passes normally.
    #[cfg_attr(feature = "serde", serde(default = "default_period_s"))]
    pub period_s: f64,
    /// Longest `dt` the adaptation integrates in one step (s). After a longer gap (a stalled
    /// host) the step adapts over this much and flags [`crate::Flags::DT_CLAMPED`]: one
    /// forward-Euler step over a long gap would otherwise jump the rule centres.
    #[cfg_attr(feature = "serde", serde(default = "default_max_dt_s"))]
    pub max_dt_s: f64,
    /// Beyond the paper: the arm's lengths learned online ([`crate::estimator`]); off by
    /// default. A scenario file's `[controller.estimator]`.
    #[cfg_attr(feature = "serde", serde(default))]
    pub estimator: EstimatorConfig,
}

/// 1 kHz.
pub const DEFAULT_PERIOD_S: f64 = 1e-3;

/// The voltage limit of the PUMA 560's drives in the paper's scenarios (V): the presets clamp
/// the effort to it.
pub const PAPER_VOLTAGE_LIMIT_V: f64 = 40.0;
/// Two periods: one skipped cycle is integrated exactly; after a longer stall (a hypervisor
/// pausing the host for milliseconds) one forward-Euler step over the whole gap, at the large
/// error the stall left, would jump the rule centres, so the step adapts over two periods and
/// says so.
pub const DEFAULT_MAX_DT_S: f64 = 2e-3;

#[cfg(feature = "serde")]
fn default_period_s() -> f64 {
    DEFAULT_PERIOD_S
}

#[cfg(feature = "serde")]
fn default_max_dt_s() -> f64 {
    DEFAULT_MAX_DT_S
}

impl Config {
    /// Simulation A: joint space, joint 2 not adapted, exact model; the effort clamped to the
    /// PUMA's 40 V drives.
    pub const fn paper_a() -> Self {
        Self {
            law: Law::Joint,
            reading: Reading::Sensor,
            a_rad: 0.05,
            b_rad_s: 1.0,
            k1: 20.0,
            k2: 100.0,
            q: [[4000.0, 0.0], [0.0, 10.0]],
            gamma: 20.0,
            theta0_scale: 1.0,
            adapt: [true, false, true],
            dh_factors: [1.0; 4],
            projection_bound: None,
            sigma: 0.0,
            dead_zone: 0.0,
            effort_limit: Some([PAPER_VOLTAGE_LIMIT_V; 3]),
            anti_windup: false,
            period_s: DEFAULT_PERIOD_S,
            max_dt_s: DEFAULT_MAX_DT_S,
            estimator: EstimatorConfig::OFF,
        }
    }

    /// Simulation B: task space through the inverse Jacobian, exact model.
    pub const fn paper_b() -> Self {
        Self { law: Law::InverseJacobian, adapt: [true; 3], ..Self::paper_a() }
    }

    /// Simulation C: task space through the inverse Jacobian, every DH length 1.5x.
    pub const fn paper_c() -> Self {
        Self { dh_factors: [1.5; 4], ..Self::paper_b() }
    }

    /// Simulation D: the improved law (eq. 37), every DH length 1.5x, gamma = 20, and
    /// `Q = diag(200000, 50)`, 5x the design's start value for D: the paper gives no `Q`, and
    /// the `Jhat^T` form shrinks the adaptation by about `sigma(J)^2` (see `scenarios/D.toml`).
    pub const fn paper_d() -> Self {
        Self { law: Law::Improved, q: [[200000.0, 0.0], [0.0, 50.0]], ..Self::paper_c() }
    }

    /// With another law.
    pub const fn with_law(self, law: Law) -> Self {
        Self { law, ..self }
    }

    /// With another reading.
    pub const fn with_reading(self, reading: Reading) -> Self {
        Self { reading, ..self }
    }

    /// With another gain `gamma`.
    pub const fn with_gamma(self, gamma: f64) -> Self {
        Self { gamma, ..self }
    }

    /// With other `k1`, `k2` and `Q`.
    pub const fn with_lyapunov(self, k1: f64, k2: f64, q: [[f64; 2]; 2]) -> Self {
        Self { k1, k2, q, ..self }
    }

    /// With other partition half-widths `a` (rad) and `b` (rad/s).
    pub const fn with_partitions(self, a_rad: f64, b_rad_s: f64) -> Self {
        Self { a_rad, b_rad_s, ..self }
    }

    /// With other DH length factors of the controller's model (a2, a3, d3, d4).
    pub const fn with_dh_factors(self, dh_factors: [f64; 4]) -> Self {
        Self { dh_factors, ..self }
    }

    /// With another nominal period (s); the longest integrated `dt` stays two periods.
    pub const fn with_period(self, period_s: f64) -> Self {
        Self { period_s, max_dt_s: 2.0 * period_s, ..self }
    }

    /// With a kinematic estimator.
    pub const fn with_estimator(self, estimator: EstimatorConfig) -> Self {
        Self { estimator, ..self }
    }

    /// With the effort clamped to `limit` per joint (`None`: unclamped, the paper's law as
    /// written).
    pub const fn with_effort_limit(self, limit: Option<[f64; 3]>) -> Self {
        Self { effort_limit: limit, ..self }
    }

    /// With the options beyond the paper.
    pub const fn with_options(self, projection_bound: Option<f64>, sigma: f64, dead_zone: f64) -> Self {
        Self { projection_bound, sigma, dead_zone, ..self }
    }

    /// Every range check of the controller, in one place. [`crate::Controller::new`] calls it.
    pub fn validate(&self) -> Result<(), crate::ConfigError> {
        let check = |key, value: f64, ok: bool, expected| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(crate::ConfigError::OutOfRange { key, value, expected })
            }
        };
        check("a_rad", self.a_rad, self.a_rad > 0.0, "a finite number > 0")?;
        check("b_rad_s", self.b_rad_s, self.b_rad_s > 0.0, "a finite number > 0")?;
        check("gamma", self.gamma, self.gamma >= 0.0, "a finite number >= 0")?;
        check("theta0_scale", self.theta0_scale, self.theta0_scale > 0.0, "a finite number > 0")?;
        for &f in &self.dh_factors {
            check("dh_factors", f, f > 0.0 && f <= 10.0, "factors in (0, 10]")?;
        }
        if let Some(b) = self.projection_bound {
            check("projection_bound", b, b > 0.0, "a finite number > 0")?;
        }
        for &l in self.effort_limit.iter().flatten() {
            check("effort_limit", l, l > 0.0, "finite numbers > 0")?;
        }
        if self.anti_windup && self.effort_limit.is_none() {
            return Err(crate::ConfigError::Incompatible {
                key: "anti_windup",
                value: "true",
                why: "it holds the adaptation while the effort is at effort_limit, and there is none: give one",
            });
        }
        check("sigma", self.sigma, self.sigma >= 0.0, "a finite number >= 0")?;
        check("dead_zone", self.dead_zone, self.dead_zone >= 0.0, "a finite number >= 0")?;
        check("period_s", self.period_s, self.period_s > 0.0 && self.period_s <= 1.0, "0 < period <= 1 s")?;
        check(
            "max_dt_s",
            self.max_dt_s,
            self.max_dt_s >= self.period_s && self.max_dt_s <= 1.0,
            "period_s <= max_dt_s <= 1 s",
        )?;
        self.estimator.validate(&self.dh_factors)?;
        if self.estimator.kind != EstimatorKind::Off {
            let incompatible = |why| crate::ConfigError::Incompatible {
                key: "estimator.kind",
                value: self.estimator.kind.name(),
                why,
            };
            if !self.law.is_task_space() {
                return Err(incompatible(
                    "the joint law uses no kinematic model, so there are no lengths to learn",
                ));
            }
            if self.reading == Reading::Model {
                return Err(incompatible(
                    "under the model reading no X is measured, so there is nothing to learn the lengths from (use reading = \"sensor\")",
                ));
            }
        }
        // k1, k2 and Q are checked by the solve.
        crate::Lyapunov::solve(self.k1, self.k2, self.q).map(|_| ())
    }
}
