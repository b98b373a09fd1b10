//! Scenario files: every built-in one loads, and bad ones are rejected with the key named.

use scenario::Scenario;

const GOOD: &str = include_str!("../../scenarios/D.toml");

fn error(text: &str) -> String {
    Scenario::parse("bad.toml", text, &[]).unwrap_err().to_string()
}

#[test]
fn every_built_in_scenario_loads() {
    for (name, _, _) in scenario::BUILT_IN {
        let s = Scenario::load(name, &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s.name, name);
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
        (GOOD.replace("substeps = 4", "substeps = 0"), "plant.substeps"),
        (GOOD.replace("v_max_volts = 40.0", "v_max_volts = 0.0"), "plant.v_max_volts"),
        (GOOD.replace("dh_factors = [1.5, 1.5, 1.5, 1.5]", "dh_factors = [1.5, 1.5, 1.5]"), "dh_factors"),
        (GOOD.replace("law = \"improved\"", "law = \"joint\""), "controller.law"),
        (GOOD.replace("[plant]", "[plant]\ncolour = 1"), "colour"),
        (GOOD.replace("name = \"D\"", "name = "), "bad.toml"),
    ];
    for (text, key) in cases {
        let e = error(&text);
        assert!(e.contains(key) && e.starts_with("bad.toml"), "expected `{key}` in: {e}");
    }
}

#[test]
fn overrides_apply_and_bad_ones_are_named() {
    let s = Scenario::load("D", &["controller.gamma=30".into(), "controller.reading=model".into()]).unwrap();
    assert_eq!(s.controller.gamma, 30.0);
    assert_eq!(s.controller.reading, scenario::ReadingSpec::Model);
    let e = Scenario::load("D", &["controller.gama=30".into()]).unwrap_err().to_string();
    assert!(e.contains("gama"), "{e}");
    let e = Scenario::load("D", &["controller.gamma=-3".into()]).unwrap_err().to_string();
    assert!(e.contains("controller.gamma"), "{e}");
    let e = Scenario::load("D", &["gamma".into()]).unwrap_err().to_string();
    assert!(e.contains("key=value"), "{e}");
}

#[test]
fn an_unknown_scenario_is_named() {
    let e = Scenario::load("Z", &[]).unwrap_err().to_string();
    assert!(e.contains("unknown scenario `Z`"), "{e}");
}
