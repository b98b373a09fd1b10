//! A payload picked up at the wrist and friction off by a factor (`plant.payload_*`,
//! `plant.friction_scale`): the two models of the loaded arm agree, the payload's gravity is
//! its weight through the wrist's Jacobian, a run is the unloaded one to the bit until the
//! pick-up, and what the drives cannot hold is refused, naming the key.

use kinematics::{ArmGeometry, Vector3};
use plant::dynamics::Method;
use plant::friction::{DEFAULT_SMOOTHING_RAD_S, Friction};
use plant::params::DRIVES;
use plant::{Dynamics, Plant, PlantConfig, PlantError};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn relative(a: &[f64], b: &[f64]) -> f64 {
    let diff: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt();
    diff / b.iter().map(|y| y * y).sum::<f64>().sqrt().max(1e-9)
}

#[test]
fn the_closed_form_equals_newton_euler_with_a_payload() {
    let mut rng = ChaCha8Rng::seed_from_u64(2500);
    let mut worst = 0.0f64;
    for n in 0..2000 {
        let mass = rng.random_range(0.0..=10.0);
        let offset = [(); 3].map(|_| rng.random_range(-0.2..=0.2));
        let closed = Dynamics::puma560_with_payload(mass, offset);
        assert_eq!(closed.method(), Method::ClosedForm);
        let rne = closed.with_method(Method::Rne).unwrap();
        let q = Vector3::from_fn(|_, _| rng.random_range(-6.3..=6.3));
        let qd = Vector3::from_fn(|_, _| rng.random_range(-4.0..=4.0));
        let tau = Vector3::from_fn(|_, _| rng.random_range(-150.0..=150.0));
        let (m, h, g) = closed.closed_form_unchecked(&q, &qd).unwrap();
        let errors = [
            relative(m.as_slice(), rne.mass_matrix_rigid_unchecked(&rne.frames(&q)).as_slice()),
            relative(h.as_slice(), rne.coriolis(&q, &qd).unwrap().as_slice()),
            relative(g.as_slice(), rne.gravity_torque(&q).unwrap().as_slice()),
            relative(
                closed.forward(&q, &qd, &tau).unwrap().as_slice(),
                rne.forward(&q, &qd, &tau).unwrap().as_slice(),
            ),
        ];
        worst = errors.iter().fold(worst, |w, e| w.max(*e));
        assert!(errors.iter().all(|e| *e <= 1e-12), "draw {n}: {mass} kg at {offset:?}, q {q:?}: {errors:?}");
    }
    println!("worst relative error with a payload [M, C qd, g, qdd]: {worst:e}");
}

#[test]
fn a_payloads_gravity_is_its_weight_through_the_wrists_jacobian() {
    // A point mass at the wrist centre adds J(q)^T (m g) to the gravity torque, J the wrist
    // centre's Jacobian: the virtual work of its weight, from the kinematics alone.
    let mass = 2.5;
    let empty = Dynamics::puma560();
    let loaded = Dynamics::puma560_with_payload(mass, [0.0; 3]);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for _ in 0..200 {
        let q = Vector3::from_fn(|_, _| rng.random_range(-3.0..=3.0));
        let added = loaded.gravity_torque(&q).unwrap() - empty.gravity_torque(&q).unwrap();
        let j = ArmGeometry::PUMA560.jacobian(&q).unwrap();
        // g(q) is the torque the drives must give to hold the arm: -J^T of the weight (0, 0, -m g).
        let expected = j.transpose() * Vector3::new(0.0, 0.0, mass * 9.81);
        assert!(
            (added - expected).norm() <= 1e-9 * expected.norm().max(1.0),
            "q {q:?}: {added:?} vs {expected:?}"
        );
    }
}

#[test]
fn friction_scales_every_term_and_a_factor_of_one_changes_nothing() {
    let base = Friction::from_drives(&DRIVES, DEFAULT_SMOOTHING_RAD_S);
    assert_eq!(base.scaled([1.0; 3]), base);
    let qd = Vector3::new(0.3, -0.2, 0.05);
    let half = base.scaled([0.5, 1.5, 0.0]).torque(&qd);
    let full = base.torque(&qd);
    let expected = Vector3::new(0.5 * full[0], 1.5 * full[1], 0.0);
    assert!((half - expected).norm() <= 1e-14 * full.norm(), "{half:?} vs {expected:?}");
}

fn q0() -> Vector3 {
    Vector3::new(0.0, 0.6, -0.4)
}

/// `ticks` of constant voltages from `q0`: the joint angles after each.
fn run(config: PlantConfig, ticks: usize) -> Vec<[f64; 3]> {
    let mut plant = Plant::new(config).unwrap();
    let effort = Vector3::new(2.0, 6.0, -1.5);
    (0..ticks).map(|_| plant.tick(&effort).unwrap().q.into()).collect()
}

#[test]
fn a_run_is_the_unloaded_one_to_the_bit_until_the_pick_up_then_the_payload_pulls_it_down() {
    let empty = PlantConfig::puma560_voltage(q0());
    let loaded = PlantConfig { payload_kg: 2.0, payload_at_s: 0.2, ..empty.clone() };
    let (a, b) = (run(empty, 400), run(loaded.clone(), 400));
    // Ticks 0..199 start before 0.2 s: the same arm. Tick 200 carries the payload.
    assert_eq!(a[..200], b[..200]);
    assert_ne!(a[200], b[200]);
    assert!(b[399][1] < a[399][1], "the shoulder sags under 2 kg: {} vs {}", b[399][1], a[399][1]);
    let mut plant = Plant::new(loaded).unwrap();
    assert!(!plant.carrying());
    for _ in 0..200 {
        plant.tick(&Vector3::zeros()).unwrap();
    }
    plant.tick(&Vector3::zeros()).unwrap();
    assert!(plant.carrying());
    // A plant resumed before the pick-up time puts the payload down again.
    plant.resume(q0(), 0.1, 100).unwrap();
    assert!(!plant.carrying());
}

#[test]
fn a_payload_from_the_start_and_an_unscaled_friction_are_the_plain_arm_when_zero() {
    let plain = PlantConfig::puma560_voltage(q0());
    let zero = PlantConfig { payload_kg: 0.0, payload_at_s: 0.0, ..plain.clone() };
    assert_eq!(run(plain.clone(), 100), run(zero, 100));
    let carried = PlantConfig { payload_kg: 1.0, ..plain.clone() };
    let plant = Plant::new(carried.clone()).unwrap();
    assert!(plant.carrying(), "payload_at_s = 0 carries it from the start");
    assert_ne!(run(plain, 100), run(carried, 100));
}

#[test]
fn payloads_the_drives_cannot_hold_and_bad_values_are_refused_naming_the_key() {
    let plain = PlantConfig::puma560_voltage(q0());
    let rated = PlantConfig { payload_kg: 2.5, ..plain.clone() };
    assert!(Plant::new(rated.clone()).is_ok());
    assert!(!rated.beyond_rated_payload());
    assert!(rated.gravity_share() < 1.0);
    let heavy = PlantConfig { payload_kg: 4.0, ..plain.clone() };
    assert!(heavy.beyond_rated_payload());
    let key = |c: PlantConfig| match Plant::new(c) {
        Err(PlantError::Config { key, .. }) => key,
        other => panic!("not refused: {other:?}"),
    };
    // Above what gravity allows at the worst pose (found by bisection on the share): the
    // ideal torque drives (0.9 N m at the motor) are the tighter; the voltage drives hold the
    // range's 10 kg at stall.
    let torque = PlantConfig::puma560_torque(q0());
    let (mut lo, mut hi) = (0.0, 10.0);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        let share = PlantConfig { payload_kg: mid, ..torque.clone() }.gravity_share();
        if share <= 1.0 { lo = mid } else { hi = mid }
    }
    println!("the torque drives hold at most {lo:.3} kg at the wrist centre");
    assert!(lo > 2.5 && lo < 10.0, "the PUMA's drives hold its rated payload, not ten times it: {lo}");
    assert_eq!(key(PlantConfig { payload_kg: hi + 0.01, ..torque }), "payload_kg");
    assert!(PlantConfig { payload_kg: 10.0, ..plain.clone() }.gravity_share() < 1.0);
    assert_eq!(key(PlantConfig { payload_kg: 10.5, ..plain.clone() }), "payload_kg");
    assert_eq!(key(PlantConfig { payload_kg: -1.0, ..plain.clone() }), "payload_kg");
    assert_eq!(key(PlantConfig { payload_kg: f64::NAN, ..plain.clone() }), "payload_kg");
    assert_eq!(key(PlantConfig { payload_at_s: -0.5, payload_kg: 1.0, ..plain.clone() }), "payload_at_s");
    assert_eq!(key(PlantConfig { payload_offset_m: [0.0, 0.9, 0.0], ..plain.clone() }), "payload_offset_m");
    let scale = plant::plant::FrictionScale::PerJoint([1.0, f64::INFINITY, 1.0]);
    assert_eq!(key(PlantConfig { friction_scale: scale, ..plain }), "friction_scale");
}
