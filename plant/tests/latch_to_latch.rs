//! The default integrator, one step from latch to latch (`Integrator::Tsit5`): a tick ends
//! inside that step and the next starts where it ended, so anything that changes the arm at a
//! tick's edge must end the step there instead.

use kinematics::Vector3;
use plant::{Disturbance, DisturbanceKind, Integrator, Plant, PlantConfig};

fn config(integrator: Integrator, substeps: u32) -> PlantConfig {
    PlantConfig {
        integrator,
        substeps,
        latch_substeps: substeps / 4,
        ..PlantConfig::puma560_voltage(Vector3::new(0.1, 0.9, -0.6))
    }
}

/// The joint angles after each of `ticks` ticks under `command(k)`.
fn path(mut plant: Plant, ticks: usize, command: impl Fn(usize) -> Vector3) -> Vec<Vector3> {
    (0..ticks).map(|k| plant.tick(&command(k)).unwrap().q).collect()
}

fn max_difference(a: &[Vector3], b: &[Vector3]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max)
}

#[test]
fn the_brake_holds_the_pose_the_plant_last_reported() {
    // The step of the tick before has already reached the next latch; engaging the brake must
    // discard it and hold the arm where the sample said it was.
    // No end stops: a tick that reaches one is split at the latch, with no step ahead.
    let mut plant =
        Plant::new(PlantConfig { end_stops: [false; 3], ..config(Integrator::Tsit5, 4) }).unwrap();
    // Every joint moving, well out of the Coulomb smoothing (where a step might be split).
    let drive = Vector3::new(8.0, -8.0, 6.0);
    for _ in 0..100 {
        plant.tick(&drive).unwrap();
    }
    let reported = plant.sample().q;
    assert!(plant.sample().qd.abs().min() > 0.3, "every joint must be moving: {}", plant.sample().qd);
    plant.set_brake([true; 3]);
    for k in 0..5 {
        assert_eq!(plant.tick(&drive).unwrap().q, reported, "tick {k} after the brake");
    }
}

#[test]
fn a_push_acts_from_the_tick_edge_it_starts_on() {
    // A joint torque from 0.1 s to 0.2 s (tick edges): the latch-to-latch step straddles both
    // edges, and must split there, as RK4 does, for the push to start and end on time. Started
    // a latch late (250 us), the path differs by 2.5e-5 rad (measured with the check removed).
    let push = Disturbance {
        kind: DisturbanceKind::JointTorque,
        amplitude: [20.0, -30.0, 10.0],
        start_s: 0.1,
        end_s: 0.2,
    };
    let pushed = |integrator, substeps| {
        let mut c = config(integrator, substeps);
        c.add_disturbance(push).unwrap();
        Plant::new(c).unwrap()
    };
    let command = |k: usize| Vector3::new(3.0 * (0.05 * k as f64).sin(), 2.0, -1.0);
    let tsit5 = path(pushed(Integrator::Tsit5, 4), 300, command);
    let reference = path(pushed(Integrator::Rk4, 64), 300, command);
    let d = max_difference(&tsit5, &reference);
    assert!(d < 1e-9, "{d:e} rad from RK4 at 64 sub-steps");
    let unpushed = path(Plant::new(config(Integrator::Tsit5, 4)).unwrap(), 300, command);
    assert!(max_difference(&unpushed, &reference) > 1e-3, "the push must show");
}

#[test]
fn torque_drives_take_the_same_step() {
    // With ideal torque drives the command enters the arm's rates too: the first stage is
    // evaluated afresh, and the path is RK4's within the integration error.
    let torque = |integrator, substeps| {
        Plant::new(PlantConfig { actuation: plant::EffortKind::Torque, ..config(integrator, substeps) })
            .unwrap()
    };
    let command = |k: usize| Vector3::new(20.0 * (0.02 * k as f64).sin(), 40.0, 10.0);
    let d = max_difference(
        &path(torque(Integrator::Tsit5, 4), 500, command),
        &path(torque(Integrator::Rk4, 64), 500, command),
    );
    assert!(d < 1e-9, "{d:e} rad from RK4 at 64 sub-steps");
}
