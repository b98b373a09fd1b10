//! Joint friction: viscous `B G^2 qd` plus asymmetric Coulomb `|G| Tc`, smoothed at zero speed.
//!
//! Ideal Coulomb friction jumps at `qd = 0`; an explicit integrator then chatters around rest.
//! We smooth it with `s = tanh(qd / v_eps)` and
//!
//! ```text
//! coulomb(qd) = c_mean * s + c_skew * s^2,   c_mean = (c+ + |c-|) / 2,  c_skew = (c+ - |c-|) / 2
//! ```
//!
//! which is infinitely differentiable, tends to exactly `c+` for `qd >> v_eps` and to `-|c-|`
//! for `qd << -v_eps` (within 0.02 % beyond `5 v_eps`), and always opposes the motion, because
//! `|c_skew| < c_mean` whenever both levels are positive. `v_eps` defaults to 0.01 rad/s
//! (0.57 deg/s): the stiffest joint (waist) then has a friction slope `|G| c_mean / v_eps` of
//! about 2 600 N m s/rad, a time constant near 1 ms, which the 0.25 ms RK4 sub-step resolves.

use crate::params::DriveTrain;
use kinematics::Vector3;

/// Default smoothing speed `v_eps` (rad/s, joint side).
pub const DEFAULT_SMOOTHING_RAD_S: f64 = 0.01;

/// Link-side friction coefficients of the three joints, made by [`Friction::from_drives`] or
/// [`Friction::none`], in the form [`Friction::torque`] reads on every call.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friction {
    /// Viscous coefficient `B G^2` (N m s / rad).
    viscous: Vector3,
    /// `c_mean = (c+ + |c-|) / 2` of the Coulomb levels `|G| Tc+` and `|G| |Tc-|` (N m).
    coulomb_mean: [f64; 3],
    /// `c_skew = (c+ - |c-|) / 2` (N m).
    coulomb_skew: [f64; 3],
    /// `1 / v_eps` (s/rad).
    per_speed: f64,
}

impl Friction {
    /// Link-side friction of the given drives, smoothed with `v_eps = smoothing_rad_s`.
    pub fn from_drives(drives: &[DriveTrain; 3], smoothing_rad_s: f64) -> Self {
        let g = |j: usize| drives[j].gear_ratio.abs();
        let plus = |j: usize| drives[j].coulomb_plus_nm * g(j);
        let minus = |j: usize| drives[j].coulomb_minus_nm.abs() * g(j);
        Self {
            viscous: Vector3::from_fn(|j, _| drives[j].viscous_nms_per_rad * g(j) * g(j)),
            coulomb_mean: core::array::from_fn(|j| 0.5 * (plus(j) + minus(j))),
            coulomb_skew: core::array::from_fn(|j| 0.5 * (plus(j) - minus(j))),
            per_speed: 1.0 / smoothing_rad_s,
        }
    }

    /// This friction with each joint's viscous and Coulomb terms together times `factor`
    /// (`plant.friction_scale`); a factor of 1 changes nothing, to the bit.
    pub fn scaled(mut self, factor: [f64; 3]) -> Self {
        for (j, f) in factor.into_iter().enumerate() {
            self.viscous[j] *= f;
            self.coulomb_mean[j] *= f;
            self.coulomb_skew[j] *= f;
        }
        self
    }

    /// No friction at all (for conservation checks).
    pub fn none() -> Self {
        Self {
            viscous: Vector3::zeros(),
            coulomb_mean: [0.0; 3],
            coulomb_skew: [0.0; 3],
            per_speed: 1.0 / DEFAULT_SMOOTHING_RAD_S,
        }
    }

    /// The friction torque acting on each joint at joint speed `qd` (N m). It opposes the
    /// motion: its sign is opposite to `qd`'s.
    #[inline]
    pub fn torque(&self, qd: &Vector3) -> Vector3 {
        let mut torque = Vector3::zeros();
        for j in 0..3 {
            let s = smooth_sign(qd[j] * self.per_speed);
            // `0.0 - x` rather than `-x`: no negative zero at rest.
            torque[j] =
                0.0 - (self.viscous[j] * qd[j] + self.coulomb_mean[j] * s + self.coulomb_skew[j] * s * s);
        }
        torque
    }
}

/// `tanh(x)` to within a few 1e-16 (absolute; the friction scales it, so absolute is what
/// counts), from one `exp`: `(1 - e) / (1 + e)` with `e = exp(-2|x|)`, about twice as fast as
/// `f64::tanh` (an `expm1`, a division and a call). From `|x| = 20` on, `1 - tanh` is below
/// half an ulp of 1 and the result is exactly `+-1`, without the `exp`.
#[inline]
fn smooth_sign(x: f64) -> f64 {
    let a = x.abs();
    if a >= 20.0 {
        return 1f64.copysign(x);
    }
    let e = (-2.0 * a).exp();
    ((1.0 - e) / (1.0 + e)).copysign(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::DRIVES;

    fn friction() -> Friction {
        Friction::from_drives(&DRIVES, DEFAULT_SMOOTHING_RAD_S)
    }

    #[test]
    fn smooth_sign_is_tanh() {
        let mut worst: f64 = 0.0;
        for k in 0..=400_000 {
            let x = k as f64 * 6e-5;
            for x in [x, -x] {
                worst = worst.max((smooth_sign(x) - x.tanh()).abs());
            }
        }
        assert!(worst <= 4.5e-16, "smooth_sign differs from tanh by {worst}");
        assert_eq!(smooth_sign(0.0), 0.0);
        assert_eq!(smooth_sign(1e300), 1.0);
        assert_eq!(smooth_sign(-f64::INFINITY), -1.0);
        assert!(smooth_sign(f64::NAN).is_nan());
    }

    #[test]
    fn always_opposes_the_motion() {
        let f = friction();
        for k in -2000..=2000 {
            let v = k as f64 * 1e-4;
            let t = f.torque(&Vector3::repeat(v));
            for j in 0..3 {
                assert!(t[j] * v <= 0.0, "joint {j} at {v} rad/s: {}", t[j]);
            }
        }
        assert_eq!(f.torque(&Vector3::zeros()), Vector3::zeros());
    }

    #[test]
    fn reaches_the_asymmetric_coulomb_levels_away_from_zero() {
        let f = friction();
        let v = 5.0 * DEFAULT_SMOOTHING_RAD_S;
        let up = f.torque(&Vector3::repeat(v)) + f.viscous * v;
        let down = f.torque(&Vector3::repeat(-v)) - f.viscous * v;
        for j in 0..3 {
            let g = DRIVES[j].gear_ratio.abs();
            let want_up = -g * DRIVES[j].coulomb_plus_nm;
            let want_down = -g * DRIVES[j].coulomb_minus_nm;
            assert!((up[j] / want_up - 1.0).abs() < 2e-4, "joint {j}: {} vs {want_up}", up[j]);
            assert!((down[j] / want_down - 1.0).abs() < 2e-4, "joint {j}: {} vs {want_down}", down[j]);
        }
        // Joint 1, moving positive at 1 rad/s: the hand-computed link-side friction.
        let t1 = f.torque(&Vector3::new(1.0, 0.0, 0.0))[0];
        let by_hand = -(0.00148 * 62.6111f64.powi(2) + 0.395 * 62.6111);
        assert!((t1 - by_hand).abs() < 1e-9, "{t1} vs {by_hand}");
    }

    #[test]
    fn is_smooth_through_zero() {
        // The slope just left and just right of zero agree: no kink for the integrator.
        let f = friction();
        let h = 1e-7;
        let slope =
            |v: f64| (f.torque(&Vector3::repeat(v + h)) - f.torque(&Vector3::repeat(v - h))) / (2.0 * h);
        let (left, right) = (slope(-1e-5), slope(1e-5));
        for j in 0..3 {
            assert!((left[j] / right[j] - 1.0).abs() < 0.01, "joint {j}: {} vs {}", left[j], right[j]);
        }
    }
}
