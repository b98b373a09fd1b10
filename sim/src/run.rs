//! The offline simulator: the same controller and plant code as the real-time trio, in one
//! process, in lockstep, much faster than real time.
//!
//! Period `k`: the controller reads the plant's sample at `t_k` and computes `u_k`, with the
//! reference at `t_k` and `dt = t_k - t_k-1` (the nominal period at `k = 0`); the plant holds
//! `u_k` over `[t_k, t_k+1)`. The trio in lockstep mode does exactly this (`afc::link`).

use crate::metrics::{self, Summary};
use crate::setup::Scenario;
use afc::{Controller, Input, fuzzy::RULES};
use kinematics::{ArmGeometry, Vector3};
use plant::{Plant, PlantError};
use std::time::Instant;

/// One controller period of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    /// Time (s).
    pub t: f64,
    /// Reference position: task space (m) or joint space (rad).
    pub reference: Vector3,
    /// True wrist-centre position (m).
    pub x_true: Vector3,
    /// Position the controller used (m): measured, or from its own model.
    pub x_used: Vector3,
    /// True joint angles (rad).
    pub q: Vector3,
    /// Joint reference (rad): the reference itself, or its inverse kinematics on the start branch.
    pub q_ref: Vector3,
    /// Applied command after the drive's saturation (V or N m, joint sense).
    pub applied: Vector3,
    /// The controller's command before saturation.
    pub command: Vector3,
    /// Torque the drives apply at the joints (N m).
    pub torque: Vector3,
    /// Drive at its limit.
    pub saturated: [bool; 3],
    /// Rule centres of the three joints.
    pub theta: [[f64; RULES]; 3],
}

impl TraceRow {
    /// True task-space error `X_d - X` (m).
    pub fn task_error(&self) -> Vector3 {
        self.reference - self.x_true
    }

    /// Task-space error in the controller's coordinates, `X_d - Xhat` (m).
    pub fn task_error_model(&self) -> Vector3 {
        self.reference - self.x_used
    }

    /// Joint error `q_ref - q`, wrapped into (-pi, pi] (joint 1 turns without end).
    pub fn joint_error(&self) -> Vector3 {
        (self.q_ref - self.q).map(|d| {
            let w = (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            if w == -std::f64::consts::PI { std::f64::consts::PI } else { w }
        })
    }
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Every period.
    pub trace: Vec<TraceRow>,
    /// The metrics.
    pub summary: Summary,
}

/// Runs `scenario` for its duration (or `duration_s` if given). `progress` is called about
/// every simulated second with the simulated time.
pub fn run(
    scenario: &Scenario,
    duration_s: Option<f64>,
    mut progress: impl FnMut(f64),
) -> Result<RunResult, String> {
    let duration_s = duration_s.unwrap_or(scenario.duration_s);
    let mut plant = Plant::new(scenario.plant.clone()).map_err(|e| format!("{}: {e}", scenario.source))?;
    let mut controller =
        Controller::new(scenario.controller).map_err(|e| format!("{}: {e}", scenario.source))?;
    let periods = (duration_s / scenario.controller.period_s).round() as usize;
    let task_space = scenario.controller.law.is_task_space();
    let truth = ArmGeometry::PUMA560;
    let mut trace = Vec::with_capacity(periods);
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
            x: sample.x,
            xd: sample.xd,
            hold_adaptation: sample.braked.iter().any(|&b| b),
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
                trace.push(row);
                break;
            }
        }
        trace.push(row);
        if k % 1000 == 999 {
            progress(row.t);
        }
    }
    let wall_time_s = started.elapsed().as_secs_f64();
    let summary =
        metrics::summarise(scenario, &trace, *controller.theta(), failure.as_ref(), duration_s, wall_time_s);
    Ok(RunResult { trace, summary })
}
