//! What the tests share: where the repository is, the check that a program's figures are
//! `puma-sim run D`'s to the bit, and the ABI's last error and presets from Rust.
// Each test file uses its part.
#![allow(dead_code)]

use afc_capi::afc_status::AFC_STATUS_OK;
use afc_capi::{afc_config, afc_config_preset, afc_last_error, afc_preset};
use std::ffi::CStr;
use std::path::{Path, PathBuf};

/// The message of the last failing call on this thread.
pub fn last_error() -> String {
    // SAFETY: afc_last_error returns a NUL-terminated string.
    unsafe { CStr::from_ptr(afc_last_error()) }.to_string_lossy().into_owned()
}

/// A preset of the paper's runs, through the ABI.
pub fn preset(p: afc_preset) -> afc_config {
    let mut c = std::mem::MaybeUninit::uninit();
    // SAFETY: a valid out pointer.
    assert_eq!(unsafe { afc_config_preset(p as u32, c.as_mut_ptr()) }, AFC_STATUS_OK);
    // SAFETY: filled above.
    unsafe { c.assume_init() }
}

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
