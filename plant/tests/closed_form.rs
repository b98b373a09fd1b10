//! The generated closed form (`tools/derive_dynamics.py`, Lagrange) against the Newton-Euler
//! recursion, two derivations of the same arm: equal to 1e-12 relative on thousands of seeded
//! random states, term by term and through the forward dynamics.

use kinematics::{ArmGeometry, Matrix3, Vector3};
use plant::dynamics::Method;
use plant::{Dynamics, Plant, PlantConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const STATES: usize = 5000;
const TOLERANCE: f64 = 1e-12;

fn random_vector(rng: &mut ChaCha8Rng, bound: f64) -> Vector3 {
    Vector3::from_fn(|_, _| rng.random_range(-bound..=bound))
}

/// `|a - b| / |b|` (Frobenius), with `|b|` floored at `floor` for terms that pass near zero.
fn relative(a: &[f64], b: &[f64], floor: f64) -> f64 {
    let diff: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt();
    let size: f64 = b.iter().map(|y| y * y).sum::<f64>().sqrt();
    diff / size.max(floor)
}

#[test]
fn closed_form_equals_newton_euler_on_random_states() {
    let rne = Dynamics::puma560().with_method(Method::Rne).unwrap();
    let closed = Dynamics::puma560();
    assert_eq!(closed.method(), Method::ClosedForm, "the PUMA's default is the closed form");
    let mut rng = ChaCha8Rng::seed_from_u64(560);
    let mut worst = [0.0f64; 5];
    for n in 0..STATES {
        // Any angle (the closed form must hold beyond the joint limits too), brisk speeds.
        let q = random_vector(&mut rng, 2.0 * std::f64::consts::PI);
        let qd = random_vector(&mut rng, 4.0);
        let tau = random_vector(&mut rng, 150.0);
        let held = [rng.random_bool(0.1), rng.random_bool(0.1), rng.random_bool(0.1)];
        let (m, h, g) = closed.closed_form_unchecked(&q, &qd).unwrap();
        let m_ref: Matrix3 = rne.mass_matrix_rigid_unchecked(&rne.frames(&q));
        let h_ref = rne.coriolis(&q, &qd).unwrap();
        let g_ref = rne.gravity_torque(&q).unwrap();
        let qdd = closed.forward_unchecked(&q, &qd, &tau, held).unwrap();
        let qdd_ref = rne.forward_unchecked(&q, &qd, &tau, held).unwrap();
        let errors = [
            relative(m.as_slice(), m_ref.as_slice(), 1e-9),
            relative(h.as_slice(), h_ref.as_slice(), 1e-9),
            relative(g.as_slice(), g_ref.as_slice(), 1e-9),
            relative(qdd.as_slice(), qdd_ref.as_slice(), 1e-9),
            relative(&[m[(0, 1)], m[(0, 2)], m[(1, 2)]], &[m[(1, 0)], m[(2, 0)], m[(2, 1)]], 1e-300),
        ];
        for (w, e) in worst.iter_mut().zip(errors) {
            *w = w.max(e);
        }
        assert!(
            errors.iter().all(|&e| e <= TOLERANCE),
            "state {n}: q {q:?} qd {qd:?} tau {tau:?} held {held:?}: relative errors \
             [M, C qd, g, qdd, symmetry] = {errors:?}"
        );
    }
    println!("worst relative error over {STATES} states [M, C qd, g, qdd, symmetry]: {worst:?}");
}

#[test]
fn the_closed_form_is_refused_for_another_structure() {
    let mut links = ArmGeometry::PUMA560.dh_links();
    links[1].alpha_rad = 0.3;
    let other = Dynamics::new(links, &plant::params::LINKS, plant::friction::Friction::none());
    assert_eq!(other.method(), Method::Rne, "an arm of another twist falls back to the recursion");
    assert!(other.closed_form_unchecked(&Vector3::zeros(), &Vector3::zeros()).is_none());
    let refused = other.with_method(Method::ClosedForm).unwrap_err().to_string();
    assert!(refused.contains("dynamics") && refused.contains("rne"), "{refused}");
}

#[test]
fn both_models_drive_the_plant_along_the_same_path() {
    let run = |method: Method| {
        let mut config = PlantConfig::puma560_voltage(Vector3::new(0.2, 0.9, -1.4));
        config.dynamics = method;
        let mut plant = Plant::new(config).unwrap();
        let mut last = plant.sample();
        for k in 0..2000 {
            // A swinging voltage: the arm moves through a large part of its space.
            let v = 8.0 * (k as f64 * 0.004).sin();
            last = plant.tick(&Vector3::new(v, 3.0 * v, -v)).unwrap();
        }
        last
    };
    let (a, b) = (run(Method::ClosedForm), run(Method::Rne));
    let moved = (a.q - Vector3::new(0.2, 0.9, -1.4)).norm();
    assert!(moved > 0.1, "the arm should move, it moved {moved} rad");
    let gap = (a.q - b.q).norm() + (a.qd - b.qd).norm();
    assert!(gap < 1e-9, "after 2 s the two models differ by {gap} in q and qd");
}

#[test]
fn angle_addition_from_a_nearby_base_equals_the_direct_call() {
    use plant::dynamics::Angles;
    let dynamics = Dynamics::puma560();
    let mut rng = ChaCha8Rng::seed_from_u64(561);
    let mut worst: f64 = 0.0;
    for n in 0..STATES {
        let q = random_vector(&mut rng, 2.0 * std::f64::consts::PI);
        let qd = random_vector(&mut rng, 4.0);
        let tau = random_vector(&mut rng, 150.0);
        // Mostly an RK4 stage's few milliradians, sometimes beyond the series' range.
        let reach = if n % 10 == 0 { 0.5 } else { 0.05 };
        let base = q + random_vector(&mut rng, reach);
        let near = dynamics.forward_near_unchecked(&Angles::at(&base), &q, &qd, &tau, [false; 3]).unwrap();
        let direct = dynamics.forward_unchecked(&q, &qd, &tau, [false; 3]).unwrap();
        let e = relative(near.as_slice(), direct.as_slice(), 1e-9);
        worst = worst.max(e);
        assert!(e <= 1e-13, "state {n}: q {q:?} base {base:?}: relative difference {e}");
    }
    println!("worst relative difference, angle addition against sin_cos: {worst:e}");
}
