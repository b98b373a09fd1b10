//! `puma-bench why` with a known cause injected: the attribution is asserted, never the timing.
//! Root only (SCHED_FIFO, tracefs); without root the tests fail saying so, they do not skip.

use serde_json::Value;
use std::sync::Mutex;

/// One run at a time: a hog of one test would make another's loop late.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn why(args: &[&str]) -> Value {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    // SAFETY: geteuid has no preconditions.
    assert_eq!(
        unsafe { libc::geteuid() },
        0,
        "puma-bench why needs root (SCHED_FIFO and tracefs): run the tests as root"
    );
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_puma-bench"))
        .args(["why", "--json"])
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "puma-bench why {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn causes(report: &Value) -> &Vec<Value> {
    report["late"].as_array().unwrap()
}

/// The late wake-ups due inside one of the injection's spans (from, to + `after_ns`).
fn due_in<'a>(report: &'a Value, spans: &[(u64, u64)], after_ns: u64) -> Vec<&'a Value> {
    causes(report)
        .iter()
        .filter(|l| {
            let due = l["due_ns"].as_u64().unwrap();
            spans.iter().any(|&(from, to)| due >= from && due < to + after_ns)
        })
        .collect()
}

#[test]
fn the_late_wake_ups_a_fifo_hog_causes_are_attributed_to_it_by_name_and_pid() {
    let r = why(&["--duration", "5", "--hog", "3"]);
    let hog = r["inject_pid"].as_u64().unwrap();
    let bursts: Vec<(u64, u64)> = serde_json::from_value(r["bursts_ns"].clone()).unwrap();
    assert!(bursts.len() >= 9, "a burst every 500 ms over 5 s: {}", bursts.len());
    // A late wake-up the hog caused: the loop was due while a burst ran. The hog stamps its
    // burst's start once it runs, some 30 us after its timer; a wake-up due on the same
    // millisecond, just before the stamp, is held by the hog too (the CI of 8c4b615: 0 of 11
    // counted, every late one due 29 us before its burst's stamp).
    let from_its_timer: Vec<(u64, u64)> =
        bursts.iter().map(|&(from, to)| (from.saturating_sub(200_000), to)).collect();
    let caused = due_in(&r, &from_its_timer, 0);
    assert!(
        caused.len() >= bursts.len() - 1,
        "{} late wake-ups in {} bursts ({} late in all, by cause {}; bursts {bursts:?}; late {:?})",
        caused.len(),
        bursts.len(),
        r["late_wakeups"],
        r["by_cause"],
        causes(&r).iter().map(|l| l["due_ns"].clone()).collect::<Vec<_>>()
    );
    let named = caused
        .iter()
        .filter(|l| {
            l["cause"] == "preempted" && l["comm"] == "puma-why-inject" && l["pid"].as_u64() == Some(hog)
        })
        .count();
    let share = named as f64 / caused.len() as f64;
    eprintln!(
        "the hog caused {} late wake-ups; {named} attributed to it by name and pid ({:.1} %)",
        caused.len(),
        100.0 * share
    );
    assert!(share >= 0.95, "{named} of {} attributed to the hog: {caused:#?}", caused.len());
    for l in caused.iter().filter(|l| l["pid"].as_u64() == Some(hog)) {
        // SCHED_FIFO 90: kernel priority 9, above the loop's 18.
        assert_eq!((l["prio"].as_i64(), l["below_the_loop"].as_bool()), (Some(9), Some(false)), "{l}");
    }
}

#[test]
fn loopback_traffic_on_the_loop_cpu_is_named_not_unexplained() {
    let r = why(&["--duration", "3", "--loopback"]);
    let recorded: Vec<&Value> = causes(&r).iter().filter(|l| l["cause"] != "not_recorded").collect();
    assert!(!recorded.is_empty(), "loopback TCP on the loop's CPU made no late wake-up: {r}");
    let unexplained = recorded.iter().filter(|l| l["cause"] == "unexplained").count();
    let injection = recorded
        .iter()
        .filter(|l| {
            let comm = l["comm"].as_str().unwrap_or("");
            comm.starts_with("puma-why-") || l["action"] == "NET_RX"
        })
        .count();
    eprintln!(
        "{} late wake-ups recorded ({} not): {injection} named the loopback's threads or NET_RX, {unexplained} unexplained; by cause {}",
        recorded.len(),
        causes(&r).len() - recorded.len(),
        r["by_cause"]
    );
    assert!(unexplained * 10 <= recorded.len(), "more than 10 % unexplained");
    assert!(injection * 2 > recorded.len(), "most late wake-ups name the injected load");
}

#[test]
fn the_late_wake_ups_network_softirqs_cause_name_net_rx() {
    let r = why(&["--duration", "3", "--softirq"]);
    let bursts: Vec<(u64, u64)> = serde_json::from_value(r["bursts_ns"].clone()).unwrap();
    assert!(bursts.len() >= 50, "a 10 ms burst every 50 ms over 3 s: {}", bursts.len());
    // A late wake-up the bursts caused: due while one sent, or in the 2 ms after (the packets
    // it sent are still being received).
    let caused = due_in(&r, &bursts, 2_000_000);
    let net_rx = caused.iter().filter(|l| l["cause"] == "softirq" && l["action"] == "NET_RX").count();
    eprintln!(
        "{} late wake-ups in {} bursts, {net_rx} named NET_RX; by cause {}",
        caused.len(),
        bursts.len(),
        r["by_cause"]
    );
    // Each burst holds the loop's CPU in NET_RX for milliseconds here: several late wake-ups.
    assert!(caused.len() * 2 >= bursts.len(), "{} late wake-ups in {} bursts", caused.len(), bursts.len());
    assert!(net_rx * 100 >= caused.len() * 95, "{net_rx} of {} named NET_RX: {caused:#?}", caused.len());
}

#[test]
fn the_late_wake_ups_the_loops_own_page_faults_cause_name_them() {
    let r = why(&["--duration", "3", "--page-faults", "16"]);
    let touches: Vec<(u64, u64)> = serde_json::from_value(r["bursts_ns"].clone()).unwrap();
    assert!(touches.len() >= 5, "a touch every 500 ms over 3 s: {}", touches.len());
    // The wake-ups due while the loop was touching its memory.
    let caused = due_in(&r, &touches, 0);
    let named =
        caused.iter().filter(|l| l["cause"] == "page_faults" && l["count"].as_u64() > Some(0)).count();
    eprintln!(
        "{} late wake-ups in {} touches, {named} named page_faults; by cause {}",
        caused.len(),
        touches.len(),
        r["by_cause"]
    );
    assert!(
        caused.len() + 1 >= touches.len(),
        "{} late wake-ups in {} touches: {r}",
        caused.len(),
        touches.len()
    );
    assert!(named * 100 >= caused.len() * 95, "{named} of {} named page_faults: {caused:#?}", caused.len());
}

#[test]
fn without_the_recorder_the_loop_runs_alike_and_classifies_nothing() {
    let r = why(&["--duration", "1", "--no-recorder", "--threshold-us", "1"]);
    assert_eq!((r["recorded"].as_bool(), causes(&r).len()), (Some(false), 0));
    assert_eq!(r["cycles"], 1000);
    // Every wake-up is at least 1 us late: the clock read comes after the wake-up.
    assert!(r["late_wakeups"].as_u64().unwrap() > 900, "{r}");
    let [p50, p99, _, max]: [f64; 4] = serde_json::from_value(r["wake_latency_us"].clone()).unwrap();
    assert!(p50 <= p99 && p99 <= max);
}
