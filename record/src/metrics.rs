//! Metrics of a run, written as `summary.json`.
//!
//! "Steady" means the last 2 s. The stability verdict is about boundedness, not accuracy: it is
//! `true` when the run completed with a finite state, its steady-state true error stayed below
//! 5 cm (task) or 0.25 rad (joint), no drive spent more than half of the last 2 s at its limit,
//! and every rule centre stayed below 1e4 in magnitude. The reasons for a `false` verdict are
//! listed.
//!
//! The summary is computed as the rows stream ([`Summariser`]): running sums and maxima for the
//! whole run, and the last 2 s in a ring of fixed capacity, so its memory does not grow with the
//! run's length. The simulator and the monitor both use it.

use crate::row::TraceRow;
use afc::{CirclePhase, Lyapunov, Reading, Reference};
use kinematics::ArmGeometry;
use scenario::{Actuation, PlantSection, Scenario};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Length of the steady-state window (s).
pub const STEADY_WINDOW_S: f64 = 2.0;

/// RMS, maximum and steady-state maximum of an error norm.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct ErrorStats {
    /// Root mean square over the run.
    pub rms: f64,
    /// Maximum over the run.
    pub max: f64,
    /// Maximum over the last 2 s.
    pub steady_max: f64,
}

/// The same, per joint.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct JointErrorStats {
    /// Root mean square per joint.
    pub rms: [f64; 3],
    /// Maximum of the absolute error per joint.
    pub max: [f64; 3],
    /// Maximum of the absolute error per joint over the last 2 s.
    pub steady_max: [f64; 3],
}

/// Maximum absolute values per joint.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct MaxAbs {
    /// Per joint.
    pub max_abs: [f64; 3],
}

/// The stability verdict and its reasons.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Stability {
    /// The verdict.
    pub stable: bool,
    /// Why not, if not.
    pub reasons: Vec<String>,
}

/// Everything `summary.json` holds.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Scenario file.
    pub source: String,
    /// `sensor` or `model`.
    pub reading: String,
    /// Update law.
    pub law: String,
    /// The circle's phase start (`paper`, `smoothed`), or null in joint space.
    pub phase: Option<String>,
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
    /// What the kinematic estimator learned; null without one.
    #[serde(default)]
    pub estimation: Option<Estimation>,
    /// What a payload picked up during the run cost; null without one (or in joint space).
    #[serde(default)]
    pub pick_up: Option<PickUpError>,
    /// The live changes made during the run, in order (`gamma`, `q` and `p_n` above are the
    /// values it started with); absent from a run without any.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parameter_changes: Vec<ParameterChange>,
}

/// A change of the controller's live settings, as it took effect.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct ParameterChange {
    /// The period it took effect in: the plant's tick (from 0) of the first sample stepped on
    /// with the new values.
    pub cycle: u64,
    /// That period's sample time (plant time, s).
    pub t_s: f64,
    /// What changed.
    pub set: afc::Change,
}

/// The error a payload picked up during the run caused (`plant.payload_*`).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct PickUpError {
    /// The payload (kg).
    pub payload_kg: f64,
    /// When it was picked up (s).
    pub at_s: f64,
    /// The largest task error from the pick-up on (m).
    pub peak_error_m: f64,
    /// How long after the pick-up the task error was back under 0.1 mm for good (s): 0 if it
    /// never left; null if it was not back at the end.
    pub recovered_after_s: Option<f64>,
}

/// The task error a pick-up may cause and still count as recovered (m).
pub const RECOVERED_BELOW_M: f64 = 1e-4;

/// Follows the task error from a pick-up on.
#[derive(Debug, Clone, Copy)]
struct PickUpTracker {
    payload_kg: f64,
    at_s: f64,
    peak_error_m: f64,
    /// The last time at or after the pick-up the error was 0.1 mm or more (a NaN counts).
    last_above: Option<f64>,
    rows: u64,
}

impl PickUpTracker {
    fn push(&mut self, t: f64, task_error: f64) {
        if t < self.at_s {
            return;
        }
        self.peak_error_m = self.peak_error_m.max(task_error);
        if task_error.is_nan() || task_error >= RECOVERED_BELOW_M {
            self.last_above = Some(t);
        }
        self.rows += 1;
    }

    fn result(&self, period_s: f64, end_s: f64) -> Option<PickUpError> {
        (self.rows > 0).then(|| PickUpError {
            payload_kg: self.payload_kg,
            at_s: self.at_s,
            peak_error_m: self.peak_error_m,
            recovered_after_s: EstimationTracker::held_from(self.last_above, period_s, end_s)
                .map(|t| (t - self.at_s).max(0.0)),
        })
    }
}

/// What a run's kinematic estimator learned ([`afc::estimator`]).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Estimation {
    /// The estimator (`rls`).
    pub kind: String,
    /// The model's factors (a2, a3, d3, d4) at the end; the truth is 1.
    pub factors_final: [f64; 4],
    /// From when on every factor stayed within 1 % of the truth (s); null if not at the end.
    pub factors_within_1pct_s: Option<f64>,
    /// From when on the model's wrist centre at the arm's joint angles stayed within 0.1 mm of
    /// the true one (s): what the motion can determine, when it cannot determine every length.
    pub fit_within_0p1mm_s: Option<f64>,
    /// The model's wrist-centre error at the end (m).
    pub fit_error_final_m: f64,
}

/// Follows the model's factors through the rows.
#[derive(Debug, Clone, Copy)]
struct EstimationTracker {
    kind: afc::EstimatorKind,
    factors: [f64; 4],
    fit_error_m: f64,
    /// The last time each condition failed (s), if it ever did.
    factors_last_off: Option<f64>,
    fit_last_off: Option<f64>,
    rows: u64,
}

impl EstimationTracker {
    fn push(&mut self, r: &TraceRow) {
        let n = ArmGeometry::PUMA560;
        let [a2, a3, d3, d4] = r.factors;
        let model =
            ArmGeometry { a2_m: n.a2_m * a2, a3_m: n.a3_m * a3, d3_m: n.d3_m * d3, d4_m: n.d4_m * d4 };
        self.fit_error_m = (model.at_unchecked(&r.q).position() - r.x_true).norm();
        if !r.factors.iter().all(|f| (f - 1.0).abs() < 0.01) {
            self.factors_last_off = Some(r.t);
        }
        // A NaN fit counts as off.
        if self.fit_error_m.is_nan() || self.fit_error_m >= 1e-4 {
            self.fit_last_off = Some(r.t);
        }
        self.factors = r.factors;
        self.rows += 1;
    }

    /// The first time after which a condition held to the end, given its last failure.
    fn held_from(last_off: Option<f64>, period_s: f64, end_s: f64) -> Option<f64> {
        match last_off {
            None => Some(0.0),
            Some(t) if t + period_s < end_s => Some(t + period_s),
            Some(_) => None,
        }
    }
}

/// Sum of squares, count and maximum of a stream of values.
#[derive(Debug, Clone, Copy, Default)]
struct Running {
    sum_sq: f64,
    n: u64,
    max: f64,
}

impl Running {
    fn push(&mut self, v: f64) {
        self.sum_sq += v * v;
        self.n += 1;
        // f64::max ignores a NaN: the steady-state check below catches non-finite runs.
        self.max = self.max.max(v);
    }

    fn rms(&self) -> f64 {
        (self.sum_sq / self.n.max(1) as f64).sqrt()
    }
}

/// What the steady-state window needs of a row.
#[derive(Debug, Clone, Copy)]
struct SteadyEntry {
    t: f64,
    task: f64,
    task_model: f64,
    joint: [f64; 3],
    saturated: [bool; 3],
}

/// The summary of a run, computed as its rows arrive.
///
/// Memory is fixed at construction: running sums and maxima, and a ring holding the last 2 s of
/// rows (one entry per period, plus margin). If time goes backwards (a restarted plant starts
/// again from `t = 0`), the window starts again with the new plant.
#[derive(Debug, Clone)]
pub struct Summariser {
    scenario: String,
    source: String,
    overrides: Vec<String>,
    phase: Option<String>,
    config: afc::Config,
    voltage: [bool; 3],
    task: Running,
    task_model: Running,
    joint: [Running; 3],
    voltage_max: [f64; 3],
    command_max: [f64; 3],
    torque_max: [f64; 3],
    saturated: [u64; 3],
    rows: u64,
    last_t: Option<f64>,
    window: VecDeque<SteadyEntry>,
    window_capacity: usize,
    estimation: Option<EstimationTracker>,
    pick_up: Option<PickUpTracker>,
    change_schedule: scenario::ChangeSchedule,
    changes: Vec<ParameterChange>,
}

impl Summariser {
    /// A summariser for a run of `scenario`.
    pub fn new<P: PlantSection>(scenario: &Scenario<P>) -> Self {
        let config = scenario.controller;
        let capacity = (STEADY_WINDOW_S / config.period_s).ceil() as usize + 2;
        Self {
            scenario: scenario.name.clone(),
            source: scenario.source.clone(),
            overrides: scenario.overrides.clone(),
            phase: match scenario.reference {
                Reference::Circle { phase: CirclePhase::Paper, .. } => Some("paper".into()),
                Reference::Circle { phase: CirclePhase::Smoothed, .. } => Some("smoothed".into()),
                Reference::JointCosine { .. } => None,
            },
            config,
            voltage: [scenario.plant.actuation() == Actuation::Voltage; 3],
            task: Running::default(),
            task_model: Running::default(),
            joint: [Running::default(); 3],
            voltage_max: [0.0; 3],
            command_max: [0.0; 3],
            torque_max: [0.0; 3],
            saturated: [0; 3],
            rows: 0,
            last_t: None,
            window: VecDeque::with_capacity(capacity),
            window_capacity: capacity,
            estimation: (config.estimator.kind != afc::EstimatorKind::Off && config.law.is_task_space())
                .then_some(EstimationTracker {
                    kind: config.estimator.kind,
                    factors: config.dh_factors,
                    fit_error_m: f64::NAN,
                    factors_last_off: None,
                    fit_last_off: None,
                    rows: 0,
                }),
            pick_up: scenario.plant.pick_up().filter(|_| config.law.is_task_space()).map(|p| PickUpTracker {
                payload_kg: p.mass_kg,
                at_s: p.at_s,
                peak_error_m: 0.0,
                last_above: None,
                rows: 0,
            }),
            change_schedule: scenario::ChangeSchedule::new(scenario.events.clone()),
            changes: Vec::with_capacity(scenario.events.len()),
        }
    }

    /// Rows seen.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Adds a row. The scenario's scheduled changes due at its time are noted at it: the
    /// controller makes them before the step of the first sample at or after their time, in
    /// the simulator and in the trio alike.
    pub fn push(&mut self, r: &TraceRow) {
        while let Some(e) = self.change_schedule.next_due(r.t) {
            let cycle = (r.t / self.config.period_s).round() as u64;
            self.changes.push(ParameterChange { cycle, t_s: r.t, set: e.change });
        }
        if let Some(e) = self.estimation.as_mut() {
            e.push(r);
        }
        let task_space = self.config.law.is_task_space();
        let task = r.task_error().norm();
        let task_model = r.task_error_model().norm();
        if let Some(p) = self.pick_up.as_mut() {
            p.push(r.t, task);
        }
        if task_space {
            self.task.push(task);
            self.task_model.push(task_model);
        }
        let joint_error = r.joint_error();
        let joint: [f64; 3] = std::array::from_fn(|j| joint_error[j].abs());
        for (j, &joint_j) in joint.iter().enumerate() {
            self.joint[j].push(joint_j);
            let v = if self.voltage[j] { r.applied[j] } else { 0.0 };
            self.voltage_max[j] = self.voltage_max[j].max(v.abs());
            self.command_max[j] = self.command_max[j].max(r.command[j].abs());
            self.torque_max[j] = self.torque_max[j].max(r.torque[j].abs());
            self.saturated[j] += u64::from(r.saturated[j]);
        }
        self.rows += 1;
        if self.last_t.is_some_and(|last| r.t < last) {
            self.window.clear();
        }
        self.last_t = Some(r.t);
        // The window of a run ending with this row starts here; it only moves forward.
        let from = r.t + self.config.period_s - STEADY_WINDOW_S;
        while self.window.front().is_some_and(|e| e.t < from) || self.window.len() >= self.window_capacity {
            self.window.pop_front();
        }
        self.window.push_back(SteadyEntry { t: r.t, task, task_model, joint, saturated: r.saturated });
    }

    /// The simulated time reached (s): the last row's time plus a period.
    pub fn simulated_s(&self) -> f64 {
        self.last_t.map_or(0.0, |t| t + self.config.period_s)
    }

    /// The summary of the rows so far. `failure` is the plant's error if the run ended early.
    pub fn summary(
        &self,
        theta_final: [[f64; 9]; 3],
        failure: Option<&str>,
        duration_s: f64,
        wall_time_s: f64,
    ) -> Summary {
        let cfg = &self.config;
        let task_space = cfg.law.is_task_space();
        let simulated_s = self.simulated_s();
        let steady_from = simulated_s - STEADY_WINDOW_S;
        let steady: Vec<&SteadyEntry> = self.window.iter().filter(|e| e.t >= steady_from).collect();
        let steady_max = |f: &dyn Fn(&SteadyEntry) -> f64| steady.iter().fold(0.0f64, |m, e| m.max(f(e)));
        let with_steady = |r: &Running, f: &dyn Fn(&SteadyEntry) -> f64| ErrorStats {
            rms: r.rms(),
            max: r.max,
            steady_max: steady_max(f),
        };
        let task = task_space.then(|| with_steady(&self.task, &|e| e.task));
        let task_model = (task_space && cfg.reading == Reading::Model)
            .then(|| with_steady(&self.task_model, &|e| e.task_model));
        let joint = JointErrorStats {
            rms: self.joint.map(|r| r.rms()),
            max: self.joint.map(|r| r.max),
            steady_max: std::array::from_fn(|j| steady_max(&|e| e.joint[j])),
        };
        let n = self.rows.max(1) as f64;
        let saturation_fraction = self.saturated.map(|c| c as f64 / n);

        let steady_error =
            task.map_or(joint.steady_max.iter().copied().fold(0.0, f64::max), |t| t.steady_max);
        let steady_saturation = std::array::from_fn(|j| {
            steady.iter().filter(|e| e.saturated[j]).count() as f64 / steady.len().max(1) as f64
        });
        let reasons =
            instability(failure, simulated_s, steady_error, task_space, steady_saturation, &theta_final);
        let stable = reasons.is_empty();
        // The configuration was checked at load: the solve cannot fail here.
        let p_n = Lyapunov::solve(cfg.k1, cfg.k2, cfg.q).map_or([f64::NAN; 2], |l| l.p_n());
        Summary {
            scenario: self.scenario.clone(),
            source: self.source.clone(),
            reading: cfg.reading.name().into(),
            law: cfg.law.name().into(),
            phase: self.phase.clone(),
            overrides: self.overrides.clone(),
            duration_s,
            simulated_s,
            stable,
            stability: Stability { stable, reasons },
            task_error_m: task,
            task_error_model_m: task_model,
            joint_error_rad: joint,
            voltage_v: MaxAbs { max_abs: self.voltage_max },
            command: MaxAbs { max_abs: self.command_max },
            torque_nm: MaxAbs { max_abs: self.torque_max },
            saturation_fraction,
            theta_final,
            gamma: cfg.gamma,
            q: cfg.q,
            gamma_q: cfg.q.map(|row| row.map(|x| x * cfg.gamma)),
            p_n,
            dh_factors: cfg.dh_factors,
            wall_time_s,
            realtime_factor: simulated_s / wall_time_s.max(1e-9),
            plant_error: failure.map(str::to_owned),
            estimation: self.estimation.filter(|e| e.rows > 0).map(|e| Estimation {
                kind: e.kind.name().to_owned(),
                factors_final: e.factors,
                factors_within_1pct_s: EstimationTracker::held_from(
                    e.factors_last_off,
                    cfg.period_s,
                    simulated_s,
                ),
                fit_within_0p1mm_s: EstimationTracker::held_from(e.fit_last_off, cfg.period_s, simulated_s),
                fit_error_final_m: e.fit_error_m,
            }),
            pick_up: self.pick_up.and_then(|p| p.result(cfg.period_s, simulated_s)),
            parameter_changes: self.changes.clone(),
        }
    }
}

/// Why a run is not stable: the plant stopped, the steady error at or above the limit (0.05 m
/// in task space, 0.25 rad in joint space; NaN too), a drive saturated more than half the
/// steady window (`steady_saturation`: the fraction of it per joint), the rule centres
/// diverged. Empty when it is stable.
pub fn instability(
    failure: Option<&str>,
    simulated_s: f64,
    steady_error: f64,
    task_space: bool,
    steady_saturation: [f64; 3],
    theta_final: &[[f64; 9]; 3],
) -> Vec<String> {
    let mut reasons = Vec::new();
    if let Some(e) = failure {
        reasons.push(format!("the plant stopped at t = {simulated_s:.3} s: {e}"));
    }
    let limit = if task_space { 0.05 } else { 0.25 };
    // NaN (a run that went non-finite) fails too.
    if steady_error.is_nan() || steady_error >= limit {
        reasons.push(format!(
            "steady-state error {steady_error:.4} {} >= {limit}",
            if task_space { "m" } else { "rad" }
        ));
    }
    for (j, frac) in steady_saturation.into_iter().enumerate() {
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
    reasons
}
