//! Beyond the paper: the arm's lengths learned online, so that the controller's model, and
//! with it `Jhat`, improves while it runs.
//!
//! Under the sensor reading the controller measures the wrist centre `X` and the joint angles
//! `q`, and the wrist centre is linear in the four lengths `phi = (a2, a3, d3, d4)`
//! ([`kinematics::ArmGeometry`]): with `r = a2 c2 + a3 c23 - d4 s23` and
//! `h = a2 s2 + a3 s23 + d4 c23`, `X = [c1 r + s1 d3, s1 r - c1 d3, h] = Y(q) phi`. The
//! controller's model is `phi = phi_0 * f`, the robot's nominal lengths times the factors `f`
//! the scenario configures (`dh_factors`); the estimate is kept as factors, and learned as
//! lengths. It is a linear regression on what the controller already has, as in the
//! adaptive-Jacobian controllers of Cheah, Liu and Slotine (IEEE TAC 2006).
//!
//! **The law: recursive least squares, without forgetting**, the model it gives clamped to a
//! physical box. The lengths are constant, so the estimate is the least-squares fit of every
//! measurement so far, `phi = argmin sum |X_k - Y_k phi|^2 / sigma^2 + (phi - phi_c)^T P_0^-1
//! (phi - phi_c)`, computed one step at a time: `K = P Y^T (Y P Y^T + sigma^2 I)^-1`,
//! `phi <- phi + K (X - Y phi)`, `P <- P - K Y P`. The prior `phi_c` is the configured model,
//! `sigma` the noise the sensor is assumed to have, and `P_0 = diag((prior_sd phi_0,i)^2)`: the
//! prior is as uncertain of each length relative to its size. Where the data leave a
//! direction undetermined, that prior decides where the error stays: in the lengths that are
//! small, the 2 cm `a3` rather than the 43 cm `a2` and `d4`, which is what the Jacobian
//! minds least (below).
//!
//! Why not a forgetting factor, nor a gradient law. A forgetting factor is for parameters that
//! drift; these do not, and forgetting makes `P` grow without bound in a direction that is
//! never excited, which the paper's circle has (below): the first small excitation after it
//! throws the estimate across the box. A gradient law `phi' = gain Y^T (X - Y phi)` has no
//! covariance, but it learns a weakly excited direction at a rate that falls as its gain
//! rises: fast where the motion excites strongly, it crawls where it excites weakly (with the
//! elbow swinging by a radian every 9 s, a gain of 20 1/s left a2 3 % wrong after 30 s).
//! Least squares weighs each direction by the information gathered in it. It costs a 3x3
//! inverse and a few 4x4 products per step.
//!
//! **Why it converges.** It is a linear regression: with `X = Y phi_true` (the sensor reading),
//! the estimate after `k` steps is the regularised least-squares solution, whose error is
//! `(P_0^-1 + sum Y^T Y / sigma^2)^-1 P_0^-1 (phi_c - phi_true)`. In every direction the motion
//! excites, the information `sum Y^T Y` grows with the time spent moving and the error falls
//! as its inverse; in a direction it never excites, the prior's error stays. The lengths all
//! converge when the motion excites all four directions (persistent excitation: the stacked
//! `Y` has rank 4), which needs the elbow to move: scenario E's circle, off the waist axis,
//! does it. The box clamps the model the controller uses, not the least-squares state: a
//! clamped state would no longer be the least-squares fit, and from a model that starts at
//! the box's edge (a factor drawn at 0.3) the next corrections would then push the other
//! lengths to the corners. Kept apart, the fit converges wherever it starts, and the
//! controller never sees an unphysical arm.
//!
//! **Where it cannot work.**
//! - The paper's circle goes round the waist axis at a constant height, so the reach `r` and
//!   the height `h` are constant and `q2`, `q3` do not move. Only `r`, `h` and `d3` are
//!   determined; `a2` against `(a3, d4)` is not (the direction `(1, -cos q3, 0, sin q3)` of
//!   the lengths changes neither). The estimate keeps the configured model's error along that
//!   one direction. `Jhat`'s first two columns become exact, its third keeps an error; the
//!   sweeps in `docs/results.md` measure what that costs the steering margin.
//! - Under the model reading no `X` is measured: there is nothing to regress on, and the
//!   option is refused for it ([`crate::ConfigError::Incompatible`]).
//! - In joint space the controller has no kinematic model to improve; refused too.
//!
//! **When it updates.** `Y(q) Y(q)^T` has the eigenvalues 1, 1 and 2 at every `q` (the
//! columns of `a3` and `d4` are orthonormal in the arm's plane, `d3`'s is normal to it), so the
//! regressor is never ill-conditioned and a condition-number test would never fire. What can
//! go wrong is a regressor that does not change: an arm that stands still brings the same
//! equation again and again, and the estimate would fit that one pose's noise ever more
//! confidently. So the estimate is updated only while the arm moves: joint speed `|qd|` at
//! least `min_speed_rad_s`. Near a singularity of `Jhat` the controller holds its output, and
//! the estimate, which does not use `Jhat`, goes on.

use crate::error::ConfigError;
use kinematics::{ArmGeometry, Matrix3, Vector3};
use nalgebra::{Matrix3x4, Matrix4, Matrix4x3, Vector4};

/// Which estimator runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize), serde(rename_all = "snake_case"))]
#[repr(u32)]
pub enum EstimatorKind {
    /// None: the configured model throughout (the paper's law).
    #[default]
    Off = 0,
    /// Recursive least squares on the wrist centre, as this module describes.
    Rls = 1,
}

impl EstimatorKind {
    /// The name used in scenario files and summaries.
    pub fn name(self) -> &'static str {
        match self {
            Self::Off => "off",
            Self::Rls => "rls",
        }
    }
}

/// The estimator's settings: a scenario file's `[controller.estimator]`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize), serde(deny_unknown_fields))]
pub struct EstimatorConfig {
    /// Which estimator; `off` by default.
    #[cfg_attr(feature = "serde", serde(default))]
    pub kind: EstimatorKind,
    /// How far the configured model may be from the truth: the prior's standard deviation of
    /// each length, relative to the length (a factor: 0.5 is half of it).
    #[cfg_attr(feature = "serde", serde(default = "default_prior_sd"))]
    pub prior_sd: f64,
    /// The noise the sensor of `X` is assumed to have, per coordinate (m).
    #[cfg_attr(feature = "serde", serde(default = "default_noise_sd"))]
    pub noise_sd_m: f64,
    /// The physical box of the factors `[lowest, highest]`; the estimate is clamped into it.
    #[cfg_attr(feature = "serde", serde(default = "default_box"))]
    pub factor_box: [f64; 2],
    /// The excitation test: the estimate is updated only while `|qd|` is at least this (rad/s).
    #[cfg_attr(feature = "serde", serde(default = "default_min_speed"))]
    pub min_speed_rad_s: f64,
}

/// The default prior standard deviation, relative to each length: the configured factors may
/// be off by about a half, as the paper's 50 % uncertainty.
pub const DEFAULT_PRIOR_SD: f64 = 0.5;
/// The default assumed sensor noise (m): a tenth of a millimetre, a laser tracker's class.
pub const DEFAULT_NOISE_SD_M: f64 = 1e-4;
/// The default box of the factors: from a third to three times the nominal lengths.
pub const DEFAULT_BOX: [f64; 2] = [0.3, 3.0];
/// The default excitation threshold (rad/s): well below the circle's pi rad/s, above a
/// standing arm's jitter.
pub const DEFAULT_MIN_SPEED_RAD_S: f64 = 0.05;

#[cfg(feature = "serde")]
fn default_prior_sd() -> f64 {
    DEFAULT_PRIOR_SD
}

#[cfg(feature = "serde")]
fn default_noise_sd() -> f64 {
    DEFAULT_NOISE_SD_M
}

#[cfg(feature = "serde")]
fn default_box() -> [f64; 2] {
    DEFAULT_BOX
}

#[cfg(feature = "serde")]
fn default_min_speed() -> f64 {
    DEFAULT_MIN_SPEED_RAD_S
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self::OFF
    }
}

impl EstimatorConfig {
    /// No estimator (the paper's law), with the default settings for when one is switched on.
    pub const OFF: Self = Self {
        kind: EstimatorKind::Off,
        prior_sd: DEFAULT_PRIOR_SD,
        noise_sd_m: DEFAULT_NOISE_SD_M,
        factor_box: DEFAULT_BOX,
        min_speed_rad_s: DEFAULT_MIN_SPEED_RAD_S,
    };

    /// Recursive least squares with the default settings.
    pub const RLS: Self = Self { kind: EstimatorKind::Rls, ..Self::OFF };

    /// Every range check, the keys named as in the scenario file (`estimator.prior_sd`), and
    /// that the configured model's factors lie in the box.
    pub fn validate(&self, dh_factors: &[f64; 4]) -> Result<(), ConfigError> {
        let check = |key, value: f64, ok: bool, expected| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(ConfigError::OutOfRange { key, value, expected })
            }
        };
        let (p, n) = (self.prior_sd, self.noise_sd_m);
        check("estimator.prior_sd", p, p > 0.0 && p <= 5.0, "0 < prior_sd <= 5 (relative to each length)")?;
        check("estimator.noise_sd_m", n, n > 0.0 && n <= 0.1, "0 < noise_sd_m <= 0.1 m")?;
        let [lo, hi] = self.factor_box;
        check("estimator.factor_box", lo, lo > 0.0 && lo <= 1.0, "[lowest, highest] with 0 < lowest <= 1")?;
        check(
            "estimator.factor_box",
            hi,
            (1.0..=10.0).contains(&hi),
            "[lowest, highest] with 1 <= highest <= 10",
        )?;
        check(
            "estimator.min_speed_rad_s",
            self.min_speed_rad_s,
            self.min_speed_rad_s >= 0.0,
            "a finite number >= 0",
        )?;
        if self.kind != EstimatorKind::Off {
            for &f in dh_factors {
                check("dh_factors", f, (lo..=hi).contains(&f), "factors inside estimator.factor_box")?;
            }
        }
        Ok(())
    }
}

fn nominal() -> [f64; 4] {
    let ArmGeometry { a2_m, a3_m, d3_m, d4_m } = ArmGeometry::PUMA560;
    [a2_m, a3_m, d3_m, d4_m]
}

/// The regressor of the lengths at `q`: `X = Y(q) phi` for the arm with lengths
/// `phi = (a2, a3, d3, d4)`. Each column is a unit vector.
pub fn regressor(q: &Vector3) -> Matrix3x4<f64> {
    let (s1, c1) = crate::math::sin_cos(q[0]);
    let (s2, c2) = crate::math::sin_cos(q[1]);
    let (s23, c23) = crate::math::sin_cos(q[1] + q[2]);
    // Columns: dX/da2, dX/da3, dX/dd3, dX/dd4.
    Matrix3x4::new(
        c1 * c2,
        c1 * c23,
        s1,
        -c1 * s23, //
        s1 * c2,
        s1 * c23,
        -c1,
        -s1 * s23, //
        s2,
        s23,
        0.0,
        c23,
    )
}

/// The estimator's state: the least-squares fit of the lengths, and its covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimator {
    config: EstimatorConfig,
    /// The fitted lengths (m), unclamped.
    lengths: Vector4<f64>,
    /// Their covariance (m^2).
    p: Matrix4<f64>,
    /// The model's factors: the fit over the nominal lengths, clamped to the box.
    factors: Vector4<f64>,
}

impl Estimator {
    /// Starts from the configured model's factors (checked by [`EstimatorConfig::validate`]),
    /// with the prior's covariance.
    pub fn new(config: EstimatorConfig, dh_factors: [f64; 4]) -> Self {
        let mut e =
            Self { config, lengths: Vector4::zeros(), p: Matrix4::zeros(), factors: Vector4::zeros() };
        e.set_factors(dh_factors);
        e
    }

    /// The model's factors (a2, a3, d3, d4), inside the box.
    pub fn factors(&self) -> [f64; 4] {
        self.factors.into()
    }

    /// The model those factors give (every factor is inside the box, so positive). Built from
    /// the factors, so that a snapshot's factors restore the very same model.
    pub fn model(&self) -> ArmGeometry {
        let l = self.factors.component_mul(&Vector4::from(nominal()));
        ArmGeometry { a2_m: l[0], a3_m: l[1], d3_m: l[2], d4_m: l[3] }
    }

    /// Starts again from `factors` (the configured model, or a restored snapshot's) as the
    /// prior: clamped into the box, with the prior's covariance.
    pub fn set_factors(&mut self, factors: [f64; 4]) {
        self.factors = Vector4::from(factors);
        self.clamp();
        self.lengths = self.factors.component_mul(&Vector4::from(nominal()));
        let sd = Vector4::from(nominal()) * self.config.prior_sd;
        self.p = Matrix4::from_diagonal(&sd.component_mul(&sd));
    }

    fn clamp(&mut self) {
        let [lo, hi] = self.config.factor_box;
        self.factors.iter_mut().for_each(|f| *f = f.clamp(lo, hi));
    }

    /// One step on the measured `q`, `qd` and wrist centre `x`. Returns whether it updated (the
    /// arm moved fast enough to bring new information). The caller has checked the inputs to
    /// be finite. Kept out of line: the controller's step stays as compact with the
    /// estimator off as it was before there was one.
    #[inline(never)]
    pub fn update(&mut self, q: &Vector3, qd: &Vector3, x: &Vector3) -> bool {
        if self.config.kind == EstimatorKind::Off || qd.norm() < self.config.min_speed_rad_s {
            return false;
        }
        let y = regressor(q);
        let py: Matrix4x3<f64> = self.p * y.transpose();
        let noise = self.config.noise_sd_m * self.config.noise_sd_m;
        // S = Y P Y^T + sigma^2 I is at least sigma^2 I: always invertible, unless P was
        // corrupted, in which case nothing is learned from this sample.
        let Some(s_inv) = (y * py + Matrix3::identity() * noise).try_inverse() else { return false };
        let k = py * s_inv;
        let lengths = self.lengths + k * (x - y * self.lengths);
        let p = self.p - k * (y * self.p);
        if !(lengths.iter().all(|v| v.is_finite()) && p.iter().all(|v| v.is_finite())) {
            return false;
        }
        self.lengths = lengths;
        // Kept symmetric against rounding.
        self.p = (p + p.transpose()) * 0.5;
        self.factors = lengths.component_div(&Vector4::from(nominal()));
        self.clamp();
        true
    }

    /// The model's wrist centre at `q` minus the measured `x`: what the model still gets wrong.
    pub fn fit_error(&self, q: &Vector3, x: &Vector3) -> Vector3 {
        regressor(q) * self.factors.component_mul(&Vector4::from(nominal())) - x
    }
}
