//! The drive's limits, end to end: a trio whose controller drives a joint past its soft limit
//! is braked by the plant at the next tick, and the run says which joint and which limit. D
//! under the model reading (the controller's wrong model of the arm) drives joint 3 up into
//! its soft limit (0.768 rad, 1 degree inside its end stop) within 0.1 s.

use std::time::Duration;
use system_tests::{SIGINT, TrioArgs, begin, bin, read_json, start_trio};

#[test]
fn a_joint_past_its_soft_limit_brakes_the_arm_and_the_summary_names_it() {
    past_the_soft_limit("limit", (bin("puma-plant"), &["run"]), &["--set", "controller.reading=model"]);
}

#[test]
fn the_c_drive_bridge_enforces_the_same_limits() {
    // The bridge reads the scenario itself (with no overrides): the model reading is the
    // controller's only.
    let program = system_tests::c_plant_bridge().to_path_buf();
    past_the_soft_limit("limit-c", (program, &["--scenario", "D"]), &[]);
}

/// Runs the lockstep trio with the plant side `plant` (`plant_set`: its own overrides) and
/// the controller under the model reading, and checks the trip against `puma-sim`.
fn past_the_soft_limit(name: &str, plant: (std::path::PathBuf, &[&str]), plant_set: &[&str]) {
    let (_turn, ns, out) = begin(name);
    let mut loops = vec!["--lockstep", "--duration", "1"];
    loops.extend_from_slice(plant_set);
    let controller = if plant_set.is_empty() { &["--set", "controller.reading=model"][..] } else { &[][..] };
    let args = TrioArgs { monitor: &["--mode", "lockstep"], loops: &loops, controller };
    let (mut monitor, mut plant, mut controller) = start_trio(&ns, &out, plant, args);
    assert!(plant.wait(Duration::from_secs(60)).success(), "see {}", out.join("plant.log").display());
    assert!(controller.wait(Duration::from_secs(60)).success());
    monitor.signal(SIGINT);
    assert!(monitor.wait(Duration::from_secs(30)).success());

    let summary = read_json(&out.join("summary.json"));
    let faults = summary["faults"].as_array().unwrap();
    let limit =
        faults.iter().find(|f| f["kind"] == "limit").unwrap_or_else(|| panic!("no limit fault: {faults:?}"));
    assert_eq!(limit["joints"], serde_json::json!([3]), "{limit}");
    assert_eq!(limit["limits"], serde_json::json!(["position"]), "{limit}");
    let tripped_at = limit["first_s"].as_f64().unwrap();
    assert!(tripped_at < 0.1, "tripped at {tripped_at} s");
    let plant_json = read_json(&out.join("plant.json"));
    assert_eq!(plant_json["report"]["limit_trips"], 1, "latched: one trip");

    // The simulator stops at the same state, naming the same joint; up to it the two are the
    // same run to the bit.
    let sim_out = out.join("sim");
    let sim = std::process::Command::new(bin("puma-sim"))
        .args(["run", "D", "--duration", "1", "--no-figures", "--set", "controller.reading=model", "--out"])
        .arg(&sim_out)
        .output()
        .unwrap();
    assert!(sim.status.success());
    let sim_summary = read_json(&sim_out.join("summary.json"));
    let why = sim_summary["stability"]["reasons"][0].as_str().unwrap().to_owned();
    assert!(why.contains("joint 3 position"), "{why}");
    let trio = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let offline = std::fs::read_to_string(sim_out.join("trace.csv")).unwrap();
    let (trio, offline): (Vec<&str>, Vec<&str>) = (trio.lines().collect(), offline.lines().collect());
    let trip_row = offline.len() - 1;
    assert!(trip_row > 10 && trip_row < 100, "the simulator stopped at row {trip_row}");
    for k in 0..trip_row {
        assert_eq!(trio[k], offline[k], "row {k}");
    }
    // From the trip on the arm stands: braked, its joints no longer move.
    let column = |name: &str| trio[0].split(',').position(|c| c == name).unwrap();
    let (q1, q3) = (column("q1_rad"), column("q3_rad"));
    let at = |k: usize, c: usize| trio[k].split(',').nth(c).unwrap().parse::<f64>().unwrap();
    for k in trip_row + 2..trio.len() {
        assert_eq!((at(k, q1), at(k, q3)), (at(trip_row + 1, q1), at(trip_row + 1, q3)), "row {k} moved");
    }
    assert_eq!(trio.len(), 1001, "the trio ran on, braked");
}
