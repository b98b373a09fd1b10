//! The reports the plant and the controller write at exit (`plant.json`, `controller.json`),
//! as types: the processes write them, the monitor reads them into its summary.

use realtime::RtReport;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::{Duration, Instant};

/// Resident memory of a process at the start of its loop and at its end (kB).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ResidentKb {
    /// When the loop started.
    pub start: Option<u64>,
    /// When it ended.
    pub end: Option<u64>,
}

/// Counters of the plant's loop.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PlantCounters {
    /// Ticks published.
    pub ticks: u64,
    /// Ticks without a fresh command.
    pub stale_command_ticks: u64,
    /// Commands rejected (non-finite, wrong unit, absurd).
    pub rejected_commands: u64,
    /// Ticks spent braked for lack of commands.
    pub command_lost_ticks: u64,
    /// Times the brake went on for lack of commands (the grace window ran out).
    #[serde(default)]
    pub command_lost_events: u64,
    /// Periods the schedule skipped.
    pub skipped_periods: u64,
    /// Commands that arrived after the latch of the state they answer (applied at the next).
    #[serde(default)]
    pub late_commands: u64,
    /// Ticks that started a whole period or more late: the machine held the plant.
    #[serde(default)]
    pub late_wakeups: u64,
    /// The longest run of periods the plant ran without a fresh command: the gap the grace
    /// window must ride out.
    #[serde(default)]
    pub longest_command_gap: u64,
    /// E-stop engagements (requests that found it released).
    #[serde(default)]
    pub estop_engagements: u64,
    /// E-stop releases.
    #[serde(default)]
    pub estop_releases: u64,
    /// Periods run with the e-stop engaged.
    #[serde(default)]
    pub estop_ticks: u64,
    /// Limit trips (a state beyond a limit while none was tripped).
    #[serde(default)]
    pub limit_trips: u64,
    /// Periods run with a limit tripped.
    #[serde(default)]
    pub limit_ticks: u64,
}

/// `plant.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantReport {
    /// Scenario name.
    pub scenario: String,
    /// The real-time options in force.
    pub rt_options: RtReport,
    /// The loop's counters.
    pub report: PlantCounters,
    /// Resident memory.
    pub resident_kb: ResidentKb,
    /// Where the arm was when this emulator took it over from a previous one's checkpoint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resumed: Option<Resumed>,
}

/// A plant resumed from a checkpoint: the arm where the previous emulator left it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Resumed {
    /// Plant time it resumed at (s).
    pub time_s: f64,
    /// Ticks the previous emulators had run.
    pub ticks: u64,
    /// Joint angles it resumed at (rad).
    pub q: [f64; 3],
    /// Joint speeds when the checkpoint was written (rad/s); it resumed standing, braked.
    pub qd_at_checkpoint: [f64; 3],
}

/// Counters of the controller's node: the link's, and the node's own.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ControllerCounters {
    /// The link's counters.
    #[serde(flatten)]
    pub link: afc::link::LinkCounters,
    /// Errors from the state subscriber.
    pub receive_errors: u64,
}

/// What `--restore` did.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Restored {
    /// The snapshot file.
    pub from: String,
    /// Whether the learned state was restored.
    pub ok: bool,
    /// Cycles the snapshot had run.
    pub cycles: Option<u64>,
    /// Why it was refused.
    pub refused: Option<String>,
}

/// What starts a real-time controller cycle.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "lowercase")]
pub enum WakeOn {
    /// The deadline: each plant tick plus the offset.
    #[default]
    Timer,
    /// The state of the tick, as soon as it arrives; at the latest the deadline.
    State,
}

impl WakeOn {
    /// `timer` or `state`, as in the reports and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Timer => "timer",
            Self::State => "state",
        }
    }
}

/// `controller.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerReport {
    /// Scenario name.
    pub scenario: String,
    /// The real-time options in force.
    pub rt_options: RtReport,
    /// The node's counters.
    pub report: ControllerCounters,
    /// The cycle's deadline after the plant's tick (us).
    pub offset_us: u64,
    /// What started a real-time cycle.
    #[serde(default)]
    pub wake: WakeOn,
    /// What `--restore` did, if asked.
    pub restored: Option<Restored>,
    /// Resident memory.
    pub resident_kb: ResidentKb,
}

/// Writes a report as pretty JSON.
pub fn write<T: Serialize>(path: &Path, report: &T) -> std::io::Result<()> {
    let text = serde_json::to_string_pretty(report)?;
    safefile::write(path, text + "\n").map_err(std::io::Error::other)
}

/// Reads a report, waiting up to `wait` for its writer (a process at exit) to finish it.
/// `Ok(None)`: no file by then. `Err`: a file that is not such a report, named with why.
pub fn read<T: DeserializeOwned>(path: &Path, wait: Duration) -> Result<Option<T>, crate::ReadError> {
    let until = Instant::now() + wait;
    loop {
        let last_error = match safefile::read_to_string(path, crate::MAX_REPORT_BYTES) {
            Ok(text) => match serde_json::from_str::<T>(&text) {
                Ok(v) => return Ok(Some(v)),
                Err(source) => {
                    Some(crate::ReadError::Json { path: path.to_path_buf(), what: "a report", source })
                }
            },
            Err(_) => None,
        };
        if Instant::now() > until {
            return match last_error {
                Some(e) => Err(e),
                None => Ok(None),
            };
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}
