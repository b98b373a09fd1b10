//! Classical fourth-order Runge-Kutta on a fixed-size state.

use nalgebra::SVector;

/// One RK4 step of `x' = f(x)` over `h`. The right-hand side may fail; the first error is
/// returned and `x` is not advanced.
pub fn rk4_step<const N: usize, E>(
    x: &SVector<f64, N>,
    h: f64,
    mut f: impl FnMut(&SVector<f64, N>) -> Result<SVector<f64, N>, E>,
) -> Result<SVector<f64, N>, E> {
    let k1 = f(x)?;
    let k2 = f(&(x + k1 * (0.5 * h)))?;
    let k3 = f(&(x + k2 * (0.5 * h)))?;
    let k4 = f(&(x + k3 * h))?;
    Ok(x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn harmonic_oscillator_error_falls_as_h_to_the_fourth() {
        // x'' = -x from (1, 0): exact (cos t, -sin t).
        let run = |steps: usize| {
            let h = 2.0 / steps as f64;
            let mut x = Vector2::new(1.0, 0.0);
            for _ in 0..steps {
                x = rk4_step(&x, h, |s| Ok::<_, ()>(Vector2::new(s.y, -s.x))).unwrap();
            }
            (x - Vector2::new(2f64.cos(), -(2f64.sin()))).norm()
        };
        let errors: Vec<f64> = [10, 20, 40, 80].into_iter().map(run).collect();
        for w in errors.windows(2) {
            let ratio = w[0] / w[1];
            assert!((14.0..18.0).contains(&ratio), "error ratio {ratio} for halved step: {errors:?}");
        }
    }
}
