//! The C example, compiled with `cc` against the generated header and `libafc.a` by the
//! README's command line, run, and checked: its figures equal the simulator's to the last bit.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// `target/<profile>`, next to this test's executable.
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable");
    exe.parent().and_then(Path::parent).expect("target/<profile>/deps/<test>").to_path_buf()
}

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The closed-loop example, compiled once for all the tests of this file.
fn closed_loop() -> &'static Path {
    static PROGRAM: OnceLock<PathBuf> = OnceLock::new();
    PROGRAM.get_or_init(|| compile("closed_loop"))
}

/// Builds `libafc.a` (a no-op when fresh) and compiles `examples/c/<name>.c` against it.
fn compile(name: &str) -> PathBuf {
    let profile = profile_dir();
    let release = profile.file_name().is_some_and(|n| n == "release");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut build = Command::new(cargo);
    build.args(["build", "-p", "afc-ffi"]).current_dir(repo_root());
    if release {
        build.arg("--release");
    }
    assert!(build.status().expect("cargo runs").success(), "cargo build -p afc-ffi failed");
    let library = profile.join("libafc.a");
    assert!(library.exists(), "{} was not built", library.display());
    let out = profile.join(format!("{name}-example"));
    // The README's line: cc -O2 examples/c/closed_loop.c -Iafc/ffi/include target/release/libafc.a -lm -lpthread -ldl -o closed_loop
    let status = Command::new("cc")
        .args(["-O2", "-Wall", "-Wextra", "-Werror"])
        .arg(format!("examples/c/{name}.c"))
        .args(["-Iafc/ffi/include"])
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
    assert_eq!(c["steps"], 10000);

    let scenario = sim::Scenario::load("D", &[]).unwrap();
    let summary = sim::run(&scenario, None, |_| {}).unwrap().summary;
    let sim = summary.task_error_m.expect("D is in task space");
    let bits = |key: &str| c["task_error_m"][key].as_f64().expect("a number").to_bits();
    assert_eq!(bits("rms"), sim.rms.to_bits(), "rms: C {} vs sim {}", c["task_error_m"]["rms"], sim.rms);
    assert_eq!(bits("max"), sim.max.to_bits(), "max");
    assert_eq!(bits("steady_max"), sim.steady_max.to_bits(), "steady_max");
    assert!(sim.steady_max < 1e-4, "and it is the paper's result: {} m", sim.steady_max);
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
