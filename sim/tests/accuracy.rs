//! The plant's integration error, against a converged reference: scenario D with RK4 at 64
//! sub-steps a tick (the latch kept at 250 us: a quarter of the sub-steps), where halving the
//! step changes the path by less than 1e-12 m (docs/model.md, "Accuracy budget"). RK4 at 4
//! sub-steps, the scheme of every earlier result, set the budget; each integrator is held
//! within its own measured error, and the default within the budget.

use sim::Scenario;

/// The true wrist-centre path of D under `overrides`, and its summary's rms task error.
fn path(overrides: &[String]) -> (Vec<kinematics::Vector3>, f64) {
    let scenario = Scenario::load("D", overrides).unwrap();
    let run = sim::run(&scenario, None, |_| {}).unwrap();
    let rms = run.summary.task_error_m.expect("D is in task space").rms;
    (run.trace.iter().map(|r| r.x_true).collect(), rms)
}

/// RK4 at `substeps` equal sub-steps, the latch at a quarter of the tick.
fn rk4(substeps: u32) -> Vec<kinematics::Vector3> {
    path(&[
        "plant.integrator=\"rk4\"".to_string(),
        format!("plant.substeps={substeps}"),
        format!("plant.latch_substeps={}", substeps / 4),
    ])
    .0
}

fn max_distance(a: &[kinematics::Vector3], b: &[kinematics::Vector3]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max)
}

#[test]
fn rk4_is_within_its_measured_budget_and_converges_at_fourth_order() {
    let reference = rk4(64);
    let (e4, e8, e16) = (
        max_distance(&rk4(4), &reference),
        max_distance(&rk4(8), &reference),
        max_distance(&rk4(16), &reference),
    );
    eprintln!("max |x - x_64|: 4 sub-steps {e4:.3e} m, 8: {e8:.3e} m, 16: {e16:.3e} m");
    // The budget, measured 2026-12-15: 4.1e-10 m over the 10 s.
    assert!(e4 < 5e-10, "4 sub-steps: {e4} m from the converged path");
    // Halving the step divides the error by about 2^4.
    for (coarse, fine) in [(e4, e8), (e8, e16)] {
        let ratio = coarse / fine;
        assert!((10.0..25.0).contains(&ratio), "error ratio {ratio} on halving the step");
    }
    // And the reference is converged: 128 sub-steps are within 1e-12 m of it.
    assert!(max_distance(&rk4(128), &reference) < 1e-12);
}

#[test]
fn every_faster_scheme_is_within_its_measured_error_and_the_budget() {
    let reference = rk4(64);
    let budget = max_distance(&rk4(4), &reference);
    // Measured 2026-12-15 (RK4 at 4 sub-steps: 4.11e-10 m).
    for (integrator, measured) in [("tsit5", 1.24e-10), ("rk4_dp5", 1.73e-10), ("rk4_rk6", 1.49e-10)] {
        let (path, _) = path(&[format!("plant.integrator=\"{integrator}\"")]);
        let e = max_distance(&path, &reference);
        eprintln!("{integrator}: {e:.3e} m from the converged path (rk4 at 4 sub-steps {budget:.3e} m)");
        assert!(e < 1.25 * measured, "{integrator}: {e} m from the converged path, measured {measured}");
        assert!(e < budget, "{integrator}: {e} m, beyond RK4's {budget} m");
    }
    // The default is the first: a plant section without the key gets it, and D names it.
    assert_eq!(plant::Integrator::default(), plant::Integrator::Tsit5);
    assert_eq!(Scenario::load("D", &[]).unwrap().plant.integrator, plant::Integrator::Tsit5);
}

#[test]
fn rk4_reproduces_the_earlier_results_exactly() {
    // D's true path as every result before the split schemes had it, to the bit: the FNV-1a
    // hash of the x_true bits of the 10 000 rows of its trace.csv, made by commit bc72508 on
    // x86-64 with FMA (glibc picks its `exp` and `sin_cos` by the CPU: elsewhere the last bits
    // may differ, and only the rms below is checked).
    let (path, rms) = path(&["plant.integrator=\"rk4\"".to_string()]);
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for v in path.iter().flat_map(|x| x.iter()) {
        hash = (hash ^ v.to_bits()).wrapping_mul(0x0100_0000_01b3);
    }
    assert_eq!(path.len(), 10_000);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("fma") {
        assert_eq!(hash, 0x1b1b_8a51_474f_c257, "rk4's path differs from the earlier one");
    }
    // And its rms task error as docs/model.md prints it (13 digits).
    assert!((rms - 9.001656600276e-3).abs() < 1e-15, "rk4's rms {rms:.15e} m");
}
