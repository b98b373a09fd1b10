//! What the tests that build C and C++ programs share: where the repository is, and the check
//! that a program's figures are `puma-sim run D`'s to the bit.

use std::path::{Path, PathBuf};

pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `target/<profile>`, next to the running test's executable.
pub fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable");
    exe.parent().and_then(Path::parent).expect("target/<profile>/deps/<test>").to_path_buf()
}

/// Asserts that a program's JSON line (`task_error_m`: rms, max, steady_max) equals the
/// simulator's summary of scenario D to the last bit, and that it is the paper's result.
pub fn assert_equals_puma_sim_d(program: &str, json: &serde_json::Value) {
    assert_eq!(json["steps"], 10000, "{program}: {json}");
    let scenario = sim::Scenario::load("D", &[]).unwrap();
    let summary = sim::run(&scenario, None, |_| {}).unwrap().summary;
    let sim = summary.task_error_m.expect("D is in task space");
    let value = |key: &str| {
        json["task_error_m"][key].as_f64().unwrap_or_else(|| panic!("{program}: no {key} in {json}"))
    };
    for (key, expected) in [("rms", sim.rms), ("max", sim.max), ("steady_max", sim.steady_max)] {
        let got = value(key);
        assert_eq!(
            got.to_bits(),
            expected.to_bits(),
            "{program}: {key} {got} against the simulator's {expected}"
        );
    }
    assert!(sim.steady_max < 1e-4, "and it is the paper's result: {} m", sim.steady_max);
}
