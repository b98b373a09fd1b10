//! Explicit Runge-Kutta methods on a fixed-size state: the classical fourth-order one, and
//! higher orders by their tableaus.

use nalgebra::SVector;

/// One RK4 step of `x' = f(x)` over `h`. The right-hand side may fail; the first error is
/// returned and `x` is not advanced.
pub fn rk4_step<const N: usize, E>(
    x: &SVector<f64, N>,
    h: f64,
    mut f: impl FnMut(&SVector<f64, N>) -> Result<SVector<f64, N>, E>,
) -> Result<SVector<f64, N>, E> {
    let k1 = f(x)?;
    rk4_step_from(x, &k1, h, f)
}

/// [`rk4_step`] with its first stage `k1 = f(x)` already evaluated.
#[inline(always)]
pub fn rk4_step_from<const N: usize, E>(
    x: &SVector<f64, N>,
    k1: &SVector<f64, N>,
    h: f64,
    mut f: impl FnMut(&SVector<f64, N>) -> Result<SVector<f64, N>, E>,
) -> Result<SVector<f64, N>, E> {
    let k1 = *k1;
    let k2 = f(&(x + k1 * (0.5 * h)))?;
    let k3 = f(&(x + k2 * (0.5 * h)))?;
    let k4 = f(&(x + k3 * h))?;
    Ok(x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0))
}

/// An explicit Runge-Kutta method of `S` stages: `k_i = f(x + h sum_j a_ij k_j)`,
/// `x' = x + h sum_i b_i k_i` (the Butcher tableau; `a` strictly lower triangular).
#[derive(Debug, Clone, Copy)]
pub struct Tableau<const S: usize> {
    /// Stage coefficients, row `i` for stage `i`.
    pub a: [[f64; S]; S],
    /// Weights of the stages in the step.
    pub b: [f64; S],
}

/// One step of the explicit method `t` for `x' = f(x)` over `h`.
pub fn erk_step<const N: usize, const S: usize, E>(
    t: &Tableau<S>,
    x: &SVector<f64, N>,
    h: f64,
    mut f: impl FnMut(&SVector<f64, N>) -> Result<SVector<f64, N>, E>,
) -> Result<SVector<f64, N>, E> {
    let k1 = f(x)?;
    erk_step_from(t, x, &k1, h, f)
}

/// [`erk_step`] with its first stage `k1 = f(x)` already evaluated (the first stage of an
/// explicit method is always at `x`).
#[inline(always)]
pub fn erk_step_from<const N: usize, const S: usize, E>(
    t: &Tableau<S>,
    x: &SVector<f64, N>,
    k1: &SVector<f64, N>,
    h: f64,
    mut f: impl FnMut(&SVector<f64, N>) -> Result<SVector<f64, N>, E>,
) -> Result<SVector<f64, N>, E> {
    let mut k = [SVector::<f64, N>::zeros(); S];
    k[0] = *k1;
    for i in 1..S {
        let mut y = *x;
        for (kj, &a) in k[..i].iter().zip(&t.a[i]) {
            if a != 0.0 {
                y += kj * (h * a);
            }
        }
        k[i] = f(&y)?;
    }
    let mut y = *x;
    for (ki, &b) in k.iter().zip(&t.b) {
        if b != 0.0 {
            y += ki * (h * b);
        }
    }
    Ok(y)
}

/// Dormand and Prince's 5(4) pair (J. R. Dormand and P. J. Prince, J. Comput. Appl. Math. 6,
/// 1980), its fifth-order solution: 6 stages (the seventh serves only the error estimate,
/// which a fixed step does not use).
pub const DP5: Tableau<6> = Tableau {
    a: [
        [0.0; 6],
        [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
        [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
        [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0],
        [9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0],
    ],
    b: [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
};

/// Butcher's sixth-order method of 7 stages (J. C. Butcher, "On Runge-Kutta processes of high
/// order", J. Austral. Math. Soc. 4, 1964).
pub const RK6: Tableau<7> = Tableau {
    a: [
        [0.0; 7],
        [1.0 / 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 2.0 / 3.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [1.0 / 12.0, 1.0 / 3.0, -1.0 / 12.0, 0.0, 0.0, 0.0, 0.0],
        [-1.0 / 16.0, 9.0 / 8.0, -3.0 / 16.0, -3.0 / 8.0, 0.0, 0.0, 0.0],
        [0.0, 9.0 / 8.0, -3.0 / 8.0, -3.0 / 4.0, 1.0 / 2.0, 0.0, 0.0],
        [9.0 / 44.0, -9.0 / 11.0, 63.0 / 44.0, 18.0 / 11.0, 0.0, -16.0 / 11.0, 0.0],
    ],
    b: [11.0 / 120.0, 0.0, 27.0 / 40.0, 27.0 / 40.0, -4.0 / 15.0, -4.0 / 15.0, 11.0 / 120.0],
};

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    /// The error after integrating a nonlinear pendulum-like system for 2 s in `steps` steps of
    /// `step`, against the same at 4096 steps.
    fn errors(step: impl Fn(&Vector2<f64>, f64) -> Vector2<f64>) -> Vec<f64> {
        let run = |steps: usize| {
            let h = 2.0 / steps as f64;
            let mut x = Vector2::new(1.0, 0.0);
            for _ in 0..steps {
                x = step(&x, h);
            }
            x
        };
        let exact = run(4096);
        [10, 20, 40].into_iter().map(|n| (run(n) - exact).norm()).collect()
    }

    /// `x'' = -sin x - x'/5`: a damped pendulum, nonlinear so that every order condition counts.
    fn pendulum(s: &Vector2<f64>) -> Result<Vector2<f64>, ()> {
        Ok(Vector2::new(s.y, -s.x.sin() - 0.2 * s.y))
    }

    fn assert_order(errors: &[f64], order: i32) {
        let want = 2f64.powi(order);
        for w in errors.windows(2) {
            let ratio = w[0] / w[1];
            assert!(
                (0.8 * want..1.25 * want).contains(&ratio),
                "error ratio {ratio} for a halved step, order {order} wants {want}: {errors:?}"
            );
        }
    }

    #[test]
    fn rk4_error_falls_as_h_to_the_fourth() {
        assert_order(&errors(|x, h| rk4_step(x, h, pendulum).unwrap()), 4);
    }

    #[test]
    fn dormand_prince_is_of_fifth_order() {
        assert_order(&errors(|x, h| erk_step(&DP5, x, h, pendulum).unwrap()), 5);
    }

    #[test]
    fn butchers_method_is_of_sixth_order() {
        assert_order(&errors(|x, h| erk_step(&RK6, x, h, pendulum).unwrap()), 6);
    }

    #[test]
    fn every_tableau_is_consistent() {
        // The weights sum to 1; the stages' nodes c_i = sum_j a_ij lie in [0, 1].
        fn check<const S: usize>(t: &Tableau<S>) {
            assert!((t.b.iter().sum::<f64>() - 1.0).abs() < 1e-15);
            for row in &t.a {
                let c: f64 = row.iter().sum();
                assert!((-1e-15..=1.0 + 1e-15).contains(&c), "node {c}");
            }
        }
        check(&DP5);
        check(&RK6);
    }
}
