//! How a run ends: its exit status, and what the launcher adds to the monitor's summary (the
//! supervision's outages, the death that ended the run) and says in its final lines. Pure
//! functions of what happened, tested without a trio.

use crate::plan::Plan;
use crate::supervise::{Outage, Process, Supervision};
use record::summary::{Fault, FaultKind, TrioSummary};

/// The exit status of a run (run.sh's).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// Every process succeeded.
    Succeeded = 0,
    /// A process failed (named in the messages), or the run could not start.
    Failed = 1,
    /// A bad option.
    BadOption = 2,
    /// SIGINT or SIGTERM.
    Interrupted = 130,
}

impl Exit {
    /// As the process's exit code.
    pub fn code(self) -> i32 {
        self as i32
    }
}

/// How the waiting ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// The real-time run's duration passed.
    Duration,
    /// SIGINT or SIGTERM.
    Interrupted,
    /// The dashboard's `q`.
    StopAsked,
    /// A process ended the run (an unsupervised one died, or one ran out of restarts), this
    /// many ms into the run.
    Died(Process, u64),
    /// Lockstep: the loops finished.
    Finished,
}

/// The signal that ended a process, from its exit status as a shell reports it.
pub fn signal_of(exit_status: i32) -> Option<i32> {
    (exit_status > 128).then_some(exit_status - 128)
}

/// The run's exit status, from how it ended, each process's exit status and whether the one
/// that ended it `gave_up` (a supervised process out of restarts); and the processes that failed.
pub fn exit_of(end: End, statuses: &[(Process, i32)], gave_up: bool) -> (Exit, Vec<Process>) {
    let failed: Vec<Process> = statuses
        .iter()
        .filter(|&&(_, rc)| rc != 0 && rc != Exit::Interrupted.code())
        .map(|&(p, _)| p)
        .collect();
    let exit = match end {
        End::Interrupted => Exit::Interrupted,
        End::Died(..) if gave_up => Exit::Failed,
        _ if !failed.is_empty() => Exit::Failed,
        _ => Exit::Succeeded,
    };
    (exit, failed)
}

/// The outage of `p`, which died with `exit_status` at `died_ms` into the run: back at `up_ms`
/// with its new log, or (`None`) given up.
pub fn outage(p: Process, exit_status: i32, died_ms: u64, back: Option<(u64, Option<String>)>) -> Outage {
    Outage {
        process: p.name().into(),
        exit_status,
        signal: signal_of(exit_status),
        at_s: died_ms as f64 * 1e-3,
        down_ms: back.as_ref().map(|(up_ms, _)| up_ms - died_ms),
        restarted: back.is_some(),
        log: back.and_then(|(_, log)| log),
    }
}

/// The outages, with what the others did meanwhile, into the summary.
pub fn add_supervision(summary: &mut TrioSummary, plan: &Plan, outages: Vec<Outage>) {
    let mut respawn: Vec<String> = plan.supervised.iter().map(|p| p.name().to_owned()).collect();
    respawn.sort_unstable();
    summary.supervision = Some(Supervision {
        respawn,
        max_restarts: plan.policy.max_restarts,
        restart_window_s: plan.policy.restart_window_ms / 1000,
        recovered: outages.iter().all(|o| o.restarted),
        outages,
        controller_cycles_held: summary.fault_count(FaultKind::PlantLost),
        plant_ticks_braked_for_lost_commands: summary.fault_count(FaultKind::CommandLost),
    });
}

/// The process whose death ended the run, into the summary's faults.
pub fn add_death(summary: &mut TrioSummary, p: Process, exit_status: i32, died_ms: u64) {
    let at_s = died_ms as f64 / 1e3;
    summary.faults.push(Fault {
        kind: FaultKind::ProcessDied,
        count: 1,
        first_s: at_s,
        last_s: at_s,
        process: Some(p.name().into()),
        exit_status: Some(exit_status),
        signal: signal_of(exit_status),
        ..Fault::default()
    });
}

/// The run in two lines: what the machine did (and, with `--why`, why the late events were
/// late), then the loop's timing and tracking (last, where a user looks); then a line per
/// process whose death ended the run.
pub fn final_lines(s: &TrioSummary) -> Vec<String> {
    let c = &s.controller;
    let e = s.tracking.task_error_m.as_ref();
    let (w, what) = if c.state_to_wake_us.count > c.wake_latency_us.count {
        (&c.state_to_wake_us, "state to wake-up")
    } else {
        (&c.wake_latency_us, "wake latency")
    };
    // A counter is missing when its process's report is (it died before writing it).
    let opt =
        |v: Option<u64>, who: &str| v.map_or(format!("unknown ({who} report missing)"), |v| v.to_string());
    let headline = format!(
        "{} cycles, {} deadline misses, {what} p50/p99/max {:.0}/{:.0}/{:.0} us, lost samples {}; task error rms {:.3} mm, last 2 s max {:.4} mm",
        c.cycles,
        opt(c.deadline_misses, "controller"),
        w.p50,
        w.p99,
        w.max,
        s.monitor.lost_samples,
        e.map_or(f64::NAN, |e| 1e3 * e.rms),
        e.map_or(f64::NAN, |e| 1e3 * e.steady_max),
    );
    let st = &s.stalls;
    let steal = st.steal_ms.map_or("?".to_owned(), |v| format!("{v:.0}"));
    let mut lines = vec![format!(
        "the machine: steal {steal} ms, late wake-ups plant {} controller {}; brakes for lost commands {}, plant lost {}",
        st.plant_late_wakeups,
        st.controller_late_wakeups,
        opt(s.plant.brakes_for_lost_commands, "plant"),
        opt(c.plant_lost_events, "controller"),
    )];
    if let Some(l) = &s.lateness {
        let recorded = if l.recorded { "" } else { " (no flight recorder: the telemetry's causes only)" };
        let causes = if l.events == 0 { String::new() } else { format!(": {}", l.lines().join("; ")) };
        lines.push(format!(
            "why late: {} late events, {} with a named cause{recorded}{causes} (summary.json, late_events.jsonl)",
            l.events, l.named
        ));
    }
    lines.push(headline);
    for f in s.faults.iter().filter(|f| f.kind == FaultKind::ProcessDied) {
        let how = f
            .signal
            .map_or(format!("exit status {}", f.exit_status.unwrap_or(0)), |sig| format!("signal {sig}"));
        lines.push(format!(
            "{} died {:.1} s into the run ({how}): summary.json's faults say so",
            f.process.as_deref().unwrap_or("?"),
            f.first_s
        ));
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The summary of a real run: `puma-launch --lockstep --duration 0.3` (the monitor's
    /// summary.json before the launcher's additions).
    fn lockstep_summary() -> TrioSummary {
        serde_json::from_str(include_str!("../tests/data/lockstep-summary.json")).expect("a summary")
    }

    #[test]
    fn the_late_events_causes_come_before_the_headline() {
        let mut s = lockstep_summary();
        let mut l = lateness::trio::Lateness { recorded: true, ..Default::default() };
        l.add(lateness::trio::LateEvent {
            who: lateness::trio::Loop::Plant,
            what: lateness::trio::What::WokeLate,
            cycle: 7,
            due_ns: 1,
            at_ns: 2,
            attribution: lateness::Attribution {
                cause: lateness::Cause::VcpuNotRunning,
                late_us: 1500.0,
                evidence: vec![],
                events: 0,
                page_faults: 0,
            },
        });
        s.lateness = Some(l);
        let lines = final_lines(&s);
        assert_eq!(lines.len(), 3);
        assert_eq!(
            lines[1],
            "why late: 1 late events, 1 with a named cause: plant.woke_late 1: vcpu_not_running 1 (summary.json, late_events.jsonl)"
        );
        assert!(lines[2].contains("cycles"), "{lines:?}");
    }

    #[test]
    fn the_exit_status_names_what_ended_the_run() {
        let ok = [(Process::Plant, 0), (Process::Controller, 0), (Process::Monitor, 0)];
        assert_eq!(exit_of(End::Duration, &ok, false), (Exit::Succeeded, vec![]));
        // A process stopped by the launcher's SIGINT reports 130: not a failure.
        let stopped = [(Process::Plant, 130), (Process::Controller, 0)];
        assert_eq!(exit_of(End::StopAsked, &stopped, false).0, Exit::Succeeded);
        let killed = [(Process::Plant, 137), (Process::Controller, 0)];
        assert_eq!(
            exit_of(End::Died(Process::Plant, 3000), &killed, false),
            (Exit::Failed, vec![Process::Plant])
        );
        // Interrupted wins over a failure on the way out.
        assert_eq!(exit_of(End::Interrupted, &killed, false).0, Exit::Interrupted);
        // A supervised process that ran out of restarts fails the run, even if its last exit was 0.
        let restarted = [(Process::Plant, 0)];
        assert_eq!(exit_of(End::Died(Process::Plant, 9), &restarted, true).0, Exit::Failed);
        assert_eq!(
            [Exit::Succeeded, Exit::Failed, Exit::BadOption, Exit::Interrupted].map(Exit::code),
            [0, 1, 2, 130]
        );
    }

    #[test]
    fn a_death_is_a_fault_and_a_final_line() {
        let mut s = lockstep_summary();
        add_death(&mut s, Process::Plant, 137, 3200);
        assert_eq!(s.fault_count(FaultKind::ProcessDied), 1);
        assert_eq!(s.faults[0].signal, Some(9));
        let lines = final_lines(&s);
        assert_eq!(lines.len(), 3);
        assert_eq!(lines[2], "plant died 3.2 s into the run (signal 9): summary.json's faults say so");
        assert!(lines[1].starts_with("300 cycles, 0 deadline misses"), "{}", lines[1]);
        // A process that died before writing its report leaves its counters unknown, not "None".
        s.controller.deadline_misses = None;
        s.plant.brakes_for_lost_commands = None;
        let lines = final_lines(&s);
        assert!(lines[1].contains("unknown (controller report missing) deadline misses"), "{}", lines[1]);
        assert!(lines[0].contains("brakes for lost commands unknown (plant report missing)"), "{}", lines[0]);
    }

    #[test]
    fn the_supervision_section_counts_the_outages() {
        use clap::Parser;
        let args =
            crate::Args::try_parse_from(["run.sh", "--respawn", "plant", "--respawn", "controller"]).unwrap();
        let plan = Plan::new(&args, "out".into(), "bin".into()).unwrap();
        let mut s = lockstep_summary();
        let outages = vec![
            outage(Process::Plant, 137, 3000, Some((3412, Some("plant.restart1.log".into())))),
            outage(Process::Controller, 1, 5000, None),
        ];
        assert_eq!(outages[0].down_ms, Some(412));
        add_supervision(&mut s, &plan, outages);
        let sup = s.supervision.unwrap();
        assert_eq!(sup.respawn, ["controller", "plant"]);
        assert_eq!((sup.max_restarts, sup.restart_window_s), (5, 60));
        assert!(!sup.recovered, "the controller was given up");
    }
}
