//! The controller's `step` never touches the heap, for every law and both readings.

use controller::{
    AdaptationOptions, CirclePhase, Controller, ControllerConfig, ControllerInput, Law, Lyapunov, Reading,
    Reference, fuzzy,
};
use kinematics::{ArmGeometry, IkBranch, LengthFactors, Vector3};
use realtime::alloc_counter::{CountingAllocator, allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn step_does_not_allocate() {
    let circle = Reference::Circle {
        center: Vector3::new(0.0, 0.0, 0.4013),
        radius_m: 0.203,
        rate_rad_s: std::f64::consts::PI,
        phase: CirclePhase::Smoothed { tau_s: 1.0 },
    };
    let joint = Reference::JointCosine {
        q0: Vector3::new(0.0, 0.5, -1.0),
        amplitude: Vector3::new(0.5, 0.0, 0.5),
        half_period_s: 2.5,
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
        reference: joint,
        options: AdaptationOptions { projection_bound: Some(40.0), sigma: 0.1, dead_zone: 1e-6 },
    };
    let mut controllers = vec![Controller::new(base.clone()).unwrap()];
    for law in [Law::InverseJacobian, Law::Improved] {
        for reading in [Reading::Sensor, Reading::Model] {
            controllers.push(
                Controller::new(ControllerConfig { law, reading, reference: circle, ..base.clone() })
                    .unwrap(),
            );
        }
    }
    let q0 = ArmGeometry::PUMA560.inverse(&circle.at(0.0).pos, IkBranch::default()).unwrap();
    let before = allocations();
    let mut checksum = 0.0;
    for k in 0..5000 {
        let t = k as f64 * 1e-3;
        let q = q0 + Vector3::new(0.01 * t.sin(), 0.02 * t.cos(), -0.01);
        let input = ControllerInput {
            time_s: t,
            q,
            qd: Vector3::new(0.1, 0.0, -0.1),
            x: ArmGeometry::PUMA560.forward(&q).unwrap(),
            xd: Vector3::zeros(),
            hold_adaptation: k % 7 == 0,
        };
        for c in controllers.iter_mut() {
            checksum += c.step(&input).effort.sum();
            if k % 100 == 0 {
                c.step(&ControllerInput { time_s: 0.0, q: Vector3::repeat(f64::NAN), ..input });
            }
        }
    }
    let after = allocations();
    assert!(checksum.is_finite());
    assert_eq!(after - before, 0, "{} allocations in 25 000 steps", after - before);
}
