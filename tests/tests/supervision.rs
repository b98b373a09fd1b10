//! A supervised trio: `./run.sh --respawn` restarts a process killed with `kill -9` while the
//! others go on, records the outage in summary.json, resumes the controller's learning from
//! the monitor's snapshot, and ends the run naming the process when its restarts run out.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use system_tests::peers::until_plant_time;
use system_tests::{OutDir, begin, namespace, nodes_of, out_dir, read_json, take_turn};

fn run_sh(ns: &str, out: &Path, args: &[&str]) -> Child {
    Command::new(system_tests::run_sh())
        .args(args)
        .args(["--ns", ns, "--out"])
        .arg(out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(out.with_extension("stderr")).unwrap())
        .spawn()
        .unwrap()
}

/// `kill -9` the process `program` of namespace `ns`, once it runs.
fn kill9(program: &str, ns: &str) {
    let pattern = format!("{program} run .*--ns {ns} ");
    let until = Instant::now() + Duration::from_secs(20);
    while Instant::now() < until {
        let status = Command::new("pkill").args(["-9", "-f", &pattern]).status().unwrap();
        if status.success() {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("no {program} on namespace {ns} to kill");
}

/// Waits for run.sh (a watchdog kills it after 60 s); its exit code and its stderr.
fn finish(mut child: Child, out: &Path) -> (Option<i32>, String) {
    let until = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > until {
            let _ = child.kill();
            panic!("run.sh did not end within 60 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    (status.code(), std::fs::read_to_string(out.with_extension("stderr")).unwrap_or_default())
}

/// Waits until run.sh says the trio runs: its clock starts once all three are ready, and a
/// loaded machine can take a second or more to get there.
fn started(out: &Path) {
    let until = Instant::now() + Duration::from_secs(60);
    while !std::fs::read_to_string(out.with_extension("stderr"))
        .unwrap_or_default()
        .contains("run.sh: scenario")
    {
        assert!(Instant::now() < until, "run.sh did not start the trio within 60 s");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn supervised_run(name: &str, kill: &str) -> (OutDir, serde_json::Value, String) {
    let (ns, out) = (namespace(name), out_dir(name));
    let child = run_sh(&ns, &out, &["--respawn", "all", "--duration", "8"]);
    started(&out);
    until_plant_time(&ns, 3.0);
    kill9(kill, &ns);
    let (code, stderr) = finish(child, &out);
    assert_eq!(code, Some(0), "every outage recovered, so run.sh succeeds: {stderr}");
    assert!(nodes_of(&ns).is_empty(), "nodes left behind: {:?}", nodes_of(&ns));
    let s = read_json(&out.join("summary.json"));
    let typed = record::summary::TrioSummary::read(&out.join("summary.json")).expect("a TrioSummary");
    assert!(typed.supervision.is_some(), "the launcher's section, typed");
    (out, s, stderr)
}

fn the_outage(s: &serde_json::Value, process: &str) -> serde_json::Value {
    let sup = &s["supervision"];
    assert_eq!(sup["recovered"], true, "{sup}");
    let outages = sup["outages"].as_array().unwrap();
    assert_eq!(outages.len(), 1, "{sup}");
    let o = outages[0].clone();
    assert_eq!((o["process"].as_str(), o["signal"].as_u64()), (Some(process), Some(9)), "{o}");
    assert!((2.5..6.0).contains(&o["at_s"].as_f64().unwrap()), "{o}");
    eprintln!("{process} killed at {} s: down {} ms", o["at_s"], o["down_ms"]);
    o
}

#[test]
fn a_killed_plant_is_restarted_and_the_controller_keeps_its_timing_and_reacquires_it() {
    let _turn = take_turn();
    let (_, s, _) = supervised_run("respawn-plant", "puma-plant");
    let o = the_outage(&s, "plant");
    assert!(o["down_ms"].as_u64().unwrap() < 5000, "{o}");
    // The controller went on at 1 kHz throughout, one process for the whole run.
    let cycles = s["controller"]["cycles"].as_u64().unwrap();
    assert!(cycles > 7000, "{cycles} cycles in 8 s");
    assert_eq!(s["monitor"]["plant_restarts"], 1, "the controller locked onto the new plant");
    assert!(s["supervision"]["controller_cycles_held"].as_u64().unwrap() > 0, "it held meanwhile");
    // And tracking recovered (generous: a loaded 2-core machine stalls).
    assert!(s["tracking"]["task_error_m"]["steady_max"].as_f64().unwrap() < 0.1, "{}", s["tracking"]);
}

#[test]
fn a_killed_controller_comes_back_from_the_snapshot_not_from_theta0() {
    let _turn = take_turn();
    let (out, s, _) = supervised_run("respawn-controller", "puma-controller");
    let o = the_outage(&s, "controller");
    assert_eq!(o["log"], "controller.restart1.log");
    // The restarted controller restored the snapshot as it was at the restart.
    let report = read_json(&out.join("controller.json"));
    assert_eq!(report["restored"]["ok"], true, "{report}");
    let snapshot = record::snapshot::read(&out.join("restore.1.json")).unwrap();
    assert!(snapshot.cycles > 1000, "it had learned for a while: {} cycles", snapshot.cycles);
    assert_ne!(snapshot.theta, [afc::fuzzy::theta0(); 3]);
    let log = std::fs::read_to_string(out.join("controller.restart1.log")).unwrap();
    assert!(log.contains("restored the learned state"), "{log}");
    // The plant braked while no controller was there, and tracking recovered.
    assert!(s["tracking"]["task_error_m"]["steady_max"].as_f64().unwrap() < 0.1, "{}", s["tracking"]);
}

#[test]
fn restarts_that_run_out_end_the_run_naming_the_process() {
    let (_turn, ns, out) = begin("respawn-out");
    let child = run_sh(&ns, &out, &["--respawn", "plant", "--max-restarts", "1", "--duration", "20"]);
    started(&out);
    until_plant_time(&ns, 2.0);
    kill9("puma-plant", &ns);
    // The restarted plant resumes at the dead one's plant time: half a second on, it runs.
    until_plant_time(&ns, 2.5);
    kill9("puma-plant", &ns);
    let (code, stderr) = finish(child, &out);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("plant: restarts ran out"), "{stderr}");
    let s = read_json(&out.join("summary.json"));
    let outages = s["supervision"]["outages"].as_array().unwrap();
    assert_eq!(outages.len(), 2, "{outages:?}");
    assert_eq!(
        (outages[0]["restarted"].as_bool(), outages[1]["restarted"].as_bool()),
        (Some(true), Some(false))
    );
    assert_eq!(s["supervision"]["recovered"], false);
    assert!(nodes_of(&ns).is_empty(), "nodes left behind: {:?}", nodes_of(&ns));
}

/// The arm is where it was across a restart of its emulator: in lockstep, the first state of
/// a plant started with `--resume` is the dead one's last, at the same plant time, where a
/// plant without the checkpoint starts again at the scenario's q0.
#[test]
fn a_restarted_plant_resumes_the_arm_where_it_was() {
    use system_tests::peers::{Peer, drain};
    use system_tests::{Proc, SIGINT, SIGKILL, bin};
    let (_turn, ns, out) = begin("resume");
    let probe = Peer::open(&ns);
    let states = probe.states();
    let checkpoint = out.join("plant.checkpoint");
    let ck = checkpoint.to_str().unwrap();
    let plant = |log: &str, extra: &[&str]| {
        let mut args = vec!["run", "--ns", &ns, "--lockstep", "--checkpoint", ck];
        args.extend_from_slice(extra);
        let mut p = Proc::start("plant", &bin("puma-plant"), &args, &out.join(log));
        p.wait_ready(Duration::from_secs(20));
        p
    };
    let mut controller = Proc::start(
        "controller",
        &bin("puma-controller"),
        &["run", "--ns", &ns, "--lockstep", "--startup-timeout", "20"],
        &out.join("controller.log"),
    );
    let mut first = plant("plant1.log", &[]);
    // Let the arm move well away from q0, then kill its emulator.
    let until = Instant::now() + Duration::from_secs(20);
    let mut seen = Vec::new();
    while seen.last().is_none_or(|s: &wire::payload::StateV1| s.plant_time_s < 1.0) {
        assert!(Instant::now() < until, "the lockstep trio did not reach 1 s of plant time");
        seen.extend(drain(&states));
        std::thread::sleep(Duration::from_millis(5));
    }
    first.signal(SIGKILL);
    first.wait(Duration::from_secs(5));
    seen.extend(drain(&states));
    let last = *seen.iter().max_by_key(|s| s.seq).unwrap();
    let q0 = seen.iter().min_by_key(|s| s.seq).unwrap().q;
    let moved = (0..3).map(|j| (last.q[j] - q0[j]).abs()).fold(0.0, f64::max);
    assert!(moved > 0.1, "the arm moved {moved} rad from q0 before the kill");

    let mut second = plant("plant2.log", &["--resume"]);
    let until = Instant::now() + Duration::from_secs(20);
    let resumed = loop {
        if let Some(s) = drain(&states).into_iter().find(|s| s.seq == 0) {
            break s;
        }
        assert!(Instant::now() < until, "no state from the resumed plant");
        std::thread::sleep(Duration::from_millis(5));
    };
    // The checkpoint is written as each state is integrated: the resumed arm is at the last
    // state published, or the one integrated after it (one period on, 1 ms at most).
    let dt = resumed.plant_time_s - last.plant_time_s;
    assert!(
        dt == 0.0 || (dt - 1e-3).abs() < 1e-9,
        "plant time went from {} to {}",
        last.plant_time_s,
        resumed.plant_time_s
    );
    let jump = (0..3).map(|j| (resumed.q[j] - last.q[j]).abs()).fold(0.0, f64::max);
    let speed = (0..3).map(|j| last.qd[j].abs()).fold(0.0, f64::max);
    assert!(
        jump <= speed * 1e-3 * 1.5 + 1e-12,
        "q jumped {jump} rad across the restart (speed {speed} rad/s)"
    );
    assert!(resumed.qd.iter().all(|&v| v == 0.0), "it resumes standing: {:?}", resumed.qd);
    let log = std::fs::read_to_string(out.join("plant2.log")).unwrap();
    assert!(log.contains("resumed the arm from"), "{log}");
    second.signal(SIGINT);
    second.wait(Duration::from_secs(20));
    controller.signal(SIGINT);
    controller.wait(Duration::from_secs(20));
}

/// Without `--respawn`, a process killed with `kill -9` ends the run: summary.json's faults
/// name it with its exit status and signal, and no final line prints a missing counter as
/// `None`.
#[test]
fn an_unsupervised_death_is_in_the_summary_naming_the_process() {
    let (_turn, ns, out) = begin("death");
    let child = run_sh(&ns, &out, &["--duration", "20"]);
    started(&out);
    until_plant_time(&ns, 2.0);
    kill9("puma-plant", &ns);
    let (code, stderr) = finish(child, &out);
    assert_ne!(code, Some(0), "a death ends the run as a failure: {stderr}");
    let s = record::summary::TrioSummary::read(&out.join("summary.json")).expect("a TrioSummary");
    let death = s
        .faults
        .iter()
        .find(|f| f.kind == record::summary::FaultKind::ProcessDied)
        .unwrap_or_else(|| panic!("{:?}", s.faults));
    assert_eq!(
        (death.process.as_deref(), death.exit_status, death.signal),
        (Some("plant"), Some(137), Some(9)),
        "{death:?}"
    );
    assert!((1.0..15.0).contains(&death.first_s), "{death:?}");
    assert!(stderr.contains("plant died") && !stderr.contains("None"), "{stderr}");
}
