//! The controller's `step` for each law (and both readings for the task-space laws).
//!
//! Run: `cargo bench -p controller --bench step`

use controller::{
    AdaptationOptions, CirclePhase, Controller, ControllerConfig, ControllerInput, Law, Lyapunov, Reading,
    Reference, fuzzy,
};
use criterion::{Criterion, criterion_group, criterion_main};
use kinematics::{ArmGeometry, IkBranch, LengthFactors, Vector3};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let circle = Reference::Circle {
        center: Vector3::new(0.0, 0.0, 0.4013),
        radius_m: 0.203,
        rate_rad_s: std::f64::consts::PI,
        phase: CirclePhase::Paper,
    };
    let base = ControllerConfig {
        period_s: 1e-3,
        law: Law::Joint,
        reading: Reading::Sensor,
        a_rad: 0.05,
        b_rad_s: 1.0,
        lyapunov: Lyapunov::solve(20.0, 100.0, [[4000.0, 0.0], [0.0, 10.0]]).unwrap(),
        gamma: 20.0,
        theta0: [fuzzy::theta0(); 3],
        adapt: [true; 3],
        dh_factors: LengthFactors::uniform(1.5),
        reference: Reference::JointCosine {
            q0: Vector3::new(0.0, 0.5, -1.0),
            amplitude: Vector3::new(0.5, 0.0, 0.5),
            half_period_s: 2.5,
        },
        options: AdaptationOptions::default(),
    };
    let q = ArmGeometry::PUMA560.inverse(&circle.at(0.0).pos, IkBranch::default()).unwrap()
        + Vector3::repeat(0.01);
    let input = ControllerInput {
        time_s: 0.0,
        q,
        qd: Vector3::new(0.1, -0.2, 0.3),
        x: ArmGeometry::PUMA560.forward(&q).unwrap(),
        xd: Vector3::new(0.01, 0.02, 0.0),
        hold_adaptation: false,
    };
    let cases = [
        ("step_joint", base.clone()),
        (
            "step_inverse_jacobian_sensor",
            ControllerConfig { law: Law::InverseJacobian, reference: circle, ..base.clone() },
        ),
        ("step_improved_sensor", ControllerConfig { law: Law::Improved, reference: circle, ..base.clone() }),
        (
            "step_improved_model",
            ControllerConfig {
                law: Law::Improved,
                reading: Reading::Model,
                reference: circle,
                ..base.clone()
            },
        ),
    ];
    for (name, config) in cases {
        let mut controller = Controller::new(config).unwrap();
        c.bench_function(name, |b| b.iter(|| controller.step(black_box(&input))));
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
