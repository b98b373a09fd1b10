//! Learning that survives a restart: the monitor keeps the controller's newest learned state
//! on disk, and a controller started with `--restore` resumes from it; a corrupt or
//! mismatched file is refused with a message and the controller starts from theta0. In
//! lockstep, so that the first cycle after the restart can be checked to the last bit.

use std::path::Path;
use std::time::Duration;
use system_tests::{OutDir, SIGINT, TrioArgs, bin, namespace, out_dir, read_json, start_trio, take_turn};

/// A lockstep trio on scenario D for `seconds`, the controller with `controller_extra`.
fn lockstep_run(name: &str, seconds: &str, controller_extra: &[&str]) -> OutDir {
    let (ns, out) = (namespace(name), out_dir(name));
    let args = TrioArgs {
        monitor: &["--mode", "lockstep"],
        loops: &["--lockstep", "--duration", seconds],
        controller: controller_extra,
    };
    let (mut monitor, mut plant, mut controller) = start_trio(&ns, &out, (bin("puma-plant"), &["run"]), args);
    assert!(plant.wait(Duration::from_secs(60)).success(), "plant: {}", out.join("plant.log").display());
    assert!(controller.wait(Duration::from_secs(60)).success());
    monitor.signal(SIGINT);
    assert!(monitor.wait(Duration::from_secs(30)).success());
    out
}

/// The rule centres of the first row of a trace (after the first cycle's step).
fn first_theta(out: &Path) -> [[f64; 9]; 3] {
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let mut lines = trace.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    std::array::from_fn(|j| {
        std::array::from_fn(|k| {
            let column = header.iter().position(|h| *h == format!("theta{}_{}", j + 1, k + 1)).unwrap();
            row[column].parse().unwrap()
        })
    })
}

/// What the first cycle of scenario D computes from `start` (the plant at rest at its start).
fn first_step_from(start: Option<&afc::Snapshot>) -> [[f64; 9]; 3] {
    let scenario = scenario::Scenario::<plant::PlantConfig>::load("D", &[]).unwrap();
    let sample = plant::Plant::new(scenario.plant.clone()).unwrap().sample();
    let mut controller = afc::Controller::new(scenario.controller).unwrap();
    if let Some(s) = start {
        controller.restore(s).unwrap();
    }
    controller.step(&afc::Input {
        dt_s: scenario.controller.period_s,
        reference: scenario.reference.at(sample.time_s),
        q: sample.q_measured,
        qd: sample.qd,
        x: sample.x,
        xd: sample.xd,
        hold_adaptation: [false; 3],
    });
    *controller.theta()
}

#[test]
fn a_restarted_controller_resumes_from_the_monitor_s_snapshot() {
    let _turn = take_turn();
    let first = lockstep_run("learn", "2", &[]);
    let file = first.join(record::snapshot::FILE_NAME);
    let snapshot = record::snapshot::read(&file).unwrap();
    let summary = read_json(&first.join("summary.json"));
    let theta_final: [[f64; 9]; 3] =
        serde_json::from_value(summary["tracking"]["theta_final"].clone()).unwrap();
    assert_eq!(snapshot.theta, theta_final, "the snapshot is the last cycle's learned state");
    assert_eq!((snapshot.cycles, snapshot.law), (2000, afc::Law::Improved));
    assert_ne!(snapshot.theta, [afc::fuzzy::theta0(); 3], "it has learned");

    let restarted = lockstep_run("resume", "1", &["--restore", file.to_str().unwrap()]);
    let report = read_json(&restarted.join("controller.json"));
    assert_eq!(report["restored"]["ok"], true, "{report}");
    assert_eq!(report["restored"]["cycles"], 2000);
    // Its first cycle stepped from the snapshot, not from theta0: to the last bit.
    assert_eq!(first_theta(&restarted), first_step_from(Some(&snapshot)));
    assert_ne!(first_theta(&restarted), first_step_from(None));
}

#[test]
fn a_corrupt_or_mismatched_snapshot_is_refused_and_the_controller_starts_from_theta0() {
    let _turn = take_turn();
    let dir = out_dir("bad-snapshot");
    let joint = afc::Controller::new(afc::Config::paper_a()).unwrap().snapshot();
    let cases = [
        ("corrupt.json", "{ \"version\": 1, \"law\": ".to_owned(), "not a controller snapshot"),
        ("joint.json", serde_json::to_string(&joint).unwrap(), "law"),
        ("missing.json", String::new(), "reading "),
    ];
    for (name, text, why) in cases {
        let path = dir.join(name);
        if !text.is_empty() {
            std::fs::write(&path, text).unwrap();
        }
        let out =
            lockstep_run(&format!("refused-{}", &name[..4]), "0.2", &["--restore", path.to_str().unwrap()]);
        let report = read_json(&out.join("controller.json"));
        assert_eq!(report["restored"]["ok"], false, "{name}: {report}");
        assert!(report["restored"]["refused"].as_str().unwrap().contains(why), "{name}: {report}");
        let log = std::fs::read_to_string(out.join("controller.log")).unwrap();
        assert!(log.contains("refused") && log.contains("starting from theta0"), "{name}: {log}");
        assert_eq!(first_theta(&out), first_step_from(None), "{name}: a fresh start");
    }
}
