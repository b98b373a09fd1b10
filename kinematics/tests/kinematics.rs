//! Checks of the closed-form kinematics against the generic DH chain, finite differences and
//! the parameter file.

use kinematics::{ArmGeometry, IkBranch, KinematicsError, LengthFactors, PUMA560_DH, Vector3};

/// A deterministic spread of configurations over the joint ranges (no external RNG needed).
fn configurations() -> impl Iterator<Item = Vector3> {
    (0..200).map(|k| {
        let t = k as f64;
        Vector3::new(
            2.7 * (0.37 * t).sin(),
            1.5 + 2.2 * (0.53 * t + 1.0).sin(),
            -1.5 + 2.0 * (0.71 * t + 2.0).sin(),
        )
    })
}

#[test]
fn constants_match_the_parameter_file() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../params/puma560_params.json"))
        .expect("params file is in the repository");
    let json: serde_json::Value = serde_json::from_str(&text).expect("params file is JSON");
    let links = json["links"].as_array().expect("links array");
    for (j, link) in PUMA560_DH.iter().enumerate() {
        assert_eq!(link.a_m, links[j]["a_m"].as_f64().unwrap(), "a{}", j + 1);
        assert_eq!(link.alpha_rad, links[j]["alpha_rad"].as_f64().unwrap(), "alpha{}", j + 1);
        if j > 0 {
            assert_eq!(link.d_m, links[j]["d_m"].as_f64().unwrap(), "d{}", j + 1);
        }
    }
    // d1 is the pedestal: zero here by design, kept as a constant.
    assert_eq!(PUMA560_DH[0].d_m, 0.0);
    assert!((kinematics::PEDESTAL_M - links[0]["d_m"].as_f64().unwrap()).abs() < 1e-12);
    assert_eq!(ArmGeometry::PUMA560.d4_m, links[3]["d_m"].as_f64().unwrap());
    let wc = json["three_joint_equivalent_wrist_locked"]["wrist_centre_in_frame3_m"][2].as_f64();
    assert_eq!(Some(ArmGeometry::PUMA560.d4_m), wc);
}

#[test]
fn zero_pose_matches_the_toolbox() {
    // Corke's toolbox, d1 = 0: fkine(qz) puts the wrist centre at (a2 + a3, -d3, d4).
    let x = ArmGeometry::PUMA560.forward(&Vector3::zeros()).unwrap();
    assert!((x - Vector3::new(0.4521, -0.15005, 0.4318)).norm() < 1e-12, "{x}");
}

#[test]
fn closed_form_equals_the_dh_chain() {
    for factors in [
        LengthFactors::uniform(1.0),
        LengthFactors::uniform(1.5),
        LengthFactors::from_array([0.6, 1.4, 0.8, 1.2]),
    ] {
        let arm = ArmGeometry::PUMA560.scaled(factors).unwrap();
        for q in configurations() {
            let closed = arm.forward(&q).unwrap();
            let chain = arm.forward_by_chain(&q).unwrap();
            assert!((closed - chain).norm() < 1e-12, "q = {q}: {closed} vs {chain}");
        }
    }
}

#[test]
fn jacobian_equals_finite_differences() {
    let arm = ArmGeometry::PUMA560;
    let h = 1e-6;
    for q in configurations() {
        let j = arm.jacobian(&q).unwrap();
        for c in 0..3 {
            let mut dq = Vector3::zeros();
            dq[c] = h;
            let fd = (arm.forward(&(q + dq)).unwrap() - arm.forward(&(q - dq)).unwrap()) / (2.0 * h);
            assert!((j.column(c) - fd).norm() < 1e-8, "q = {q}, column {c}: {} vs {fd}", j.column(c));
        }
    }
}

#[test]
fn jacobian_dot_equals_finite_differences_along_the_motion() {
    let arm = ArmGeometry::PUMA560;
    let h = 1e-6;
    for (k, q) in configurations().enumerate() {
        let qd = Vector3::new((k as f64).cos(), 0.7 * (1.3 * k as f64).sin(), -1.1 + 0.01 * k as f64);
        let jd = arm.at(&q).unwrap().jacobian_dot(&qd);
        let fd = (arm.jacobian(&(q + qd * h)).unwrap() - arm.jacobian(&(q - qd * h)).unwrap()) / (2.0 * h);
        assert!((jd - fd).norm() < 1e-7, "q = {q}, qd = {qd}: {jd} vs {fd}");
    }
}

#[test]
fn inverse_round_trip_on_every_branch() {
    let arm = ArmGeometry::PUMA560;
    let mut solved = [0usize; 4];
    for q in configurations() {
        let x = arm.forward(&q).unwrap();
        for (b, branch) in IkBranch::ALL.into_iter().enumerate() {
            match arm.inverse(&x, branch) {
                Ok(qs) => {
                    let back = arm.forward(&qs).unwrap();
                    assert!((back - x).norm() < 1e-9, "{branch:?} at x = {x}: reached {back}");
                    assert_eq!(arm.branch_of(&qs).unwrap(), branch, "q = {qs}");
                    solved[b] += 1;
                }
                Err(e) => {
                    panic!("{branch:?}: a point reached by q = {q} must be reachable on every branch: {e}")
                }
            }
        }
        // The configuration itself is recovered on its own branch.
        let own = arm.branch_of(&q).unwrap();
        let qs = arm.inverse(&x, own).unwrap();
        let wrapped = (qs - q)
            .map(|d| (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI);
        assert!(wrapped.norm() < 1e-8, "q = {q} came back as {qs}");
    }
    assert!(solved.iter().all(|&n| n == 200));
}

#[test]
fn paper_circle_start_is_within_joint_limits_on_the_default_branch() {
    let arm = ArmGeometry::PUMA560;
    // The paper's circle at t = 0: (0, 0.203, 0.4013).
    let q = arm.inverse(&Vector3::new(0.0, 0.203, 0.4013), IkBranch::default()).unwrap();
    assert!((-0.785..=3.927).contains(&q[1]) && (-3.927..=0.785).contains(&q[2]), "q = {q}");
}

#[test]
fn unreachable_and_bad_inputs_are_errors() {
    let arm = ArmGeometry::PUMA560;
    assert!(matches!(
        arm.inverse(&Vector3::new(2.0, 0.0, 0.0), IkBranch::default()),
        Err(KinematicsError::Unreachable { .. })
    ));
    assert!(matches!(
        arm.inverse(&Vector3::new(0.0, 0.05, 0.3), IkBranch::default()),
        Err(KinematicsError::Unreachable { .. })
    ));
    assert!(matches!(
        arm.forward(&Vector3::new(f64::NAN, 0.0, 0.0)),
        Err(KinematicsError::NonFinite { what: "q", .. })
    ));
    assert!(matches!(
        arm.inverse(&Vector3::new(0.1, f64::INFINITY, 0.0), IkBranch::default()),
        Err(KinematicsError::NonFinite { .. })
    ));
    assert!(matches!(
        arm.scaled(LengthFactors::uniform(-1.0)),
        Err(KinematicsError::BadFactor { name: "a2", .. })
    ));
    assert!(matches!(
        arm.scaled(LengthFactors::from_array([1.0, 1.0, f64::NAN, 1.0])),
        Err(KinematicsError::BadFactor { name: "d3", .. })
    ));
}

#[test]
fn scaling_multiplies_the_lengths() {
    let wrong = ArmGeometry::PUMA560.scaled(LengthFactors::uniform(1.5)).unwrap();
    assert!((wrong.a2_m - 0.6477).abs() < 1e-12 && (wrong.d4_m - 0.6477).abs() < 1e-12);
    // A uniformly scaled arm is the true arm magnified: positions scale by the factor.
    let q = Vector3::new(0.3, 1.1, -2.0);
    let x = ArmGeometry::PUMA560.forward(&q).unwrap();
    assert!((wrong.forward(&q).unwrap() - 1.5 * x).norm() < 1e-12);
}
