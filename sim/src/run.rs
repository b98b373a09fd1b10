//! The offline simulator: the same controller and plant code as the real-time trio, in one
//! process, in lockstep, much faster than real time.
//!
//! Period `k`: the controller reads the plant's sample at `t_k` and computes `u_k`, with the
//! reference at `t_k` and `dt = t_k - t_k-1` (the nominal period at `k = 0`); the plant holds
//! `u_k` over `[t_k, t_k+1)`. The trio in lockstep mode does exactly this (`afc::link`).
//!
//! The joint limits the trio's drive enforces (`plant::drive`) are checked on every sample as
//! the drive checks them. A tripped limit ends the run, as a failure that names the time and
//! the joint: in the trio the arm would stand braked from there until an operator's release.
//! (Commands are saturated by the plant; the trio's drive also rejects one beyond 1000 times
//! its limit, which only a diverging controller sends: there the two part.)

use crate::SimError;
use crate::setup::Scenario;
use afc::{Controller, Input, RefPoint, Reference};
use kinematics::{ArmGeometry, IkBranch, Vector3};
use plant::Plant;
use record::{Summariser, Summary, TraceRow};
use std::time::Instant;

/// A finished run.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Every period.
    pub trace: Vec<TraceRow>,
    /// The metrics.
    pub summary: Summary,
}

/// Runs `scenario` for its duration (or `duration_s` if given) and keeps every period.
/// `progress` is called about every simulated second with the simulated time.
pub fn run(
    scenario: &Scenario,
    duration_s: Option<f64>,
    progress: impl FnMut(f64),
) -> Result<RunResult, SimError> {
    let mut trace = Vec::with_capacity(periods(scenario, duration_s));
    let summary = simulate(scenario, duration_s, None, progress, |row| trace.push(*row))?;
    Ok(RunResult { trace, summary })
}

/// The periods of a run of `scenario` over its duration (or `duration_s` if given).
fn periods(scenario: &Scenario, duration_s: Option<f64>) -> usize {
    (duration_s.unwrap_or(scenario.duration_s) / scenario.controller.period_s).round() as usize
}

/// The reference at every period of a run, with its joint-space image: the same for every
/// run of a scenario that differs only in the controller (a sweep's trials differ in the
/// model's lengths, a gain search's candidates in their gains), so such runs compute it once.
/// A run finds here exactly what it would compute itself; a run of a scenario with another
/// reference, branch, space or period computes its own.
#[derive(Debug, Clone)]
pub struct ReferencePath {
    of: PathOf,
    points: Vec<PathPoint>,
}

/// What a path depends on.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PathOf {
    reference: Reference,
    branch: IkBranch,
    task_space: bool,
    period_s: f64,
}

impl PathOf {
    fn of(scenario: &Scenario) -> Self {
        Self {
            reference: scenario.reference,
            branch: scenario.branch,
            task_space: scenario.controller.law.is_task_space(),
            period_s: scenario.plant.period_s,
        }
    }
}

/// The reference at a sample time.
#[derive(Debug, Clone, Copy)]
struct PathPoint {
    t: f64,
    reference: RefPoint,
    /// The joint reference: the reference itself in joint space, its inverse kinematics on
    /// the scenario's branch in task space (NaN out of reach).
    q_ref: Vector3,
}

impl PathPoint {
    fn at(scenario: &Scenario, t: f64) -> Self {
        let reference = scenario.reference.at(t);
        let q_ref = if scenario.controller.law.is_task_space() {
            ArmGeometry::PUMA560.inverse(&reference.pos, scenario.branch).unwrap_or(Vector3::repeat(f64::NAN))
        } else {
            reference.pos
        };
        Self { t, reference, q_ref }
    }
}

impl ReferencePath {
    /// The path of `scenario` over its duration (or `duration_s` if given), at the plant's
    /// sample times.
    pub fn new(scenario: &Scenario, duration_s: Option<f64>) -> Self {
        // The plant's clock: its sample after `k` ticks is at `k * period`.
        let points = (0..periods(scenario, duration_s))
            .map(|k| PathPoint::at(scenario, k as f64 * scenario.plant.period_s))
            .collect();
        Self { of: PathOf::of(scenario), points }
    }

    /// Whether a run of `scenario` follows this path.
    fn fits(&self, scenario: &Scenario) -> bool {
        self.of == PathOf::of(scenario)
    }

    /// Period `k`'s point if it is at `t`.
    fn get(&self, k: usize, t: f64) -> Option<PathPoint> {
        self.points.get(k).copied().filter(|p| p.t == t)
    }
}

/// What the controller reads of the plant's sample: the measured joints and end point, and
/// the brake (the adaptation holds while the arm is braked).
fn input(sample: &plant::PlantSample, reference: RefPoint, dt_s: f64) -> Input {
    Input {
        dt_s,
        reference,
        q: sample.q_measured,
        qd: sample.qd,
        x: sample.x_measured,
        xd: sample.xd,
        hold_adaptation: sample.braked,
    }
}

/// Runs `scenario` as [`run`] does, but hands each period to `observe` instead of keeping it
/// (sweeps and the gain search need the summary and a few counts, not the trace). The
/// reference comes from `path` if it is this scenario's and has the period, else it is
/// computed.
pub fn simulate(
    scenario: &Scenario,
    duration_s: Option<f64>,
    path: Option<&ReferencePath>,
    mut progress: impl FnMut(f64),
    mut observe: impl FnMut(&TraceRow),
) -> Result<Summary, SimError> {
    let duration_s = duration_s.unwrap_or(scenario.duration_s);
    let mut plant = Plant::new(scenario.plant.clone())
        .map_err(|error| SimError::Plant { file: scenario.source.clone(), error })?;
    let mut controller = Controller::new(scenario.controller)
        .map_err(|error| SimError::Controller { file: scenario.source.clone(), error })?;
    let periods = periods(scenario, Some(duration_s));
    let mut summariser = Summariser::new(scenario);
    let mut failure: Option<String> = None;
    let limits = scenario.plant.enforced_limits();
    let started = Instant::now();
    let path = path.filter(|p| p.fits(scenario));
    let mut sample = plant.sample();
    let mut clock = afc::SampleClock::new();
    for k in 0..periods {
        let dt_s = clock.dt(sample.time_s, scenario.controller.period_s);
        let PathPoint { reference, q_ref, .. } = path
            .and_then(|p| p.get(k, sample.time_s))
            .unwrap_or_else(|| PathPoint::at(scenario, sample.time_s));
        let out = controller.step(&input(&sample, reference, dt_s));
        let mut row = TraceRow {
            t: sample.time_s,
            reference: reference.pos,
            x_true: sample.x,
            x_used: out.x_used,
            q: sample.q,
            q_ref,
            applied: Vector3::zeros(),
            command: out.effort,
            torque: Vector3::zeros(),
            saturated: [false; 3],
            theta: *controller.theta(),
            factors: controller.factors(),
            estop: false,
        };
        if let Some(trips) = limits.map(|l| l.check(sample.q_measured.into(), sample.qd.into()))
            && trips.any()
        {
            failure = Some(format!("the drive tripped a limit at t = {:.3} s ({trips})", sample.time_s));
            summariser.push(&row);
            observe(&row);
            break;
        }
        match plant.tick(&out.effort) {
            Ok(next) => {
                row.applied = next.applied_effort;
                row.torque = next.joint_torque_nm;
                row.saturated = next.saturated;
                sample = next;
            }
            Err(e) => {
                failure = Some(e.to_string());
                summariser.push(&row);
                observe(&row);
                break;
            }
        }
        summariser.push(&row);
        observe(&row);
        if k % 1000 == 999 {
            progress(row.t);
        }
    }
    let wall_time_s = started.elapsed().as_secs_f64();
    Ok(summariser.summary(*controller.theta(), failure.as_deref(), duration_s, wall_time_s))
}
