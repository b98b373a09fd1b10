//! The Lyapunov matrix of the error dynamics (paper eqs. 10, 15, 18).
//!
//! `Lambda = [[0, 1], [-k2, -k1]]`; `P` solves `Lambda^T P + P Lambda = -Q`, and the adaptation
//! laws use `p_n`, the last column of `P`: `(p12, p22)`. In closed form
//! `p12 = q11 / (2 k2)`, `p22 = (q22 + 2 p12) / (2 k1)`, `p11 = k1 p12 + k2 p22 - q12`.
//! `P` is linear in `Q`, so only `gamma * Q` shapes the adaptation; both are reported.

use crate::error::ConfigError;

/// The solved Lyapunov equation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lyapunov {
    /// Error-rate gain `k1` (1/s).
    pub k1: f64,
    /// Error gain `k2` (1/s^2).
    pub k2: f64,
    /// `Q`, symmetric positive definite.
    pub q: [[f64; 2]; 2],
    /// `P`, symmetric positive definite.
    pub p: [[f64; 2]; 2],
}

impl Lyapunov {
    /// Solves for `P`; `k1`, `k2` must be positive (Lambda Hurwitz) and `Q` positive definite.
    pub fn solve(k1: f64, k2: f64, q: [[f64; 2]; 2]) -> Result<Self, ConfigError> {
        for (key, value) in [("k1", k1), ("k2", k2)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ConfigError::OutOfRange { key, value, expected: "finite and > 0" });
            }
        }
        let [[q11, q12], [q21, q22]] = q;
        if ![q11, q12, q21, q22].iter().all(|x| x.is_finite()) || q12 != q21 {
            return Err(ConfigError::OutOfRange {
                key: "q",
                value: q12,
                expected: "a finite symmetric 2x2 matrix",
            });
        }
        if !(q11 > 0.0 && q11 * q22 - q12 * q12 > 0.0) {
            return Err(ConfigError::OutOfRange {
                key: "q",
                value: q11 * q22 - q12 * q12,
                expected: "positive definite (q11 > 0, det > 0)",
            });
        }
        let p12 = q11 / (2.0 * k2);
        let p22 = (q22 + 2.0 * p12) / (2.0 * k1);
        let p11 = k1 * p12 + k2 * p22 - q12;
        Ok(Self { k1, k2, q, p: [[p11, p12], [p12, p22]] })
    }

    /// `p_n = (p12, p22)`, the last column of `P`.
    pub fn p_n(&self) -> [f64; 2] {
        [self.p[0][1], self.p[1][1]]
    }

    /// The residual `Lambda^T P + P Lambda + Q` (zero when solved).
    pub fn residual(&self) -> [[f64; 2]; 2] {
        let lambda = nalgebra::Matrix2::new(0.0, 1.0, -self.k2, -self.k1);
        let p = nalgebra::Matrix2::new(self.p[0][0], self.p[0][1], self.p[1][0], self.p[1][1]);
        let q = nalgebra::Matrix2::new(self.q[0][0], self.q[0][1], self.q[1][0], self.q[1][1]);
        let r = lambda.transpose() * p + p * lambda + q;
        [[r[(0, 0)], r[(0, 1)]], [r[(1, 0)], r[(1, 1)]]]
    }
}
