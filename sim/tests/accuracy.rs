//! The plant's integration error, against a converged reference: scenario D with RK4 at 4
//! sub-steps a tick (the default) against 64 (the latch kept at 250 us: a quarter of the
//! sub-steps), where halving the step changes the path by less than 1e-12 m
//! (docs/model.md, "Accuracy budget"). The default's error is the budget a faster scheme must
//! keep; RK4's order shows in how the error falls with the step.

use sim::Scenario;

/// The true wrist-centre path of D with `substeps` RK4 sub-steps a tick.
fn path(substeps: u32) -> Vec<kinematics::Vector3> {
    let overrides = [format!("plant.substeps={substeps}"), format!("plant.latch_substeps={}", substeps / 4)];
    let scenario = Scenario::load("D", &overrides).unwrap();
    sim::run(&scenario, None, |_| {}).unwrap().trace.iter().map(|r| r.x_true).collect()
}

fn max_distance(a: &[kinematics::Vector3], b: &[kinematics::Vector3]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max)
}

#[test]
fn the_default_integration_is_within_its_measured_budget_and_rk4_converges_at_fourth_order() {
    let reference = path(64);
    let (e4, e8, e16) = (
        max_distance(&path(4), &reference),
        max_distance(&path(8), &reference),
        max_distance(&path(16), &reference),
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
    assert!(max_distance(&path(128), &reference) < 1e-12);
}
