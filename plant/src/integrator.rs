//! Explicit Runge-Kutta methods on a fixed-size state: the classical fourth-order one, and
//! higher orders by their tableaus, one with a continuous extension.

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
    f: impl FnMut(&SVector<f64, N>) -> Result<SVector<f64, N>, E>,
) -> Result<SVector<f64, N>, E> {
    Ok(erk_stages_from(t, x, k1, h, f)?.0)
}

/// [`erk_step_from`], and the stages it evaluated.
#[inline(always)]
pub fn erk_stages_from<const N: usize, const S: usize, E>(
    t: &Tableau<S>,
    x: &SVector<f64, N>,
    k1: &SVector<f64, N>,
    h: f64,
    mut f: impl FnMut(&SVector<f64, N>) -> Result<SVector<f64, N>, E>,
) -> Result<(SVector<f64, N>, [SVector<f64, N>; S]), E> {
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
    Ok((y, k))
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

/// Tsitouras' 5(4) pair (Ch. Tsitouras, Comput. Math. Appl. 62, 2011), its fifth-order
/// solution: 6 stages (the seventh, at the step's end, serves the error estimate and
/// [`tsit5_dense`]).
pub const TSIT5: Tableau<6> = Tableau {
    a: [
        [0.0; 6],
        [0.161, 0.0, 0.0, 0.0, 0.0, 0.0],
        [-0.008480655492356989, 0.335480655492357, 0.0, 0.0, 0.0, 0.0],
        [2.897153057105493, -6.359448489975075, 4.3622954328695815, 0.0, 0.0, 0.0],
        [5.325864828439257, -11.748883564062828, 7.4955393428898365, -0.09249506636175525, 0.0, 0.0],
        [
            5.86145544294642,
            -12.92096931784711,
            8.159367898576159,
            -0.071584973281401,
            -0.028269050394068383,
            0.0,
        ],
    ],
    b: [
        0.09646076681806523,
        0.01,
        0.4798896504144996,
        1.379008574103742,
        -3.290069515436081,
        2.324710524099774,
    ],
};

/// The solution at `x0 + theta h` of a [`TSIT5`] step from `x0` with stages `k` and
/// `k7 = f(x1)`: Tsitouras' continuous extension of fourth order (its weights as polynomials
/// in `theta`, with the digits the paper gives, more than an `f64` holds).
#[allow(clippy::excessive_precision)]
#[inline(always)]
pub fn tsit5_dense<const N: usize>(
    x0: &SVector<f64, N>,
    k: &[SVector<f64, N>; 6],
    k7: &SVector<f64, N>,
    h: f64,
    t: f64,
) -> SVector<f64, N> {
    let t2 = t * t;
    let w = [
        -1.0530884977290216
            * t
            * (t - 1.3299890189751412)
            * (t2 - 1.4364028541716351 * t + 0.7139816917074209),
        0.1017 * t2 * (t2 - 2.1966568338249754 * t + 1.2949852507374631),
        2.490627285651252793 * t2 * (t2 - 2.38535645472061657 * t + 1.57803468208092486),
        -16.54810288924490272 * (t - 1.21712927295533244) * (t - 0.61620406037800089) * t2,
        47.37952196281928122 * (t - 1.203071208372362603) * (t - 0.658047292653547382) * t2,
        -34.87065786149660974 * (t - 1.2) * (t - 0.666666666666666667) * t2,
    ];
    let mut y = *x0 + k7 * (h * 2.5 * (t - 1.0) * (t - 0.6) * t2);
    for (ki, &wi) in k.iter().zip(&w) {
        y += ki * (h * wi);
    }
    y
}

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
    fn tsitouras_method_is_of_fifth_order() {
        // At these steps its error falls faster than h^5 (the method's sixth-order error terms
        // are made small, and here they dominate): at least fifth order, and below DP5's.
        let (tsit5, dp5) = (
            errors(|x, h| erk_step(&TSIT5, x, h, pendulum).unwrap()),
            errors(|x, h| erk_step(&DP5, x, h, pendulum).unwrap()),
        );
        for w in tsit5.windows(2) {
            assert!(w[0] / w[1] > 0.8 * 32.0, "error ratio {} for a halved step: {tsit5:?}", w[0] / w[1]);
        }
        for (e, d) in tsit5.iter().zip(&dp5) {
            assert!(e < d, "Tsitouras {tsit5:?} against Dormand and Prince {dp5:?}");
        }
    }

    /// The continuous extension at 3/4 of one step from the same start, against the exact path
    /// there: an error of order `h^5`, as a fourth-order interpolant has; and at the step's end
    /// it is the step itself, to rounding.
    #[test]
    fn tsitouras_continuous_extension_is_of_fourth_order() {
        let x0 = Vector2::new(1.0, 0.0);
        let exact = |t: f64| (0..1024).fold(x0, |x, _| erk_step(&DP5, &x, t / 1024.0, pendulum).unwrap());
        let step = |h: f64, theta: f64| {
            let k1 = pendulum(&x0).unwrap();
            let (x1, k) = erk_stages_from(&TSIT5, &x0, &k1, h, pendulum).unwrap();
            (x1, tsit5_dense(&x0, &k, &pendulum(&x1).unwrap(), h, theta))
        };
        let e: Vec<f64> =
            [0.4, 0.2, 0.1].into_iter().map(|h| (step(h, 0.75).1 - exact(0.75 * h)).norm()).collect();
        assert_order(&e, 5);
        let (x1, at_end) = step(0.1, 1.0);
        assert!((x1 - at_end).norm() < 1e-15, "{x1} against {at_end}");
        assert_eq!(step(0.1, 0.0).1, x0);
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
        check(&TSIT5);
        check(&RK6);
    }
}
