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
    let mut run = Stepper::new(scenario, duration_s, path)?;
    while let Some(row) = run.step(None) {
        observe(&row);
        if run.periods_done() % 1000 == 0 {
            progress(row.t);
        }
    }
    Ok(run.finish())
}

/// A run of a scenario taken one period at a time: [`simulate`] is its loop, and a host that
/// adds an effort of its own to the controller's (a learning agent's residual, the Python
/// package's Gymnasium environment) steps it itself. Without a residual, or with a zero one,
/// it is [`simulate`]'s run to the bit.
#[derive(Debug)]
pub struct Stepper<'p> {
    scenario: Scenario,
    path: Option<&'p ReferencePath>,
    plant: Plant,
    controller: Controller,
    summariser: Summariser,
    limits: Option<plant::drive::JointLimits>,
    sample: plant::PlantSample,
    clock: afc::SampleClock,
    k: usize,
    /// The scenario's scheduled changes not yet made.
    change_schedule: scenario::ChangeSchedule,
    periods: usize,
    duration_s: f64,
    failure: Option<String>,
    started: Instant,
}

impl<'p> Stepper<'p> {
    /// The run of `scenario` over its duration (or `duration_s`), at rest at its start; the
    /// reference from `path` where it fits (see [`simulate`]).
    pub fn new(
        scenario: &Scenario,
        duration_s: Option<f64>,
        path: Option<&'p ReferencePath>,
    ) -> Result<Self, SimError> {
        let duration_s = duration_s.unwrap_or(scenario.duration_s);
        let plant = Plant::new(scenario.plant.clone())
            .map_err(|error| SimError::Plant { file: scenario.source.clone(), error })?;
        let controller = Controller::new(scenario.controller)
            .map_err(|error| SimError::Controller { file: scenario.source.clone(), error })?;
        Ok(Self {
            path: path.filter(|p| p.fits(scenario)),
            sample: plant.sample(),
            plant,
            controller,
            summariser: Summariser::new(scenario),
            limits: scenario.plant.enforced_limits(),
            clock: afc::SampleClock::new(),
            k: 0,
            change_schedule: scenario::ChangeSchedule::new(scenario.events.clone()),
            periods: periods(scenario, Some(duration_s)),
            duration_s,
            failure: None,
            started: Instant::now(),
            scenario: scenario.clone(),
        })
    }

    /// The plant's sample the next period starts from.
    pub fn sample(&self) -> &plant::PlantSample {
        &self.sample
    }

    /// The reference of the next period.
    pub fn reference(&self) -> RefPoint {
        self.point().reference
    }

    fn point(&self) -> PathPoint {
        self.path
            .and_then(|p| p.get(self.k, self.sample.time_s))
            .unwrap_or_else(|| PathPoint::at(&self.scenario, self.sample.time_s))
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// Periods run so far.
    pub fn periods_done(&self) -> usize {
        self.k
    }

    /// Periods the run has in all.
    pub fn periods(&self) -> usize {
        self.periods
    }

    /// Why the run stopped early (the plant failed, or the drive tripped a limit), if it did.
    pub fn failure(&self) -> Option<&str> {
        self.failure.as_deref()
    }

    /// One period: the controller's effort for the current sample, plus `residual` where it
    /// is not zero, held by the plant over the period. Returns the period's row, or `None`
    /// once the run is over (its duration reached, or stopped by a failure: [`Self::failure`]).
    pub fn step(&mut self, residual: Option<&Vector3>) -> Option<TraceRow> {
        if self.k >= self.periods || self.failure.is_some() {
            return None;
        }
        self.make_scheduled_changes();
        if self.failure.is_some() {
            return None;
        }
        let sample = &self.sample;
        let dt_s = self.clock.dt(sample.time_s, self.scenario.controller.period_s);
        let PathPoint { reference, q_ref, .. } = self.point();
        let out = self.controller.step(&input(sample, reference, dt_s));
        let mut effort = out.effort;
        if let Some(r) = residual {
            // Only where it is not zero: a zero residual leaves the command as it is, to the
            // sign of a zero.
            for j in 0..3 {
                if r[j] != 0.0 {
                    effort[j] += r[j];
                }
            }
        }
        let mut row = TraceRow {
            t: sample.time_s,
            reference: reference.pos,
            x_true: sample.x,
            x_used: out.x_used,
            q: sample.q,
            q_ref,
            applied: Vector3::zeros(),
            command: effort,
            torque: Vector3::zeros(),
            saturated: [false; 3],
            theta: *self.controller.theta(),
            factors: self.controller.factors(),
            estop: false,
        };
        self.k += 1;
        if let Some(trips) = self.limits.map(|l| l.check(sample.q_measured.into(), sample.qd.into()))
            && trips.any()
        {
            self.failure = Some(format!("the drive tripped a limit at t = {:.3} s ({trips})", sample.time_s));
        } else {
            match self.plant.tick(&effort) {
                Ok(next) => {
                    row.applied = next.applied_effort;
                    row.torque = next.joint_torque_nm;
                    row.saturated = next.saturated;
                    self.sample = next;
                }
                Err(e) => self.failure = Some(e.to_string()),
            }
        }
        self.summariser.push(&row);
        Some(row)
    }

    /// Makes the scenario's changes that are due at the current sample, before its step, as
    /// the trio's controller does (the summariser notes them at the row). One the controller
    /// refuses (a host that built the events itself skipped the file's checks) stops the run,
    /// naming it.
    fn make_scheduled_changes(&mut self) {
        while let Some(event) = self.change_schedule.next_due(self.sample.time_s) {
            if let Err(e) = self.controller.change(&event.change) {
                self.failure = Some(format!("the change scheduled at t = {} s was refused: {e}", event.at_s));
                return;
            }
        }
    }

    /// The run's summary, as `puma-sim run` writes it (over the periods run).
    pub fn finish(self) -> Summary {
        let wall_time_s = self.started.elapsed().as_secs_f64();
        self.summariser.summary(
            *self.controller.theta(),
            self.failure.as_deref(),
            self.duration_s,
            wall_time_s,
        )
    }
}
