//! Physical laws the model must obey. Each could fail: a sign error in the recursion, a wrong
//! inertia, a friction that injects energy, an integrator of the wrong order.

use kinematics::{Matrix3, Vector3};
use nalgebra::SVector;
use plant::friction::Friction;
use plant::integrator::rk4_step;
use plant::{Dynamics, Plant, PlantConfig};

/// A deterministic spread of configurations, velocities and accelerations.
fn samples() -> impl Iterator<Item = (Vector3, Vector3, Vector3)> {
    (0..100).map(|k| {
        let t = k as f64;
        let q = Vector3::new(
            3.0 * (0.37 * t).sin(),
            1.5 + 2.2 * (0.53 * t + 1.0).sin(),
            -1.5 + 2.0 * (0.71 * t + 2.0).sin(),
        );
        let qd = Vector3::new(2.0 * (1.1 * t).cos(), -1.5 * (0.3 * t).sin(), 3.0 * (0.9 * t + 0.5).cos());
        let qdd = Vector3::new(5.0 * (0.2 * t).sin(), 4.0 * (0.8 * t).cos(), -6.0 * (1.7 * t).sin());
        (q, qd, qdd)
    })
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let dynamics = Dynamics::puma560();
    for (q, _, _) in samples() {
        let m = dynamics.mass_matrix(&q).unwrap();
        assert!((m - m.transpose()).norm() < 1e-12, "asymmetric at {q}: {m}");
        let eig = m.symmetric_eigenvalues();
        assert!(eig.min() > 0.1, "not positive definite at {q}: eigenvalues {eig}");
        // The rigid part alone is also positive definite (the waist has I_yy and link masses).
        let rigid = dynamics.mass_matrix_rigid_unchecked(&dynamics.frames(&q));
        assert!(rigid.symmetric_eigenvalues().min() > 0.0, "rigid M at {q}: {rigid}");
    }
}

#[test]
fn inverse_then_forward_dynamics_round_trip() {
    let dynamics = Dynamics::puma560();
    for (q, qd, qdd) in samples() {
        let tau = dynamics.inverse(&q, &qd, &qdd).unwrap();
        let back = dynamics.forward(&q, &qd, &tau).unwrap();
        assert!((back - qdd).norm() < 1e-9 * (1.0 + qdd.norm()), "q = {q}: {back} vs {qdd}");
        // And the decomposition tau = M qdd + C qd + g - friction holds term by term.
        let sum = dynamics.mass_matrix(&q).unwrap() * qdd
            + dynamics.coriolis(&q, &qd).unwrap()
            + dynamics.gravity_torque(&q).unwrap()
            - dynamics.friction_torque(&qd).unwrap();
        assert!((sum - tau).norm() < 1e-9, "q = {q}: {sum} vs {tau}");
    }
}

#[test]
fn gravity_is_the_gradient_of_the_potential_energy() {
    let dynamics = Dynamics::puma560();
    let h = 1e-6;
    for (q, _, _) in samples() {
        let g = dynamics.gravity_torque(&q).unwrap();
        let grad = Vector3::from_fn(|j, _| {
            let dq = Vector3::ith(j, h);
            (dynamics.potential_energy(&(q + dq)).unwrap() - dynamics.potential_energy(&(q - dq)).unwrap())
                / (2.0 * h)
        });
        assert!((g - grad).norm() < 1e-6, "q = {q}: g = {g}, dU/dq = {grad}");
    }
}

#[test]
fn gravity_at_the_zero_pose_is_the_known_value() {
    let g = Dynamics::puma560().gravity_torque(&Vector3::zeros()).unwrap();
    assert!((g - Vector3::new(0.0, 37.4837, 0.2489)).norm() < 1e-3, "{g}");
}

#[test]
fn mdot_minus_two_c_is_skew_symmetric() {
    let dynamics = Dynamics::puma560();
    let h = 1e-6;
    for (q, qd, _) in samples() {
        let c = dynamics.coriolis_matrix(&q, &qd).unwrap();
        assert!((c * qd - dynamics.coriolis(&q, &qd).unwrap()).norm() < 1e-9, "C qd at {q}");
        let mdot = (dynamics.mass_matrix(&(q + qd * h)).unwrap()
            - dynamics.mass_matrix(&(q - qd * h)).unwrap())
            / (2.0 * h);
        let n: Matrix3 = mdot - 2.0 * c;
        assert!(
            (n + n.transpose()).norm() < 1e-6 * (1.0 + mdot.norm()),
            "q = {q}, qd = {qd}: N + N^T = {}",
            n + n.transpose()
        );
    }
}

/// Total mechanical energy (rotors included).
fn energy(dynamics: &Dynamics, q: &Vector3, qd: &Vector3) -> f64 {
    dynamics.kinetic_energy(q, qd).unwrap() + dynamics.potential_energy(q).unwrap()
}

#[test]
fn energy_is_conserved_in_free_motion_without_friction() {
    let dynamics = Dynamics::puma560().with_friction(Friction::none());
    let mut x = SVector::<f64, 6>::from_column_slice(&[0.3, 0.8, -1.2, 1.5, -2.0, 3.0]);
    let split =
        |x: &SVector<f64, 6>| (Vector3::from(x.fixed_rows::<3>(0)), Vector3::from(x.fixed_rows::<3>(3)));
    let (q, qd) = split(&x);
    let e0 = energy(&dynamics, &q, &qd);
    let h = 1e-4;
    let mut worst: f64 = 0.0;
    for _ in 0..30_000 {
        x = rk4_step(&x, h, |s| {
            let (q, qd) = split(s);
            let qdd = dynamics.forward_unchecked(&q, &qd, &Vector3::zeros(), [false; 3])?;
            Ok::<_, plant::PlantError>(SVector::<f64, 6>::from_iterator(qd.iter().chain(qdd.iter()).copied()))
        })
        .unwrap();
        let (q, qd) = split(&x);
        worst = worst.max((energy(&dynamics, &q, &qd) - e0).abs());
    }
    // 3 s of tumbling through gravity: the energy swings between kinetic and potential by tens
    // of joules; what is lost is only the integrator's truncation.
    assert!(worst < 1e-6 * e0.abs().max(1.0), "energy drifted by {worst} J from {e0} J");
}

#[test]
fn friction_drains_energy_in_free_motion() {
    let mut config = PlantConfig::puma560_torque(Vector3::new(0.3, 0.8, -1.2));
    config.qd0 = Vector3::new(1.5, -2.0, 3.0);
    config.end_stops = [false; 3];
    let mut plant = Plant::new(config).unwrap();
    let dynamics = *plant.dynamics();
    let s = plant.sample();
    let mut e = energy(&dynamics, &s.q, &s.qd);
    let e0 = e;
    for tick in 0..3000 {
        let s = plant.tick(&Vector3::zeros()).unwrap();
        let now = energy(&dynamics, &s.q, &s.qd);
        assert!(now <= e + 1e-9, "energy rose at tick {tick}: {e} -> {now}");
        e = now;
    }
    assert!(e0 - e > 1.0, "friction drained only {} J", e0 - e);
}

/// Runs the voltage-driven arm for 0.2 s from a moving state under a varying voltage. The
/// voltages push each joint along its motion, so no speed crosses zero, where the smoothed
/// Coulomb friction bends sharply and no integrator is in its asymptotic regime.
fn run_with_substeps(substeps: u32) -> SVector<f64, 6> {
    let mut config = PlantConfig::puma560_voltage(Vector3::new(0.2, 1.0, -1.0));
    config.qd0 = Vector3::new(0.5, 0.4, 0.8);
    config.substeps = substeps;
    config.integrator = plant::Integrator::Rk4;
    // The command changes every tick: a latch one sub-step into the tick would sit at another
    // time for each step count. At the tick's start it sits at the same time for all.
    config.latch_substeps = 0;
    config.end_stops = [false; 3];
    let mut plant = Plant::new(config).unwrap();
    let mut s = plant.sample();
    for k in 0..200 {
        let v = Vector3::new(12.0, 25.0 + 0.05 * k as f64, 8.0);
        s = plant.tick(&v).unwrap();
        assert!(s.qd.iter().all(|&w| w > 0.05), "a speed came near zero at tick {k}: {}", s.qd);
    }
    SVector::<f64, 6>::from_iterator(s.q.iter().chain(s.qd.iter()).copied())
}

#[test]
fn integrator_error_falls_as_the_fourth_power_of_the_step() {
    let reference = run_with_substeps(256);
    let errors: Vec<f64> =
        [1, 2, 4, 8].into_iter().map(|n| (run_with_substeps(n) - reference).norm()).collect();
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        // RK4 halves the step: the error falls 16-fold. A second-order scheme would give 4.
        assert!((11.0..22.0).contains(&ratio), "error ratio {ratio} when halving the step: {errors:?}");
    }
}

#[test]
fn voltage_motor_reaches_its_hand_computed_steady_speed() {
    // Joint 1 (vertical axis: no gravity torque) driven at 10 V, joints 2 and 3 braked.
    let mut plant = Plant::new(PlantConfig::puma560_voltage(Vector3::new(0.0, 1.0, -1.0))).unwrap();
    plant.set_brake([false, true, true]);
    let mut config_stops = plant.config().end_stops;
    config_stops[0] = false;
    let mut config = plant.config().clone();
    config.end_stops = config_stops;
    let mut plant = Plant::new(config).unwrap();
    plant.set_brake([false, true, true]);
    let mut s = plant.sample();
    for _ in 0..4000 {
        s = plant.tick(&Vector3::new(10.0, 0.0, 0.0)).unwrap();
    }
    // Steady state: |G| Km i = B G^2 qd + |G| Tc+ and R i = v - Kb |G| qd, so
    // qd = (Km v / R - Tc+) / (|G| (Km Kb / R + B)).
    let (g, km, kb, r, b, tc) = (62.6111, 0.12, 0.12, 1.0, 0.00148, 0.395);
    let qd = (km * 10.0 / r - tc) / (g * (km * kb / r + b));
    let i = (10.0 - kb * g * qd) / r;
    assert!((s.qd[0] - qd).abs() < 1e-6, "speed {} vs {qd} rad/s", s.qd[0]);
    // G1 < 0: the motor-side current has the opposite sign of the joint-sense current.
    assert!((s.motor_current_a[0] + i).abs() < 1e-6, "current {} vs {}", s.motor_current_a[0], -i);
    assert!((s.motor_voltage_v[0] + 10.0).abs() < 1e-12);
    assert!((s.joint_torque_nm[0] - g * km * i).abs() < 1e-6);
    assert_eq!(s.qd[1], 0.0);
    assert_eq!(s.qd[2], 0.0);
}

#[test]
fn the_brake_holds_the_arm_against_gravity() {
    let q0 = Vector3::new(0.1, 0.9, -0.6);
    let mut plant = Plant::new(PlantConfig::puma560_voltage(q0)).unwrap();
    plant.set_brake([true; 3]);
    for _ in 0..1000 {
        plant.tick(&Vector3::zeros()).unwrap();
    }
    assert_eq!(plant.sample().q, q0);
    // Released, it falls.
    plant.set_brake([false; 3]);
    for _ in 0..200 {
        plant.tick(&Vector3::zeros()).unwrap();
    }
    assert!((plant.sample().q - q0).norm() > 0.01);
}

#[test]
fn end_stops_stop_the_joint_and_say_so() {
    // The shoulder falls under gravity with no torque, down towards its lower stop at -45 deg.
    let q0 = Vector3::new(0.0, -0.5, 0.0);
    let mut plant = Plant::new(PlantConfig::puma560_voltage(q0)).unwrap();
    let mut s = plant.sample();
    for _ in 0..3000 {
        s = plant.tick(&Vector3::zeros()).unwrap();
    }
    assert_eq!(s.q[1], -std::f64::consts::FRAC_PI_4);
    assert!(s.at_end_stop[1]);
    // Without the stop the same fall goes through it.
    let mut config = PlantConfig::puma560_voltage(q0);
    config.end_stops[1] = false;
    let mut free = Plant::new(config).unwrap();
    for _ in 0..3000 {
        s = free.tick(&Vector3::zeros()).unwrap();
    }
    assert!(s.q[1] < -std::f64::consts::FRAC_PI_4 - 0.05, "{}", s.q[1]);
}

#[test]
fn disturbances_act_only_in_their_window() {
    let q0 = Vector3::new(0.0, 1.2, -1.0);
    let mut config = PlantConfig::puma560_voltage(q0);
    config
        .add_disturbance(plant::Disturbance {
            kind: plant::DisturbanceKind::MeasuredPosition,
            amplitude: [0.05, 0.0, 0.05],
            start_s: 0.01,
            end_s: 0.02,
        })
        .unwrap();
    config
        .add_disturbance(plant::Disturbance {
            kind: plant::DisturbanceKind::JointTorque,
            amplitude: [30.0, 0.0, 0.0],
            start_s: 0.0,
            end_s: 0.05,
        })
        .unwrap();
    let mut plant = Plant::new(config).unwrap();
    plant.set_brake([false, true, true]);
    for k in 1..=60 {
        let s = plant.tick(&Vector3::zeros()).unwrap();
        let offset = s.q_measured - s.q;
        let inside = (10..20).contains(&k);
        let want = if inside { Vector3::new(0.05, 0.0, 0.05) } else { Vector3::zeros() };
        assert!((offset - want).norm() < 1e-12, "tick {k}: offset {offset}");
    }
    // The push turned the waist (joint 1 moves only under it: no gravity about a vertical axis).
    assert!(plant.sample().q[0] > 1e-3, "{}", plant.sample().q[0]);
}

#[test]
fn a_non_finite_command_is_rejected_and_changes_nothing() {
    let mut plant = Plant::new(PlantConfig::puma560_voltage(Vector3::new(0.0, 1.0, -1.0))).unwrap();
    plant.tick(&Vector3::new(1.0, 2.0, 3.0)).unwrap();
    let before = plant.sample();
    let err = plant.tick(&Vector3::new(0.0, f64::NAN, 0.0)).unwrap_err();
    assert_eq!(err.to_string(), "non-finite effort on joint 2: NaN");
    assert_eq!(plant.sample(), before);
    assert_eq!(plant.ticks(), 1);
}

#[test]
fn saturation_is_applied_and_flagged() {
    let mut plant = Plant::new(PlantConfig::puma560_voltage(Vector3::new(0.0, 1.0, -1.0))).unwrap();
    let s = plant.tick(&Vector3::new(100.0, -5.0, -400.0)).unwrap();
    assert_eq!(s.saturated, [true, false, true]);
    // Motor-side voltage: joint sense times sign(G) = (-, +, -).
    assert_eq!(s.motor_voltage_v, Vector3::new(-40.0, -5.0, 40.0));
    let mut torque = Plant::new(PlantConfig::puma560_torque(Vector3::new(0.0, 1.0, -1.0))).unwrap();
    let s = torque.tick(&Vector3::new(1000.0, 0.0, 0.0)).unwrap();
    assert_eq!(s.joint_torque_nm[0], 0.9 * 62.6111);
    assert!(s.saturated[0]);
}

#[test]
fn bad_configuration_is_named() {
    let q0 = Vector3::new(0.0, 1.0, -1.0);
    let mut c = PlantConfig::puma560_voltage(q0);
    c.substeps = 0;
    assert!(Plant::new(c).unwrap_err().to_string().contains("substeps"));
    let mut c = PlantConfig::puma560_voltage(q0);
    c.period_s = f64::NAN;
    assert!(Plant::new(c).unwrap_err().to_string().contains("period_s"));
    let c = PlantConfig::puma560_voltage(Vector3::new(0.0, 5.0, 0.0));
    assert!(Plant::new(c).unwrap_err().to_string().contains("q0"));
    let mut c = PlantConfig::puma560_voltage(q0);
    c.torque_limit_motor_nm = -1.0;
    assert!(Plant::new(c).unwrap_err().to_string().contains("torque_limit_motor_nm"));
    let mut c = PlantConfig::puma560_torque(q0);
    c.motor.resistance_ohm = f64::NAN;
    assert!(Plant::new(c).unwrap_err().to_string().contains("motor.resistance_ohm"));
    let mut c = PlantConfig::puma560_voltage(q0);
    let d = plant::Disturbance {
        kind: plant::DisturbanceKind::JointTorque,
        amplitude: [0.0; 3],
        start_s: 1.0,
        end_s: 1.0,
    };
    c.add_disturbance(d).unwrap();
    assert!(Plant::new(c).unwrap_err().to_string().contains("disturbance.start_s"));
    let mut c = PlantConfig::puma560_voltage(q0);
    for _ in 0..plant::plant::MAX_DISTURBANCES {
        c.add_disturbance(d).unwrap();
    }
    assert!(c.add_disturbance(d).is_err());
}

#[test]
fn non_finite_model_queries_are_errors() {
    let dynamics = Dynamics::puma560();
    let nan = Vector3::new(0.0, 0.0, f64::NAN);
    assert_eq!(dynamics.gravity_torque(&nan).unwrap_err().to_string(), "non-finite q on joint 3: NaN");
    assert!(dynamics.forward(&Vector3::zeros(), &Vector3::zeros(), &Vector3::repeat(f64::INFINITY)).is_err());
    assert!(dynamics.inverse(&Vector3::zeros(), &nan, &Vector3::zeros()).is_err());
}
