//! The trio under the flight recorder (`puma-monitor --why`), with injected causes: the late
//! events they make must be attributed to them. Each asserts the attribution, never a timing
//! figure. As root (the recorder is a tracefs instance): CI runs them so; they fail, never skip.

use lateness::trio::{LateEvent, Lateness, Loop, What};
use std::time::Duration;
use system_tests::{Proc, SIGINT, begin, bin, read_json};

fn assert_root() {
    // SAFETY: geteuid has no preconditions.
    assert_eq!(unsafe { libc::geteuid() }, 0, "the flight recorder needs root (CI runs these tests as root)");
}

/// What a run under the recorder found.
struct Found {
    summary: Lateness,
    events: Vec<LateEvent>,
    /// What `during` returned: the injections' windows (CLOCK_MONOTONIC ns).
    windows: Vec<(u64, u64)>,
    out: String,
}

impl Found {
    /// The events of `who` and `what` inside an injection's window (the machine makes late
    /// events of its own besides), and how many of them are of cause `kind`.
    fn injected(&self, who: Loop, what: What, kind: &str) -> (usize, usize) {
        let inside = |e: &&LateEvent| self.windows.iter().any(|(a, b)| e.at_ns >= *a && e.due_ns <= *b);
        let of: Vec<&LateEvent> =
            self.events.iter().filter(|e| e.who == who && e.what == what).filter(inside).collect();
        (of.iter().filter(|e| e.attribution.cause.kind() == kind).count(), of.len())
    }
}

/// Runs the trio with `controller` arguments for `seconds`, calling `during` with the plant
/// once it runs; returns what the monitor found.
fn run(
    test: &str,
    controller: &[&str],
    seconds: f64,
    during: impl FnOnce(&Proc) -> Vec<(u64, u64)>,
) -> Found {
    assert_root();
    let (_turn, ns, out) = begin(test);
    let (mut monitor, mut plant, mut controller) = system_tests::start_trio(
        &ns,
        &out,
        (bin("puma-plant"), &["run"]),
        system_tests::TrioArgs { monitor: &["--why"], loops: &[], controller },
    );
    controller.wait_ready(Duration::from_secs(20));
    // Past the start (the first cycles find no state yet).
    std::thread::sleep(Duration::from_millis(500));
    let windows = during(&plant);
    std::thread::sleep(Duration::from_secs_f64(seconds));
    for p in [&mut controller, &mut plant] {
        p.signal(SIGINT);
        assert!(p.wait(Duration::from_secs(20)).success());
    }
    monitor.signal(SIGINT);
    assert!(monitor.wait(Duration::from_secs(30)).success(), "see {}", out.join("monitor.log").display());
    let summary = read_json(&out.join(record::files::SUMMARY));
    let lateness: Lateness =
        serde_json::from_value(summary["lateness"].clone()).expect("summary.json has lateness");
    assert!(lateness.recorded, "the flight recorder ran: {:?}", lateness.not_recorded_because);
    let text = std::fs::read_to_string(out.join(record::files::LATE_EVENTS)).expect("late_events.jsonl");
    let events: Vec<LateEvent> =
        text.lines().map(|l| serde_json::from_str(l).expect("a late event")).collect();
    assert_eq!(
        events.len() as u64,
        lateness.events,
        "late_events.jsonl holds every event the summary counts"
    );
    eprintln!("{}", lateness.lines().join("\n"));
    Found { summary: lateness, events, windows, out: out.display().to_string() }
}

#[test]
fn the_controllers_own_overrun_is_its_own_compute() {
    // 1.2 ms of work in a 1 ms period, all the run: each cycle with a fresh state publishes
    // after its next deadline.
    let f = run("why-overload", &["--extra-load-us", "1200"], 2.0, |_| vec![(0, u64::MAX)]);
    let (own, all) = [What::DeadlineMiss, What::WokeLate]
        .iter()
        .map(|w| f.injected(Loop::Controller, *w, "own_compute"))
        .fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    eprintln!("own compute: {own} of {all}");
    assert!(all >= 100, "the overload makes late cycles: {all} ({})", f.out);
    assert!(own as f64 >= 0.95 * all as f64, "{own} of {all} late cycles are its own compute ({})", f.out);
    // The worst of the controller's own late cycles is its compute (the plant's late ticks,
    // counted from 100 us, may be worse: the host's stalls).
    let worst = f
        .summary
        .worst
        .iter()
        .find(|e| e.who == Loop::Controller && matches!(e.what, What::DeadlineMiss | What::WokeLate));
    assert_eq!(worst.map(|e| e.attribution.cause.kind()), Some("own_compute"), "{:?}", f.summary.worst);
}

#[test]
fn a_stopped_plant_is_the_controllers_peer_and_the_plants_own_stop() {
    // The plant stopped for 5 ms, 10 times: the controller's cycles meanwhile have no fresh
    // state, and the plant's next tick wakes 5 ms late.
    let f = run("why-sigstop", &[], 0.5, |plant| {
        (0..10)
            .map(|_| {
                let from = realtime::clock::monotonic_ns();
                plant.signal(libc::SIGSTOP);
                std::thread::sleep(Duration::from_millis(5));
                plant.signal(libc::SIGCONT);
                let to = realtime::clock::monotonic_ns();
                std::thread::sleep(Duration::from_millis(200));
                // The tick after the stop is late until the plant has run it.
                (from, to + 2_000_000)
            })
            .collect()
    });
    let (stopped, ticks) = f.injected(Loop::Plant, What::WokeLate, "stopped");
    let (peer, stale) = f.injected(Loop::Controller, What::StaleState, "peer");
    eprintln!("stopped: {stopped} of {ticks} late ticks; peer: {peer} of {stale} stale cycles");
    assert!(ticks >= 10, "each stop makes a late tick: {ticks} ({})", f.out);
    assert!(
        stopped as f64 >= 0.95 * ticks as f64,
        "{stopped} of {ticks} late ticks are the stop ({})",
        f.out
    );
    assert!(stale >= 10, "each stop leaves the controller without states: {stale} ({})", f.out);
    assert!(peer as f64 >= 0.95 * stale as f64, "{peer} of {stale} stale cycles are the plant's ({})", f.out);
    // The peer's own cause goes with it.
    let inside = |e: &&LateEvent| f.windows.iter().any(|(a, b)| e.at_ns >= *a && e.due_ns <= *b);
    let peers: Vec<&LateEvent> =
        f.events.iter().filter(|e| e.what == What::StaleState).filter(inside).collect();
    let with_stop = peers
        .iter()
        .filter(
            |e| matches!(&e.attribution.cause, lateness::Cause::Peer { why, .. } if why.kind() == "stopped"),
        )
        .count();
    assert!(with_stop as f64 >= 0.95 * peers.len() as f64, "{with_stop} of {} name the stop", peers.len());
}
