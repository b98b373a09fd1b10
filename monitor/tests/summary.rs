//! The trio summary's assembly (`monitor::summary::trio_summary`), without a run: what comes
//! from the plant's and the controller's reports, and what stands in when a report is missing.

use monitor::Recorder;
use monitor::live::Stalls;
use monitor::summary::{RunEnd, final_lines, trio_summary};
use record::report::{ControllerCounters, ControllerReport, PlantCounters, PlantReport, ResidentKb, WakeOn};
use record::summary::{Recording, RunMode, TrioSummary};
use scenario::{DriveView, Scenario};

fn end() -> RunEnd {
    let scenario = Scenario::<DriveView>::load("D", &[]).unwrap();
    let summariser = record::Summariser::new(&scenario);
    RunEnd {
        scenario: "D".into(),
        mode: RunMode::Lockstep,
        namespace: "summary-test".into(),
        period_s: 1e-3,
        duration_s: 0.0,
        tracking: summariser.summary([[0.0; 9]; 3], None, 0.0, 0.0),
        trace_rows: 0,
        recording: Recording::default(),
        telemetry_points: 0,
        telemetry_rate_hz: 100.0,
        zenoh: false,
        receive_queue_peak: 0,
        monitor_kb: ResidentKb::default(),
        cpu_s: None,
        steal_ms_per_cpu: None,
        steal_resolution_ms: None,
        stalls: Stalls { steal_ms: Some(20.0), plant_late_wakeups: 3, controller_late_wakeups: 4 },
    }
}

fn recorder() -> Recorder {
    Recorder::new(kinematics::IkBranch::default(), true, 1_000_000)
}

fn plant_report() -> PlantReport {
    PlantReport {
        scenario: "D".into(),
        rt_options: Default::default(),
        report: PlantCounters {
            ticks: 5000,
            command_lost_events: 2,
            late_wakeups: 7,
            longest_command_gap: 30,
            ..Default::default()
        },
        resident_kb: ResidentKb { start: Some(4000), end: Some(4100) },
        resumed: None,
    }
}

fn controller_report() -> ControllerReport {
    let mut report = ControllerCounters::default();
    report.link.cycles = 4990;
    report.link.deadline_misses = 1;
    report.link.late_wakeups = 9;
    report.link.longest_silence_ns = 12_500_000;
    ControllerReport {
        scenario: "D".into(),
        rt_options: Default::default(),
        report,
        offset_us: 150,
        wake: WakeOn::State,
        restored: None,
        resident_kb: ResidentKb { start: Some(3000), end: Some(3000) },
    }
}

#[test]
fn the_reports_counters_are_merged_in() {
    let (rec, end) = (recorder(), end());
    let s = trio_summary(&rec, &end, Some(&plant_report()), Some(&controller_report()));
    assert_eq!(s.plant.ticks, 5000);
    assert_eq!(s.plant.brakes_for_lost_commands, Some(2));
    assert_eq!((s.plant.late_wakeups, s.stalls.plant_late_wakeups), (7, 7), "the plant's own count");
    assert_eq!(s.stalls.plant_longest_command_gap_ms, Some(30.0), "30 periods of 1 ms");
    assert_eq!((s.controller.cycles, s.controller.deadline_misses), (4990, Some(1)));
    assert_eq!((s.controller.late_wakeups, s.controller.wake), (9, Some(WakeOn::State)));
    assert_eq!(s.stalls.controller_longest_state_gap_ms, Some(12.5));
    assert_eq!(
        (s.memory_kb.plant.unwrap().end, s.memory_kb.controller.unwrap().start),
        (Some(4100), Some(3000))
    );
    assert!(s.rt_options.plant.is_some() && s.rt_options.controller.is_some());
}

/// A process killed before its report (a `kill -9`) leaves its counters null, not zero: the
/// summary does not claim that nothing happened. What the monitor saw on the wire stands in
/// where it has a count of its own.
#[test]
fn a_missing_report_leaves_its_counters_null() {
    let (rec, end) = (recorder(), end());
    let s = trio_summary(&rec, &end, None, None);
    assert_eq!(s.plant.brakes_for_lost_commands, None);
    assert_eq!((s.plant.rejected_commands, s.plant.skipped_periods), (None, None));
    assert_eq!(s.plant.ticks, rec.state_gaps.received, "the states seen on the wire");
    assert_eq!(
        (s.plant.late_wakeups, s.controller.late_wakeups),
        (3, 4),
        "the late wake-ups seen in the flags"
    );
    assert_eq!((s.controller.deadline_misses, s.controller.offset_us), (None, None));
    assert_eq!(
        (s.stalls.plant_longest_command_gap_ms, s.stalls.controller_longest_state_gap_ms),
        (None, None)
    );
    assert!(s.rt_options.plant.is_none() && s.memory_kb.controller.is_none());
    let lines = final_lines(&rec, &s, &end.stalls);
    let second = &lines[1];
    assert!(second.contains("deadline misses null"), "{second}");
}

#[test]
fn the_summary_reads_back_with_its_mode_as_a_word() {
    let (rec, end) = (recorder(), end());
    let s = trio_summary(&rec, &end, Some(&plant_report()), None);
    let text = serde_json::to_string(&s).unwrap();
    assert!(text.contains(r#""mode":"lockstep""#), "{text}");
    assert_eq!(serde_json::from_str::<TrioSummary>(&text).unwrap(), s);
}
