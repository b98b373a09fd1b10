//! Beyond the paper, in the closed loop: the kinematic estimator learns the arm's lengths on
//! seeded draws of the wrong model, and the improved law then tracks where the fixed model
//! could not (a draw whose model steers some direction the wrong way).

use sim::sweep::{draw_factors, steering};
use sim::{Scenario, run};

const FILE: &str = "../scenarios/D-estimator.toml";

#[test]
fn the_estimate_converges_to_the_true_lengths_on_seeded_draws_and_the_law_then_tracks() {
    let scenario = Scenario::load(FILE, &[]).unwrap();
    // The first five held-out draws of the sweeps in docs/results.md (seed 1000).
    for factors in draw_factors(5, 1000, sim::sweep::DEFAULT_FACTOR_RANGE) {
        let draw = scenario.with_dh_factors(factors.to_array());
        let s = run(&draw, None, |_| {}).unwrap().summary;
        let e = s.estimation.clone().expect("the scenario has an estimator");
        assert!(e.factors_final.iter().all(|f| (f - 1.0).abs() < 0.01), "{factors:?}: learned {e:?}");
        assert!(
            e.fit_error_final_m < 1e-6,
            "{factors:?}: the model's wrist centre is off by {} m",
            e.fit_error_final_m
        );
        let tracking = s.task_error_m.unwrap();
        assert!(
            s.stable && tracking.steady_max < 1e-4,
            "{factors:?}: {:?}, {tracking:?}",
            s.stability.reasons
        );
    }
}

#[test]
fn a_model_that_steers_wrong_is_corrected_and_tracks() {
    // Held-out draw 41 (seed 1000), a short forearm (factors 1.28, 1.24, 1.17, 0.75): the fixed
    // model pushes some task-error direction the wrong way on the circle, and the tuned gains
    // lose the arm (docs/results.md, the gain search): unstable, 8.4 to 8.9 cm steady under
    // every integrator, and RK4 at 64 and 128 sub-steps. (Draw 8, the one before, fails or
    // tracks by the integrator's rounding: RK4 at 64 and 128 sub-steps disagree on it.)
    let wrong = draw_factors(42, 1000, sim::sweep::DEFAULT_FACTOR_RANGE)[41].to_array();
    let fixed = Scenario::load("../scenarios/D-tuned.toml", &[]).unwrap().with_dh_factors(wrong);
    assert!(steering(&fixed).gain_margin < 0.0, "the draw steers wrong: {:?}", steering(&fixed));
    let without = run(&fixed, None, |_| {}).unwrap().summary;
    assert!(
        without.task_error_m.unwrap().steady_max > 1e-2,
        "without the estimator it fails: {:?}",
        without.task_error_m
    );
    let learning = Scenario::load(FILE, &[]).unwrap().with_dh_factors(wrong);
    let with = run(&learning, None, |_| {}).unwrap().summary;
    let learned = with.estimation.unwrap().factors_final;
    assert!(steering(&learning.with_dh_factors(learned)).gain_margin > 0.9, "learned {learned:?}");
    assert!(with.stable && with.task_error_m.unwrap().steady_max < 1e-4, "{:?}", with.task_error_m);
}

#[test]
fn with_the_estimator_off_every_result_is_as_before_to_the_bit() {
    let d = Scenario::load("D", &[]).unwrap();
    let off = Scenario::load("D", &["controller.estimator.kind=off".into()]).unwrap();
    let (a, b) = (run(&d, Some(2.0), |_| {}).unwrap(), run(&off, Some(2.0), |_| {}).unwrap());
    assert_eq!(a.trace, b.trace);
    assert!(a.summary.estimation.is_none());
    assert!(a.trace.iter().all(|r| r.factors == [1.5; 4]), "the model stays the configured one");
}
