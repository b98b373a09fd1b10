//! The kinematic estimator: the regression it rests on, convergence where the motion excites
//! every length, what the paper's circle leaves undetermined, the excitation test, the box,
//! the refusals, and the snapshot that carries the estimate.

use afc::estimator::{Estimator, EstimatorConfig, regressor};
use afc::{Config, ConfigError, Controller, Flags, Input, Reading, RestoreError};
use kinematics::{ArmGeometry, LengthFactors, Vector3};

const DT: f64 = 1e-3;
const WRONG: [f64; 4] = [1.5, 0.6, 1.3, 0.7];

fn truth(q: &Vector3) -> Vector3 {
    ArmGeometry::PUMA560.forward(q).unwrap()
}

/// The error of the lengths (m) of a model with factors `f`.
fn error_norm(f: [f64; 4]) -> f64 {
    let n = ArmGeometry::PUMA560;
    let nominal = [n.a2_m, n.a3_m, n.d3_m, n.d4_m];
    f.iter().zip(nominal).map(|(v, l)| ((v - 1.0) * l).powi(2)).sum::<f64>().sqrt()
}

/// Runs the estimator along `q(t)` for `seconds`, the measurements from the true arm.
fn run(config: EstimatorConfig, q: impl Fn(f64) -> Vector3, seconds: f64) -> Estimator {
    let mut estimator = Estimator::new(config, WRONG);
    let steps = (seconds / DT) as usize;
    for k in 0..steps {
        let t = k as f64 * DT;
        let (qk, qn) = (q(t), q(t + DT));
        let qd = (qn - qk) / DT;
        estimator.update(&qk, &qd, &truth(&qk));
    }
    estimator
}

#[test]
fn the_wrist_centre_is_the_regressor_times_the_factors() {
    for k in 0..50 {
        let q = Vector3::new(0.3 * k as f64, 1.7 - 0.07 * k as f64, -2.0 + 0.09 * k as f64);
        let f = [0.5 + 0.02 * k as f64, 1.9 - 0.03 * k as f64, 0.8, 1.0 + 0.01 * k as f64];
        let model = ArmGeometry::PUMA560.scaled(LengthFactors::from_array(f)).unwrap();
        let lengths = nalgebra::Vector4::new(model.a2_m, model.a3_m, model.d3_m, model.d4_m);
        let x = regressor(&q) * lengths;
        assert!((x - model.forward(&q).unwrap()).norm() < 1e-15, "at {q:?}");
    }
}

#[test]
fn the_factors_converge_to_the_truth_when_the_elbow_moves() {
    // The waist turns and the shoulder and elbow swing: every direction is excited.
    let motion = |t: f64| Vector3::new(0.9 * t, 0.8 + 0.3 * (1.3 * t).sin(), 0.6 + 0.4 * (0.7 * t).sin());
    let mut last = error_norm(WRONG);
    for seconds in [1.0, 3.0, 10.0] {
        let f = run(EstimatorConfig::RLS, motion, seconds).factors();
        let now = error_norm(f);
        assert!(now < 0.5 * last, "after {seconds} s the lengths are {now} m off, before {last}");
        last = now;
    }
    let f = run(EstimatorConfig::RLS, motion, 10.0).factors();
    assert!(f.iter().all(|v| (v - 1.0).abs() < 1e-3), "factors {f:?}");
}

#[test]
fn on_the_paper_circle_the_reach_the_height_and_d3_are_learned_and_a2_against_a3_d4_is_not() {
    // The paper's circle: the waist turns at pi rad/s, the shoulder and the elbow stand.
    let (q2, q3) = (0.840_218_663_303_880_2, 0.592_121_936_954_186_1);
    let circle = |t: f64| Vector3::new(std::f64::consts::PI * t, q2, q3);
    let estimator = run(EstimatorConfig::RLS, circle, 10.0);
    let f = estimator.factors();
    // The model's wrist centre is right everywhere on the circle...
    for k in 0..20 {
        let q = circle(0.1 * k as f64);
        assert!(estimator.fit_error(&q, &truth(&q)).norm() < 1e-9, "at {q:?}");
        // ... and so are the Jacobian's first two columns (they depend on r, h, d3 only).
        let j = ArmGeometry::PUMA560.jacobian(&q).unwrap();
        let jhat = estimator.model().jacobian(&q).unwrap();
        assert!((j.column(0) - jhat.column(0)).norm() < 1e-9 && (j.column(1) - jhat.column(1)).norm() < 1e-9);
    }
    // The lengths' error lies along the one direction the circle leaves undetermined:
    // (1, -cos q3, 0, sin q3) in (a2, a3, d3, d4).
    let n = ArmGeometry::PUMA560;
    let error = nalgebra::Vector4::new(
        (f[0] - 1.0) * n.a2_m,
        (f[1] - 1.0) * n.a3_m,
        (f[2] - 1.0) * n.d3_m,
        (f[3] - 1.0) * n.d4_m,
    );
    let null = nalgebra::Vector4::new(1.0, -q3.cos(), 0.0, q3.sin()).normalize();
    assert!(error.norm() > 1e-3, "a residual error remains: {f:?}");
    assert!((error - null * error.dot(&null)).norm() < 1e-9 * error.norm().max(1.0), "error {error:?}");
}

#[test]
fn a_standing_arm_leaves_the_estimate_where_it_is() {
    let mut estimator = Estimator::new(EstimatorConfig::RLS, WRONG);
    let q = Vector3::new(0.1, 0.8, 0.6);
    let slow = Vector3::new(0.01, 0.0, 0.0);
    for _ in 0..1000 {
        assert!(!estimator.update(&q, &slow, &truth(&q)));
    }
    assert_eq!(estimator.factors(), WRONG);
    let mut controller = Controller::new(Config::paper_d().with_estimator(EstimatorConfig::RLS)).unwrap();
    let input = Input { dt_s: DT, q, qd: slow, x: truth(&q), ..Input::default() };
    let out = controller.step(&input);
    assert!(!out.flags.contains(Flags::ESTIMATE_UPDATED));
    assert_eq!(out.factors, [1.5; 4]);
    let moving = controller.step(&Input { qd: Vector3::new(1.0, 0.0, 0.0), ..input });
    assert!(moving.flags.contains(Flags::ESTIMATE_UPDATED));
    assert_ne!(moving.factors, [1.5; 4]);
    assert_eq!(controller.factors(), moving.factors);
}

#[test]
fn the_estimate_stays_in_its_box() {
    // Measurements from an arm whose forearm is five times the nominal one: outside the box.
    let long = ArmGeometry::PUMA560.scaled(LengthFactors { d4: 5.0, ..LengthFactors::default() }).unwrap();
    let mut estimator = Estimator::new(EstimatorConfig::RLS, [1.0; 4]);
    for k in 0..20_000 {
        let t = k as f64 * DT;
        let q = Vector3::new(0.9 * t, 0.8 + 0.3 * (1.3 * t).sin(), 0.6 + 0.4 * (0.7 * t).sin());
        estimator.update(&q, &Vector3::new(0.9, 0.0, 0.0), &long.forward(&q).unwrap());
        let [lo, hi] = EstimatorConfig::RLS.factor_box;
        assert!(estimator.factors().iter().all(|f| (lo..=hi).contains(f)));
    }
    assert!(estimator.factors()[3] > 2.5, "pushed to the box's top: {:?}", estimator.factors());
}

#[test]
fn the_option_is_refused_where_it_cannot_work_naming_the_key() {
    let rls = EstimatorConfig::RLS;
    let model = Config::paper_d().with_reading(Reading::Model).with_estimator(rls);
    let err = Controller::new(model).unwrap_err();
    assert!(matches!(err, ConfigError::Incompatible { key: "estimator.kind", .. }), "{err:?}");
    assert!(err.to_string().contains("model reading") && err.to_string().contains("estimator.kind"), "{err}");
    let joint = Config::paper_a().with_estimator(rls);
    assert_eq!(Controller::new(joint).unwrap_err().key(), Some("estimator.kind"));
    for (config, key) in [
        (EstimatorConfig { prior_sd: -1.0, ..rls }, "estimator.prior_sd"),
        (EstimatorConfig { noise_sd_m: 0.0, ..rls }, "estimator.noise_sd_m"),
        (EstimatorConfig { factor_box: [1.2, 3.0], ..rls }, "estimator.factor_box"),
        (EstimatorConfig { min_speed_rad_s: f64::NAN, ..rls }, "estimator.min_speed_rad_s"),
    ] {
        let err = Controller::new(Config::paper_d().with_estimator(config)).unwrap_err();
        assert_eq!(err.key(), Some(key), "{err}");
    }
    // The model must start inside the box.
    let outside = Config::paper_d().with_dh_factors([1.5, 1.5, 1.5, 3.5]).with_estimator(rls);
    assert_eq!(Controller::new(outside).unwrap_err().key(), Some("dh_factors"));
    // Off, none of it applies: the paper's law under the model reading is as it was.
    assert!(Controller::new(Config::paper_d().with_reading(Reading::Model)).is_ok());
}

#[test]
fn the_snapshot_carries_the_estimate_and_restores_it() {
    let config = Config::paper_d().with_estimator(EstimatorConfig::RLS);
    let mut learner = Controller::new(config).unwrap();
    for k in 0..500 {
        let t = k as f64 * DT;
        let q = Vector3::new(0.9 * t, 0.8, 0.6);
        learner.step(&Input {
            dt_s: DT,
            q,
            qd: Vector3::new(0.9, 0.0, 0.0),
            x: truth(&q),
            ..Input::default()
        });
    }
    let saved = learner.snapshot();
    assert_eq!(saved.version, 2);
    assert_ne!(saved.dh_factors, [1.5; 4], "it learned");
    let mut resumed = Controller::new(config).unwrap();
    resumed.restore(&saved).unwrap();
    assert_eq!((resumed.factors(), resumed.model()), (learner.factors(), learner.model()));
    // Reset goes back to the configured model.
    resumed.reset();
    assert_eq!(resumed.factors(), [1.5; 4]);
    // A factor outside the box, or not finite, is refused and changes nothing.
    let mut outside = saved;
    outside.dh_factors[1] = 7.0;
    assert_eq!(resumed.restore(&outside), Err(RestoreError::FactorOutsideBox { index: 1, value: 7.0 }));
    outside.dh_factors[1] = f64::NAN;
    assert!(matches!(resumed.restore(&outside), Err(RestoreError::NonFinite { joint: 1, .. })));
    assert_eq!(resumed.factors(), [1.5; 4]);
    // Without an estimator the configured model stays whatever the snapshot says.
    let mut fixed = Controller::new(Config::paper_d()).unwrap();
    fixed.restore(&saved).unwrap();
    assert_eq!(fixed.factors(), [1.5; 4]);
}

#[cfg(feature = "serde")]
#[test]
fn a_version_one_snapshot_is_refused_for_its_version() {
    let v1 = r#"{"version":1,"law":"improved","theta":[[0,0,0,0,0,0,0,0,0],[0,0,0,0,0,0,0,0,0],[0,0,0,0,0,0,0,0,0]],"cycles":5,"last_effort":[0,0,0]}"#;
    let snapshot: afc::Snapshot = serde_json::from_str(v1).unwrap();
    let mut c = Controller::new(Config::paper_d()).unwrap();
    let err = c.restore(&snapshot).unwrap_err();
    assert_eq!(err, RestoreError::Version { found: 1, expected: 2 });
    assert!(err.to_string().contains("format 1, expected 2"), "{err}");
}
