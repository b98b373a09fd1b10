//! `summary.json` of a trio run, typed: the monitor writes it, the launcher adds its
//! supervision section, the benchmark's report reads it.

use crate::hgrm::Percentiles;
use crate::metrics::Summary;
use crate::report::{ResidentKb, WakeOn};
use realtime::RtReport;
use serde::{Deserialize, Serialize};

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrioSummary {
    /// Scenario name.
    pub scenario: String,
    /// `realtime` or `lockstep`.
    pub mode: RunMode,
    /// The iceoryx2 namespace.
    pub namespace: String,
    /// Simulated time covered (s).
    pub duration_s: f64,
    /// What the OS granted each loop (null: its report was missing).
    pub rt_options: RtOptions,
    /// The controller's counters and timing.
    pub controller: ControllerSection,
    /// The plant's counters and timing.
    pub plant: PlantSection,
    /// End-to-end latency.
    pub latency: Latency,
    /// What the machine, not the loop, did.
    pub stalls: Stalls,
    /// The monitor's own counters and what it recorded.
    pub monitor: MonitorSection,
    /// Resident memory of the three.
    pub memory_kb: Memory,
    /// The tracking figures, over every tick.
    pub tracking: Summary,
    /// Fault kinds seen on the wire.
    pub faults: Vec<Fault>,
    /// Every e-stop request the monitor saw, with the plant's answer.
    #[serde(default)]
    pub estop: Vec<EstopRecord>,
    /// Added by the launcher when it supervised processes (`--respawn`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub supervision: Option<Supervision>,
    /// Every late event and its cause (`--why`): counts per loop and cause, the worst with
    /// their evidence.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lateness: Option<lateness::trio::Lateness>,
}

/// How the trio was paced.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum RunMode {
    /// Each loop on its own clock, as on a real arm.
    #[default]
    Realtime,
    /// The plant advances only when the controller has answered: deterministic.
    Lockstep,
}

impl RunMode {
    /// `realtime` or `lockstep`, as in summary.json and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Realtime => "realtime",
            Self::Lockstep => "lockstep",
        }
    }
}

/// The real-time options in force, per loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct RtOptions {
    /// The plant's.
    pub plant: Option<RtReport>,
    /// The controller's.
    pub controller: Option<RtReport>,
}

/// The controller's section. Counters are null when its report was missing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerSection {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles whose command was published after the next period had begun.
    pub deadline_misses: Option<u64>,
    /// Periods the schedule skipped.
    pub skipped_periods: Option<u64>,
    /// Cycles without a fresh state.
    pub stale_state_cycles: Option<u64>,
    /// States rejected as implausible or foreign.
    pub rejected_states: Option<u64>,
    /// Times the plant was declared lost (hold commands sent).
    pub plant_lost_events: Option<u64>,
    /// Wake-ups a whole period or more late.
    pub late_wakeups: u64,
    /// The cycle's deadline after the tick (us).
    pub offset_us: Option<u64>,
    /// What started a cycle.
    pub wake: Option<WakeOn>,
    /// Timer wake-ups: at or after the deadline.
    pub wake_latency_us: Percentiles,
    /// Cycles the state woke before their deadline.
    pub woken_by_state: u64,
    /// How long after the state's sampling those cycles woke.
    pub state_to_wake_us: Percentiles,
    /// Draining the subscribers.
    pub drain_us: Percentiles,
    /// Drain to command ready: the controller's work.
    pub compute_us: Percentiles,
    /// Publishing the command.
    pub publish_us: Percentiles,
    /// Age of the state when drained.
    pub state_age_us: Percentiles,
}

/// The plant's section. Counters are null when its report was missing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantSection {
    /// Ticks run.
    pub ticks: u64,
    /// Ticks without a fresh command.
    pub stale_command_ticks: Option<u64>,
    /// Commands rejected.
    pub rejected_commands: Option<u64>,
    /// Periods the schedule skipped.
    pub skipped_periods: Option<u64>,
    /// Commands that missed the latch of the state they answer (applied at the next).
    pub late_commands: Option<u64>,
    /// Times the brake went on because the grace window ran out without a command.
    pub brakes_for_lost_commands: Option<u64>,
    /// Wake-ups a whole period or more late.
    pub late_wakeups: u64,
    /// The plant's own wake-up lateness.
    pub tick_latency_us: Percentiles,
}

/// End-to-end latency.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Latency {
    /// A state's sampling to the command answering it applied.
    pub sensor_to_actuator_us: Percentiles,
}

/// What the machine did: the hypervisor's steal time, late wake-ups, the longest gaps ridden out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct Stalls {
    /// Steal time over the run, all CPUs (ms).
    pub steal_ms: Option<f64>,
    /// Per CPU (ms).
    pub steal_ms_per_cpu: Option<Vec<f64>>,
    /// The kernel's resolution of it (ms).
    pub steal_resolution_ms: Option<f64>,
    /// The plant's late wake-ups.
    pub plant_late_wakeups: u64,
    /// The controller's late wake-ups.
    pub controller_late_wakeups: u64,
    /// The plant's skipped periods.
    pub plant_skipped_periods: Option<u64>,
    /// The controller's skipped periods.
    pub controller_skipped_periods: Option<u64>,
    /// The longest time the plant ran without a fresh command (ms).
    pub plant_longest_command_gap_ms: Option<f64>,
    /// The controller's longest time without a fresh state (ms).
    pub controller_longest_state_gap_ms: Option<f64>,
}

/// Samples received and missing on one channel.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChannelCount {
    /// Samples received.
    pub received: u64,
    /// Samples missing between received ones.
    pub lost: u64,
}

/// The three channels.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Channels {
    /// `<ns>/state`.
    pub state: ChannelCount,
    /// `<ns>/command`.
    pub command: ChannelCount,
    /// `<ns>/telemetry`.
    pub telemetry: ChannelCount,
}

/// What was recorded.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Recording {
    /// One tick in this many.
    pub every: u64,
    /// run.mcap and its continuations, in order.
    pub mcap_files: Vec<String>,
    /// Their total size (B).
    pub mcap_bytes: u64,
    /// The split size (MB).
    pub mcap_split_mb: u64,
    /// trace.csv's size (B).
    pub trace_bytes: u64,
}

/// The monitor's section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MonitorSection {
    /// Samples received on the three channels.
    pub samples: u64,
    /// Sequence gaps on the three channels.
    pub lost_samples: u64,
    /// Per channel.
    pub channels: Channels,
    /// Rows written to trace.csv.
    pub trace_rows: u64,
    /// What was recorded.
    pub recording: Recording,
    /// Downsampled points for the dashboard and Zenoh.
    pub telemetry_points: u64,
    /// Their rate (Hz).
    pub telemetry_rate_hz: f64,
    /// Plants the controller locked onto after the first.
    pub plant_restarts: u64,
    /// Most samples waiting between the receiving and the recording thread.
    pub receive_queue_peak: usize,
    /// Its resident memory.
    pub resident_kb: ResidentKb,
    /// CPU time of all its threads over the run (s).
    pub cpu_s: Option<f64>,
    /// Whether it published over Zenoh.
    pub zenoh: bool,
}

/// Resident memory at the start of the loop and at its end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Memory {
    /// The plant's.
    pub plant: Option<ResidentKb>,
    /// The controller's.
    pub controller: Option<ResidentKb>,
    /// The monitor's.
    pub monitor: ResidentKb,
}

/// What a fault is: a flag seen on the wire (`wire::faults`), or a process that died.
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    Serialize,
    Deserialize,
    strum::IntoStaticStr,
    strum::EnumIter,
)]
#[serde(rename_all = "snake_case")]
#[strum(serialize_all = "snake_case")]
pub enum FaultKind {
    /// The plant braked: no fresh command within its grace window.
    #[default]
    CommandLost,
    /// The plant refused a command (not finite, or out of order).
    CommandRejected,
    /// The plant's integration diverged.
    Diverged,
    /// The controller held: no fresh state within its timeout.
    PlantLost,
    /// The controller refused a state.
    StateRejected,
    /// The controller's output was held at its last value.
    OutputHeld,
    /// A controller cycle ended after its deadline.
    LateCycle,
    /// A command reached the plant after its latch.
    LateCommand,
    /// The e-stop was engaged.
    Estop,
    /// A joint tripped a soft limit or a speed limit.
    Limit,
    /// A process died (added by the launcher).
    ProcessDied,
}

impl FaultKind {
    /// Its name in summary.json (`command_lost`, ..., `process_died`).
    pub fn name(self) -> &'static str {
        self.into()
    }

    /// Every kind, in the order of their declaration.
    pub fn all() -> impl Iterator<Item = Self> {
        <Self as strum::IntoEnumIterator>::iter()
    }
}

impl std::fmt::Display for FaultKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One fault kind seen on the wire, or a process that died (`process_died`, added by the
/// launcher).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Fault {
    /// What.
    pub kind: FaultKind,
    /// Samples that carried it (a death: 1).
    pub count: u64,
    /// Plant or controller time when first seen (s); a death: seconds into the run.
    pub first_s: f64,
    /// Plant or controller time when last seen (s).
    pub last_s: f64,
    /// A death: which process (`plant`, `controller`, `monitor`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub process: Option<String>,
    /// A death: its exit status (128 + the signal for a signal).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exit_status: Option<i32>,
    /// A death by a signal: the signal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signal: Option<i32>,
    /// A `limit`: the joints that tripped one (from 1).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub joints: Vec<u8>,
    /// A `limit`: which limits tripped (`position`, `speed`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub limits: Vec<String>,
}

impl Fault {
    /// Its kind, with the joints of a `limit` (`limit (joints 3; position)`) or the process of
    /// a death (`process_died (plant)`).
    pub fn label(&self) -> String {
        let joints: Vec<String> = self.joints.iter().map(|j| j.to_string()).collect();
        match (&self.process, joints.is_empty()) {
            (Some(p), _) => format!("{} ({p})", self.kind),
            (None, false) => {
                format!("{} (joints {}; {})", self.kind, joints.join(", "), self.limits.join(", "))
            }
            (None, true) => self.kind.name().to_owned(),
        }
    }
}

/// An e-stop request and what the plant did with it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstopRecord {
    /// `engage` or `release`.
    pub action: String,
    /// Who sent it: `puma-estop`, `dashboard`, `c` or `other`.
    pub source: String,
    /// The sender's process id.
    pub pid: u32,
    /// When it was sent (CLOCK_MONOTONIC ns).
    pub request_ns: u64,
    /// Whether the plant acknowledged it (null: no answer seen).
    pub accepted: Option<bool>,
    /// The tick from whose latch the plant acted on it.
    pub tick: Option<u64>,
    /// Plant time of that tick (s).
    pub plant_time_s: Option<f64>,
    /// From the request to the latch that acted on it (us).
    pub request_to_latch_us: Option<f64>,
    /// Engage: the first state flagged e-stopped and braked after it, and how many ticks
    /// after the acting one (1: the next tick, as specified).
    pub braked_seq: Option<u64>,
    /// `braked_seq - tick`.
    pub ticks_to_braked: Option<u64>,
}

/// A supervised process's outage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outage {
    /// `monitor`, `plant` or `controller`.
    pub process: String,
    /// Its exit status as a shell reports it (128 + the signal for a signal).
    pub exit_status: i32,
    /// The signal that ended it, if one did.
    pub signal: Option<i32>,
    /// When it died (s since the trio started).
    pub at_s: f64,
    /// From its death until it was ready again (ms); absent when it was not restarted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub down_ms: Option<u64>,
    /// Whether it was restarted.
    pub restarted: bool,
    /// The restarted process's log file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub log: Option<String>,
}

/// The launcher's `supervision` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Supervision {
    /// The supervised processes, by name, sorted.
    pub respawn: Vec<String>,
    /// Restarts allowed within the window.
    pub max_restarts: u32,
    /// The window (s).
    pub restart_window_s: u64,
    /// Every outage, in order.
    pub outages: Vec<Outage>,
    /// Every outage ended in a restart.
    pub recovered: bool,
    /// The controller's cycles flagged plant_lost over the run (it held meanwhile).
    pub controller_cycles_held: u64,
    /// The plant's ticks flagged command_lost over the run (it braked meanwhile).
    pub plant_ticks_braked_for_lost_commands: u64,
}

impl TrioSummary {
    /// Samples of one fault kind (0 if never seen).
    pub fn fault_count(&self, kind: FaultKind) -> u64 {
        self.faults.iter().find(|f| f.kind == kind).map_or(0, |f| f.count)
    }

    /// Reads `path`.
    pub fn read(path: &std::path::Path) -> Result<Self, crate::ReadError> {
        let text = safefile::read_to_string(path, crate::MAX_REPORT_BYTES)?;
        serde_json::from_str(&text).map_err(|source| crate::ReadError::Json {
            path: path.to_path_buf(),
            what: "not a trio summary",
            source,
        })
    }

    /// Writes `path`, pretty (without following a link planted there).
    pub fn write(&self, path: &std::path::Path) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(self).map_err(std::io::Error::other)? + "\n";
        safefile::write(path, text).map_err(std::io::Error::other)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The names the code prints are the ones summary.json holds, so that a summary written
    /// before these were enums still reads.
    #[test]
    fn names_are_the_serialised_strings() {
        assert_eq!(FaultKind::all().count(), 11);
        for k in FaultKind::all() {
            assert_eq!(serde_json::to_string(&k).unwrap(), format!("\"{}\"", k.name()));
            assert_eq!(serde_json::from_str::<FaultKind>(&format!("\"{}\"", k.name())).unwrap(), k);
        }
        for m in [RunMode::Realtime, RunMode::Lockstep] {
            assert_eq!(serde_json::to_string(&m).unwrap(), format!("\"{}\"", m.name()));
        }
        assert!(serde_json::from_str::<FaultKind>("\"plant_gone\"").is_err(), "an unknown kind is refused");
    }
}
