//! Scenario files: TOML, one per scenario, in `scenarios/`. Built-in names (`A`, `B`, `C`,
//! `D`, `E`, `D-torque`) map to the files of the repository, embedded in the binaries.
//!
//! Every key is required unless marked optional, unknown keys are errors, and every value is
//! range-checked with its full key named, before any run starts. The result is plain data:
//! the plant and the controller each turn it into their own configuration, so that neither
//! depends on the other (the controller never sees the dynamics).

#![warn(missing_docs)]

use kinematics::{ArmBranch, ArmGeometry, ElbowBranch, IkBranch, LengthFactors, Vector3};
use serde::Deserialize;
use std::path::Path;

/// The scenarios shipped with the repository: name, file name, contents.
pub const BUILT_IN: [(&str, &str, &str); 6] = [
    ("A", "A.toml", include_str!("../../scenarios/A.toml")),
    ("B", "B.toml", include_str!("../../scenarios/B.toml")),
    ("C", "C.toml", include_str!("../../scenarios/C.toml")),
    ("D", "D.toml", include_str!("../../scenarios/D.toml")),
    ("E", "E.toml", include_str!("../../scenarios/E.toml")),
    ("D-torque", "D-torque.toml", include_str!("../../scenarios/D-torque.toml")),
];

/// What can be wrong with a scenario.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Neither a built-in name nor a readable file.
    #[error(
        "unknown scenario `{name}`: not one of A, B, C, D, E, D-torque, and not a readable file ({reason})"
    )]
    Unknown {
        /// What was asked for.
        name: String,
        /// Why the file could not be read.
        reason: String,
    },
    /// Not valid TOML, an unknown key, a missing key or a wrong type.
    #[error("{file}: {message}")]
    Parse {
        /// The scenario file.
        file: String,
        /// The parser's message (names the key and the line).
        message: String,
    },
    /// A value out of its range.
    #[error("{file}: `{key}` = {value} is out of range: expected {expected}")]
    OutOfRange {
        /// The scenario file.
        file: String,
        /// The full key, e.g. `controller.gamma`.
        key: String,
        /// The offending value, as written.
        value: String,
        /// What is allowed.
        expected: String,
    },
    /// A `--set key=value` override that does not apply.
    #[error("override `{0}`: {1}")]
    Override(String, String),
}

/// The file's schema.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: String,
    description: String,
    duration_s: f64,
    reference: ReferenceFile,
    controller: ControllerFile,
    plant: PlantFile,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")]
enum ReferenceFile {
    JointCosine {
        q0_rad: [f64; 3],
        amplitude_rad: [f64; 3],
        half_period_s: f64,
    },
    Circle {
        center_m: [f64; 3],
        radius_m: f64,
        rate_rad_s: f64,
        phase: PhaseFile,
        smoothing_tau_s: f64,
        start_branch: BranchFile,
    },
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case")]
enum PhaseFile {
    Paper,
    Smoothed,
}

/// How the circle's phase starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PhaseSpec {
    /// `phi = omega t`.
    Paper,
    /// `phi = omega (t - tau (1 - exp(-t / tau)))`.
    Smoothed {
        /// `tau` (s).
        tau_s: f64,
    },
}

/// The reference trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReferenceSpec {
    /// `q0 + A (1 - cos(pi t / T)) / 2`.
    JointCosine {
        /// Start (rad).
        q0: Vector3,
        /// Amplitude (rad).
        amplitude: Vector3,
        /// `T` (s).
        half_period_s: f64,
    },
    /// The circle of eq. (21).
    Circle {
        /// Centre (m).
        center: Vector3,
        /// Radius (m).
        radius_m: f64,
        /// Rate at full speed (rad/s).
        rate_rad_s: f64,
        /// Phase start.
        phase: PhaseSpec,
    },
}

impl ReferenceSpec {
    /// Whether it is in task space.
    pub fn is_task_space(&self) -> bool {
        matches!(self, Self::Circle { .. })
    }

    /// Position at `t_s` (circle only; joint references return `q0`).
    fn start(&self) -> Vector3 {
        match *self {
            Self::JointCosine { q0, .. } => q0,
            Self::Circle { center, radius_m, .. } => center + Vector3::new(0.0, radius_m, 0.0),
        }
    }
}

/// Update law.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LawSpec {
    /// eq. (18), joint space.
    Joint,
    /// eq. (18) through the inverse Jacobian.
    InverseJacobian,
    /// eq. (37).
    Improved,
}

/// Where X comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadingSpec {
    /// Measured.
    Sensor,
    /// From the controller's own model.
    Model,
}

/// The controller's settings, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerSpec {
    /// Update law.
    pub law: LawSpec,
    /// Where X comes from.
    pub reading: ReadingSpec,
    /// Error half-width (rad).
    pub a_rad: f64,
    /// Error-rate half-width (rad/s).
    pub b_rad_s: f64,
    /// `k1`.
    pub k1: f64,
    /// `k2`.
    pub k2: f64,
    /// `Q`, symmetric positive definite.
    pub q: [[f64; 2]; 2],
    /// `gamma`.
    pub gamma: f64,
    /// Factor on Table 1's theta0.
    pub theta0_scale: f64,
    /// Which joints adapt.
    pub adapt: [bool; 3],
    /// DH factors of the controller's model.
    pub dh_factors: LengthFactors,
    /// Box projection bound.
    pub projection_bound: Option<f64>,
    /// Sigma-modification rate.
    pub sigma: f64,
    /// Dead zone.
    pub dead_zone: f64,
    /// Control period (s).
    pub period_s: f64,
}

/// Drive type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActuationSpec {
    /// Voltage-driven DC motors.
    Voltage,
    /// Ideal torque drives.
    Torque,
}

/// Disturbance location.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DisturbanceKindSpec {
    /// On the reported joint positions.
    MeasuredPosition,
    /// On the joint torques.
    JointTorque,
}

/// One disturbance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbanceSpec {
    /// Where.
    pub kind: DisturbanceKindSpec,
    /// Per joint (rad or N m).
    pub amplitude: [f64; 3],
    /// Window start (s).
    pub start_s: f64,
    /// Window end (s).
    pub end_s: f64,
}

/// The plant's settings, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantSpec {
    /// Drive type.
    pub actuation: ActuationSpec,
    /// RK4 sub-steps per tick.
    pub substeps: u32,
    /// End stops on, per joint.
    pub end_stops: [bool; 3],
    /// Coulomb smoothing (rad/s).
    pub coulomb_smoothing_rad_s: f64,
    /// `Km`.
    pub km_nm_per_a: f64,
    /// `Kb`.
    pub kb_v_s_per_rad: f64,
    /// `R`.
    pub resistance_ohm: f64,
    /// `L`.
    pub inductance_h: f64,
    /// Voltage limit.
    pub v_max_volts: f64,
    /// Motor-side torque limit of the torque drives.
    pub torque_limit_motor_nm: f64,
    /// Disturbances.
    pub disturbances: Vec<DisturbanceSpec>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
enum BranchFile {
    LeftUp,
    LeftDown,
    RightUp,
    RightDown,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
enum LawFile {
    Joint,
    InverseJacobian,
    Improved,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
enum ReadingFile {
    Sensor,
    Model,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ControllerFile {
    law: LawFile,
    reading: ReadingFile,
    a_rad: f64,
    b_rad_s: f64,
    k1: f64,
    k2: f64,
    q: [[f64; 2]; 2],
    gamma: f64,
    theta0_scale: f64,
    adapt: [bool; 3],
    dh_factors: [f64; 4],
    #[serde(default)]
    projection_bound: Option<f64>,
    #[serde(default)]
    sigma: f64,
    #[serde(default)]
    dead_zone: f64,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case")]
enum ActuationFile {
    Voltage,
    Torque,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlantFile {
    actuation: ActuationFile,
    substeps: u32,
    end_stops: [bool; 3],
    coulomb_smoothing_rad_s: f64,
    km_nm_per_a: f64,
    kb_v_s_per_rad: f64,
    resistance_ohm: f64,
    inductance_h: f64,
    v_max_volts: f64,
    torque_limit_motor_nm: f64,
    #[serde(default)]
    disturbance: Vec<DisturbanceFile>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct DisturbanceFile {
    kind: DisturbanceKindFile,
    amplitude: [f64; 3],
    start_s: f64,
    end_s: f64,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
enum DisturbanceKindFile {
    MeasuredPosition,
    JointTorque,
}

/// A checked scenario, ready to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Its name (from the file).
    pub name: String,
    /// One line on what it shows.
    pub description: String,
    /// Where it came from (a built-in file name or a path).
    pub source: String,
    /// Simulated time (s).
    pub duration_s: f64,
    /// The reference.
    pub reference: ReferenceSpec,
    /// The controller.
    pub controller: ControllerSpec,
    /// The plant.
    pub plant: PlantSpec,
    /// The IK branch the run starts on and on which joint references are computed.
    pub branch: IkBranch,
    /// The start, at rest (rad): on the reference.
    pub q0: Vector3,
    /// The overrides that were applied, as given.
    pub overrides: Vec<String>,
}

impl Scenario {
    /// Loads a built-in scenario by name, or a file by path, and applies `key=value` overrides.
    pub fn load(name_or_path: &str, overrides: &[String]) -> Result<Self, ScenarioError> {
        let (source, text) = match BUILT_IN.iter().find(|(name, _, _)| *name == name_or_path) {
            Some((_, file, text)) => (format!("scenarios/{file}"), (*text).to_owned()),
            None => {
                let text = std::fs::read_to_string(Path::new(name_or_path)).map_err(|e| {
                    ScenarioError::Unknown { name: name_or_path.to_owned(), reason: e.to_string() }
                })?;
                (name_or_path.to_owned(), text)
            }
        };
        Self::parse(&source, &text, overrides)
    }

    /// Parses scenario text; `source` names it in errors.
    pub fn parse(source: &str, text: &str, overrides: &[String]) -> Result<Self, ScenarioError> {
        let parse_error = |message: String| ScenarioError::Parse { file: source.to_owned(), message };
        let mut file: ScenarioFile = toml::from_str(text).map_err(|e| parse_error(e.to_string()))?;
        if !overrides.is_empty() {
            let mut table: toml::Table = toml::from_str(text).map_err(|e| parse_error(e.to_string()))?;
            for o in overrides {
                apply_override(&mut table, o)?;
            }
            file = toml::Value::Table(table).try_into().map_err(|e: toml::de::Error| {
                ScenarioError::Override(overrides.join(" "), e.message().to_owned())
            })?;
        }
        let mut scenario = build(source, file)?;
        scenario.overrides = overrides.to_vec();
        Ok(scenario)
    }

    /// The same scenario with other DH factors in the controller's model (for sweeps).
    pub fn with_dh_factors(&self, factors: LengthFactors) -> Self {
        let mut s = self.clone();
        s.controller.dh_factors = factors;
        s
    }

    /// The same scenario with another reading.
    pub fn with_reading(&self, reading: ReadingSpec) -> Self {
        let mut s = self.clone();
        s.controller.reading = reading;
        s
    }
}

/// Sets `a.b.c = value` in the table; the value is parsed as TOML (`20`, `"model"`, `[1, 2]`),
/// or taken as a bare string when it does not parse (`reading=model`).
fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), ScenarioError> {
    let fail = |why: &str| ScenarioError::Override(assignment.to_owned(), why.to_owned());
    let (key, raw) =
        assignment.split_once('=').ok_or_else(|| fail("expected key=value, e.g. controller.gamma=30"))?;
    let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").ok_or_else(|| fail("no value"))?,
        Err(_) => toml::Value::String(raw.to_owned()),
    };
    let mut parts: Vec<&str> = key.trim().split('.').collect();
    let last = parts.pop().ok_or_else(|| fail("empty key"))?;
    let mut node = table;
    for part in parts {
        node = node
            .get_mut(part)
            .and_then(|v| v.as_table_mut())
            .ok_or_else(|| fail(&format!("no table `{part}` in the scenario")))?;
    }
    if !node.contains_key(last) && !["projection_bound", "sigma", "dead_zone"].contains(&last) {
        return Err(fail(&format!("no key `{last}` there (overrides can only change existing keys)")));
    }
    node.insert(last.to_owned(), value);
    Ok(())
}

/// Range checks, one key at a time.
struct Checker<'a> {
    file: &'a str,
}

impl Checker<'_> {
    fn check(&self, key: &str, value: f64, ok: bool, expected: &str) -> Result<(), ScenarioError> {
        if ok && value.is_finite() {
            Ok(())
        } else {
            Err(ScenarioError::OutOfRange {
                file: self.file.to_owned(),
                key: key.to_owned(),
                value: format!("{value}"),
                expected: expected.to_owned(),
            })
        }
    }

    fn positive(&self, key: &str, value: f64) -> Result<(), ScenarioError> {
        self.check(key, value, value > 0.0, "a finite number > 0")
    }

    fn non_negative(&self, key: &str, value: f64) -> Result<(), ScenarioError> {
        self.check(key, value, value >= 0.0, "a finite number >= 0")
    }

    fn finite(&self, key: &str, values: &[f64]) -> Result<(), ScenarioError> {
        values.iter().try_for_each(|&v| self.check(key, v, true, "finite numbers"))
    }
}

fn build(source: &str, f: ScenarioFile) -> Result<Scenario, ScenarioError> {
    let c = Checker { file: source };
    c.check(
        "duration_s",
        f.duration_s,
        f.duration_s > 0.0 && f.duration_s <= 3600.0,
        "0 < duration <= 3600 s",
    )?;

    // Reference, and the start at rest on it.
    let (reference, branch) = match f.reference {
        ReferenceFile::JointCosine { q0_rad, amplitude_rad, half_period_s } => {
            c.finite("reference.q0_rad", &q0_rad)?;
            c.finite("reference.amplitude_rad", &amplitude_rad)?;
            c.positive("reference.half_period_s", half_period_s)?;
            let q0 = Vector3::from(q0_rad);
            let r = ReferenceSpec::JointCosine { q0, amplitude: Vector3::from(amplitude_rad), half_period_s };
            (r, ArmGeometry::PUMA560.branch_of(&q0).unwrap_or_default())
        }
        ReferenceFile::Circle { center_m, radius_m, rate_rad_s, phase, smoothing_tau_s, start_branch } => {
            c.finite("reference.center_m", &center_m)?;
            c.positive("reference.radius_m", radius_m)?;
            c.finite("reference.rate_rad_s", &[rate_rad_s])?;
            c.positive("reference.smoothing_tau_s", smoothing_tau_s)?;
            let phase = match phase {
                PhaseFile::Paper => PhaseSpec::Paper,
                PhaseFile::Smoothed => PhaseSpec::Smoothed { tau_s: smoothing_tau_s },
            };
            let r = ReferenceSpec::Circle { center: Vector3::from(center_m), radius_m, rate_rad_s, phase };
            let branch = match start_branch {
                BranchFile::LeftUp => IkBranch::LEFT_UP,
                BranchFile::LeftDown => IkBranch { arm: ArmBranch::Left, elbow: ElbowBranch::Down },
                BranchFile::RightUp => IkBranch { arm: ArmBranch::Right, elbow: ElbowBranch::Up },
                BranchFile::RightDown => IkBranch { arm: ArmBranch::Right, elbow: ElbowBranch::Down },
            };
            (r, branch)
        }
    };
    let q0 = match reference {
        ReferenceSpec::JointCosine { q0, .. } => q0,
        ReferenceSpec::Circle { .. } => {
            let start = reference.start();
            ArmGeometry::PUMA560.inverse(&start, branch).map_err(|e| ScenarioError::OutOfRange {
                file: source.to_owned(),
                key: "reference".into(),
                value: format!("start {:?}", [start.x, start.y, start.z]),
                expected: format!("a start point the arm can reach ({e})"),
            })?
        }
    };

    // Controller.
    let k = &f.controller;
    c.positive("controller.a_rad", k.a_rad)?;
    c.positive("controller.b_rad_s", k.b_rad_s)?;
    c.positive("controller.k1", k.k1)?;
    c.positive("controller.k2", k.k2)?;
    c.finite("controller.q", k.q.as_flattened())?;
    let det = k.q[0][0] * k.q[1][1] - k.q[0][1] * k.q[1][0];
    c.check(
        "controller.q",
        det,
        k.q[0][0] > 0.0 && det > 0.0 && k.q[0][1] == k.q[1][0],
        "a symmetric positive definite 2x2 matrix",
    )?;
    c.non_negative("controller.gamma", k.gamma)?;
    c.positive("controller.theta0_scale", k.theta0_scale)?;
    for &x in &k.dh_factors {
        c.check("controller.dh_factors", x, x > 0.0 && x <= 10.0, "factors in (0, 10]")?;
    }
    if let Some(b) = k.projection_bound {
        c.positive("controller.projection_bound", b)?;
    }
    c.non_negative("controller.sigma", k.sigma)?;
    c.non_negative("controller.dead_zone", k.dead_zone)?;
    let law = match k.law {
        LawFile::Joint => LawSpec::Joint,
        LawFile::InverseJacobian => LawSpec::InverseJacobian,
        LawFile::Improved => LawSpec::Improved,
    };
    if reference.is_task_space() == (law == LawSpec::Joint) {
        return Err(ScenarioError::OutOfRange {
            file: source.to_owned(),
            key: "controller.law".into(),
            value: format!("{:?}", k.law),
            expected: "`joint` with a joint_cosine reference, `inverse_jacobian` or `improved` with a circle"
                .into(),
        });
    }
    let controller = ControllerSpec {
        law,
        reading: match k.reading {
            ReadingFile::Sensor => ReadingSpec::Sensor,
            ReadingFile::Model => ReadingSpec::Model,
        },
        a_rad: k.a_rad,
        b_rad_s: k.b_rad_s,
        k1: k.k1,
        k2: k.k2,
        q: k.q,
        gamma: k.gamma,
        theta0_scale: k.theta0_scale,
        adapt: k.adapt,
        dh_factors: LengthFactors::from_array(k.dh_factors),
        projection_bound: k.projection_bound,
        sigma: k.sigma,
        dead_zone: k.dead_zone,
        period_s: 1e-3,
    };

    // Plant.
    let p = &f.plant;
    c.check("plant.substeps", f64::from(p.substeps), (1..=1000).contains(&p.substeps), "1 to 1000")?;
    for (key, value) in [
        ("plant.coulomb_smoothing_rad_s", p.coulomb_smoothing_rad_s),
        ("plant.km_nm_per_a", p.km_nm_per_a),
        ("plant.kb_v_s_per_rad", p.kb_v_s_per_rad),
        ("plant.resistance_ohm", p.resistance_ohm),
        ("plant.inductance_h", p.inductance_h),
        ("plant.v_max_volts", p.v_max_volts),
        ("plant.torque_limit_motor_nm", p.torque_limit_motor_nm),
    ] {
        c.positive(key, value)?;
    }
    const MAX_DISTURBANCES: usize = 8;
    if p.disturbance.len() > MAX_DISTURBANCES {
        return Err(ScenarioError::OutOfRange {
            file: source.to_owned(),
            key: "plant.disturbance".into(),
            value: format!("{} entries", p.disturbance.len()),
            expected: format!("at most {MAX_DISTURBANCES}"),
        });
    }
    let mut disturbances = Vec::with_capacity(p.disturbance.len());
    for (n, d) in p.disturbance.iter().enumerate() {
        let key = format!("plant.disturbance[{n}]");
        c.finite(&format!("{key}.amplitude"), &d.amplitude)?;
        c.check(&format!("{key}.start_s"), d.start_s, d.start_s < d.end_s, "start_s < end_s")?;
        c.finite(&format!("{key}.end_s"), &[d.end_s])?;
        let kind = match d.kind {
            DisturbanceKindFile::MeasuredPosition => DisturbanceKindSpec::MeasuredPosition,
            DisturbanceKindFile::JointTorque => DisturbanceKindSpec::JointTorque,
        };
        disturbances.push(DisturbanceSpec {
            kind,
            amplitude: d.amplitude,
            start_s: d.start_s,
            end_s: d.end_s,
        });
    }
    let plant = PlantSpec {
        actuation: match p.actuation {
            ActuationFile::Voltage => ActuationSpec::Voltage,
            ActuationFile::Torque => ActuationSpec::Torque,
        },
        substeps: p.substeps,
        end_stops: p.end_stops,
        coulomb_smoothing_rad_s: p.coulomb_smoothing_rad_s,
        km_nm_per_a: p.km_nm_per_a,
        kb_v_s_per_rad: p.kb_v_s_per_rad,
        resistance_ohm: p.resistance_ohm,
        inductance_h: p.inductance_h,
        v_max_volts: p.v_max_volts,
        torque_limit_motor_nm: p.torque_limit_motor_nm,
        disturbances,
    };
    Ok(Scenario {
        name: f.name,
        description: f.description,
        source: source.to_owned(),
        duration_s: f.duration_s,
        reference,
        controller,
        plant,
        branch,
        q0,
        overrides: Vec::new(),
    })
}
