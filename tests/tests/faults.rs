//! Faults and bad input: each case of issue #6 with the behaviour it must show. Timing is
//! measured and printed (run with --nocapture to see it), never asserted beyond a generous
//! bound; the counts and flags are asserted.

use iceoryx2::prelude::ZeroCopySend;
use std::time::Duration;
use system_tests::peers::{Peer, collect, drain, until_plant_time};
use system_tests::{Proc, SIGINT, SIGKILL, begin, bin, nodes_of, read_json, repo_root};
use wire::payload::{CommandMode, CommandV1, EffortKindWire, StateV1, TelemetryV2, faults};

fn plant(ns: &str, out: &std::path::Path, log: &str, extra: &[&str]) -> Proc {
    let mut args = vec!["run", "--ns", ns, "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    Proc::start("plant", &bin("puma-plant"), &args, &out.join(log))
}

fn controller(ns: &str, out: &std::path::Path, log: &str, extra: &[&str]) -> Proc {
    let mut args = vec!["run", "--ns", ns, "--out", out.to_str().unwrap(), "--startup-timeout", "20"];
    args.extend_from_slice(extra);
    Proc::start("controller", &bin("puma-controller"), &args, &out.join(log))
}

fn stop(p: &mut Proc) {
    p.signal(SIGINT);
    let status = p.wait(Duration::from_secs(20));
    assert!(status.success(), "{} exited with {status}", p.name);
}

/// The loop kept its timing through the fault: it went on (its deadlines move on through the
/// window), and every deadline it ran is on its grid, `epoch + k period`, in order: none
/// slipped, whatever the machine stalled (a stall skips periods, never shifts them). No rate
/// is asserted: how many periods a window holds is the machine's business.
fn assert_on_the_grid(deadlines: impl Iterator<Item = u64>, period_ns: u64, what: &str) {
    let d: Vec<u64> = deadlines.collect();
    assert!(d.len() >= 2, "{what}: the loop went on ({} samples in the window)", d.len());
    for w in d.windows(2) {
        assert!(
            w[1] > w[0] && (w[1] - w[0]) % period_ns == 0,
            "{what}: {} then {} is off the grid",
            w[0],
            w[1]
        );
    }
}

#[test]
fn plant_killed_controller_holds_flags_and_resumes_with_its_adapted_parameters() {
    let (_turn, ns, out) = begin("plantkill");
    let probe = Peer::open(&ns);
    let tel = probe.telemetry();
    let mut c = controller(&ns, &out, "controller.log", &[]);
    let mut p = plant(&ns, &out, "plant1.log", &[]);
    let before = collect(&tel, 1500);
    let last_good = *before.iter().rev().find(|t| t.state_seq != u64::MAX).expect("the loop ran");
    p.signal(SIGKILL);
    p.wait(Duration::from_secs(5));
    let during = collect(&tel, 500);
    // The last cycle that used a state, wherever it fell.
    let last_good = *before.iter().chain(&during).rfind(|t| t.state_seq != u64::MAX).unwrap_or(&last_good);
    // Cycles from the last one with a state to the first flagged PLANT_LOST.
    let first_lost =
        during.iter().position(|t| t.flags & faults::PLANT_LOST != 0).expect("plant_lost is flagged");
    let lost_after = during[first_lost].cycle - last_good.cycle;
    eprintln!("plant killed: plant_lost flagged {lost_after} cycles after the last state");
    // The default timeout is 30 ms, measured on the controller's clock: about 30 cycles.
    assert!(lost_after <= 30 + 3, "noticed after {lost_after} cycles (default timeout 30 ms)");
    assert_on_the_grid(during.iter().map(|t| t.deadline_ns), 1_000_000, "the controller's deadlines");
    let held: Vec<&TelemetryV2> = during.iter().filter(|t| t.flags & faults::PLANT_LOST != 0).collect();
    assert!(held.iter().all(|t| t.theta == last_good.theta), "no adaptation while the plant is lost");
    let theta0 = afc::fuzzy::theta0();
    assert_ne!(last_good.theta[0], theta0, "the parameters had adapted");

    let mut p2 = plant(&ns, &out, "plant2.log", &[]);
    let after = collect(&tel, 1500);
    let resumed =
        after.iter().find(|t| t.state_seq != u64::MAX).expect("the controller resumed on the new plant");
    let step: f64 = resumed
        .theta
        .iter()
        .flatten()
        .zip(last_good.theta.iter().flatten())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(step < 5.0, "adapted parameters kept across the restart (largest change {step})");
    assert!(after.last().unwrap().flags & faults::PLANT_LOST == 0);
    stop(&mut c);
    stop(&mut p2);
    let log = std::fs::read_to_string(out.join("controller.log")).unwrap();
    assert!(log.contains("re-acquired"), "the re-acquisition is logged: {log}");
    assert_eq!(read_json(&out.join("controller.json"))["report"]["acquisitions"], 2);
}

#[test]
fn controller_killed_plant_brakes_flags_and_a_new_controller_takes_over() {
    let (_turn, ns, out) = begin("ctrlkill");
    let probe = Peer::open(&ns);
    let states = probe.states();
    let mut p = plant(&ns, &out, "plant.log", &[]);
    let mut c = controller(&ns, &out, "controller1.log", &[]);
    collect(&states, 1000);
    c.signal(SIGKILL);
    c.wait(Duration::from_secs(5));
    let during = collect(&states, 500);
    let lost = during.iter().find(|s| s.faults & faults::COMMAND_LOST != 0).expect("command_lost is flagged");
    let braked_ms = (lost.sampled_ns - lost.command_applied_ns) as f64 / 1e6;
    eprintln!("controller killed: brake {braked_ms:.1} ms after the last fresh command (grace window 30 ms)");
    // The grace window is counted in periods the plant ran: 30 of them, plus the plant's own
    // stalls, which the window rides out.
    assert!(braked_ms < 80.0);
    assert!(during.iter().rev().take(100).all(|s| s.faults & faults::BRAKED != 0), "braked and holding");
    assert_on_the_grid(during.iter().map(|s| s.deadline_ns), 1_000_000, "the plant's ticks");
    let mut c2 = controller(&ns, &out, "controller2.log", &[]);
    let after = collect(&states, 1500);
    stop(&mut c2);
    stop(&mut p);
    let tail = &after[after.len() - 100..];
    let braked = tail.iter().filter(|s| s.faults & (faults::BRAKED | faults::COMMAND_LOST) != 0).count();
    assert!(
        braked <= 5,
        "the new controller drives the arm: {braked} of the last 100 states braked or without commands"
    );
    assert!(
        tail[99].command_seq > tail[0].command_seq + 50,
        "commands flow: {} then {}",
        tail[0].command_seq,
        tail[99].command_seq
    );
}

#[test]
fn a_stalled_monitor_loses_only_its_own_samples() {
    let (_turn, ns, out) = begin("monstall");
    let o = out.to_str().unwrap();
    let mut m = Proc::start(
        "monitor",
        &bin("puma-monitor"),
        &["--ns", &ns, "--out", o, "--quiet"],
        &out.join("monitor.log"),
    );
    m.wait_ready(Duration::from_secs(20));
    let mut p = plant(&ns, &out, "plant.log", &[]);
    let mut c = controller(&ns, &out, "controller.log", &[]);
    let t = until_plant_time(&ns, 1.0);
    m.signal(19); // SIGSTOP: 5.5 s of plant time, longer than the monitor's 4096-sample buffers hold.
    let t = until_plant_time(&ns, t + 5.5);
    m.signal(18); // SIGCONT
    until_plant_time(&ns, t + 1.0);
    stop(&mut c);
    stop(&mut p);
    stop(&mut m);
    let s = read_json(&out.join("summary.json"));
    let lost = s["monitor"]["lost_samples"].as_u64().unwrap();
    eprintln!("monitor stalled 5.5 s: it counted {lost} lost samples; the loop: {}", s["controller"]);
    assert!(lost > 1000, "the monitor's own losses are counted: {lost}");
    let ticks = s["plant"]["ticks"].as_f64().unwrap();
    let stale = s["plant"]["stale_command_ticks"].as_f64().unwrap();
    // A loop blocked by the stalled monitor would go without commands for the whole 5.5 s of
    // its 7.5 s (about 70 % of the ticks); a loaded 2-core machine alone costs a few percent.
    assert!(stale < 0.25 * ticks, "the loop is unaffected: {stale} stale command ticks of {ticks}");
    assert_eq!(s["plant"]["rejected_commands"], 0);
}

fn good_state(seq: u64, epoch: u64, q: [f64; 3], x: [f64; 3]) -> StateV1 {
    let now = realtime::monotonic_ns();
    StateV1 {
        seq,
        plant_time_s: seq as f64 * 1e-3,
        tick_epoch_ns: epoch,
        period_ns: 1_000_000,
        deadline_ns: now,
        sampled_ns: now,
        publish_ns: now,
        q,
        x,
        ..StateV1::empty()
    }
}

#[test]
fn non_finite_or_absurd_states_are_rejected_counted_and_lead_to_hold() {
    let (_turn, ns, out) = begin("badstate");
    let fake_plant = Peer::open(&ns);
    let publisher = fake_plant.state_publisher();
    let tel = fake_plant.telemetry();
    // The fake plant is this test's own thread, without real-time scheduling: it publishes up
    // to a millisecond late on this machine. The controller waits half a period for it, so
    // that the test checks the rejection of bad samples, not this thread's wake-up latency.
    let mut c = controller(&ns, &out, "controller.log", &["--offset-us", "500"]);
    c.wait_ready(Duration::from_secs(20));
    let spec = scenario::Scenario::<plant::PlantConfig>::load("D", &[]).unwrap();
    let q: [f64; 3] = spec.q0.into();
    let x: [f64; 3] = kinematics::ArmGeometry::PUMA560.forward(&spec.q0).unwrap().into();
    let epoch = realtime::monotonic_ns();
    let mut seen = Vec::new();
    let mut schedule = realtime::Schedule::new(epoch, 1_000_000);
    for k in 0..1600u64 {
        schedule.wait();
        let mut s = good_state(k, epoch, q, x);
        match k {
            400..800 => s.q[1] = f64::NAN,
            800..1200 => s.qd[0] = 1e9,
            _ => {}
        }
        publisher.send_copy(s).unwrap();
        seen.extend(drain(&tel));
    }
    // Until the controller has answered the last state.
    let until = std::time::Instant::now() + Duration::from_secs(10);
    while !seen.iter().any(|t| t.state_seq >= 1599) {
        assert!(std::time::Instant::now() < until, "no telemetry of the last state within 10 s");
        seen.extend(drain(&tel));
        std::thread::yield_now();
    }
    stop(&mut c);
    let report = &read_json(&out.join("controller.json"))["report"];
    let rejected = report["rejected_states"].as_u64().unwrap();
    eprintln!("bad states: {rejected} rejected of 800 bad");
    assert!(rejected >= 700, "rejected and counted: {rejected}");
    assert!(seen.iter().any(|t| t.flags & faults::STATE_REJECTED != 0));
    // By the clock, not by cycle numbers: the controller's first cycle is whenever it saw its
    // first state, while state k went out at epoch + k ms.
    let at_ms = |t: &TelemetryV2| t.wake_ns.saturating_sub(epoch) / 1_000_000;
    let bad_window: Vec<&TelemetryV2> = seen.iter().filter(|t| (500..1100).contains(&at_ms(t))).collect();
    assert!(!bad_window.is_empty(), "no cycle ran while the states were bad");
    assert!(
        bad_window.iter().all(|t| t.flags & faults::PLANT_LOST != 0),
        "after 30 ms of bad samples: the safe state (hold)"
    );
    let recovered: Vec<&TelemetryV2> = seen.iter().filter(|t| (1300..1550).contains(&t.state_seq)).collect();
    assert!(
        recovered.len() > 200 && recovered.iter().all(|t| t.flags & faults::PLANT_LOST == 0),
        "recovers on good states"
    );
}

#[test]
fn non_finite_or_absurd_commands_are_rejected_and_the_plant_brakes() {
    let (_turn, ns, out) = begin("badcmd");
    let fake_controller = Peer::open(&ns);
    let publisher = fake_controller.command_publisher();
    let states = fake_controller.states();
    let mut p = plant(&ns, &out, "plant.log", &[]);
    p.wait_ready(Duration::from_secs(20));
    let mut seen = Vec::new();
    let mut schedule = realtime::Schedule::new(realtime::monotonic_ns(), 1_000_000);
    for k in 0..1600u64 {
        schedule.wait();
        let mut c = CommandV1::hold(k, EffortKindWire::Voltage, realtime::monotonic_ns());
        c.mode = CommandMode::Run as u32;
        c.effort = [0.0, 3.0, 0.0];
        match k {
            400..700 => c.effort[0] = f64::NAN,
            700..1000 => c.effort[1] = 1e6,
            1000..1200 => c.kind = EffortKindWire::Torque as u32,
            _ => {}
        }
        publisher.send_copy(c).unwrap();
        seen.extend(drain(&states));
    }
    stop(&mut p);
    let report = &read_json(&out.join("plant.json"))["report"];
    let rejected = report["rejected_commands"].as_u64().unwrap();
    eprintln!("bad commands: {rejected} rejected of 800 bad");
    assert!(rejected >= 700, "rejected and counted: {rejected}");
    assert!(seen.iter().any(|s| s.faults & faults::COMMAND_REJECTED != 0));
    let braked = seen
        .iter()
        .filter(|s| s.faults & faults::BRAKED != 0 && s.faults & faults::COMMAND_LOST != 0)
        .count();
    assert!(braked > 500, "after the command timeout without a good command: braked ({braked} states)");
    assert!(
        seen.iter().all(|s| s.applied_effort.iter().all(|e| e.is_finite() && e.abs() <= 40.0)),
        "nothing bad applied"
    );
}

/// Another version of the state payload, as a peer built from another contract would have.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("puma::StateV2")]
struct StateV2 {
    seq: u64,
    q: [f32; 6],
}

#[test]
fn a_peer_with_another_schema_is_refused_and_the_loop_goes_on() {
    let (_turn, ns, out) = begin("schema");
    let mut p = plant(&ns, &out, "plant.log", &[]);
    let mut c = controller(&ns, &out, "controller.log", &[]);
    until_plant_time(&ns, 0.8);
    let probe = Peer::open(&ns);
    let tel = probe.telemetry();
    let err = wire::Channels::pubsub::<StateV2>(&probe.channels.node, &ns, "state")
        .expect_err("another schema is refused");
    let text = err.to_string();
    assert!(text.contains("schema mismatch") && text.contains(&format!("{ns}/state")), "{text}");
    let after = collect(&tel, 500);
    let fresh = after.iter().filter(|t| t.state_seq != u64::MAX).count();
    // A disturbed loop would lose most of its states. An undisturbed one finds the state there
    // in about 98 % of cycles: the controller wakes 100 us after the tick and the plant
    // publishes 50 to 300 us after it (p50 to p99) on this machine, more in a noisy minute.
    assert!(
        !after.is_empty() && fresh as f64 > 0.9 * after.len() as f64,
        "the loop is not disturbed: {fresh} of {} cycles fresh",
        after.len()
    );
    stop(&mut c);
    stop(&mut p);
}

#[test]
fn leftovers_of_killed_processes_are_cleaned_by_the_next_start() {
    let (_turn, ns, out) = begin("leftover");
    let o = out.to_str().unwrap();
    let mut m = Proc::start(
        "monitor",
        &bin("puma-monitor"),
        &["--ns", &ns, "--out", o, "--quiet"],
        &out.join("m.log"),
    );
    let mut p = plant(&ns, &out, "p.log", &[]);
    let mut c = controller(&ns, &out, "c.log", &[]);
    until_plant_time(&ns, 1.0);
    for proc in [&mut m, &mut p, &mut c] {
        proc.signal(SIGKILL);
        proc.wait(Duration::from_secs(5));
    }
    // The plant's two (its loop's and its e-stop thread's), the controller's, the monitor's.
    assert_eq!(nodes_of(&ns).len(), 4, "four dead nodes left: {:?}", nodes_of(&ns));
    let status = std::process::Command::new(system_tests::run_sh())
        .args(["--duration", "2", "--ns", &ns, "--out"])
        .arg(out.join("again"))
        .status()
        .unwrap();
    assert!(status.success(), "the next start runs normally");
    assert!(nodes_of(&ns).is_empty(), "and nothing is left: {:?}", nodes_of(&ns));
    assert!(
        read_json(&out.join("again").join("summary.json"))["controller"]["cycles"].as_u64().unwrap() > 1000
    );
}

#[test]
fn bad_configuration_is_refused_with_a_message_and_nothing_left_behind() {
    let (_turn, ns, out) = begin("badcfg");
    let run_sh = |args: &[&str]| {
        let duration: &[&str] = if args.contains(&"--duration") { &[] } else { &["--duration", "1"] };
        let o = std::process::Command::new(system_tests::run_sh())
            .args(args)
            .args(["--ns", &ns])
            .args(duration)
            .output()
            .unwrap();
        (o.status.success(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (ok, err) = run_sh(&["--scenario", "nope", "--out", out.join("a").to_str().unwrap()]);
    // The first process to read the scenario (the monitor) says what is wrong; run.sh names it.
    assert!(
        !ok && err.contains("unknown scenario `nope`") && err.contains("monitor exited before it was ready"),
        "{err}"
    );
    let bad_toml = out.join("bad.toml");
    std::fs::write(&bad_toml, "name = \"x\"\nduration_s = [").unwrap();
    let (ok, err) =
        run_sh(&["--scenario", bad_toml.to_str().unwrap(), "--out", out.join("b").to_str().unwrap()]);
    assert!(!ok && err.contains("bad.toml"), "{err}");
    let range = out.join("range.toml");
    let d = std::fs::read_to_string(repo_root().join("scenarios/D.toml")).unwrap();
    std::fs::write(&range, d.replace("gamma = 20.0", "gamma = -20.0")).unwrap();
    let (ok, err) =
        run_sh(&["--scenario", range.to_str().unwrap(), "--out", out.join("c").to_str().unwrap()]);
    assert!(!ok && err.contains("controller.gamma"), "{err}");
    let (ok, err) = run_sh(&["--duration", "x"]);
    assert!(!ok && err.contains("--duration"), "{err}");
    // No cargo on the PATH: said, not a crash.
    let o = std::process::Command::new(system_tests::run_sh())
        .env("PATH", "/usr/bin:/bin")
        .args(["--ns", &ns])
        .output()
        .unwrap();
    assert!(
        !o.status.success() && String::from_utf8_lossy(&o.stderr).contains("cargo"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // A namespace already in use.
    let mut p = plant(&ns, &out, "p.log", &[]);
    p.wait_ready(Duration::from_secs(20));
    let second = std::process::Command::new(bin("puma-plant")).args(["run", "--ns", &ns]).output().unwrap();
    let text = String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success() && text.contains("already has its publisher"), "{text}");
    stop(&mut p);
    let ps = std::process::Command::new("pgrep").args(["-f", &ns]).output().unwrap();
    assert!(ps.stdout.is_empty(), "processes left: {}", String::from_utf8_lossy(&ps.stdout));
    assert!(nodes_of(&ns).is_empty(), "nodes left: {:?}", nodes_of(&ns));
}

#[test]
fn overload_counts_every_missed_period_and_keeps_the_grid() {
    let (_turn, ns, out) = begin("overload");
    let probe = Peer::open(&ns);
    let tel = probe.telemetry();
    let states = probe.states();
    let mut p = plant(&ns, &out, "plant.log", &[]);
    // 1.5 ms of work in a 1 ms period: every cycle overruns into the next.
    let mut c = controller(&ns, &out, "controller.log", &["--extra-load-us", "1500"]);
    let seen = collect(&tel, 1500);
    let epoch = drain(&states).last().map(|s| s.tick_epoch_ns).expect("states");
    stop(&mut c);
    stop(&mut p);
    let ctrl = &read_json(&out.join("controller.json"))["report"];
    let plant = &read_json(&out.join("plant.json"))["report"];
    let (cycles, skipped) = (ctrl["cycles"].as_u64().unwrap(), ctrl["skipped_periods"].as_u64().unwrap());
    let (ticks, stale) = (plant["ticks"].as_u64().unwrap(), plant["stale_command_ticks"].as_u64().unwrap());
    eprintln!(
        "overload: {cycles} cycles, {skipped} periods skipped; plant {ticks} ticks, {stale} without a fresh command"
    );
    assert!(skipped as f64 > 0.3 * cycles as f64, "the overruns are counted: {skipped} of {cycles}");
    // No drift: every deadline is on the grid epoch + offset + k period.
    // The controller's default --offset-us (woken by the state, bounded 200 us after the tick).
    let offset = 200_000;
    assert!(
        seen.iter().all(|t| (t.deadline_ns - epoch - offset).is_multiple_of(1_000_000)),
        "deadlines stay on the grid"
    );
    // The plant's stale ticks match the periods the controller skipped (give or take start and end).
    let diff = stale.abs_diff(skipped) as f64;
    assert!(
        diff < 0.1 * stale.max(skipped) as f64 + 50.0,
        "plant stale {stale} vs controller skipped {skipped}"
    );
}

/// The attacks of another user run for real: the test, as root, runs the project's own
/// binaries as user `nobody`. It fails, never skips, when it cannot.
fn as_nobody(
    program: &std::path::Path,
    out: &std::path::Path,
    args: &[&str],
    env: &[(&str, &str)],
) -> std::process::Output {
    use std::os::unix::fs::PermissionsExt;
    use std::os::unix::process::CommandExt;
    // SAFETY: geteuid has no preconditions.
    assert_eq!(unsafe { geteuid() }, 0, "this attack test runs as root (CI does), to act as another user");
    // The binary, where user nobody may run it.
    let copy = out.join(program.file_name().unwrap());
    std::fs::copy(program, &copy).unwrap();
    std::fs::set_permissions(out, std::fs::Permissions::from_mode(0o755)).unwrap();
    std::fs::set_permissions(&copy, std::fs::Permissions::from_mode(0o755)).unwrap();
    std::process::Command::new(&copy)
        .args(args)
        .env_remove("PUMA_RUNTIME_DIR")
        .env_remove("XDG_RUNTIME_DIR")
        .envs(env.iter().copied())
        .uid(65534)
        .gid(65534)
        .output()
        .unwrap()
}

/// Another user's controller on the trio's namespace runs in its own private root and never
/// reaches the trio's plant: no command of it arrives.
#[test]
fn another_users_controller_never_reaches_the_trio() {
    let (_turn, ns, out) = begin("otheruser");
    let mut p = plant(&ns, &out, "plant.log", &[]);
    p.wait_ready(Duration::from_secs(20));
    let o = as_nobody(
        &bin("puma-controller"),
        &out,
        &["run", "--ns", &ns, "--startup-timeout", "2", "--no-rt"],
        &[],
    );
    let text = String::from_utf8_lossy(&o.stderr);
    eprintln!("another user: {text}");
    assert!(!o.status.success() && text.contains("no plant published state"), "{text}");
    stop(&mut p);
    let report = read_json(&out.join("plant.json"));
    assert_eq!(report["report"]["rejected_commands"], 0, "{report}");
    let (ticks, stale) = (
        report["report"]["ticks"].as_u64().unwrap(),
        report["report"]["stale_command_ticks"].as_u64().unwrap(),
    );
    assert!(
        // The first two latches are never counted stale (no command can answer state 0 in time).
        ticks > 500 && stale + 2 >= ticks,
        "no command reached the plant: {stale} of {ticks} ticks without one"
    );
}

/// A runtime directory another user made first is refused, naming it and its owner; the
/// trio does not run inside it.
#[test]
fn a_runtime_directory_another_user_made_is_refused() {
    let (_turn, ns, out) = begin("foreignroot");
    let dir = out.join("planted");
    std::fs::create_dir(&dir).unwrap();
    // SAFETY: chown of a directory the test just made.
    let path = std::ffi::CString::new(dir.to_str().unwrap()).unwrap();
    assert_eq!(unsafe { chown(path.as_ptr(), 65534, 65534) }, 0, "chown to nobody");
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).unwrap();
    let o = std::process::Command::new(bin("puma-plant"))
        .args(["run", "--ns", &ns, "--duration", "1", "--no-rt"])
        .env("PUMA_RUNTIME_DIR", &dir)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{text}");
    assert!(
        text.contains(dir.to_str().unwrap()) && text.contains("owned by uid 65534"),
        "names the path and the owner: {text}"
    );
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "nothing was made inside it");
}

/// A service pre-created by another program with a second publisher slot is refused: iceoryx2
/// alone would join it, and a second commander could publish beside the controller.
#[test]
fn a_service_precreated_with_two_publishers_is_refused() {
    use iceoryx2::prelude::*;
    let (_turn, ns, out) = begin("twopub");
    let config = wire::channels::config().unwrap();
    let node = NodeBuilder::new().config(&config).create::<wire::channels::Ipc>().unwrap();
    let name: ServiceName = format!("{ns}/command").as_str().try_into().unwrap();
    let _service = node
        .service_builder(&name)
        .publish_subscribe::<CommandV1>()
        .max_publishers(2)
        .max_subscribers(wire::channels::MAX_SUBSCRIBERS)
        .max_nodes(wire::channels::MAX_NODES)
        .subscriber_max_buffer_size(wire::channels::MAX_BUFFER)
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .enable_safe_overflow(true)
        .create()
        .unwrap();
    let o = std::process::Command::new(bin("puma-controller"))
        .args(["run", "--ns", &ns, "--startup-timeout", "2", "--no-rt", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{text}");
    assert!(
        text.contains(&format!("service `{ns}/command` exists with settings other than the trio's"))
            && text.contains("publishers: 2"),
        "{text}"
    );
}

unsafe extern "C" {
    fn geteuid() -> u32;
    fn chown(path: *const std::ffi::c_char, owner: u32, group: u32) -> i32;
}
