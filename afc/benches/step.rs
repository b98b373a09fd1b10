//! `afc::Controller::step` for each law (and both readings for the task-space laws), and the
//! improved law with the kinematic estimator learning on every step.
//!
//! Run: `cargo bench -p afc --bench step`

use afc::{Config, Controller, Input, Law, Reading, Reference};
use criterion::{Criterion, criterion_group, criterion_main};
use kinematics::{ArmGeometry, IkBranch, Vector3};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let circle = Reference::paper_circle();
    let q = ArmGeometry::PUMA560.inverse(&circle.at(0.0).pos, IkBranch::default()).unwrap()
        + Vector3::repeat(0.01);
    let task = Input {
        dt_s: 1e-3,
        reference: circle.at(0.0),
        q,
        qd: Vector3::new(0.1, -0.2, 0.3),
        x: ArmGeometry::PUMA560.forward(&q).unwrap(),
        xd: Vector3::new(0.01, 0.02, 0.0),
        hold_adaptation: [false; 3],
    };
    let joint = Input { reference: Reference::paper_joint().at(0.0), ..task };
    let cases = [
        ("step_joint", Config::paper_a(), joint),
        ("step_inverse_jacobian_sensor", Config::paper_c(), task),
        ("step_improved_sensor", Config::paper_d(), task),
        ("step_improved_model", Config::paper_d().with_reading(Reading::Model), task),
        ("step_improved_sensor_estimator", Config::paper_d().with_estimator(afc::EstimatorConfig::RLS), task),
    ];
    for (name, config, input) in cases {
        assert_eq!(config.law == Law::Joint, name == "step_joint");
        let mut controller = Controller::new(config).unwrap();
        c.bench_function(name, |b| b.iter(|| controller.step(black_box(&input))));
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
