//! The controller node's command line: its help, and configuration errors named before any
//! port is opened. (Also what makes `cargo test` build `puma-controller` before the system
//! tests, which start it.)

use std::process::Command;

fn run(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_puma-controller")).args(args).output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr),
    )
}

#[test]
fn help_names_every_option() {
    let (ok, text) = run(&["run", "--help"]);
    assert!(ok);
    for option in [
        "--scenario",
        "--ns",
        "--lockstep",
        "--duration",
        "--offset-us",
        "--state-timeout-ms",
        "--wake",
        "--pm-qos",
        "--set",
    ] {
        assert!(text.contains(option), "--help lacks {option}:\n{text}");
    }
}

#[test]
fn configuration_errors_name_the_file_and_the_key() {
    let (ok, text) =
        run(&["run", "--scenario", "D", "--set", "controller.gamma=-2", "--ns", "cli-never-opened"]);
    assert!(!ok);
    assert!(text.contains("scenarios/D.toml") && text.contains("controller.gamma"), "{text}");
    let (ok, text) = run(&["run", "--scenario", "D", "--set", "controller.max_dt_s=0.0001"]);
    assert!(!ok && text.contains("controller.max_dt_s"), "{text}");
    let (ok, text) = run(&["run", "--offset-us", "1000"]);
    assert!(!ok && text.contains("--offset-us 1000"), "{text}");
    let (ok, text) = run(&["run", "--scenario", "no-such-file.toml"]);
    assert!(!ok && text.contains("unknown scenario `no-such-file.toml`"), "{text}");
}
