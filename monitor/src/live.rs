//! What a live view needs, as plain data: downsampled telemetry points, a status once a second,
//! and the view model that the dashboard draws. The local monitor builds them from the wire;
//! the Zenoh publisher sends the very same JSON, so a remote dashboard shows the same view.

use record::hgrm::Percentiles;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

pub use record::summary::Fault;

/// One downsampled controller cycle, as published under `puma/<ns>/telemetry`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct TelemetryPoint {
    /// Controller cycle.
    pub cycle: u64,
    /// Plant time of the state the cycle answered (s).
    pub t_s: f64,
    /// True position (m), or joint angles (rad) in joint space.
    pub x: [f64; 3],
    /// Reference.
    pub x_d: [f64; 3],
    /// Norm of the true error (m or rad).
    pub error: f64,
    /// The controller's command (V or N m).
    pub effort: [f64; 3],
    /// The effort the plant applied over the period, after saturation.
    pub applied: [f64; 3],
    /// Drive at its limit, per joint.
    pub saturated: [bool; 3],
    /// The controller's flag word (wire::payload::faults bits).
    pub flags: u32,
    /// Wake-up latency of this cycle (us): after the deadline for a timer wake-up, after the
    /// state's sampling for a cycle the state woke.
    pub wake_us: f64,
    /// Compute time of this cycle (us).
    pub compute_us: f64,
    /// Age of the state at the drain (us).
    pub state_age_us: f64,
    /// Deadline misses so far.
    pub late_cycles: u64,
    /// Rule centres after the cycle.
    pub theta: [[f64; 9]; 3],
    /// The controller's model factors (a2, a3, d3, d4) after the cycle.
    #[serde(default = "unknown_factors")]
    pub factors: [f64; 4],
}

fn unknown_factors() -> [f64; 4] {
    [f64::NAN; 4]
}

/// The run's status, once a second under `puma/<ns>/status`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Status {
    /// Scenario.
    pub scenario: String,
    /// Namespace.
    pub namespace: String,
    /// Seconds since the monitor started.
    pub elapsed_s: f64,
    /// Task space (m) or joint space (rad).
    pub task_space: bool,
    /// Unit of the effort: "V" or "N m".
    pub effort_unit: String,
    /// The drives' limits, when known (voltage drives).
    pub effort_limit: Option<[f64; 3]>,
    /// Samples received, all channels.
    pub samples: u64,
    /// Samples lost, all channels.
    pub lost: u64,
    /// Rows joined.
    pub rows: u64,
    /// Controller wake-up latency so far: the timer wake-ups, after their deadline.
    pub wake_us: Percentiles,
    /// The cycles the state woke: from the state's sampling to the wake-up.
    #[serde(default)]
    pub state_wake_us: Percentiles,
    /// Deadline misses.
    pub deadline_misses: u64,
    /// Latest true error (m or rad).
    pub error: Option<f64>,
    /// Faults seen.
    pub faults: Vec<Fault>,
    /// What the machine, not the loop, did.
    #[serde(default)]
    pub stalls: Stalls,
}

/// The machine's stalls over the run: the hypervisor's steal time, and the wake-ups it made a
/// period or more late. A rising count with the steal time says the error came from the host.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq)]
pub struct Stalls {
    /// Steal time of all CPUs since the monitor started (ms, 10 ms resolution), if readable.
    pub steal_ms: Option<f64>,
    /// Plant ticks that started a whole period or more late (woke that late, or skipped
    /// periods before them).
    pub plant_late_wakeups: u64,
    /// Controller cycles that started a whole period or more late.
    pub controller_late_wakeups: u64,
}

impl Status {
    /// The wake-ups that paced the loop, and what they are measured from: the state's
    /// sampling when the state woke most cycles, else the deadline.
    pub fn pacing_wake(&self) -> (&'static str, &Percentiles) {
        if self.state_wake_us.count > self.wake_us.count {
            ("state to wake", &self.state_wake_us)
        } else {
            ("wake", &self.wake_us)
        }
    }
}

impl Stalls {
    /// For a narrow pane: `stalls: steal 30 ms, late wake-ups p/c 2/1`.
    pub fn compact(&self) -> String {
        let steal = self.steal_ms.map_or("?".to_owned(), |ms| format!("{ms:.0} ms"));
        format!(
            "stalls: steal {steal}, late wake-ups p/c {}/{}",
            self.plant_late_wakeups, self.controller_late_wakeups
        )
    }
}

impl std::fmt::Display for Stalls {
    /// `stalls: steal 30 ms, late wake-ups plant 2 controller 1`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.steal_ms {
            Some(ms) => write!(f, "stalls: steal {ms:.0} ms")?,
            None => write!(f, "stalls: steal ?")?,
        }
        write!(
            f,
            ", late wake-ups plant {} controller {}",
            self.plant_late_wakeups, self.controller_late_wakeups
        )
    }
}

/// How far back the error chart goes (s).
pub const CHART_WINDOW_S: f64 = 10.0;
/// Points kept for the chart and the sparkline.
const POINTS: usize = 2000;

/// The dashboard's model: the recent points and the latest status.
#[derive(Debug, Clone)]
pub struct LiveView {
    /// Recent points, oldest first.
    pub points: VecDeque<TelemetryPoint>,
    /// The latest status.
    pub status: Option<Status>,
    /// Frozen: new data is kept out of the view.
    pub frozen: bool,
    /// Points received.
    pub received: u64,
    /// Whether the run has ended (the final summary arrived).
    pub ended: bool,
}

impl Default for LiveView {
    fn default() -> Self {
        Self {
            points: VecDeque::with_capacity(POINTS),
            status: None,
            frozen: false,
            received: 0,
            ended: false,
        }
    }
}

impl LiveView {
    /// Adds a point (unless frozen).
    pub fn point(&mut self, p: TelemetryPoint) {
        self.received += 1;
        if self.frozen {
            return;
        }
        if self.points.back().is_some_and(|b| p.t_s < b.t_s) {
            // A restarted plant starts its clock again: a new chart.
            self.points.clear();
        }
        if self.points.len() == POINTS {
            self.points.pop_front();
        }
        self.points.push_back(p);
    }

    /// Takes a status (unless frozen).
    pub fn status(&mut self, s: Status) {
        if !self.frozen {
            self.status = Some(s);
        }
    }

    /// Flips the freeze.
    pub fn toggle_freeze(&mut self) {
        self.frozen = !self.frozen;
    }

    /// The latest point.
    pub fn latest(&self) -> Option<&TelemetryPoint> {
        self.points.back()
    }

    /// `(t, error)` of the last [`CHART_WINDOW_S`], in the display unit (mm or mrad).
    pub fn error_series(&self) -> Vec<(f64, f64)> {
        let Some(last) = self.latest() else { return Vec::new() };
        self.points
            .iter()
            .filter(|p| p.t_s >= last.t_s - CHART_WINDOW_S && p.error.is_finite())
            .map(|p| (p.t_s, p.error * 1e3))
            .collect()
    }

    /// Wake-up latencies of the recent points (us, rounded), oldest first.
    pub fn wake_series(&self, n: usize) -> Vec<u64> {
        let skip = self.points.len().saturating_sub(n);
        self.points.iter().skip(skip).map(|p| p.wake_us.max(0.0).round() as u64).collect()
    }
}
