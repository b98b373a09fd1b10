//! The C example, compiled with `cc` against the source tree's header and the library built
//! with all its parts (`libafc_capi.a`), run, and checked: its figures equal the simulator's to
//! the last bit. (`tests/install.rs` builds it against the installed library, through
//! pkg-config.)

mod common;

use common::{assert_equals_puma_sim_d, profile_dir, repo_root};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The defines of a library built with `--features full`.
const FEATURES: [&str; 3] = ["-DAFC_FEATURE_SCENARIO", "-DAFC_FEATURE_EMULATOR", "-DAFC_FEATURE_WIRE"];

/// The closed-loop example, compiled once for all the tests of this file.
fn closed_loop() -> &'static Path {
    static PROGRAM: OnceLock<PathBuf> = OnceLock::new();
    PROGRAM.get_or_init(|| compile("closed_loop"))
}

/// Builds the library with all its parts (a no-op when fresh) and compiles `examples/c/<name>.c`
/// against it.
fn compile(name: &str) -> PathBuf {
    let profile = profile_dir();
    let release = profile.file_name().is_some_and(|n| n == "release");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut build = Command::new(cargo);
    build.args(["build", "-p", "afc-capi", "--features", "full"]).current_dir(repo_root());
    if release {
        build.arg("--release");
    }
    assert!(build.status().expect("cargo runs").success(), "cargo build -p afc-capi --features full failed");
    let library = profile.join("libafc_capi.a");
    assert!(library.exists(), "{} was not built", library.display());
    let out = profile.join(format!("{name}-example"));
    // The source tree's header: the parts the library holds are defined here (an installed
    // library's afc_features.h defines them).
    let status = Command::new("cc")
        .args(["-O2", "-Wall", "-Wextra", "-Werror"])
        .arg(format!("examples/c/{name}.c"))
        .args(FEATURES)
        .args(["-Icapi/include"])
        .arg(&library)
        .args(["-lm", "-lpthread", "-ldl", "-o"])
        .arg(&out)
        .current_dir(repo_root())
        .status()
        .expect("cc runs (a C compiler is needed)");
    assert!(status.success(), "cc failed on examples/c/{name}.c");
    out
}

#[test]
fn the_c_closed_loop_equals_the_simulator_to_the_last_bit() {
    let out = Command::new(closed_loop()).output().expect("closed_loop runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "closed_loop failed: {stderr}");
    eprintln!("{}", stderr.trim());
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert_eq!(stdout.lines().count(), 1, "one JSON line: {stdout}");
    let c: serde_json::Value = serde_json::from_str(&stdout).expect("JSON");
    assert_eq!(c["scenario"], "D");
    assert_equals_puma_sim_d("closed_loop", &c);
}

#[test]
fn the_c_closed_loop_learns_the_arm_s_lengths_as_the_simulator_does() {
    let file = repo_root().join("scenarios/D-estimator.toml");
    let out = Command::new(closed_loop()).arg(&file).output().expect("closed_loop runs");
    assert!(out.status.success(), "closed_loop failed: {}", String::from_utf8_lossy(&out.stderr));
    let c: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON line");
    let factors: Vec<f64> = c["factors"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    // From the 1.5x model to the true arm: every factor within 1 % after 10 s.
    assert!(factors.iter().all(|f| (f - 1.0).abs() < 0.01), "factors {factors:?}");
    let scenario = sim::Scenario::load(file.to_str().unwrap(), &[]).unwrap();
    let summary = sim::run(&scenario, None, |_| {}).unwrap().summary;
    let learned = summary.estimation.expect("the scenario has an estimator").factors_final;
    assert_eq!(factors, learned.to_vec(), "the same estimate as the simulator's, to the bit");
    let steady = c["task_error_m"]["steady_max"].as_f64().unwrap();
    assert_eq!(steady.to_bits(), summary.task_error_m.unwrap().steady_max.to_bits());
    assert!(steady < 1e-4, "and it tracks: {steady} m");
}

#[test]
fn the_c_example_names_a_bad_argument() {
    let out = Command::new(closed_loop()).arg("Z").output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("usage: closed_loop"));
}
