//! The drives' output latch: a tick integrates up to the latch with the command in force and
//! from the latch with the new one.

use kinematics::Vector3;
use plant::{Integrator, Plant, PlantConfig, PlantError};

/// RK4 at 4 sub-steps, where every latch falls on the same grid of steps: moving it changes
/// nothing but when the command changes, to the bit.
fn plant(latch_substeps: u32) -> Plant {
    plant_with(Integrator::Rk4, latch_substeps)
}

fn plant_with(integrator: Integrator, latch_substeps: u32) -> Plant {
    let mut config = PlantConfig::puma560_voltage(Vector3::new(0.3, 0.9, -0.4));
    config.latch_substeps = latch_substeps;
    config.integrator = integrator;
    Plant::new(config).unwrap()
}

/// Ten ticks of alternating commands; the state after each.
fn run(latch_substeps: u32, commands: &[Vector3]) -> Vec<Vector3> {
    let mut p = plant(latch_substeps);
    commands.iter().map(|u| p.tick(u).unwrap().q).collect()
}

#[test]
fn every_integrator_is_named_as_a_scenario_names_it() {
    for integrator in [Integrator::Rk4, Integrator::Rk4Dp5, Integrator::Rk4Rk6, Integrator::Tsit5] {
        let named: Integrator = serde_json::from_str(&format!("\"{}\"", integrator.name())).unwrap();
        assert_eq!(named, integrator);
    }
}

#[test]
fn a_split_scheme_places_the_latch_as_rk4_does() {
    // The split schemes end a step on the latch wherever it is, and the latch-to-latch one
    // starts its steps there: they follow RK4's path at every latch, within their integration
    // error, and a latch moved changes their path.
    let u = commands();
    for integrator in [Integrator::Rk4Dp5, Integrator::Rk4Rk6, Integrator::Tsit5] {
        for latch in 0..=4 {
            let mut p = plant_with(integrator, latch);
            let split: Vec<Vector3> = u.iter().map(|c| p.tick(c).unwrap().q).collect();
            let rk4 = run(latch, &u);
            for (k, (a, b)) in split.iter().zip(&rk4).enumerate() {
                let d = (a - b).norm();
                assert!(d < 1e-8, "{integrator:?}, latch {latch}, tick {k}: {d:e} rad from RK4");
            }
        }
        let (mut early, mut late) = (plant_with(integrator, 1), plant_with(integrator, 3));
        let (a, b) = (early.tick(&u[0]).unwrap().q, late.tick(&u[0]).unwrap().q);
        assert!((a - b).norm() > 1e-7, "{integrator:?}: the latch's place must show");
    }
}

fn commands() -> Vec<Vector3> {
    (0..10)
        .map(|k| Vector3::new(8.0 * (k as f64).sin(), -6.0 + k as f64, 3.0 * (0.5 * k as f64).cos()))
        .collect()
}

#[test]
fn when_the_command_does_not_change_the_latch_changes_nothing() {
    // The arm falls under gravity with the drives at 0 V: held and new commands are the same.
    let zeros = vec![Vector3::zeros(); 10];
    let ideal = run(0, &zeros);
    for latch in 1..=4 {
        assert_eq!(run(latch, &zeros), ideal, "latch {latch}");
    }
}

#[test]
fn a_latch_at_the_end_of_the_tick_applies_each_command_one_period_later() {
    // L = T: tick k runs on command k-1 throughout; the same as L = 0 fed the commands one late.
    let u = commands();
    let late: Vec<Vector3> = std::iter::once(Vector3::zeros()).chain(u[..9].iter().copied()).collect();
    assert_eq!(run(4, &u), run(0, &late));
}

#[test]
fn a_latch_inside_the_tick_lies_between_no_dead_time_and_a_whole_period() {
    let u = commands();
    let (ideal, one, whole) = (run(0, &u), run(1, &u), run(4, &u));
    for k in 1..10 {
        let d_one = (one[k] - ideal[k]).norm();
        let d_whole = (whole[k] - ideal[k]).norm();
        assert!(d_one > 0.0, "tick {k}: a 1-sub-step latch must differ from none");
        assert!(
            d_one < d_whole,
            "tick {k}: 1 sub-step of dead time ({d_one:e}) vs a whole period ({d_whole:e})"
        );
    }
}

#[test]
fn the_sample_reports_the_command_latched_in_the_tick() {
    let mut p = plant(1);
    p.tick(&Vector3::new(10.0, 0.0, 0.0)).unwrap();
    let s = p.tick(&Vector3::new(60.0, -2.0, 1.0)).unwrap();
    // Saturated at the 40 V limit, and flagged.
    assert_eq!(s.applied_effort, Vector3::new(40.0, -2.0, 1.0));
    assert_eq!(s.saturated, [true, false, false]);
}

#[test]
fn a_latch_beyond_the_tick_is_refused_naming_the_key() {
    let mut config = PlantConfig::puma560_voltage(Vector3::zeros());
    config.latch_substeps = 5;
    match Plant::new(config) {
        Err(PlantError::Config { key, .. }) => assert_eq!(key, "latch_substeps"),
        other => panic!("expected a config error, got {other:?}"),
    }
}
