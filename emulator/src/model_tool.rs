//! `puma-plant model`: the model as a JSON-lines query service, for checking it against other
//! tools (MATLAB, Python toolboxes).
//!
//! One JSON object per input line, `{"q":[3], "qd":[3], "qdd":[3]}` with an optional
//! `"tau":[3]`; one JSON object per valid line out. A bad line gets a message on the error
//! stream naming its line number and the problem, and is otherwise skipped. SI units.

use kinematics::{ArmGeometry, Matrix3, Vector3};
use plant::dynamics::Dynamics;
use serde::Serialize;
use std::io::{self, BufRead, Write};

/// The answer to one query line.
#[derive(Debug, Serialize)]
pub struct ModelAnswer {
    /// Rigid-body inverse dynamics, no rotors, no friction (N m).
    pub tau_rigid: [f64; 3],
    /// Full model: `M qdd + coriolis + gravity - friction` (N m).
    pub tau: [f64; 3],
    /// Mass matrix with `diag(Jm G^2)` (kg m^2), row-major.
    pub mass_matrix: [[f64; 3]; 3],
    /// Rigid-body mass matrix (kg m^2), row-major.
    pub mass_matrix_rigid: [[f64; 3]; 3],
    /// Torque that holds the arm still against gravity (N m).
    pub gravity: [f64; 3],
    /// `C(q, qd) qd` (N m).
    pub coriolis: [f64; 3],
    /// Friction torque acting on each joint, opposing the motion (N m).
    pub friction: [f64; 3],
    /// Wrist-centre position, shoulder frame (m).
    pub wrist_position: [f64; 3],
    /// Positional Jacobian (m/rad), row-major.
    pub jacobian: [[f64; 3]; 3],
    /// Forward dynamics of the full model (rad/s^2), only when `tau` was given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub qdd: Option<[f64; 3]>,
}

const FIELDS: [&str; 4] = ["q", "qd", "qdd", "tau"];

/// Why a line was not answered: the message to print (without the line number).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct LineError(String);

impl From<String> for LineError {
    fn from(message: String) -> Self {
        Self(message)
    }
}

impl From<&str> for LineError {
    fn from(message: &str) -> Self {
        Self(message.to_owned())
    }
}

/// Parses and answers one line.
pub fn answer_line(dynamics: &Dynamics, line: &str) -> Result<ModelAnswer, LineError> {
    let value: serde_json::Value = serde_json::from_str(line).map_err(|e| format!("not valid JSON: {e}"))?;
    let object = value
        .as_object()
        .ok_or("expected a JSON object such as {\"q\":[0,0,0],\"qd\":[0,0,0],\"qdd\":[0,0,0]}")?;
    if let Some(key) = object.keys().find(|k| !FIELDS.contains(&k.as_str())) {
        return Err(format!("unknown field `{key}` (expected q, qd, qdd and optionally tau)").into());
    }
    let vector = |key: &str| -> Result<Option<Vector3>, LineError> {
        let Some(v) = object.get(key) else { return Ok(None) };
        let items =
            v.as_array().ok_or_else(|| format!("field `{key}`: expected an array of 3 numbers, got {v}"))?;
        if items.len() != 3 {
            return Err(format!(
                "field `{key}`: expected an array of 3 numbers, got {} elements",
                items.len()
            )
            .into());
        }
        let mut out = Vector3::zeros();
        for (j, item) in items.iter().enumerate() {
            let x =
                item.as_f64().ok_or_else(|| format!("field `{key}`[{j}]: expected a number, got {item}"))?;
            if !x.is_finite() {
                return Err(format!("field `{key}`[{j}]: non-finite number").into());
            }
            out[j] = x;
        }
        Ok(Some(out))
    };
    let required = |key: &str| vector(key)?.ok_or_else(|| LineError(format!("missing field `{key}`")));
    let (q, qd, qdd) = (required("q")?, required("qd")?, required("qdd")?);
    let tau_in = vector("tau")?;

    let e = |err: plant::PlantError| err.to_string();
    let arm = ArmGeometry::PUMA560.at(&q).map_err(|err| err.to_string())?;
    let forward = match tau_in {
        Some(tau) => Some(dynamics.forward(&q, &qd, &tau).map_err(e)?),
        None => None,
    };
    let answer = ModelAnswer {
        tau_rigid: dynamics.inverse_rigid(&q, &qd, &qdd).map_err(e)?.into(),
        tau: dynamics.inverse(&q, &qd, &qdd).map_err(e)?.into(),
        mass_matrix: rows(&dynamics.mass_matrix(&q).map_err(e)?),
        mass_matrix_rigid: rows(&dynamics.mass_matrix_rigid_unchecked(&dynamics.frames(&q))),
        gravity: dynamics.gravity_torque(&q).map_err(e)?.into(),
        coriolis: dynamics.coriolis(&q, &qd).map_err(e)?.into(),
        friction: dynamics.friction_torque(&qd).map_err(e)?.into(),
        wrist_position: arm.position().into(),
        jacobian: rows(&arm.jacobian()),
        qdd: forward.map(Into::into),
    };
    let finite =
        answer.tau.iter().chain(&answer.tau_rigid).chain(answer.qdd.iter().flatten()).all(|x| x.is_finite());
    if !finite {
        return Err("the result overflowed to a non-finite number (inputs too large)".into());
    }
    Ok(answer)
}

fn rows(m: &Matrix3) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

/// Answers every line of `input` on `output`; problems go to `errors` as `line N: ...`.
/// Blank lines are skipped. Returns how many lines were rejected.
pub fn run(input: impl BufRead, mut output: impl Write, mut errors: impl Write) -> io::Result<usize> {
    let dynamics = Dynamics::puma560();
    let mut rejected = 0;
    for (n, line) in input.lines().enumerate() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        match answer_line(&dynamics, &line) {
            Ok(answer) => {
                serde_json::to_writer(&mut output, &answer)?;
                writeln!(output)?;
            }
            Err(message) => {
                rejected += 1;
                writeln!(errors, "line {}: {message}", n + 1)?;
            }
        }
    }
    output.flush()?;
    Ok(rejected)
}
