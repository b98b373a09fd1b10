//! Scenario files: every built-in one loads, and bad ones are rejected with the file and the
//! key named, whichever component owns the key.

use plant::PlantConfig;

/// The whole file, the plant's section checked by the plant.
type Scenario = scenario::Scenario<PlantConfig>;
/// The file as the controller reads it: the plant's section reduced to its unit.
type ControllerView = scenario::Scenario<scenario::DriveView>;

const GOOD: &str = include_str!("../../scenarios/D.toml");

fn error(text: &str) -> String {
    Scenario::parse("bad.toml", text, &[]).unwrap_err().to_string()
}

#[test]
fn every_built_in_scenario_loads_in_both_views() {
    for (name, _, _) in scenario::BUILT_IN {
        let s = Scenario::load(name, &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s.name, name);
        assert_eq!(s.plant.q0, s.q0, "the plant starts where the scenario says");
        let c = ControllerView::load(name, &[]).unwrap();
        assert_eq!((c.controller, c.reference, c.q0), (s.controller, s.reference, s.q0));
        let unit = if s.plant.actuation == plant::EffortKind::Voltage {
            scenario::Actuation::Voltage
        } else {
            scenario::Actuation::Torque
        };
        assert_eq!(c.plant.actuation, unit);
        // The controller clamps its effort at exactly the drives' limit, to the bit: a drive at
        // the controller's clamp then reports itself saturated (plant::Actuator::saturate).
        let drives = s.plant.actuators().map(|a| a.limit());
        let clamp = s.controller.effort_limit.unwrap_or_else(|| panic!("{name}: no effort limit"));
        for j in 0..3 {
            assert_eq!(clamp[j], drives[j], "{name}: joint {} {clamp:?} {drives:?}", j + 1);
        }
    }
}

#[test]
fn a_reference_is_checked_over_its_whole_path() {
    // D's circle 1.6 times as fast stays inside every speed limit; 1.75 times as fast, the
    // waist passes its 5.32 rad/s from the first period on (the paper's phase starts at full
    // speed).
    assert!(Scenario::load("D", &["reference.rate_rad_s=5.0".into()]).is_ok());
    let e = Scenario::load("D", &["reference.rate_rad_s=5.5".into()]).unwrap_err().to_string();
    assert!(e.contains("t = 0.001 s: joint 1 at 5.500 rad/s, beyond its speed limit 5.324 rad/s"), "{e}");
    // A slow circle whose start is reachable but which passes the edge of the workspace
    // (the arm stretched straight, where the joint speeds it needs grow without bound):
    // refused at the time it gets there, naming the joint.
    let far =
        ["reference.center_m=[0.4, 0.0, 0.4013]", "reference.radius_m=0.45", "reference.rate_rad_s=0.5"];
    let e = Scenario::load("D", &far.map(String::from)).unwrap_err().to_string();
    assert!(e.contains("the reference at t = 1.498 s: joint 2"), "{e}");
    // A joint reference beyond a narrowed soft limit, at the time it crosses it.
    let e = Scenario::load("A", &["plant.limits.q_rad=[[-2.0, 0.3], [-0.6, 3.0], [-3.0, 0.6]]".into()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("t = 1.411 s: joint 1 at 0.3002 rad, outside its soft limits [-2.0000, 0.3000] rad"),
        "{e}"
    );
    // The controller's view does not know the limits, and the plant's refuses: the trio does
    // not start.
    assert!(ControllerView::load("D", &["reference.rate_rad_s=5.5".into()]).is_ok());
}

#[test]
fn limits_may_only_narrow_the_arm_s() {
    for (set, named) in [
        ("plant.limits.qd_rad_s=[6.0, 1.0, 1.0]", "limits.qd_rad_s (joint 1)"),
        ("plant.limits.qd_rad_s=[1.0, 0.0, 1.0]", "limits.qd_rad_s (joint 2)"),
        ("plant.limits.q_rad=[[-2.7, 2.7], [-1.0, 3.0], [-3.0, 0.6]]", "limits.q_rad (joint 2)"),
        ("plant.limits.q_rad=[[-2.7, 2.7], [3.0, 1.0], [-3.0, 0.6]]", "limits.q_rad (joint 2)"),
    ] {
        let e = Scenario::load("D", &[set.into()]).unwrap_err().to_string();
        assert!(e.contains(named), "{set}: {e}");
    }
}

#[test]
fn unknown_keys_wrong_types_and_bad_values_are_named() {
    let cases = [
        (GOOD.replace("gamma = 20.0", "gama = 20.0"), "gama"),
        (GOOD.replace("gamma = 20.0", "gamma = \"fast\""), "gamma"),
        (GOOD.replace("gamma = 20.0", "gamma = -1.0"), "controller.gamma"),
        (GOOD.replace("k1 = 20.0", "k1 = nan"), "controller.k1"),
        (GOOD.replace("q = [[200000.0, 0.0], [0.0, 50.0]]", "q = [[1.0, 2.0], [2.0, 1.0]]"), "controller.q"),
        (GOOD.replace("radius_m = 0.203", "radius_m = 2.0"), "reference"),
        (GOOD.replace("radius_m = 0.203", "radius_m = -0.2"), "reference.radius_m"),
        (GOOD.replace("substeps = 4", "substeps = 0"), "plant.substeps"),
        (GOOD.replace("v_max_volts = 40.0", "v_max_volts = 0.0"), "plant.motor.v_max_volts"),
        (GOOD.replace("dh_factors = [1.5, 1.5, 1.5, 1.5]", "dh_factors = [1.5, 1.5, 1.5]"), "dh_factors"),
        (
            GOOD.replace("dh_factors = [1.5, 1.5, 1.5, 1.5]", "dh_factors = [1.5, 1.5, 1.5, 11]"),
            "controller.dh_factors",
        ),
        (GOOD.replace("law = \"improved\"", "law = \"joint\""), "controller.law"),
        (GOOD.replace("[plant]", "[plant]\ncolour = 1"), "colour"),
        (GOOD.replace("start_branch = \"left_up\"", ""), "start_branch"),
        (GOOD.replace("name = \"D\"", "name = "), "bad.toml"),
    ];
    for (text, key) in cases {
        let e = error(&text);
        assert!(e.contains(key) && e.starts_with("bad.toml"), "expected `{key}` in: {e}");
    }
}

/// The line (from 1) of the first line of `text` that starts with `prefix`.
fn line_starting(text: &str, prefix: &str) -> usize {
    text.lines().position(|l| l.trim_start().starts_with(prefix)).expect("the line is in the text") + 1
}

#[test]
fn a_value_out_of_range_is_named_with_its_line() {
    for (from, to, key) in [
        ("gamma = 20.0", "gamma = -1.0", "controller.gamma"),
        ("substeps = 4", "substeps = 0", "plant.substeps"),
        ("v_max_volts = 40.0", "v_max_volts = 0.0", "plant.motor.v_max_volts"),
        ("radius_m = 0.203", "radius_m = -0.2", "reference.radius_m"),
    ] {
        let text = GOOD.replace(from, to);
        let line = line_starting(&text, to);
        let e = error(&text);
        assert!(
            e.starts_with(&format!("bad.toml:{line}: `{key}`")),
            "expected bad.toml:{line}: `{key}` in: {e}"
        );
        assert_eq!(scenario::line_of(&text, key), Some(line));
    }
    // Set by an override, the key is not on a line of the file: the file alone is named.
    let e = Scenario::load("D", &["controller.gamma=-3".into()]).unwrap_err().to_string();
    assert!(e.starts_with("scenarios/D.toml: `controller.gamma` = -3"), "{e}");
    // A key the file does not write has no line.
    assert_eq!(scenario::line_of(GOOD, "controller.sigma"), None);
    assert_eq!(scenario::line_of("not toml [", "controller.gamma"), None);
}

#[test]
fn overrides_apply_and_bad_ones_are_named() {
    let s = Scenario::load("D", &["controller.gamma=30".into(), "controller.reading=model".into()]).unwrap();
    assert_eq!(s.controller.gamma, 30.0);
    assert_eq!(s.controller.reading, afc::Reading::Model);
    // An optional key the file leaves out can be set too: the schema decides, not a list.
    let s = Scenario::load("D", &["controller.sigma=0.5".into(), "plant.motor.inductance_h=0.001".into()])
        .unwrap();
    assert_eq!((s.controller.sigma, s.plant.motor.inductance_h), (0.5, 0.001));
    let e = Scenario::load("D", &["controller.gama=30".into()]).unwrap_err().to_string();
    assert!(e.contains("gama"), "{e}");
    let e = Scenario::load("D", &["controller.gamma=-3".into()]).unwrap_err().to_string();
    assert!(e.contains("controller.gamma"), "{e}");
    let e = Scenario::load("D", &["gamma".into()]).unwrap_err().to_string();
    assert!(e.contains("key=value"), "{e}");
    let e = Scenario::load("D", &["controler.gamma=3".into()]).unwrap_err().to_string();
    assert!(e.contains("no table `controler`"), "{e}");
}

#[test]
fn the_kinematic_estimator_is_a_sub_table_and_refused_where_it_cannot_work() {
    let estimator = Scenario::load("D", &["controller.estimator.kind=rls".into()]).unwrap();
    assert_eq!(estimator.controller.estimator.kind, afc::EstimatorKind::Rls);
    assert_eq!(Scenario::load("D", &[]).unwrap().controller.estimator.kind, afc::EstimatorKind::Off);
    let file = Scenario::load("scenarios/D-estimator.toml", &[]);
    let file = file.or_else(|_| Scenario::load("../scenarios/D-estimator.toml", &[])).unwrap();
    assert_eq!((file.controller.estimator, file.name.as_str()), (afc::EstimatorConfig::RLS, "D-estimator"));
    // Under the model reading no X is measured: refused, naming the key and why.
    let e = Scenario::load("D", &["controller.estimator.kind=rls".into(), "controller.reading=model".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("`controller.estimator.kind` = rls") && e.contains("model reading"), "{e}");
    let e = Scenario::load(
        "D",
        &["controller.estimator.kind=rls".into(), "controller.estimator.prior_sd=0".into()],
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("controller.estimator.prior_sd"), "{e}");
    let e = Scenario::load("D", &["controller.estimator.kinds=rls".into()]).unwrap_err().to_string();
    assert!(e.contains("kinds"), "{e}");
}

#[test]
fn an_unknown_scenario_is_named() {
    let e = Scenario::load("Z", &[]).unwrap_err().to_string();
    assert!(e.contains("unknown scenario `Z`"), "{e}");
}

#[test]
fn scheduled_changes_are_read_in_order_and_checked_on_the_configuration_before_them() {
    let with = |events: &str| format!("{GOOD}\n{events}");
    let text = with(
        "[[events]]\nat_s = 2.0\nset = { gamma = 40.0 }\n\n[[events]]\nat_s = 5.0\nset = { q = [[1000.0, 0.0], [0.0, 5.0]], adapt = [true, false, true] }\n",
    );
    let s = Scenario::parse("d.toml", &text, &[]).unwrap();
    assert_eq!(s.events.len(), 2);
    assert_eq!((s.events[0].at_s, s.events[0].change.gamma, s.events[0].change.q), (2.0, Some(40.0), None));
    assert_eq!(s.events[1].change.adapt, Some([true, false, true]));
    // The controller's view reads the same events.
    assert_eq!(ControllerView::parse("d.toml", &text, &[]).unwrap().events, s.events);
    assert!(Scenario::parse("d.toml", GOOD, &[]).unwrap().events.is_empty());

    let refused = |events: &str| Scenario::parse("bad.toml", &with(events), &[]).unwrap_err().to_string();
    // A setting that gives the learned state its meaning is refused, naming why.
    let e = refused("[[events]]\nat_s = 1.0\nset = { a_rad = 0.5 }");
    assert!(
        e.contains("events[0].set.a_rad") && e.contains("cannot change while the controller runs"),
        "{e}"
    );
    assert!(e.contains("partition"), "{e}");
    for (events, key) in [
        ("[[events]]\nat_s = 1.0\nset = { gama = 40.0 }", "gama"),
        ("[[events]]\nat_s = 1.0\nset = { gamma = -1.0 }", "events[0].set.gamma"),
        ("[[events]]\nat_s = 1.0\nset = { q = [[1.0, 2.0], [2.0, 1.0]] }", "events[0].set.q"),
        ("[[events]]\nat_s = 1.0\nset = {}", "sets nothing"),
        ("[[events]]\nat_s = 11.0\nset = { gamma = 1.0 }", "events[0].at_s"),
        ("[[events]]\nat_s = nan\nset = { gamma = 1.0 }", "events[0].at_s"),
        (
            "[[events]]\nat_s = 3.0\nset = { gamma = 1.0 }\n[[events]]\nat_s = 2.0\nset = { gamma = 2.0 }",
            "events[1].at_s",
        ),
        ("[[events]]\nset = { gamma = 1.0 }", "at_s"),
        ("[[events]]\nat_s = 1.0\nset = { gamma = 1.0 }\nwhen = 2", "when"),
    ] {
        let e = refused(events);
        assert!(e.contains(key) && e.starts_with("bad.toml"), "expected `{key}` in: {e}");
    }
}
