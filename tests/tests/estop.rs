//! The e-stop, end to end: `<ns>/estop` reaches the plant whatever the controller does; an
//! engagement brakes from the latch that takes it, so the next state shows it; it latches
//! across kills and restarts of the controller and the plant, and across a new launch on the
//! namespace; a release lets the arm move only with fresh commands. The latencies are printed
//! (run with --nocapture), never asserted; the ticks are. The C drive bridge, whose drive logic
//! is the library's (`afc_drive_*`), is held to the same.

use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use system_tests::peers::{Peer, collect, drain};
use system_tests::{Proc, SIGINT, begin, bin, nodes_of, read_json};
use wire::payload::{EstopAckV1, EstopAction, EstopSource, StateV1, faults};

fn request(ns: &str, action: EstopAction) -> EstopAckV1 {
    wire::estop::request(ns, action, EstopSource::Other, Duration::from_secs(5))
        .unwrap_or_else(|e| panic!("{} on {ns}: {e}", action.name()))
}

/// States from `states` until one with sequence number `seq` (of the current plant) arrives.
fn until_seq(states: &impl Fn() -> Vec<StateV1>, seen: &mut Vec<StateV1>, seq: u64) -> StateV1 {
    let until = Instant::now() + Duration::from_secs(20);
    loop {
        seen.extend(states());
        if let Some(s) = seen.iter().rev().find(|s| s.seq == seq) {
            return *s;
        }
        // In lockstep the loop outruns a starved test thread: the probe's buffer (4096 states)
        // then drops the oldest. Say so, rather than wait for what will not come.
        let newest = seen.iter().map(|s| s.seq).max();
        assert!(
            newest.is_none_or(|newest| newest < seq),
            "state {seq} was dropped by the probe's full buffer before the test drained it (seen up to {newest:?}; the test thread was starved)"
        );
        assert!(Instant::now() < until, "state {seq} did not come");
        std::thread::sleep(Duration::from_micros(200));
    }
}

fn percentiles(mut v: Vec<f64>) -> String {
    v.sort_by(f64::total_cmp);
    let at = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    format!("p50 {:.0} / p99 {:.0} / max {:.0} us over {}", at(0.5), at(0.99), at(1.0), v.len())
}

/// 100 engagements and releases against a running plant and controller: every engagement is
/// braked in the state after the acknowledged one, the arm stands still while engaged, and
/// after each release it moves again.
/// The plant side: `puma-plant run`, or the C drive bridge (`examples/c/plant_bridge.c`).
fn plant_side(c_bridge: bool) -> (std::path::PathBuf, &'static [&'static str]) {
    match c_bridge {
        false => (bin("puma-plant"), &["run"]),
        true => (system_tests::c_plant_bridge().to_path_buf(), &[]),
    }
}

/// Every state of a namespace as it comes, drained by a thread of its own (with its own probe:
/// iceoryx2's ports stay on their thread), so that the test's blocking calls (an e-stop
/// request waits for its answer) cannot let the probe's buffer overflow while a lockstep loop
/// runs at tens of thousands of ticks a second.
struct Collector {
    seen: Arc<Mutex<Vec<StateV1>>>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Collector {
    fn start(ns: &str) -> Self {
        let (seen, stop) = (Arc::new(Mutex::new(Vec::new())), Arc::new(AtomicBool::new(false)));
        let (opened, is_open) = std::sync::mpsc::channel();
        let (into, until, ns) = (seen.clone(), stop.clone(), ns.to_owned());
        let thread = std::thread::spawn(move || {
            let probe = Peer::open(&ns);
            let sub = probe.states();
            opened.send(()).unwrap();
            while !until.load(Ordering::Relaxed) {
                let got = drain(&sub);
                match got.is_empty() {
                    true => std::thread::sleep(Duration::from_micros(50)),
                    false => into.lock().unwrap().extend(got),
                }
            }
        });
        is_open.recv().expect("the collector's probe opened");
        Self { seen, stop, thread: Some(thread) }
    }

    /// The states collected since the last call.
    fn take(&self) -> Vec<StateV1> {
        std::mem::take(&mut *self.seen.lock().unwrap())
    }
}

impl Drop for Collector {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn hundred_engagements(ns: &str, out: &Path, c_bridge: bool, loops: &[&str]) {
    let collector = Collector::start(ns);
    let states = || collector.take();
    let o = out.to_str().unwrap();
    let (program, leading) = plant_side(c_bridge);
    let mut plant_args = leading.to_vec();
    plant_args.extend_from_slice(&["--ns", ns, "--out", o, "--duration", "3600"]);
    plant_args.extend_from_slice(loops);
    let mut plant = Proc::start("plant", &program, &plant_args, &out.join("plant.log"));
    plant.wait_ready(Duration::from_secs(20));
    let mut ctrl_args = vec!["run", "--ns", ns, "--out", o, "--duration", "3600", "--startup-timeout", "20"];
    ctrl_args.extend_from_slice(loops);
    let mut controller =
        Proc::start("controller", &bin("puma-controller"), &ctrl_args, &out.join("controller.log"));
    let mut seen = Vec::new();
    // Under way first.
    let start = until_seq(&states, &mut seen, 500);
    assert_eq!(start.faults & faults::ESTOP, 0, "a fresh namespace starts released");
    let (mut to_latch_us, mut to_state_us, mut skipped_after) = (Vec::new(), Vec::new(), 0);
    for n in 0..100 {
        seen.clear();
        let engaged = request(ns, EstopAction::Engage);
        assert_eq!((engaged.accepted, engaged.engaged), (1, 1), "engagement {n}");
        let before = until_seq(&states, &mut seen, engaged.tick);
        let after = until_seq(&states, &mut seen, engaged.tick + 1);
        assert_eq!(before.faults & faults::ESTOP, 0, "engagement {n}: state {} predates it", before.seq);
        assert_eq!(
            after.faults & (faults::ESTOP | faults::BRAKED),
            faults::ESTOP | faults::BRAKED,
            "engagement {n}: state {} is the next tick's",
            after.seq
        );
        to_latch_us.push(engaged.received_ns.saturating_sub(engaged.request_publish_ns) as f64 / 1e3);
        to_state_us.push(after.sampled_ns.saturating_sub(engaged.request_publish_ns) as f64 / 1e3);
        // A period skipped right after the acting latch (measured, not asserted: the machine
        // stalls at random; an engagement that cost the loop its period would show in all).
        if after.deadline_ns > before.deadline_ns + before.period_ns {
            skipped_after += 1;
        }
        // Standing while engaged, whatever the controller sends.
        let later = until_seq(&states, &mut seen, engaged.tick + 20);
        assert_ne!(later.faults & faults::ESTOP, 0);
        assert_eq!(
            later.q_true,
            seen.iter().find(|s| s.seq == engaged.tick + 2).unwrap().q_true,
            "no motion"
        );
        let released = request(ns, EstopAction::Release);
        assert_eq!((released.accepted, released.engaged), (1, 0), "release {n}");
        let next = until_seq(&states, &mut seen, released.tick + 1);
        assert_eq!(next.faults & faults::ESTOP, 0, "release {n}");
        // Fresh commands re-arm the drives: the arm is off its brakes a few ticks later.
        let moving = until_seq(&states, &mut seen, released.tick + 10);
        assert_eq!(moving.faults & faults::BRAKED, 0, "release {n}: state {} still braked", moving.seq);
    }
    let side = if c_bridge { "C bridge" } else { "puma-plant" };
    eprintln!("e-stop {side} {loops:?}: request to the latch that took it: {}", percentiles(to_latch_us));
    eprintln!("e-stop {side} {loops:?}: request to the first state showing it: {}", percentiles(to_state_us));
    if loops.is_empty() {
        // Real time only: lockstep has no period to skip.
        eprintln!(
            "e-stop {side} {loops:?}: periods lost right after the acting latch: {skipped_after} of 100"
        );
    }
    controller.signal(SIGINT);
    controller.wait(Duration::from_secs(20));
    plant.signal(SIGINT);
    assert!(plant.wait(Duration::from_secs(20)).success());
    let report = read_json(&out.join("plant.json"));
    assert_eq!(report["report"]["estop_engagements"], 100, "{report}");
    assert_eq!(report["report"]["estop_releases"], 100, "{report}");
}

#[test]
fn every_engagement_brakes_at_the_next_tick_in_lockstep() {
    let (_turn, ns, out) = begin("estop-lockstep");
    hundred_engagements(&ns, &out, false, &["--lockstep"]);
}

#[test]
fn the_c_drive_bridge_honours_the_estop_at_the_next_tick_in_lockstep() {
    let (_turn, ns, out) = begin("estop-c-lockstep");
    hundred_engagements(&ns, &out, true, &["--lockstep"]);
}

#[test]
fn the_c_drive_bridge_honours_the_estop_at_the_next_tick_in_real_time() {
    let (_turn, ns, out) = begin("estop-c-rt");
    hundred_engagements(&ns, &out, true, &[]);
}

#[test]
fn every_engagement_brakes_at_the_next_tick_in_real_time() {
    let (_turn, ns, out) = begin("estop-rt");
    hundred_engagements(&ns, &out, false, &[]);
}

/// No plant: `puma-estop` says so and fails; with one, it exits 0 naming the tick.
#[test]
fn puma_estop_exits_zero_only_when_the_plant_acknowledges() {
    let (_turn, ns, out) = begin("estop-tool");
    let tool = |args: &[&str]| {
        Command::new(bin("puma-estop"))
            .args(["--ns", &ns, "--timeout-ms", "500"])
            .args(args)
            .output()
            .unwrap()
    };
    let none = tool(&[]);
    let text = String::from_utf8_lossy(&none.stderr);
    assert!(!none.status.success() && text.contains("no plant answered"), "{text}");
    assert!(text.contains("NOT known to be stopped"), "an engagement nobody took says so: {text}");
    let mut plant = Proc::start(
        "plant",
        &bin("puma-plant"),
        &["run", "--ns", &ns, "--out", out.to_str().unwrap()],
        &out.join("plant.log"),
    );
    plant.wait_ready(Duration::from_secs(20));
    let engage = tool(&[]);
    let said = String::from_utf8_lossy(&engage.stdout);
    assert!(engage.status.success() && said.contains("e-stop engaged"), "{said}");
    let release = tool(&["--release"]);
    let said = String::from_utf8_lossy(&release.stdout);
    assert!(release.status.success() && said.contains("e-stop released"), "{said}");
    plant.signal(SIGINT);
    assert!(plant.wait(Duration::from_secs(20)).success());
}

/// An orderly end with the e-stop engaged leaves it engaged for the next plant on the
/// namespace (a new launch, not a resume); released, nothing is left behind.
#[test]
fn the_estop_outlives_the_plant_until_it_is_released() {
    let (_turn, ns, out) = begin("estop-latch");
    let probe = Peer::open(&ns);
    let sub = probe.states();
    let start = |log: &str| {
        let mut p = Proc::start(
            "plant",
            &bin("puma-plant"),
            &["run", "--ns", &ns, "--out", out.to_str().unwrap()],
            &out.join(log),
        );
        p.wait_ready(Duration::from_secs(20));
        p
    };
    let mut first = start("plant1.log");
    request(&ns, EstopAction::Engage);
    first.signal(SIGINT);
    assert!(first.wait(Duration::from_secs(20)).success());
    let checkpoint = wire::root::runtime_dir().unwrap().join(format!("{ns}.checkpoint"));
    assert!(checkpoint.exists(), "kept for the next plant: {}", checkpoint.display());
    drain(&sub);
    let mut second = start("plant2.log");
    let mut seen = Vec::new();
    let s = until_seq(&|| drain(&sub), &mut seen, 0);
    assert_ne!(s.faults & faults::ESTOP, 0, "the next plant starts engaged");
    let log = std::fs::read_to_string(out.join("plant2.log")).unwrap();
    assert!(log.contains("stays engaged until puma-estop --release"), "{log}");
    let released = request(&ns, EstopAction::Release);
    assert_eq!(released.engaged, 0);
    second.signal(SIGINT);
    assert!(second.wait(Duration::from_secs(20)).success());
    assert!(!checkpoint.exists(), "released and ended in order: nothing left");
}

/// Under `--respawn all`: engaged, then the controller and then the plant killed with
/// `kill -9` and restarted; the arm stays braked and does not move until the release, after
/// which it tracks again; summary.json lists both requests.
#[test]
fn the_estop_holds_across_killed_and_restarted_processes() {
    let (_turn, ns, out) = begin("estop-respawn");
    let probe = Peer::open(&ns);
    let sub = probe.states();
    let mut run = Command::new(system_tests::run_sh())
        .args(["--respawn", "all", "--duration", "14", "--ns", &ns, "--out"])
        .arg(&*out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(out.with_extension("stderr")).unwrap())
        .spawn()
        .unwrap();
    let stderr = || std::fs::read_to_string(out.with_extension("stderr")).unwrap_or_default();
    let until = Instant::now() + Duration::from_secs(60);
    while !stderr().contains("run.sh: scenario") {
        assert!(Instant::now() < until, "run.sh did not start the trio: {}", stderr());
        std::thread::sleep(Duration::from_millis(20));
    }
    system_tests::peers::until_plant_time(&ns, 2.0);
    let engaged = request(&ns, EstopAction::Engage);
    drain(&sub);
    let pkill = |program: &str| {
        let pattern = format!("{program} run .*--ns {ns} ");
        assert!(Command::new("pkill").args(["-9", "-f", &pattern]).status().unwrap().success(), "{program}");
    };
    let mut held = collect(&sub, 500);
    pkill("puma-controller");
    held.extend(collect(&sub, 1500));
    pkill("puma-plant");
    // The restarted plant's states: a new tick epoch.
    held.extend(collect(&sub, 2500));
    let epochs: std::collections::BTreeSet<u64> = held.iter().map(|s| s.tick_epoch_ns).collect();
    assert!(epochs.len() >= 2, "the restarted plant published: {} epochs", epochs.len());
    let running: Vec<&StateV1> = held.iter().filter(|s| s.faults & faults::SHUTDOWN == 0).collect();
    assert!(running.len() > 2000, "{} states while engaged", running.len());
    for s in &running {
        assert_eq!(
            s.faults & (faults::ESTOP | faults::BRAKED),
            faults::ESTOP | faults::BRAKED,
            "state {} of epoch {}",
            s.seq,
            s.tick_epoch_ns
        );
        assert_eq!(s.q_true, running[0].q_true, "no motion while engaged (state {})", s.seq);
    }
    let released = request(&ns, EstopAction::Release);
    let after = collect(&sub, 2000);
    let free = after.iter().filter(|s| s.faults & faults::BRAKED == 0).count();
    assert!(free > 1000, "moving again after the release: {free} unbraked states of {}", after.len());
    let moved = after.iter().map(|s| (s.q_true[0] - running[0].q_true[0]).abs()).fold(0.0, f64::max);
    assert!(moved > 0.01, "joint 1 moved {moved} rad after the release");
    let until = Instant::now() + Duration::from_secs(60);
    while run.try_wait().unwrap().is_none() {
        assert!(Instant::now() < until, "run.sh did not end");
        std::thread::sleep(Duration::from_millis(50));
    }
    drop((sub, probe));
    assert!(nodes_of(&ns).is_empty(), "nodes left behind: {:?}", nodes_of(&ns));
    let s = record::summary::TrioSummary::read(&out.join("summary.json")).expect("a TrioSummary");
    let actions: Vec<(&str, Option<u64>)> = s.estop.iter().map(|r| (r.action.as_str(), r.tick)).collect();
    assert_eq!(actions, [("engage", Some(engaged.tick)), ("release", Some(released.tick))], "{:?}", s.estop);
    let e = &s.estop[0];
    assert_eq!((e.source.as_str(), e.accepted, e.ticks_to_braked), ("other", Some(true), Some(1)), "{e:?}");
    assert!(s.faults.iter().any(|f| f.kind == record::summary::FaultKind::Estop), "{:?}", s.faults);
}
