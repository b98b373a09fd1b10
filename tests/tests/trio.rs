//! The trio end to end. Each test uses its own namespace and output folder, and a watchdog on
//! every process; none asserts a timing figure (this machine stalls for milliseconds at random).

use std::time::Duration;
use system_tests::{Proc, SIGINT, bin, namespace, nodes_of, out_dir, read_json, take_turn};

/// Which program plays the plant.
#[derive(Clone, Copy)]
enum PlantSide {
    /// `puma-plant run`.
    Rust,
    /// `examples/c/plant_bridge.c`, the wire contract spoken from C.
    CBridge,
}

/// Starts monitor, plant (of `side`) and controller on `ns`; returns them in that order.
fn start_trio_with(
    side: PlantSide,
    ns: &str,
    out: &std::path::Path,
    monitor: &[&str],
    loops: &[&str],
) -> (Proc, Proc, Proc) {
    // The C bridge has real-time flags but no defaults: in real time it gets what
    // puma-plant takes by default, so both sides are measured alike.
    let realtime = !loops.contains(&"--lockstep");
    let defaults = realtime::RtOptions::PLANT.as_args();
    let defaults: Vec<&str> = defaults.iter().map(String::as_str).collect();
    let plant: (std::path::PathBuf, &[&str]) = match side {
        PlantSide::Rust => (bin("puma-plant"), &["run"]),
        PlantSide::CBridge if realtime => (system_tests::c_plant_bridge().to_path_buf(), &defaults),
        PlantSide::CBridge => (system_tests::c_plant_bridge().to_path_buf(), &[]),
    };
    system_tests::start_trio(ns, out, plant, system_tests::TrioArgs { monitor, loops, controller: &[] })
}

#[test]
fn the_lockstep_trio_equals_the_offline_simulator_sample_for_sample() {
    lockstep_equals_the_simulator(PlantSide::Rust, "lockstep", &[]);
}

#[test]
fn the_lockstep_trio_equals_the_offline_simulator_with_the_latch_a_whole_period_late() {
    // L = T: each command acts one period after the state it answers (the old real-time plant).
    lockstep_equals_the_simulator(PlantSide::Rust, "lockstep-latch-t", &["--set", "plant.latch_substeps=4"]);
}

#[test]
fn the_lockstep_trio_with_the_kinematic_estimator_equals_the_offline_simulator() {
    // The estimate travels in the telemetry (TelemetryV2.factors) into trace.csv.
    lockstep_equals_the_simulator(
        PlantSide::Rust,
        "lockstep-estimator",
        &["--set", "controller.estimator.kind=rls"],
    );
}

#[test]
fn the_lockstep_trio_with_a_payload_picked_up_mid_run_equals_the_offline_simulator() {
    // The emulator picks the payload up at the tick the simulator does; friction off by half.
    lockstep_equals_the_simulator(
        PlantSide::Rust,
        "lockstep-payload",
        &[
            "--set",
            "plant.payload_kg=2.5",
            "--set",
            "plant.payload_at_s=1.5",
            "--set",
            "plant.friction_scale=0.5",
        ],
    );
}

#[test]
fn the_lockstep_trio_with_live_changes_scheduled_mid_run_equals_the_offline_simulator() {
    // The controller makes them before the step of the sample the simulator makes them at.
    lockstep_equals_the_simulator(
        PlantSide::Rust,
        "lockstep-events",
        &[
            "--set",
            "events=[{ at_s = 1.0, set = { gamma = 40.0 } }, { at_s = 2.0, set = { q = [[100000.0, 0.0], [0.0, 80.0]], adapt = [true, false, true] } }]",
        ],
    );
}

#[test]
fn the_lockstep_trio_with_the_c_drive_bridge_equals_the_offline_simulator() {
    lockstep_equals_the_simulator(PlantSide::CBridge, "c-lockstep", &[]);
}

/// The lockstep trio's trace against `puma-sim run D`, both with the scenario overrides `set`.
fn lockstep_equals_the_simulator(side: PlantSide, name: &str, set: &[&str]) {
    let _turn = take_turn();
    let ns = namespace(name);
    let out = out_dir(name);
    let loops: Vec<&str> =
        ["--lockstep", "--duration", "3"].iter().copied().chain(set.iter().copied()).collect();
    // The monitor reads the same scenario, overrides included (what a pick-up cost).
    let monitor_args: Vec<&str> = ["--mode", "lockstep"].iter().copied().chain(set.iter().copied()).collect();
    let (mut monitor, mut plant, mut controller) = start_trio_with(side, &ns, &out, &monitor_args, &loops);
    assert!(
        plant.wait(Duration::from_secs(60)).success(),
        "plant failed: see {}",
        out.join("plant.log").display()
    );
    assert!(controller.wait(Duration::from_secs(60)).success());
    monitor.signal(SIGINT);
    assert!(monitor.wait(Duration::from_secs(30)).success());

    let sim_out = out.join("sim");
    let status = std::process::Command::new(bin("puma-sim"))
        .args(["run", "D", "--duration", "3", "--no-figures"])
        .args(set)
        .arg("--out")
        .arg(&sim_out)
        .output()
        .unwrap();
    assert!(status.status.success());
    let trio = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let offline = std::fs::read_to_string(sim_out.join("trace.csv")).unwrap();
    let (trio, offline): (Vec<&str>, Vec<&str>) = (trio.lines().collect(), offline.lines().collect());
    assert_eq!(trio[0], offline[0], "same columns");
    assert_eq!(trio.len(), 3001, "3000 periods and the header");
    assert_eq!(trio.len(), offline.len());
    for (k, (a, b)) in trio.iter().zip(&offline).enumerate() {
        assert_eq!(a, b, "row {k} differs (every number is printed in shortest round-trip form)");
    }
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary["mode"], "lockstep");
    assert_eq!(summary["monitor"]["lost_samples"], 0);
    // What a pick-up cost (null without one), as the simulator summarised it.
    let offline_summary = read_json(&sim_out.join("summary.json"));
    assert_eq!(summary["tracking"]["pick_up"], offline_summary["pick_up"]);
    // The scheduled live changes (absent without any), at the same cycles.
    assert_eq!(summary["tracking"]["parameter_changes"], offline_summary["parameter_changes"]);
    if !set.is_empty() {
        // The overrides reached both: without them the run is another one.
        let plain_out = out.join("sim-plain");
        let status = std::process::Command::new(bin("puma-sim"))
            .args(["run", "D", "--duration", "3", "--no-figures", "--out"])
            .arg(&plain_out)
            .output()
            .unwrap();
        assert!(status.status.success());
        let plain = std::fs::read_to_string(plain_out.join("trace.csv")).unwrap();
        assert_ne!(plain.lines().last(), offline.last().copied(), "{set:?} changed nothing");
    }
}

#[test]
fn a_realtime_trio_tracks_the_circle_and_reports_the_full_schema() {
    realtime_tracks_and_reports(PlantSide::Rust, "realtime");
}

#[test]
fn a_realtime_trio_with_the_c_drive_bridge_tracks_and_reports_the_full_schema() {
    let s = realtime_tracks_and_reports(PlantSide::CBridge, "c-realtime");
    assert_eq!(s["plant"]["rejected_commands"], 0);
}

fn realtime_tracks_and_reports(side: PlantSide, name: &str) -> serde_json::Value {
    let _turn = take_turn();
    let ns = namespace(name);
    let out = out_dir(name);
    let (mut monitor, mut plant, mut controller) = start_trio_with(side, &ns, &out, &[], &[]);
    system_tests::peers::until_plant_time(&ns, 6.0);
    controller.signal(SIGINT);
    plant.signal(SIGINT);
    assert!(controller.wait(Duration::from_secs(20)).success());
    assert!(plant.wait(Duration::from_secs(20)).success());
    monitor.signal(SIGINT);
    assert!(monitor.wait(Duration::from_secs(30)).success());
    let s = read_json(&out.join("summary.json"));
    // It is the type the launcher and the benchmark read it as, and writes back the same.
    let typed = record::summary::TrioSummary::read(&out.join("summary.json")).expect("a TrioSummary");
    assert_eq!(serde_json::to_value(&typed).unwrap(), s, "the type holds every field");
    for key in [
        "scenario",
        "mode",
        "duration_s",
        "rt_options",
        "controller",
        "plant",
        "latency",
        "monitor",
        "tracking",
        "faults",
    ] {
        assert!(!s[key].is_null(), "summary lacks {key}: {s}");
    }
    for key in ["cycles", "deadline_misses", "skipped_periods"] {
        assert!(s["controller"][key].is_u64(), "controller.{key}");
    }
    for block in ["wake_latency_us", "compute_us", "state_age_us"] {
        for p in ["p50", "p99", "p999", "max"] {
            assert!(s["controller"][block][p].is_f64(), "controller.{block}.{p}");
        }
    }
    assert!(s["plant"]["ticks"].as_u64().unwrap() > 2000);
    assert!(s["plant"]["stale_command_ticks"].is_u64());
    assert!(s["plant"]["late_commands"].is_u64(), "commands that missed their latch: {}", s["plant"]);
    assert!(s["plant"]["tick_latency_us"]["p99"].is_f64());
    // What the loops asked of the OS is reported, granted or refused (real time by default).
    for process in ["plant", "controller"] {
        let fifo = s["rt_options"][process]["fifo"].as_str().unwrap_or("");
        assert!(fifo.starts_with("on") || fifo.starts_with("refused"), "{process}: fifo {fifo}");
    }
    assert!(s["latency"]["sensor_to_actuator_us"]["p50"].is_f64());
    assert!(s["monitor"]["samples"].as_u64().unwrap() > 6000);
    assert!(s["monitor"]["lost_samples"].is_u64());
    for name in [
        "controller_wake_latency",
        "controller_compute",
        "controller_state_age",
        "plant_tick_latency",
        "sensor_to_actuator",
    ] {
        let text = std::fs::read_to_string(out.join(format!("{name}.hgrm"))).unwrap();
        assert!(text.contains("Percentile") && text.contains("#[Max"), "{name}.hgrm");
    }
    // Generous, for a loaded 2-core machine that stalls for tens of milliseconds: the offline
    // run of D is at 0.2 mm after 6 s (9 mm RMS); the trio's drives latch at 250 us, and a stall
    // brakes the arm while the circle moves on at 0.64 m/s. An open loop, or an arm left
    // braked, is off by 0.1 to 0.4 m.
    let e = &s["tracking"]["task_error_m"];
    assert!(e["steady_max"].as_f64().unwrap() < 0.1, "task error {e}");
    assert!(e["rms"].as_f64().unwrap() < 0.05, "task error {e}");
    // The stability verdict's 5 cm steady-state bound is for offline runs: here a stall in the
    // last 2 s can brake the arm past it. What must not happen is divergence or a drive pinned.
    let reasons = s["tracking"]["stability"]["reasons"].to_string();
    assert!(!reasons.contains("diverged") && !reasons.contains("saturated"), "{reasons}");
    assert!(nodes_of(&ns).is_empty(), "nodes left behind: {:?}", nodes_of(&ns));
    s
}

#[test]
fn a_second_plant_on_the_same_namespace_is_refused_from_c_too() {
    let _turn = take_turn();
    let ns = namespace("second-plant");
    let out = out_dir("second-plant");
    let bridge = system_tests::c_plant_bridge();
    let mut first = Proc::start("first", &bridge.to_path_buf(), &["--ns", &ns], &out.join("first.log"));
    first.wait_ready(Duration::from_secs(20));
    let mut second = Proc::start("second", &bridge.to_path_buf(), &["--ns", &ns], &out.join("second.log"));
    assert!(!second.wait(Duration::from_secs(20)).success());
    let log = std::fs::read_to_string(out.join("second.log")).unwrap();
    assert!(log.contains("PUMA_STATUS_PUBLISHER_TAKEN") && log.contains(&ns), "{log}");
    // And a Rust plant after the C one: the same rule, the same message.
    let mut rust = Proc::start("rust", &bin("puma-plant"), &["run", "--ns", &ns], &out.join("rust.log"));
    assert!(!rust.wait(Duration::from_secs(20)).success());
    let log = std::fs::read_to_string(out.join("rust.log")).unwrap();
    assert!(log.contains("already has its publisher"), "{log}");
    first.signal(SIGINT);
    assert!(first.wait(Duration::from_secs(20)).success(), "the bridge stops cleanly on SIGINT");
    assert!(nodes_of(&ns).is_empty(), "nodes left behind: {:?}", nodes_of(&ns));
}

#[test]
fn a_second_controller_on_the_same_namespace_is_refused() {
    let _turn = take_turn();
    let ns = namespace("second");
    let out = out_dir("second");
    let o = out.to_str().unwrap();
    let mut first = Proc::start(
        "controller",
        &bin("puma-controller"),
        &["run", "--ns", &ns, "--startup-timeout", "20"],
        &out.join("first.log"),
    );
    first.wait_ready(Duration::from_secs(20));
    let mut second = Proc::start(
        "second",
        &bin("puma-controller"),
        &["run", "--ns", &ns, "--out", o],
        &out.join("second.log"),
    );
    let status = second.wait(Duration::from_secs(20));
    assert!(!status.success());
    let log = std::fs::read_to_string(out.join("second.log")).unwrap();
    assert!(log.contains("already has its publisher") && log.contains(&ns), "{log}");
    first.signal(SIGINT);
    first.wait(Duration::from_secs(20));
}

#[test]
fn run_sh_leaves_a_complete_folder_and_nothing_behind() {
    let _turn = take_turn();
    let ns = namespace("runsh");
    let out = out_dir("runsh");
    let status = std::process::Command::new(system_tests::run_sh())
        .args(["--duration", "2", "--ns", &ns, "--out"])
        .arg(out.as_os_str())
        .status()
        .unwrap();
    assert!(status.success());
    for f in ["summary.json", "trace.csv", "plant.json", "controller.json", "controller_wake_latency.hgrm"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let s = read_json(&out.join("summary.json"));
    assert!(s["controller"]["cycles"].as_u64().unwrap() > 1000);
    assert!(nodes_of(&ns).is_empty(), "nodes left behind: {:?}", nodes_of(&ns));
    let ps = std::process::Command::new("pgrep").args(["-f", &ns]).output().unwrap();
    assert!(ps.stdout.is_empty(), "processes left: {}", String::from_utf8_lossy(&ps.stdout));
    // A bad option is refused with a message and a non-zero exit.
    let bad = std::process::Command::new(system_tests::run_sh()).args(["--duration", "-3"]).output().unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--duration"));
}
