//! `./run.sh --tui` end to end in a real terminal (tmux): the dashboard shows its panes while
//! the trio runs, `e` and `R` engage and release the e-stop, `q` stops the trio cleanly, and
//! the figures it leaves on the terminal are those of summary.json.

use std::process::Command;
use std::time::{Duration, Instant};
use system_tests::{namespace, out_dir, read_json, take_turn};

fn tmux(args: &[&str]) -> String {
    let out = Command::new("tmux").args(args).output().unwrap_or_else(|e| {
        panic!("tmux {args:?}: {e} (the dashboard test needs tmux: apt-get install tmux)")
    });
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The pane's text, waiting up to `timeout` for `done` to hold.
fn wait_for(session: &str, timeout: Duration, done: impl Fn(&str) -> bool) -> String {
    let until = Instant::now() + timeout;
    loop {
        let screen = tmux(&["capture-pane", "-p", "-t", session]);
        if done(&screen) {
            return screen;
        }
        assert!(Instant::now() < until, "timed out; the pane shows:\n{screen}");
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// The plant time the dashboard's header shows (`plant t 12.3 s`); 0 before it shows one.
fn plant_t(screen: &str) -> f64 {
    screen
        .split("plant t ")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|t| t.parse().ok())
        .unwrap_or(0.0)
}

struct Session(String);

impl Drop for Session {
    fn drop(&mut self) {
        // Not `tmux()`: a second panic while unwinding would abort and hide the first.
        let _ = Command::new("tmux").args(["kill-session", "-t", &self.0]).output();
    }
}

#[test]
fn the_dashboard_runs_in_a_terminal_stops_on_q_and_agrees_with_the_summary() {
    let _turn = take_turn();
    let ns = namespace("tui");
    let out = out_dir("tui");
    let session = Session(ns.clone());
    let script = format!(
        "{} --tui --duration 60 --ns {ns} --out {}; echo run.sh exit=$?; sleep 60",
        system_tests::run_sh().display(),
        out.display()
    );
    tmux(&["new-session", "-d", "-s", &session.0, "-x", "132", "-y", "42", &script]);
    // The build is done (`run_sh()` built what run.sh builds); the panes come up within seconds.
    let live = wait_for(&session.0, Duration::from_secs(120), |s| {
        monitor::tui::PANES.iter().all(|p| s.contains(p)) && s.contains("LIVE") && s.contains("plant t 1.")
    });
    assert!(live.contains("effort (V, limit 40)") && live.contains("scenario D"), "{live}");
    assert!(live.contains("task error (mm, log)"), "the error on a log axis: {live}");
    // Let it run 3 s of plant time, freeze and unfreeze, then stop it from the keyboard.
    let t = plant_t(&live);
    wait_for(&session.0, Duration::from_secs(60), |s| plant_t(s) >= t + 3.0);
    tmux(&["send-keys", "-t", &session.0, "p"]);
    wait_for(&session.0, Duration::from_secs(10), |s| s.contains("FROZEN"));
    tmux(&["send-keys", "-t", &session.0, "p"]);
    wait_for(&session.0, Duration::from_secs(10), |s| s.contains("LIVE"));
    // `e` engages the plant's e-stop: the header shows what the plant's states say; `R`
    // releases it.
    tmux(&["send-keys", "-t", &session.0, "e"]);
    let engaged = wait_for(&session.0, Duration::from_secs(10), |s| s.contains("E-STOP"));
    let t = plant_t(&engaged);
    wait_for(&session.0, Duration::from_secs(60), |s| plant_t(s) >= t + 1.0);
    tmux(&["send-keys", "-t", &session.0, "R"]);
    let released =
        wait_for(&session.0, Duration::from_secs(10), |s| !s.contains("E-STOP") && s.contains("LIVE"));
    let t = plant_t(&released);
    wait_for(&session.0, Duration::from_secs(60), |s| plant_t(s) >= t + 2.0);
    tmux(&["send-keys", "-t", &session.0, "q"]);
    let end = wait_for(&session.0, Duration::from_secs(60), |s| s.contains("run.sh exit="));
    // tmux wraps long lines at the pane's width: join them back before reading the figures.
    let text = end.replace('\n', "");
    assert!(text.contains("run.sh exit=0"), "{end}");

    let summary = read_json(&out.join("summary.json"));
    let duration = summary["duration_s"].as_f64().unwrap();
    assert!(duration > 3.0 && duration < 50.0, "q stopped the run early: {duration} s");
    let e = &summary["tracking"]["task_error_m"];
    let wake = &summary["controller"]["wake_latency_us"];
    let expect = [
        format!(
            "final: {} cycles, task error rms {:.3} mm, last 2 s max {:.4} mm",
            summary["monitor"]["channels"]["telemetry"]["received"],
            e["rms"].as_f64().unwrap() * 1e3,
            e["steady_max"].as_f64().unwrap() * 1e3
        ),
        format!(
            "final: wake-up p50/p99/max {:.0}/{:.0}/{:.0} us, deadline misses {}, lost samples {}",
            wake["p50"].as_f64().unwrap(),
            wake["p99"].as_f64().unwrap(),
            wake["max"].as_f64().unwrap(),
            summary["controller"]["deadline_misses"],
            summary["monitor"]["lost_samples"]
        ),
    ];
    for line in expect {
        assert!(text.contains(&line), "the terminal lacks `{line}`:\n{end}");
    }
    assert!(text.contains("run.sh: stop asked from the dashboard") || out.join("run.sh.log").exists());
    let s = record::summary::TrioSummary::read(&out.join("summary.json")).expect("a TrioSummary");
    let sent: Vec<(&str, &str, Option<bool>)> =
        s.estop.iter().map(|r| (r.action.as_str(), r.source.as_str(), r.accepted)).collect();
    assert_eq!(
        sent,
        [("engage", "dashboard", Some(true)), ("release", "dashboard", Some(true))],
        "{:?}",
        s.estop
    );
    assert_eq!(s.estop[0].ticks_to_braked, Some(1), "{:?}", s.estop[0]);
}
