//! The paper's controller, piece by piece, against hand-computed values; and the lifecycle
//! (measured dt, the caller's reference, reset, snapshot and restore, the presets).

// Rule-by-rule comparisons read best with the rule index spelled out.
#![allow(clippy::needless_range_loop)]

use afc::fuzzy::{self, RULES, ZERO_RULE};
use afc::{
    AdaptationOptions, Config, Controller, Flags, Input, Law, Lyapunov, Reading, Reference, RestoreError,
};
use kinematics::{ArmGeometry, IkBranch, LengthFactors, Vector3};

#[test]
fn the_rule_table_gives_theta0() {
    assert_eq!(fuzzy::theta0(), [-12.0, -9.0, -6.0, -3.0, 0.0, 3.0, 6.0, 9.0, 12.0]);
    // Table 1: change of error positive & error negative is PM (+6); zero/zero is Zero.
    assert_eq!(fuzzy::theta0()[fuzzy::rule_index(0, 2)], 6.0);
    assert_eq!(fuzzy::theta0()[ZERO_RULE], 0.0);
    assert_eq!(fuzzy::theta0()[fuzzy::rule_index(2, 0)], -6.0);
}

#[test]
fn memberships_are_a_partition_of_unity_and_the_initial_rule_base_is_3_sat_plus_9_sat() {
    let (a, b) = (0.05, 1.0);
    let sat = |x: f64| x.clamp(-1.0, 1.0);
    for k in -300..=300 {
        let e = k as f64 * 0.0005;
        let edot = (k as f64 * 0.37).sin() * 2.5;
        let mu = fuzzy::memberships(e, a);
        assert!((mu.iter().sum::<f64>() - 1.0).abs() < 1e-15 && mu.iter().all(|&m| (0.0..=1.0).contains(&m)));
        let eps = fuzzy::firing(e, edot, a, b);
        assert!((eps.iter().sum::<f64>() - 1.0).abs() < 1e-14, "sum of firing strengths at ({e}, {edot})");
        let u = fuzzy::output(&fuzzy::theta0(), &eps);
        let by_hand = 3.0 * sat(e / a) + 9.0 * sat(edot / b);
        assert!((u - by_hand).abs() < 1e-12, "u({e}, {edot}) = {u}, expected {by_hand}");
    }
}

#[test]
fn the_lyapunov_equation_holds() {
    let l = Lyapunov::solve(20.0, 100.0, [[4000.0, 0.0], [0.0, 10.0]]).unwrap();
    assert_eq!(l.p_n(), [20.0, 1.25]);
    for q in [[[4000.0, 0.0], [0.0, 10.0]], [[3.0, 1.0], [1.0, 2.0]], [[200000.0, 0.0], [0.0, 50.0]]] {
        for (k1, k2) in [(20.0, 100.0), (3.0, 0.5), (50.0, 1000.0)] {
            let l = Lyapunov::solve(k1, k2, q).unwrap();
            let r = l.residual();
            let scale: f64 = q[0][0] + q[1][1];
            assert!(r.iter().flatten().all(|x: &f64| x.abs() < 1e-12 * scale), "residual {r:?}");
            let p = l.p;
            assert!(
                p[0][0] > 0.0 && p[0][0] * p[1][1] - p[0][1] * p[1][0] > 0.0,
                "P not positive definite: {p:?}"
            );
        }
    }
    assert!(Lyapunov::solve(20.0, 100.0, [[1.0, 2.0], [2.0, 1.0]]).is_err(), "indefinite Q");
    assert!(Lyapunov::solve(-1.0, 100.0, [[1.0, 0.0], [0.0, 1.0]]).is_err(), "negative k1");
    assert!(Lyapunov::solve(20.0, f64::NAN, [[1.0, 0.0], [0.0, 1.0]]).is_err(), "NaN k2");
}

const CIRCLE: Reference = Reference::paper_circle();

/// The design's start values: Q = diag(4000, 10), so p12 = 20, p22 = 1.25.
fn config(law: Law) -> Config {
    Config::paper_a().with_law(law)
}

/// The arm at rest on the circle's start, and the wrist `offset` away from it.
fn on_circle(offset: Vector3) -> Input {
    let q = ArmGeometry::PUMA560.inverse(&CIRCLE.at(0.0).pos, IkBranch::default()).unwrap();
    let x = ArmGeometry::PUMA560.forward(&q).unwrap() + offset;
    Input { dt_s: 1e-3, reference: CIRCLE.at(0.0), q, x, ..Default::default() }
}

fn joint_input(dt_s: f64) -> Input {
    Input {
        dt_s,
        reference: Reference::paper_joint().at(0.0),
        q: Vector3::new(-0.01, 0.52, -1.03),
        qd: Vector3::new(0.2, -0.1, 0.5),
        ..Default::default()
    }
}

#[test]
fn one_joint_law_step_matches_the_hand_computation() {
    let mut c = Controller::new(config(Law::Joint)).unwrap();
    // At t = 0 the reference is q0 at rest; measure an offset and a speed.
    let input = joint_input(1e-3);
    let out = c.step(&input);
    let e = Vector3::new(0.01, -0.02, 0.03);
    let edot = -input.qd;
    assert!((out.e - e).norm() < 1e-12 && (out.edot - edot).norm() < 1e-12);
    for j in 0..3 {
        let eps = fuzzy::firing(e[j], edot[j], 0.05, 1.0);
        // u from theta0, before the update.
        assert!((out.effort[j] - fuzzy::output(&fuzzy::theta0(), &eps)).abs() < 1e-12);
        // eq. (18): theta += dt gamma (p12 e + p22 edot) eps, for adapted joints only (A: 1, 3).
        let w = 20.0 * e[j] + 1.25 * edot[j];
        for k in 0..RULES {
            let want =
                if j == 1 { fuzzy::theta0()[k] } else { fuzzy::theta0()[k] + 1e-3 * 20.0 * w * eps[k] };
            assert!(
                (c.theta()[j][k] - want).abs() < 1e-12,
                "joint {j} rule {k}: {} vs {want}",
                c.theta()[j][k]
            );
        }
    }
}

#[test]
fn the_adaptation_integrates_the_measured_dt() {
    // A skipped period: the step is over 2 ms, and the update is twice the 1 ms one.
    let theta0 = fuzzy::theta0();
    let change = |dt| {
        let mut c = Controller::new(config(Law::Joint)).unwrap();
        c.step(&joint_input(dt));
        c.theta()[0][ZERO_RULE + 1] - theta0[ZERO_RULE + 1]
    };
    let (one, two) = (change(1e-3), change(2e-3));
    assert!(one.abs() > 1e-6);
    assert!((two - 2.0 * one).abs() < 1e-15 * two.abs().max(1.0), "{two} vs 2 x {one}");
    // Longer than max_dt_s (2 ms): integrated over 2 ms, and flagged.
    let mut c = Controller::new(config(Law::Joint)).unwrap();
    let out = c.step(&joint_input(0.5));
    assert!(out.flags.contains(Flags::DT_CLAMPED) && !out.flags.held());
    let clamped = c.theta()[0][ZERO_RULE + 1] - theta0[ZERO_RULE + 1];
    assert!((clamped - change(2e-3)).abs() < 1e-15, "{clamped}");
}

#[test]
fn a_stale_input_holds_the_effort_and_skips_the_adaptation() {
    let mut c = Controller::new(config(Law::Joint)).unwrap();
    let good = c.step(&joint_input(1e-3));
    let theta = *c.theta();
    for dt in [0.0, -1e-3, f64::NAN] {
        let stale = c.step(&joint_input(dt));
        assert!(stale.flags.contains(Flags::STALE_INPUT) && stale.flags.held(), "dt = {dt}");
        assert_eq!(stale.effort, good.effort);
        assert_eq!(c.theta(), &theta);
    }
}

#[test]
fn the_reference_is_the_caller_s() {
    // Two controllers, the same measurement, two references: the errors follow the reference.
    let mut c = Controller::new(config(Law::Joint)).unwrap();
    let mut input = joint_input(1e-3);
    input.reference.pos = Vector3::new(0.1, 0.2, 0.3);
    input.reference.vel = Vector3::new(1.0, 0.0, -1.0);
    let out = c.step(&input);
    assert_eq!(out.e, input.reference.pos - input.q);
    assert_eq!(out.edot, input.reference.vel - input.qd);
}

#[test]
fn the_task_space_laws_map_errors_through_the_model_jacobian() {
    let arm = ArmGeometry::PUMA560;
    // The wrist 1 cm off the circle in x, at rest.
    let input = on_circle(Vector3::new(-0.01, 0.0, 0.0));
    let big_e = input.reference.pos - input.x;
    let big_edot = input.reference.vel;
    let j = arm.jacobian(&input.q).unwrap();
    let j_inv = j.try_inverse().unwrap();
    let (e, edot) = (j_inv * big_e, j_inv * big_edot);

    let adapt_all = |law| Config { adapt: [true; 3], ..config(law) };
    let mut inv = Controller::new(adapt_all(Law::InverseJacobian)).unwrap();
    let out = inv.step(&input);
    assert!((out.e - e).norm() < 1e-12 && (out.edot - edot).norm() < 1e-12);
    let mut improved = Controller::new(adapt_all(Law::Improved)).unwrap();
    improved.step(&input);
    // eq. (37): w = J^T (p12 E + p22 Edot), the fuzzy inputs still J^-1 E, J^-1 Edot.
    let w_improved = j.transpose() * (big_e * 20.0 + big_edot * 1.25);
    let w_inverse = e * 20.0 + edot * 1.25;
    for i in 0..3 {
        let eps = fuzzy::firing(e[i], edot[i], 0.05, 1.0);
        for k in 0..RULES {
            let t0 = fuzzy::theta0()[k];
            assert!((improved.theta()[i][k] - (t0 + 0.02 * w_improved[i] * eps[k])).abs() < 1e-12);
            assert!((inv.theta()[i][k] - (t0 + 0.02 * w_inverse[i] * eps[k])).abs() < 1e-12);
        }
    }
}

#[test]
fn the_model_reading_uses_the_wrong_kinematics() {
    let mut c = Controller::new(Config::paper_d().with_reading(Reading::Model)).unwrap();
    let q = Vector3::new(0.3, 0.9, 0.5);
    // A sensor position that is ignored under the model reading.
    let out = c.step(&Input {
        dt_s: 1e-3,
        reference: CIRCLE.at(0.0),
        q,
        x: Vector3::repeat(9.0),
        ..Default::default()
    });
    let wrong = ArmGeometry::PUMA560.scaled(LengthFactors::uniform(1.5)).unwrap().forward(&q).unwrap();
    assert!((out.x_used - wrong).norm() < 1e-12);
    assert!((out.task_error - (CIRCLE.at(0.0).pos - wrong)).norm() < 1e-12);
}

#[test]
fn options_project_leak_and_freeze() {
    let mut theta = fuzzy::theta0();
    let eps = fuzzy::firing(0.03, 0.4, 0.05, 1.0);
    let opts = AdaptationOptions { projection_bound: Some(10.0), sigma: 0.0, dead_zone: 0.0 };
    for _ in 0..10_000 {
        afc::adaptation::update(&mut theta, &fuzzy::theta0(), &eps, 50.0, 20.0, 1e-3, &opts);
    }
    assert!(theta.iter().all(|t| t.abs() <= 10.0), "{theta:?}");
    // sigma-modification: with no error signal the centres decay back to theta0.
    let leak = AdaptationOptions { projection_bound: None, sigma: 5.0, dead_zone: 0.0 };
    let mut theta = [3.0; 9];
    for _ in 0..5000 {
        afc::adaptation::update(&mut theta, &fuzzy::theta0(), &eps, 0.0, 20.0, 1e-3, &leak);
    }
    for (t, t0) in theta.iter().zip(fuzzy::theta0()) {
        assert!((t - t0).abs() < 1e-6 * 20.0, "{t} vs {t0}");
    }
    // Dead zone: a small error leaves theta alone.
    let mut c = Controller::new(config(Law::Joint).with_options(None, 0.0, 1.0)).unwrap();
    let mut input = joint_input(1e-3);
    input.q = Vector3::new(0.001, 0.5, -1.0);
    input.qd = Vector3::zeros();
    c.step(&input);
    assert_eq!(c.theta(), &[fuzzy::theta0(); 3]);
}

#[test]
fn a_non_finite_input_holds_the_last_command_and_flags_it() {
    let mut c = Controller::new(config(Law::Improved)).unwrap();
    let input = on_circle(Vector3::new(-0.02, 0.0, 0.0));
    let good = c.step(&input);
    assert!(!good.flags.held());
    let theta = *c.theta();
    let cases = [
        Input { q: Vector3::new(f64::NAN, 0.0, 0.0), ..input },
        Input { x: Vector3::repeat(f64::INFINITY), ..input },
        Input { reference: afc::RefPoint { pos: Vector3::repeat(f64::NAN), ..input.reference }, ..input },
    ];
    for bad in cases {
        let out = c.step(&bad);
        assert!(out.flags.contains(Flags::NON_FINITE_INPUT) && out.flags.held());
        assert_eq!(out.effort, good.effort);
        assert_eq!(c.theta(), &theta, "no adaptation on a bad sample");
    }
}

#[test]
fn bad_configuration_is_named() {
    let err = |c: Config| Controller::new(c).unwrap_err();
    assert_eq!(err(config(Law::Joint).with_gamma(-1.0)).key(), Some("gamma"));
    assert_eq!(err(config(Law::Joint).with_partitions(f64::NAN, 1.0)).key(), Some("a_rad"));
    assert_eq!(err(config(Law::Joint).with_lyapunov(20.0, 100.0, [[1.0, 2.0], [2.0, 1.0]])).key(), Some("q"));
    assert_eq!(err(config(Law::Joint).with_period(0.0)).key(), Some("period_s"));
    assert_eq!(err(Config { max_dt_s: 1e-4, ..config(Law::Joint) }).key(), Some("max_dt_s"));
    assert_eq!(err(config(Law::Improved).with_dh_factors([0.0; 4])).key(), Some("dh_factors"));
    assert!(err(Config { sigma: -1.0, ..config(Law::Joint) }).to_string().contains("`sigma` = -1"));
    let no_limit = Config { anti_windup: true, effort_limit: None, ..config(Law::Joint) };
    assert_eq!(err(no_limit).key(), Some("anti_windup"));
}

#[test]
fn hold_adaptation_freezes_the_rule_centres_but_not_the_output() {
    let mut c = Controller::new(config(Law::Joint)).unwrap();
    let input = |hold| Input { hold_adaptation: hold, ..joint_input(1e-3) };
    let held = c.step(&input([true; 3]));
    assert!(held.flags.contains(Flags::ADAPTATION_HELD) && !held.flags.held());
    assert_eq!(c.theta(), &[fuzzy::theta0(); 3], "no update while the plant is not following");
    assert!(held.effort.norm() > 0.0, "the controller still computes its command");
    c.step(&input([false; 3]));
    assert_ne!(c.theta()[0], fuzzy::theta0(), "and adapts again once it is");
}

#[test]
fn anti_windup_holds_a_joint_at_its_limit_whose_adaptation_pushes_outward() {
    // Joint 1's limit well below its effort, joint 3's far above it.
    let clamped = Config { effort_limit: Some([0.5, 100.0, 100.0]), ..config(Law::Joint) };
    let guarded = Config { anti_windup: true, ..clamped };
    // Joint 1 pushed outward (its effort and w1 = p12 e1 + p22 edot1 agree in sign) and
    // pulled inward (they do not: e1 = 0.05 rad and the joint moving towards the reference).
    let mut outward = Vec::new();
    for (q1, qd1) in [(-0.01, 0.2), (-0.05, 0.5)] {
        let input =
            Input { q: Vector3::new(q1, 0.52, -1.03), qd: Vector3::new(qd1, -0.1, 0.5), ..joint_input(1e-3) };
        let (mut plain, mut held) = (Controller::new(clamped).unwrap(), Controller::new(guarded).unwrap());
        let before = *plain.theta();
        let (a, b) = (plain.step(&input), held.step(&input));
        let w1 = 20.0 * a.e[0] + 1.25 * a.edot[0];
        assert_eq!(a.effort, b.effort, "the effort is computed as before");
        assert_eq!(a.effort[0].abs(), 0.5, "joint 1 at its limit: {:?}", a.effort);
        assert!(a.effort[2].abs() < 100.0, "joint 3 inside its limit: {:?}", a.effort);
        assert_ne!(plain.theta()[0], before[0], "without anti-windup joint 1 adapts");
        assert!(!a.flags.contains(Flags::WINDUP_HELD));
        assert_eq!(held.theta()[2], plain.theta()[2], "joint 3, inside its limit, adapts as before");
        outward.push(a.effort[0] * w1 > 0.0);
        if a.effort[0] * w1 > 0.0 {
            assert!(b.flags.contains(Flags::WINDUP_HELD), "q1 {q1}: {:?}", b.flags);
            assert_eq!(held.theta()[0], before[0], "pushed outward: joint 1 holds its centres");
        } else {
            assert!(!b.flags.contains(Flags::WINDUP_HELD), "q1 {q1}: {:?}", b.flags);
            assert_eq!(held.theta()[0], plain.theta()[0], "pulled inward: joint 1 adapts");
        }
    }
    assert_eq!(outward, [true, false], "both cases are exercised");
}

#[test]
fn the_adaptation_is_held_per_joint() {
    // Joint 1 braked, joint 3 free (joint 2 does not adapt in simulation A's configuration).
    let mut c = Controller::new(config(Law::Joint)).unwrap();
    let before = *c.theta();
    let out = c.step(&Input { hold_adaptation: [true, false, false], ..joint_input(1e-3) });
    assert!(out.flags.contains(Flags::ADAPTATION_HELD));
    assert_eq!(c.theta()[0], before[0], "the braked joint keeps its centres");
    assert_ne!(c.theta()[2], before[2], "the free one learns");
}

/// D's controller after 50 steps on the circle with the wrist off it, and the input it took.
fn fifty_steps_of_d() -> (Controller, Input) {
    let mut c = Controller::new(Config::paper_d()).unwrap();
    let mut input = on_circle(Vector3::new(-0.01, 0.005, 0.0));
    for k in 0..50 {
        input.reference = CIRCLE.at(k as f64 * 1e-3);
        c.step(&input);
    }
    (c, input)
}

#[test]
fn snapshot_and_restore_resume_bit_for_bit_and_reset_starts_over() {
    let (mut a, mut input) = fifty_steps_of_d();
    let snapshot = a.snapshot();
    assert_eq!(snapshot.cycles, 50);
    let mut b = Controller::new(Config::paper_d()).unwrap();
    b.restore(&snapshot).unwrap();
    // From here on both answer every input with the same bits.
    for k in 50..100 {
        input.reference = CIRCLE.at(k as f64 * 1e-3);
        assert_eq!(a.step(&input), b.step(&input), "step {k}");
    }
    assert_eq!(a.theta(), b.theta());
    a.reset();
    assert_eq!((a.theta(), a.cycles()), (&[fuzzy::theta0(); 3], 0));
    assert_eq!(a.snapshot().last_effort, [0.0; 3]);
}

#[test]
fn a_bad_snapshot_is_refused_and_changes_nothing() {
    let mut c = Controller::new(Config::paper_d()).unwrap();
    let good = c.snapshot();
    let mut nan = good;
    nan.theta[2][4] = f64::NAN;
    assert_eq!(c.restore(&nan), Err(RestoreError::NonFinite { joint: 2, index: 4 }));
    let other_law = Controller::new(Config::paper_b()).unwrap().snapshot();
    assert!(matches!(c.restore(&other_law), Err(RestoreError::Law { .. })));
    let future = afc::Snapshot { version: 99, ..good };
    assert!(matches!(c.restore(&future), Err(RestoreError::Version { found: 99, .. })));
    assert_eq!(c.snapshot(), good);
}

#[test]
fn the_presets_are_the_paper_s_scenario_files() {
    for (name, preset) in [
        ("A", Config::paper_a()),
        ("B", Config::paper_b()),
        ("C", Config::paper_c()),
        ("D", Config::paper_d()),
    ] {
        let file = scenario::Scenario::<scenario::DriveView>::load(name, &[]).unwrap();
        assert_eq!(file.controller, preset, "scenario {name}");
    }
    assert_eq!(
        scenario::Scenario::<scenario::DriveView>::load("A", &[]).unwrap().reference,
        Reference::paper_joint()
    );
    assert_eq!(scenario::Scenario::<scenario::DriveView>::load("D", &[]).unwrap().reference, CIRCLE);
}

#[test]
fn a_live_change_before_the_first_step_is_the_configuration_from_the_start() {
    let changed = Config {
        gamma: 40.0,
        q: [[3000.0, 0.0], [0.0, 20.0]],
        adapt: [true, false, true],
        ..Config::paper_d()
    };
    let mut a = Controller::new(changed).unwrap();
    let mut b = Controller::new(Config::paper_d()).unwrap();
    b.change(&afc::Change { gamma: Some(40.0), q: Some(changed.q), adapt: Some(changed.adapt) }).unwrap();
    assert_eq!((b.config(), b.lyapunov()), (a.config(), a.lyapunov()));
    let mut input = on_circle(Vector3::new(-0.01, 0.005, 0.002));
    for k in 0..200 {
        input.reference = CIRCLE.at(k as f64 * 1e-3);
        assert_eq!(a.step(&input), b.step(&input), "step {k}");
    }
    assert_eq!(a.theta(), b.theta());
}

#[test]
fn a_live_change_keeps_the_learned_state_and_takes_effect_at_the_next_step() {
    let (mut a, mut input) = fifty_steps_of_d();
    let learned = *a.theta();
    // A doubled gamma doubles the next step's adaptation (to the rounding of the centres), the
    // effort being from the centres before it.
    let mut b = a.clone();
    b.change(&afc::Change { gamma: Some(2.0 * a.config().gamma), ..Default::default() }).unwrap();
    assert_eq!((b.theta(), b.cycles()), (&learned, 50));
    input.reference = CIRCLE.at(0.05);
    let (out_a, out_b) = (a.step(&input), b.step(&input));
    assert_eq!(out_a.effort, out_b.effort);
    for j in 0..3 {
        for r in 0..RULES {
            let (da, db) = (a.theta()[j][r] - learned[j][r], b.theta()[j][r] - learned[j][r]);
            assert!(
                (db - 2.0 * da).abs() <= 1e-14 * learned[j][r].abs().max(1.0),
                "joint {j} rule {r}: {da} then {db}"
            );
        }
    }
    // Switching a joint's adaptation off freezes its centres, and only its.
    b.change(&afc::Change { adapt: Some([true, false, true]), ..Default::default() }).unwrap();
    let before = *b.theta();
    input.reference = CIRCLE.at(0.051);
    b.step(&input);
    assert_eq!(b.theta()[1], before[1]);
    assert_ne!(b.theta()[0], before[0]);
}

#[test]
fn a_refused_live_change_names_the_setting_and_changes_nothing() {
    let mut c = Controller::new(Config::paper_d()).unwrap();
    let (config, lyapunov) = (*c.config(), *c.lyapunov());
    let not_pd = afc::Change { gamma: Some(40.0), q: Some([[1.0, 2.0], [2.0, 1.0]]), ..Default::default() };
    assert_eq!(c.change(&not_pd).unwrap_err().key(), Some("q"));
    let negative = afc::Change { gamma: Some(-1.0), ..Default::default() };
    assert_eq!(c.change(&negative).unwrap_err().key(), Some("gamma"));
    let nan = afc::Change { gamma: Some(f64::NAN), ..Default::default() };
    assert_eq!(c.change(&nan).unwrap_err().key(), Some("gamma"));
    // The gamma of the refused change with a bad Q was not taken either.
    assert_eq!((*c.config(), *c.lyapunov()), (config, lyapunov));
    // The settings that give the learned state its meaning are named, with why.
    for key in ["a_rad", "b_rad_s", "law", "k1", "dh_factors", "effort_limit", "period_s"] {
        assert!(afc::live::fixed_while_running(key).is_some_and(|why| why.len() > 20), "{key}");
    }
    let shown = afc::Change { gamma: Some(40.0), adapt: Some([true, false, true]), ..Default::default() };
    assert_eq!(shown.to_string(), "gamma = 40, adapt = [true, false, true]");
    for key in afc::live::LIVE_KEYS {
        assert_eq!(afc::live::fixed_while_running(key), None, "{key}");
    }
}
