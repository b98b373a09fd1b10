//! The trio's `summary.json`, assembled: the monitor's own figures with the plant's and the
//! controller's reports merged in, and the two lines a run ends with.

use crate::Recorder;
use crate::live::Stalls;
use record::hgrm;
use record::report::{ControllerReport, PlantReport, ResidentKb};
use record::summary::{
    Channels, ControllerSection, Latency, Memory, MonitorSection, PlantSection, Recording, RtOptions,
    RunMode, TrioSummary,
};

/// What a run ended with, besides the recorder: the monitor's side of its summary.
#[derive(Debug, Clone)]
pub struct RunEnd {
    /// The scenario's name.
    pub scenario: String,
    /// How the trio was paced.
    pub mode: RunMode,
    /// The iceoryx2 namespace.
    pub namespace: String,
    /// The control period (s).
    pub period_s: f64,
    /// Simulated time covered (s).
    pub duration_s: f64,
    /// The tracking figures over every tick.
    pub tracking: record::Summary,
    /// Rows written to trace.csv.
    pub trace_rows: u64,
    /// What was recorded, and where.
    pub recording: Recording,
    /// Downsampled points sent to the dashboard and Zenoh.
    pub telemetry_points: u64,
    /// Their rate (Hz).
    pub telemetry_rate_hz: f64,
    /// Whether they also went out over Zenoh.
    pub zenoh: bool,
    /// The receiver's deepest queue (samples).
    pub receive_queue_peak: usize,
    /// The monitor's resident memory.
    pub monitor_kb: ResidentKb,
    /// The monitor's CPU time (s).
    pub cpu_s: Option<f64>,
    /// The hypervisor's steal time per CPU over the run (ms), and its resolution (ms).
    pub steal_ms_per_cpu: Option<Vec<f64>>,
    /// The steal clock's resolution (ms).
    pub steal_resolution_ms: Option<f64>,
    /// What the machine cost, as the monitor saw it.
    pub stalls: Stalls,
}

/// The summary of a run: the monitor's own figures, with the plant's and the controller's
/// reports merged in. A missing report leaves its counters null, or the monitor's own count
/// where it has one (ticks and cycles seen on the wire, late wake-ups seen in the flags).
pub fn trio_summary(
    rec: &Recorder,
    end: &RunEnd,
    plant: Option<&PlantReport>,
    ctrl: Option<&ControllerReport>,
) -> TrioSummary {
    let stalls = &end.stalls;
    let c = ctrl.map(|c| c.report.link);
    let p = plant.map(|p| p.report);
    let plant_late_wakeups = p.map_or(stalls.plant_late_wakeups, |p| p.late_wakeups);
    let controller_late_wakeups = c.map_or(stalls.controller_late_wakeups, |c| c.late_wakeups);
    TrioSummary {
        scenario: end.scenario.clone(),
        mode: end.mode,
        namespace: end.namespace.clone(),
        duration_s: end.duration_s,
        rt_options: RtOptions {
            plant: plant.map(|p| p.rt_options.clone()),
            controller: ctrl.map(|c| c.rt_options.clone()),
        },
        controller: controller_section(rec, ctrl, controller_late_wakeups),
        plant: PlantSection {
            ticks: p.map_or(rec.state_gaps.received, |p| p.ticks),
            stale_command_ticks: p.map(|p| p.stale_command_ticks),
            rejected_commands: p.map(|p| p.rejected_commands),
            skipped_periods: p.map(|p| p.skipped_periods),
            late_commands: p.map(|p| p.late_commands),
            brakes_for_lost_commands: p.map(|p| p.command_lost_events),
            late_wakeups: plant_late_wakeups,
            tick_latency_us: hgrm::percentiles(&rec.tick),
        },
        latency: Latency { sensor_to_actuator_us: hgrm::percentiles(&rec.sensor_to_actuator) },
        stalls: record::summary::Stalls {
            steal_ms: stalls.steal_ms,
            steal_ms_per_cpu: end.steal_ms_per_cpu.clone(),
            steal_resolution_ms: end.steal_resolution_ms,
            plant_late_wakeups,
            controller_late_wakeups,
            plant_skipped_periods: p.map(|p| p.skipped_periods),
            controller_skipped_periods: c.map(|c| c.skipped_periods),
            // The longest gaps the loops rode out: periods the plant ran without a fresh command
            // (its grace window must be longer), and the controller's longest time without a
            // fresh state (its state timeout must be longer).
            plant_longest_command_gap_ms: p.map(|p| p.longest_command_gap as f64 * end.period_s * 1e3),
            controller_longest_state_gap_ms: c.map(|c| c.longest_silence_ns as f64 * 1e-6),
        },
        monitor: MonitorSection {
            samples: rec.samples(),
            lost_samples: rec.lost(),
            channels: Channels {
                state: rec.state_gaps.count(),
                command: rec.command_gaps.count(),
                telemetry: rec.telemetry_gaps.count(),
            },
            trace_rows: end.trace_rows,
            recording: end.recording.clone(),
            telemetry_points: end.telemetry_points,
            telemetry_rate_hz: end.telemetry_rate_hz,
            plant_restarts: rec.plant_restarts(),
            receive_queue_peak: end.receive_queue_peak,
            resident_kb: end.monitor_kb,
            cpu_s: end.cpu_s,
            zenoh: end.zenoh,
        },
        memory_kb: Memory {
            plant: plant.map(|p| p.resident_kb),
            controller: ctrl.map(|c| c.resident_kb),
            monitor: end.monitor_kb,
        },
        tracking: end.tracking.clone(),
        faults: rec.faults(),
        estop: rec.estop_records().to_vec(),
        supervision: None,
        lateness: None,
    }
}

/// The controller's section: its report's counters, else what the telemetry showed.
fn controller_section(
    rec: &Recorder,
    ctrl: Option<&ControllerReport>,
    late_wakeups: u64,
) -> ControllerSection {
    let c = ctrl.map(|c| c.report.link);
    let last = rec.last_telemetry().copied();
    ControllerSection {
        cycles: c.map_or(rec.telemetry_gaps.received, |c| c.cycles),
        deadline_misses: c.map(|c| c.deadline_misses).or(last.map(|t| t.late_cycles)),
        skipped_periods: c.map(|c| c.skipped_periods).or(last.map(|t| t.skipped_periods)),
        stale_state_cycles: c.map(|c| c.stale_state_cycles),
        rejected_states: c.map(|c| c.rejected_states),
        plant_lost_events: c.map(|c| c.plant_lost_events),
        late_wakeups,
        offset_us: ctrl.map(|c| c.offset_us),
        wake: ctrl.map(|c| c.wake),
        wake_latency_us: hgrm::percentiles(&rec.wake),
        woken_by_state: rec.woken_by_state,
        state_to_wake_us: hgrm::percentiles(&rec.state_wake),
        drain_us: hgrm::percentiles(&rec.drain),
        compute_us: hgrm::percentiles(&rec.compute),
        publish_us: hgrm::percentiles(&rec.publish),
        state_age_us: hgrm::percentiles(&rec.state_age),
    }
}

/// The two lines a run ends with, on the terminal and the dashboard.
pub fn final_lines(rec: &Recorder, summary: &TrioSummary, stalls: &Stalls) -> Vec<String> {
    let wake = hgrm::percentiles(&rec.wake);
    let e = summary.tracking.task_error_m.as_ref();
    let woken_by_state = match hgrm::percentiles(&rec.state_wake) {
        w if w.count > 0 => format!(
            ", {} cycles woken by the state: state to wake-up p50/p99/max {:.0}/{:.0}/{:.0} us",
            w.count, w.p50, w.p99, w.max
        ),
        _ => String::new(),
    };
    let mut lines = vec![
        format!(
            "puma-monitor: final: {} cycles, task error rms {:.3} mm, last 2 s max {:.4} mm",
            rec.telemetry_gaps.received,
            e.map_or(f64::NAN, |e| e.rms * 1e3),
            e.map_or(f64::NAN, |e| e.steady_max * 1e3)
        ),
        format!(
            "puma-monitor: final: wake-up p50/p99/max {:.0}/{:.0}/{:.0} us, deadline misses {}, lost samples {}, {}{}, faults {}",
            wake.p50,
            wake.p99,
            wake.max,
            summary.controller.deadline_misses.map_or("null".to_owned(), |d| d.to_string()),
            rec.lost(),
            stalls,
            woken_by_state,
            rec.faults().iter().map(|f| format!("{}x{}", f.label(), f.count)).collect::<Vec<_>>().join(" ")
        ),
    ];
    if let Some(l) = &summary.lateness {
        let recorded = if l.recorded { "" } else { " (no flight recorder: the telemetry's causes only)" };
        lines.push(format!("puma-monitor: final: {} late events, and why{recorded}:", l.events));
        lines.extend(l.lines().into_iter().map(|c| format!("puma-monitor: final:   {c}")));
    }
    lines
}
