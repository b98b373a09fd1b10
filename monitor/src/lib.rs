//! The monitor: reads the state, command and telemetry channels and never writes into the loop.
//!
//! Everything it reports is computed from the samples on the wire: tracking (the reference of
//! each controller cycle against the true position of the state it answered), timing
//! histograms (controller wake latency, compute time and state age; plant tick latency;
//! sensor to actuator), lost samples (gaps in the sequence numbers, per channel), and faults
//! (the flag words). If it stalls, the publishers overwrite its oldest samples; it counts the
//! gaps when it resumes, and the loop is unaffected.
//!
//! It streams what it sees, in fixed memory: `trace.csv` row by row, every sample into
//! `run.mcap` ([`mcap_out`]), the summary's metrics as running figures ([`record::Summariser`]).
//! It can show a live dashboard ([`tui`]) and, with the `zenoh` feature, publish read-only
//! telemetry to other machines ([`remote`]).

#![warn(missing_docs)]

pub mod live;
pub mod mcap_out;
pub mod receiver;
pub mod recorder;
#[cfg(feature = "zenoh")]
pub mod remote;
pub mod session;
pub mod summary;
pub mod tui;
pub mod why;

pub use recorder::{GapCounter, Joined, Recorder};

/// Where a Zenoh session is, and Zenoh's own configuration file if one is given (the
/// `--zenoh-*` flags; used with the `zenoh` feature).
#[derive(Debug, Clone, Default)]
pub struct Endpoints {
    /// `--zenoh-listen`.
    pub listen: Vec<String>,
    /// `--zenoh-connect`.
    pub connect: Vec<String>,
    /// `--zenoh-config`.
    pub config: Option<std::path::PathBuf>,
}

impl Endpoints {
    /// Whether any endpoint is named (in the flags or the file).
    pub fn any(&self) -> bool {
        !self.listen.is_empty() || !self.connect.is_empty() || self.config.is_some()
    }
}

use wire::payload::TelemetryV2;

/// The learned state a telemetry sample shows, as a snapshot for `--restore`: the rule centres
/// and the model's factors after that cycle, the cycles run, the effort sent.
pub fn snapshot_of(law: afc::Law, t: &TelemetryV2) -> afc::Snapshot {
    afc::Snapshot {
        version: afc::controller::SNAPSHOT_VERSION,
        law,
        theta: t.theta,
        cycles: t.cycle + 1,
        last_effort: t.effort,
        dh_factors: t.factors,
    }
}

/// Microseconds from `earlier` to `later` (CLOCK_MONOTONIC ns); NaN if the stamps are out of
/// order (a sample whose stamps were never set).
pub fn elapsed_us(later: u64, earlier: u64) -> f64 {
    if later >= earlier { (later - earlier) as f64 / 1e3 } else { f64::NAN }
}

/// The dashboard's point for a joined row.
pub fn point_of(j: &Joined, task_space: bool) -> live::TelemetryPoint {
    let t = &j.telemetry;
    let r = &j.row;
    let us = elapsed_us;
    let x = if task_space { r.x_true.into() } else { r.q.into() };
    let error = r.error_norm(task_space);
    live::TelemetryPoint {
        cycle: t.cycle,
        t_s: r.t,
        x,
        x_d: r.reference.into(),
        error,
        effort: r.command.into(),
        applied: r.applied.into(),
        saturated: r.saturated,
        flags: t.flags,
        // Woken by the state (before the deadline): how long after the state's sampling.
        wake_us: if t.wake_ns < t.deadline_ns {
            us(t.wake_ns, t.state_sampled_ns)
        } else {
            us(t.wake_ns, t.deadline_ns)
        },
        compute_us: us(t.computed_ns, t.drained_ns),
        state_age_us: us(t.drained_ns, t.state_sampled_ns),
        late_cycles: t.late_cycles,
        theta: t.theta,
        factors: t.factors,
    }
}
