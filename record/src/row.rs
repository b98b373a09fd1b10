//! One controller period of a run: what the simulator produces and what the monitor rebuilds
//! from the wire.

use afc::fuzzy::RULES;
use kinematics::Vector3;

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
    /// The controller's model factors (a2, a3, d3, d4) after the period: the kinematic
    /// estimator's estimate, or the configured ones.
    pub factors: [f64; 4],
    /// The e-stop was engaged over the period (drives off, brakes on).
    pub estop: bool,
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

    /// The norm of the true error: task (m) in task space, joint (rad) in joint space.
    pub fn error_norm(&self, task_space: bool) -> f64 {
        if task_space { self.task_error().norm() } else { self.joint_error().norm() }
    }

    /// Joint error `q_ref - q`, wrapped into (-pi, pi] (joint 1 turns without end).
    pub fn joint_error(&self) -> Vector3 {
        (self.q_ref - self.q).map(|d| {
            let w = (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            if w == -std::f64::consts::PI { std::f64::consts::PI } else { w }
        })
    }
}
