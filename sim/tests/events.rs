//! Scheduled live changes (`[[events]]`): made before the first period whose sample is at or
//! after their time, with the learned state kept, and listed in the summary at their cycle.

use sim::{Scenario, run};

const D: &str = include_str!("../../scenarios/D.toml");

fn with_events(events: &str, overrides: &[&str]) -> Scenario {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scenario::parse("D-events.toml", &format!("{D}\n{events}"), &overrides).unwrap()
}

#[test]
fn a_change_scheduled_at_zero_is_the_configuration_from_the_start_to_the_bit() {
    let set = "q = [[100000.0, 0.0], [0.0, 80.0]], adapt = [true, true, false]";
    let scheduled = run(
        &with_events(&format!("[[events]]\nat_s = 0.0\nset = {{ gamma = 40.0, {set} }}"), &[]),
        Some(2.0),
        |_| {},
    )
    .unwrap();
    let configured = run(
        &with_events(
            "",
            &[
                "controller.gamma=40.0",
                "controller.q=[[100000.0, 0.0], [0.0, 80.0]]",
                "controller.adapt=[true, true, false]",
            ],
        ),
        Some(2.0),
        |_| {},
    )
    .unwrap();
    assert!(scheduled.trace == configured.trace, "the scheduled change's run differs");
    let changes = &scheduled.summary.parameter_changes;
    assert_eq!((changes.len(), changes[0].cycle, changes[0].t_s), (1, 0, 0.0));
    assert!(configured.summary.parameter_changes.is_empty());
}

#[test]
fn a_change_mid_run_takes_effect_at_its_cycle_and_keeps_what_was_learned() {
    let plain = run(&with_events("", &[]), Some(4.0), |_| {}).unwrap();
    let events = "[[events]]\nat_s = 2.0\nset = { gamma = 60.0 }\n[[events]]\nat_s = 3.0\nset = { adapt = [false, false, false] }";
    let changed = run(&with_events(events, &[]), Some(4.0), |_| {}).unwrap();
    let first_at = |at: f64| plain.trace.iter().position(|r| r.t >= at).unwrap();
    let (k2, k3) = (first_at(2.0), first_at(3.0));
    let changes = &changed.summary.parameter_changes;
    assert_eq!(
        changes.iter().map(|c| (c.cycle as usize, c.t_s)).collect::<Vec<_>>(),
        [(k2, plain.trace[k2].t), (k3, plain.trace[k3].t)]
    );
    assert_eq!((changes[0].set.gamma, changes[1].set.adapt), (Some(60.0), Some([false; 3])));
    // Before the change the runs are one; in its period the effort is still from the centres
    // before it, and the centres (a row's are those after its step) moved with the new gamma.
    assert!(plain.trace[..k2] == changed.trace[..k2], "the runs part before the change");
    assert_eq!(plain.trace[k2].command, changed.trace[k2].command);
    assert_ne!(plain.trace[k2].theta, changed.trace[k2].theta);
    // From the adaptation's switching off, the centres stand still.
    let frozen = changed.trace[k3 - 1].theta;
    assert!(changed.trace[k3..].iter().all(|r| r.theta == frozen), "the centres moved after adapt = false");
    assert_ne!(changed.trace[k3 - 1].theta, changed.trace[k3 - 2].theta);
    // The summary keeps the configured start values.
    assert_eq!(changed.summary.gamma, plain.summary.gamma);
}

#[test]
fn a_change_the_controller_refuses_stops_the_run_naming_it() {
    // A host that builds the events itself skips the file's checks: the controller's own
    // check stops the run there, with the reason, instead of running on wrong values.
    let mut s = with_events("", &[]);
    s.events.push(scenario::ScheduledChange {
        at_s: 1.0,
        change: afc::Change { gamma: Some(-1.0), ..Default::default() },
    });
    let r = run(&s, Some(2.0), |_| {}).unwrap();
    let error = r.summary.plant_error.as_deref().unwrap_or_default();
    assert!(error.contains("t = 1 s") && error.contains("gamma"), "{error}");
    assert!(!r.summary.stable);
    assert!((r.summary.simulated_s - 1.0).abs() < 1e-9, "stopped at {} s", r.summary.simulated_s);
    assert!(r.summary.parameter_changes.is_empty());
}

#[test]
fn the_shipped_gamma_step_scenario_makes_its_change_at_5_s() {
    let s =
        Scenario::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/D-gamma-step.toml"), &[]).unwrap();
    let d = Scenario::load("D", &[]).unwrap();
    // D itself but for the name, the description and the event.
    assert_eq!((s.controller, s.plant.clone(), s.reference), (d.controller, d.plant.clone(), d.reference));
    let r = run(&s, Some(6.0), |_| {}).unwrap();
    let c = &r.summary.parameter_changes;
    assert_eq!((c.len(), c[0].cycle, c[0].t_s, c[0].set.gamma), (1, 5000, 5.0, Some(80.0)));
}
