//! The offline simulator: the same controller and plant code as the real-time trio, in one
//! process, in lockstep, much faster than real time.
//!
//! Period `k`: the controller reads the plant's sample at `t_k` and computes `u_k`, with the
//! reference at `t_k` and `dt = t_k - t_k-1` (the nominal period at `k = 0`); the plant holds
//! `u_k` over `[t_k, t_k+1)`. The trio in lockstep mode does exactly this (`afc::link`).

use crate::SimError;
use crate::setup::Scenario;
use afc::{Controller, Input};
use kinematics::{ArmGeometry, Vector3};
use plant::{Plant, PlantError};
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
    let periods = (duration_s.unwrap_or(scenario.duration_s) / scenario.controller.period_s).round() as usize;
    let mut trace = Vec::with_capacity(periods);
    let summary = simulate(scenario, duration_s, progress, |row| trace.push(*row))?;
    Ok(RunResult { trace, summary })
}

/// Runs `scenario` as [`run`] does, but hands each period to `observe` instead of keeping it
/// (sweeps and the gain search need the summary and a few counts, not the trace).
pub fn simulate(
    scenario: &Scenario,
    duration_s: Option<f64>,
    mut progress: impl FnMut(f64),
    mut observe: impl FnMut(&TraceRow),
) -> Result<Summary, SimError> {
    let duration_s = duration_s.unwrap_or(scenario.duration_s);
    let mut plant = Plant::new(scenario.plant.clone())
        .map_err(|error| SimError::Plant { file: scenario.source.clone(), error })?;
    let mut controller = Controller::new(scenario.controller)
        .map_err(|error| SimError::Controller { file: scenario.source.clone(), error })?;
    let periods = (duration_s / scenario.controller.period_s).round() as usize;
    let task_space = scenario.controller.law.is_task_space();
    let truth = ArmGeometry::PUMA560;
    let mut summariser = Summariser::new(scenario);
    let mut failure: Option<PlantError> = None;
    let started = Instant::now();
    let mut sample = plant.sample();
    let mut clock = afc::SampleClock::new();
    for k in 0..periods {
        let dt_s = clock.dt(sample.time_s, scenario.controller.period_s);
        let reference = scenario.reference.at(sample.time_s);
        let input = Input {
            dt_s,
            reference,
            q: sample.q_measured,
            qd: sample.qd,
            x: sample.x_measured,
            xd: sample.xd,
            hold_adaptation: sample.braked,
        };
        let out = controller.step(&input);
        let q_ref = if task_space {
            truth.inverse(&reference.pos, scenario.branch).unwrap_or(Vector3::repeat(f64::NAN))
        } else {
            reference.pos
        };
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
        };
        match plant.tick(&out.effort) {
            Ok(next) => {
                row.applied = next.applied_effort;
                row.torque = next.joint_torque_nm;
                row.saturated = next.saturated;
                sample = next;
            }
            Err(e) => {
                failure = Some(e);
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
    let failure = failure.map(|e| e.to_string());
    Ok(summariser.summary(*controller.theta(), failure.as_deref(), duration_s, wall_time_s))
}
