//! One closed-loop test for each claim of the paper that docs/results.md calls reproduced, and
//! the stability verdicts it reports. The simulator is deterministic and runs in lockstep, so
//! these bounds do not depend on the machine's load; they leave a margin of 2x to 10x over the
//! measured values in docs/results.md.

use sim::{Scenario, run};

fn summary(name: &str, overrides: &[&str]) -> sim::metrics::Summary {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let scenario = Scenario::load(name, &overrides).unwrap();
    run(&scenario, None, |_| {}).unwrap().summary
}

#[test]
fn a_adapted_joints_track_better_than_the_fixed_one() {
    let s = summary("A", &[]);
    let rms = s.joint_error_rad.rms;
    let steady = s.joint_error_rad.steady_max;
    assert!(rms[0] < rms[1] && rms[2] < rms[1], "rms per joint {rms:?}");
    assert!(steady[0] < 0.5 * steady[1] && steady[2] < 0.5 * steady[1], "steady per joint {steady:?}");
    assert!(s.stable, "{:?}", s.stability.reasons);
}

#[test]
fn b_tracks_the_circle_with_bounded_voltages() {
    let s = summary("B", &[]);
    let e = s.task_error_m.unwrap();
    assert!(e.steady_max < 2e-3, "steady-state error {} m", e.steady_max);
    assert!(s.stable && s.voltage_v.max_abs.iter().all(|&v| v <= 40.0));
    assert!(s.saturation_fraction.iter().all(|&f| f < 0.05), "{:?}", s.saturation_fraction);
}

#[test]
fn c_loses_control_under_the_model_reading() {
    // The paper's simulation has no joint limits and no clamp on the controller's effort:
    // without them, the commands grow without bound.
    let s = summary(
        "C",
        &[
            "controller.reading=model",
            "plant.limits.enforce=false",
            "controller.effort_limit=[1e9, 1e9, 1e9]",
        ],
    );
    assert!(!s.stable);
    assert!(s.task_error_m.unwrap().steady_max > 0.05);
    assert!(
        s.command.max_abs.iter().any(|&u| u > 1000.0),
        "commands grow without bound: {:?}",
        s.command.max_abs
    );
}

#[test]
fn c_under_the_model_reading_is_stopped_by_the_drive_s_limits() {
    // With the drive's limits (the default), the same loss of control trips joint 3's soft
    // limit within a quarter of a second (0.233 s): the drive brakes the arm, and the run ends there.
    let s = summary("C", &["controller.reading=model"]);
    assert!(!s.stable);
    let why = s.stability.reasons.join("; ");
    assert!(why.contains("tripped a limit") && why.contains("joint 3 position"), "{why}");
    assert!(s.simulated_s < 0.5, "stopped at {} s", s.simulated_s);
    assert!(s.voltage_v.max_abs.iter().all(|&v| v <= 40.0));
}

#[test]
fn c_stays_in_control_under_the_sensor_reading() {
    // The paper's failure does not appear when X is measured: the claim depends on the reading.
    let s = summary("C", &[]);
    assert!(s.stable, "{:?}", s.stability.reasons);
    assert!(s.task_error_m.unwrap().steady_max < 5e-3);
}

#[test]
fn d_reaches_the_paper_s_steady_state_error_under_the_sensor_reading() {
    let s = summary("D", &[]);
    let e = s.task_error_m.unwrap();
    assert!(e.steady_max < 1e-4, "steady-state error {} m, the paper claims < 0.1 mm", e.steady_max);
    assert!(s.stable && s.voltage_v.max_abs.iter().all(|&v| v < 40.0), "{:?}", s.voltage_v);
}

#[test]
fn runs_are_deterministic() {
    let a = Scenario::load("D", &[]).unwrap();
    let (r1, r2) = (run(&a, Some(1.0), |_| {}).unwrap(), run(&a, Some(1.0), |_| {}).unwrap());
    assert_eq!(r1.trace, r2.trace);
}
