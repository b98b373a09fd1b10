//! The fuzzy system of one joint (paper section 3, eqs. 4-5, Table 1).
//!
//! Two inputs, `z1 = e` and `z2 = edot`, three sets each (N, Z, P) forming a triangular
//! partition of unity: `N` is 1 below `-a` and falls to 0 at 0, `Z` is a triangle with feet at
//! `-a` and `+a`, `P` mirrors `N` (likewise with `b` for `edot`). Memberships sum to 1 per
//! input, so the centre-average denominator of eq. (5) is exactly 1 and never zero.
//! Nine rules, product inference: `eps_k = mu(z1) mu(z2)` and `u = theta^T eps` (eq. 4).

/// Number of rules (3 sets on each of 2 inputs).
pub const RULES: usize = 9;

/// The firing strengths `eps` of the nine rules.
pub type Firing = [f64; RULES];

/// The rule centres `theta` of one joint.
pub type Theta = [f64; RULES];

/// Memberships `[N, Z, P]` of `x` on the partition of half-width `width` (> 0).
pub fn memberships(x: f64, width: f64) -> [f64; 3] {
    let s = (x / width).clamp(-1.0, 1.0);
    [(-s).max(0.0), 1.0 - s.abs(), s.max(0.0)]
}

/// Rule index of the error set `ie` and the error-rate set `id` (N, Z, P = 0, 1, 2).
pub const fn rule_index(ie: usize, id: usize) -> usize {
    3 * id + ie
}

/// Rule strengths for error `e` (partition half-width `a`) and error rate `edot` (half-width `b`).
pub fn firing(e: f64, edot: f64, a: f64, b: f64) -> Firing {
    let mu_e = memberships(e, a);
    let mu_d = memberships(edot, b);
    let mut eps = [0.0; RULES];
    for (id, md) in mu_d.iter().enumerate() {
        for (ie, me) in mu_e.iter().enumerate() {
            eps[rule_index(ie, id)] = me * md;
        }
    }
    eps
}

/// The initial rule centres of Table 1, `theta0_k = 3 (ie - 1) + 9 (id - 1)`:
/// `[-12 -9 -6 -3 0 3 6 9 12]` (NVH NH NM / NS Z PS / PM PH PVH). The initial rule base is
/// then exactly `u = 3 sat(e/a) + 9 sat(edot/b)`.
pub fn theta0() -> Theta {
    let mut theta = [0.0; RULES];
    for id in 0..3 {
        for ie in 0..3 {
            theta[rule_index(ie, id)] = 3.0 * (ie as f64 - 1.0) + 9.0 * (id as f64 - 1.0);
        }
    }
    theta
}

/// The rule of the "zero" output set (error Z, rate Z), whose centre the paper's Fig. 7 plots.
pub const ZERO_RULE: usize = rule_index(1, 1);

/// Centre-average output `u = theta^T eps` (eq. 4 with a unit denominator).
pub fn output(theta: &Theta, eps: &Firing) -> f64 {
    theta.iter().zip(eps).map(|(t, e)| t * e).sum()
}
