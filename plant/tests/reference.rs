//! Our model against Corke's Robotics Toolbox for Python (`tools/rtb_reference.py` made the
//! data: 25 random states, the toolbox's six-joint PUMA 560 with the wrist locked).

use kinematics::{ArmGeometry, Matrix3, Vector3};
use plant::Dynamics;

fn vector(v: &serde_json::Value) -> Vector3 {
    Vector3::from_fn(|j, _| v[j].as_f64().unwrap())
}

fn matrix(v: &serde_json::Value) -> Matrix3 {
    Matrix3::from_fn(|r, c| v[r][c].as_f64().unwrap())
}

#[test]
fn dynamics_and_kinematics_match_the_robotics_toolbox() {
    let data: serde_json::Value = serde_json::from_str(include_str!("data/rtb_reference.json")).unwrap();
    let dynamics = Dynamics::puma560();
    let arm = ArmGeometry::PUMA560;
    let cases = data["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 25);
    for (k, case) in cases.iter().enumerate() {
        let (q, qd, qdd) = (vector(&case["q"]), vector(&case["qd"]), vector(&case["qdd"]));
        let close = |name: &str, ours: &[f64], theirs: &[f64], tol: f64| {
            for (a, b) in ours.iter().zip(theirs) {
                assert!(
                    (a - b).abs() <= tol * (1.0 + b.abs()),
                    "case {k} {name}: ours {ours:?}, toolbox {theirs:?}"
                );
            }
        };
        let tol = 1e-9;
        close(
            "tau",
            dynamics.inverse(&q, &qd, &qdd).unwrap().as_slice(),
            vector(&case["tau"]).as_slice(),
            tol,
        );
        close(
            "tau_rigid",
            dynamics.inverse_rigid(&q, &qd, &qdd).unwrap().as_slice(),
            vector(&case["tau_rigid"]).as_slice(),
            tol,
        );
        close(
            "mass_matrix",
            dynamics.mass_matrix(&q).unwrap().as_slice(),
            matrix(&case["mass_matrix"]).as_slice(),
            tol,
        );
        let rigid = dynamics.mass_matrix_rigid_unchecked(&dynamics.frames(&q));
        close("mass_matrix_rigid", rigid.as_slice(), matrix(&case["mass_matrix_rigid"]).as_slice(), tol);
        close(
            "gravity",
            dynamics.gravity_torque(&q).unwrap().as_slice(),
            vector(&case["gravity"]).as_slice(),
            tol,
        );
        close(
            "coriolis",
            dynamics.coriolis(&q, &qd).unwrap().as_slice(),
            vector(&case["coriolis"]).as_slice(),
            tol,
        );
        close(
            "wrist_position",
            arm.forward(&q).unwrap().as_slice(),
            vector(&case["wrist_position"]).as_slice(),
            tol,
        );
        close("jacobian", arm.jacobian(&q).unwrap().as_slice(), matrix(&case["jacobian"]).as_slice(), tol);
        // The closed form (the forward dynamics' default) against the toolbox directly.
        let (m, h, g) = dynamics.closed_form_unchecked(&q, &qd).expect("the PUMA has a closed form");
        close("closed_form_mass_matrix", m.as_slice(), matrix(&case["mass_matrix_rigid"]).as_slice(), tol);
        close("closed_form_coriolis", h.as_slice(), vector(&case["coriolis"]).as_slice(), tol);
        close("closed_form_gravity", g.as_slice(), vector(&case["gravity"]).as_slice(), tol);
    }
}
