//! The paper's controller, piece by piece, against hand-computed values.

// Rule-by-rule comparisons read best with the rule index spelled out.
#![allow(clippy::needless_range_loop)]

use controller::fuzzy::{self, RULES, ZERO_RULE};
use controller::{
    AdaptationOptions, CirclePhase, Controller, ControllerConfig, ControllerInput, Law, Lyapunov, Reading,
    Reference,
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
            let scale = q[0][0].abs() + q[1][1].abs();
            assert!(r.iter().flatten().all(|x| x.abs() < 1e-12 * scale), "residual {r:?}");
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

fn circle() -> Reference {
    Reference::Circle {
        center: Vector3::new(0.0, 0.0, 0.4013),
        radius_m: 0.203,
        rate_rad_s: std::f64::consts::PI,
        phase: CirclePhase::Paper,
    }
}

fn config(law: Law) -> ControllerConfig {
    let reference = match law {
        Law::Joint => Reference::JointCosine {
            q0: Vector3::new(0.0, 0.5, -1.0),
            amplitude: Vector3::new(0.5, 0.0, 0.5),
            half_period_s: 2.5,
        },
        _ => circle(),
    };
    ControllerConfig {
        period_s: 1e-3,
        law,
        reading: Reading::Sensor,
        a_rad: 0.05,
        b_rad_s: 1.0,
        lyapunov: Lyapunov::solve(20.0, 100.0, [[4000.0, 0.0], [0.0, 10.0]]).unwrap(),
        gamma: 20.0,
        theta0: [fuzzy::theta0(); 3],
        adapt: [true, false, true],
        dh_factors: LengthFactors::uniform(1.0),
        reference,
        options: AdaptationOptions::default(),
    }
}

#[test]
fn one_joint_law_step_matches_the_hand_computation() {
    let mut c = Controller::new(config(Law::Joint)).unwrap();
    // At t = 0 the reference is q0 at rest; measure an offset and a speed.
    let q = Vector3::new(0.0 - 0.01, 0.5 + 0.02, -1.0 - 0.03);
    let qd = Vector3::new(0.2, -0.1, 0.5);
    let out = c.step(&ControllerInput { time_s: 0.0, q, qd, ..Default::default() });
    let e = Vector3::new(0.01, -0.02, 0.03);
    let edot = -qd;
    assert!((out.e - e).norm() < 1e-12 && (out.edot - edot).norm() < 1e-12);
    for j in 0..3 {
        let eps = fuzzy::firing(e[j], edot[j], 0.05, 1.0);
        // u from theta0, before the update.
        assert!((out.effort[j] - fuzzy::output(&fuzzy::theta0(), &eps)).abs() < 1e-12);
        // eq. (18): theta += dt gamma (p12 e + p22 edot) eps, for adapted joints only.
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
fn the_task_space_laws_map_errors_through_the_model_jacobian() {
    let arm = ArmGeometry::PUMA560;
    let q = arm.inverse(&circle().at(0.0).pos, IkBranch::default()).unwrap();
    // Put the wrist 1 cm off the circle in x, at rest.
    let x = arm.forward(&q).unwrap() - Vector3::new(0.01, 0.0, 0.0);
    let input = ControllerInput {
        time_s: 0.0,
        q,
        qd: Vector3::zeros(),
        x,
        xd: Vector3::zeros(),
        hold_adaptation: false,
    };
    let reference = circle().at(0.0);
    let big_e = reference.pos - x;
    let big_edot = reference.vel;
    let j = arm.jacobian(&q).unwrap();
    let j_inv = j.try_inverse().unwrap();
    let (e, edot) = (j_inv * big_e, j_inv * big_edot);

    let mut inv =
        Controller::new(ControllerConfig { adapt: [true; 3], ..config(Law::InverseJacobian) }).unwrap();
    let out = inv.step(&input);
    assert!((out.e - e).norm() < 1e-12 && (out.edot - edot).norm() < 1e-12);
    let mut improved =
        Controller::new(ControllerConfig { adapt: [true; 3], ..config(Law::Improved) }).unwrap();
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
    let factors = LengthFactors::uniform(1.5);
    let mut c = Controller::new(ControllerConfig {
        reading: Reading::Model,
        dh_factors: factors,
        ..config(Law::Improved)
    })
    .unwrap();
    let q = Vector3::new(0.3, 0.9, 0.5);
    // A sensor position that is ignored under the model reading.
    let out = c.step(&ControllerInput {
        time_s: 0.0,
        q,
        qd: Vector3::zeros(),
        x: Vector3::repeat(9.0),
        xd: Vector3::zeros(),
        hold_adaptation: false,
    });
    let wrong = ArmGeometry::PUMA560.scaled(factors).unwrap().forward(&q).unwrap();
    assert!((out.x_used - wrong).norm() < 1e-12);
    assert!((out.task_error - (circle().at(0.0).pos - wrong)).norm() < 1e-12);
}

#[test]
fn options_project_leak_and_freeze() {
    let mut theta = fuzzy::theta0();
    let eps = fuzzy::firing(0.03, 0.4, 0.05, 1.0);
    let opts = AdaptationOptions { projection_bound: Some(10.0), sigma: 0.0, dead_zone: 0.0 };
    for _ in 0..10_000 {
        controller::adaptation::update(&mut theta, &fuzzy::theta0(), &eps, 50.0, 20.0, 1e-3, &opts);
    }
    assert!(theta.iter().all(|t| t.abs() <= 10.0), "{theta:?}");
    // sigma-modification: with no error signal the centres decay back to theta0.
    let leak = AdaptationOptions { projection_bound: None, sigma: 5.0, dead_zone: 0.0 };
    let mut theta = [3.0; 9];
    for _ in 0..5000 {
        controller::adaptation::update(&mut theta, &fuzzy::theta0(), &eps, 0.0, 20.0, 1e-3, &leak);
    }
    for (t, t0) in theta.iter().zip(fuzzy::theta0()) {
        assert!((t - t0).abs() < 1e-6 * 20.0, "{t} vs {t0}");
    }
    // Dead zone: a small error leaves theta alone.
    let mut c = Controller::new(ControllerConfig {
        options: AdaptationOptions { dead_zone: 1.0, ..Default::default() },
        ..config(Law::Joint)
    })
    .unwrap();
    c.step(&ControllerInput { time_s: 0.0, q: Vector3::new(0.001, 0.5, -1.0), ..Default::default() });
    assert_eq!(c.theta(), &[fuzzy::theta0(); 3]);
}

#[test]
fn a_non_finite_input_holds_the_last_command_and_flags_it() {
    let mut c = Controller::new(config(Law::Improved)).unwrap();
    let q = ArmGeometry::PUMA560.inverse(&circle().at(0.0).pos, IkBranch::default()).unwrap();
    let x = ArmGeometry::PUMA560.forward(&q).unwrap() - Vector3::new(0.02, 0.0, 0.0);
    let good = c.step(&ControllerInput {
        time_s: 0.0,
        q,
        qd: Vector3::zeros(),
        x,
        xd: Vector3::zeros(),
        hold_adaptation: false,
    });
    let theta = *c.theta();
    let bad = c.step(&ControllerInput {
        time_s: 0.0,
        q: Vector3::new(f64::NAN, 0.0, 0.0),
        qd: Vector3::zeros(),
        x,
        xd: Vector3::zeros(),
        hold_adaptation: false,
    });
    assert!(bad.flags.non_finite_input && bad.flags.held());
    assert_eq!(bad.effort, good.effort);
    assert_eq!(c.theta(), &theta, "no adaptation on a bad sample");
    let inf_x = c.step(&ControllerInput {
        time_s: 0.0,
        q,
        qd: Vector3::zeros(),
        x: Vector3::repeat(f64::INFINITY),
        xd: Vector3::zeros(),
        hold_adaptation: false,
    });
    assert!(inf_x.flags.non_finite_input);
    assert!(!good.flags.held());
}

#[test]
fn bad_configuration_is_named() {
    let err = |c: ControllerConfig| Controller::new(c).unwrap_err().to_string();
    assert!(err(ControllerConfig { gamma: -1.0, ..config(Law::Joint) }).contains("gamma"));
    assert!(err(ControllerConfig { a_rad: f64::NAN, ..config(Law::Joint) }).contains("a_rad"));
    assert!(err(ControllerConfig { law: Law::Joint, ..config(Law::Improved) }).contains("law"));
    assert!(
        err(ControllerConfig { dh_factors: LengthFactors::uniform(0.0), ..config(Law::Improved) })
            .contains("a2")
    );
}

#[test]
fn hold_adaptation_freezes_the_rule_centres_but_not_the_output() {
    let mut c = Controller::new(config(Law::Joint)).unwrap();
    let input = |hold| ControllerInput {
        time_s: 0.0,
        q: Vector3::new(-0.02, 0.52, -1.03),
        qd: Vector3::new(0.1, 0.0, -0.1),
        hold_adaptation: hold,
        ..Default::default()
    };
    let held = c.step(&input(true));
    assert_eq!(c.theta(), &[fuzzy::theta0(); 3], "no update while the plant is not following");
    assert!(held.effort.norm() > 0.0, "the controller still computes its command");
    c.step(&input(false));
    assert_ne!(c.theta()[0], fuzzy::theta0(), "and adapts again once it is");
}
