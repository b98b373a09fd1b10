//! The host-loop example (`afc/examples/host_loop.rs`), built by `cargo test` with the other
//! examples, run for 2 s of real time: it prints its figures, and every cycle happened.

use std::path::Path;
use std::process::Command;

#[test]
fn the_host_loop_example_runs_in_real_time_and_prints_its_figures() {
    let exe = std::env::current_exe().unwrap();
    let profile = exe.parent().and_then(Path::parent).expect("target/<profile>/deps/<test>");
    let example = profile.join("examples/host_loop");
    assert!(example.exists(), "{} is not built (cargo test builds the examples)", example.display());
    let out = Command::new(&example).args(["--duration", "2"]).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "host_loop failed: {}", String::from_utf8_lossy(&out.stderr));
    eprintln!("{stdout}");
    assert!(stdout.contains("cycles 2000,"), "{stdout}");
    assert!(stdout.contains("held outputs 0"), "every step computed: {stdout}");
    for figure in ["task error: rms", "wake-up latency (us): p50", "controller step (us): p50"] {
        assert!(stdout.contains(figure), "no `{figure}` in: {stdout}");
    }
    let bad = Command::new(&example).args(["--duration", "-1"]).output().unwrap();
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("usage: host_loop"));
}
