//! Metrics of a run, written as `summary.json`.
//!
//! "Steady" means the last 2 s. The stability verdict is about boundedness, not accuracy: it is
//! `true` when the run completed with a finite state, its steady-state true error stayed below
//! 5 cm (task) or 0.25 rad (joint), no drive spent more than half of the last 2 s at its limit,
//! and every rule centre stayed below 1e4 in magnitude. The reasons for a `false` verdict are
//! listed.

use crate::run::TraceRow;
use crate::setup::Scenario;
use afc::{CirclePhase, Lyapunov, Reading, Reference};
use kinematics::Vector3;
use plant::{EffortKind, PlantError};
use serde::Serialize;

/// Length of the steady-state window (s).
pub const STEADY_WINDOW_S: f64 = 2.0;

/// RMS, maximum and steady-state maximum of an error norm.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct ErrorStats {
    /// Root mean square over the run.
    pub rms: f64,
    /// Maximum over the run.
    pub max: f64,
    /// Maximum over the last 2 s.
    pub steady_max: f64,
}

/// The same, per joint.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct JointErrorStats {
    /// Root mean square per joint.
    pub rms: [f64; 3],
    /// Maximum of the absolute error per joint.
    pub max: [f64; 3],
    /// Maximum of the absolute error per joint over the last 2 s.
    pub steady_max: [f64; 3],
}

/// Maximum absolute values per joint.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct MaxAbs {
    /// Per joint.
    pub max_abs: [f64; 3],
}

/// The stability verdict and its reasons.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Stability {
    /// The verdict.
    pub stable: bool,
    /// Why not, if not.
    pub reasons: Vec<String>,
}

/// Everything `summary.json` holds.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Scenario file.
    pub source: String,
    /// `sensor` or `model`.
    pub reading: &'static str,
    /// Update law.
    pub law: &'static str,
    /// The circle's phase start (`paper`, `smoothed`), or null in joint space.
    pub phase: Option<&'static str>,
    /// Overrides applied (`--set`).
    pub overrides: Vec<String>,
    /// Simulated time asked for (s).
    pub duration_s: f64,
    /// Simulated time reached (s); less than the duration when the plant diverged.
    pub simulated_s: f64,
    /// The verdict.
    pub stable: bool,
    /// The verdict's reasons.
    pub stability: Stability,
    /// True task error norm (m); null in joint space.
    pub task_error_m: Option<ErrorStats>,
    /// Task error norm in the controller's own coordinates (m), under the `model` reading.
    pub task_error_model_m: Option<ErrorStats>,
    /// Joint error (rad): against the joint reference, or against the inverse kinematics of the
    /// task reference on the start branch.
    pub joint_error_rad: JointErrorStats,
    /// Applied voltage (V).
    pub voltage_v: MaxAbs,
    /// Controller command before the drive's saturation (V or N m).
    pub command: MaxAbs,
    /// Joint torque from the drives (N m).
    pub torque_nm: MaxAbs,
    /// Fraction of periods each drive spent at its limit.
    pub saturation_fraction: [f64; 3],
    /// Rule centres at the end.
    pub theta_final: [[f64; 9]; 3],
    /// `gamma`.
    pub gamma: f64,
    /// `Q`.
    pub q: [[f64; 2]; 2],
    /// `gamma * Q`: what actually shapes the adaptation.
    pub gamma_q: [[f64; 2]; 2],
    /// `p_n = (p12, p22)`.
    pub p_n: [f64; 2],
    /// DH length factors of the controller's model (a2, a3, d3, d4).
    pub dh_factors: [f64; 4],
    /// Wall-clock time of the run (s).
    pub wall_time_s: f64,
    /// Simulated seconds per wall second.
    pub realtime_factor: f64,
    /// The plant's error, if the run ended early.
    pub plant_error: Option<String>,
}

/// RMS, maximum and maximum from `steady_from` on, of `(time, value)` pairs.
pub fn stats(values: impl Iterator<Item = (f64, f64)> + Clone, steady_from: f64) -> ErrorStats {
    let (mut sum, mut n, mut max, mut steady) = (0.0, 0usize, 0.0f64, 0.0f64);
    for (t, v) in values {
        sum += v * v;
        n += 1;
        max = max.max(v);
        if t >= steady_from {
            steady = steady.max(v);
        }
    }
    ErrorStats { rms: (sum / n.max(1) as f64).sqrt(), max, steady_max: steady }
}

fn per_joint(trace: &[TraceRow], steady_from: f64, f: impl Fn(&TraceRow) -> Vector3) -> JointErrorStats {
    let s: [ErrorStats; 3] =
        std::array::from_fn(|j| stats(trace.iter().map(|r| (r.t, f(r)[j].abs())), steady_from));
    JointErrorStats { rms: s.map(|x| x.rms), max: s.map(|x| x.max), steady_max: s.map(|x| x.steady_max) }
}

fn max_abs(trace: &[TraceRow], f: impl Fn(&TraceRow) -> Vector3) -> MaxAbs {
    let mut m = [0.0f64; 3];
    for r in trace {
        for (j, v) in f(r).iter().enumerate() {
            m[j] = m[j].max(v.abs());
        }
    }
    MaxAbs { max_abs: m }
}

/// Computes the summary of a finished run.
pub fn summarise(
    scenario: &Scenario,
    trace: &[TraceRow],
    theta_final: [[f64; 9]; 3],
    failure: Option<&PlantError>,
    duration_s: f64,
    wall_time_s: f64,
) -> Summary {
    let cfg = &scenario.controller;
    let task_space = cfg.law.is_task_space();
    let simulated_s = trace.last().map_or(0.0, |r| r.t + cfg.period_s);
    let steady_from = simulated_s - STEADY_WINDOW_S;
    let task = task_space.then(|| stats(trace.iter().map(|r| (r.t, r.task_error().norm())), steady_from));
    let task_model = (task_space && cfg.reading == Reading::Model)
        .then(|| stats(trace.iter().map(|r| (r.t, r.task_error_model().norm())), steady_from));
    let joint = per_joint(trace, steady_from, TraceRow::joint_error);
    let voltage = [scenario.plant.actuation == EffortKind::Voltage; 3];
    let voltage_v = max_abs(trace, |r| Vector3::from_fn(|j, _| if voltage[j] { r.applied[j] } else { 0.0 }));
    let n = trace.len().max(1) as f64;
    let saturation_fraction =
        std::array::from_fn(|j| trace.iter().filter(|r| r.saturated[j]).count() as f64 / n);
    let steady: Vec<&TraceRow> = trace.iter().filter(|r| r.t >= steady_from).collect();

    let mut reasons = Vec::new();
    if let Some(e) = failure {
        reasons.push(format!("the plant stopped at t = {simulated_s:.3} s: {e}"));
    }
    let steady_error = task.map_or(joint.steady_max.iter().copied().fold(0.0, f64::max), |t| t.steady_max);
    let limit = if task_space { 0.05 } else { 0.25 };
    // NaN (a run that went non-finite) fails too.
    if steady_error.is_nan() || steady_error >= limit {
        reasons.push(format!(
            "steady-state error {steady_error:.4} {} >= {limit}",
            if task_space { "m" } else { "rad" }
        ));
    }
    for j in 0..3 {
        let frac = steady.iter().filter(|r| r.saturated[j]).count() as f64 / steady.len().max(1) as f64;
        if frac > 0.5 {
            reasons.push(format!(
                "joint {} drive saturated {:.0} % of the last {STEADY_WINDOW_S} s",
                j + 1,
                frac * 100.0
            ));
        }
    }
    let theta_max = theta_final
        .iter()
        .flatten()
        .fold(0.0f64, |m, t| if t.is_finite() { m.max(t.abs()) } else { f64::INFINITY });
    if theta_max >= 1e4 {
        reasons.push(format!("rule centres diverged (max |theta| = {theta_max:.3e})"));
    }
    let stable = reasons.is_empty();
    // The configuration was checked at load: the solve cannot fail here.
    let p_n = Lyapunov::solve(cfg.k1, cfg.k2, cfg.q).map_or([f64::NAN; 2], |l| l.p_n());
    Summary {
        scenario: scenario.name.clone(),
        source: scenario.source.clone(),
        reading: cfg.reading.name(),
        law: cfg.law.name(),
        phase: match scenario.reference {
            Reference::Circle { phase: CirclePhase::Paper, .. } => Some("paper"),
            Reference::Circle { phase: CirclePhase::Smoothed, .. } => Some("smoothed"),
            Reference::JointCosine { .. } => None,
        },
        overrides: scenario.overrides.clone(),
        duration_s,
        simulated_s,
        stable,
        stability: Stability { stable, reasons },
        task_error_m: task,
        task_error_model_m: task_model,
        joint_error_rad: joint,
        voltage_v,
        command: max_abs(trace, |r| r.command),
        torque_nm: max_abs(trace, |r| r.torque),
        saturation_fraction,
        theta_final,
        gamma: cfg.gamma,
        q: cfg.q,
        gamma_q: cfg.q.map(|row| row.map(|x| x * cfg.gamma)),
        p_n,
        dh_factors: cfg.dh_factors,
        wall_time_s,
        realtime_factor: simulated_s / wall_time_s.max(1e-9),
        plant_error: failure.map(|e| e.to_string()),
    }
}
