//! Scenario files: TOML, one per scenario, in `scenarios/`. Built-in names (`A`, `B`, `C`,
//! `D`, `E`, `D-torque`) map to the files of the repository, embedded in the binaries.
//!
//! A file composes the components' own configuration types, each validated by its owner:
//!
//! - `[reference]` is an [`afc::Reference`], `[controller]` an [`afc::Config`], both checked
//!   by `afc` (the only place their ranges are written);
//! - `[plant]` is a section type `P` of the caller's choice: the plant's own configuration
//!   (`plant::PlantConfig`, which checks itself) for the plant and the simulator, or
//!   [`DriveView`], the one key the other processes need. The controller thus never depends
//!   on the plant.
//!
//! Unknown keys are errors, and every error names the file and the key. Where the plant
//! section knows the joint limits its drive enforces ([`PlantSection::joint_limits`]), the
//! reference is checked over its whole path at load: reachable, inside the soft limits and
//! within the speed limits at every control period, or refused naming the time and the joint.

#![warn(missing_docs)]

use afc::{Config, Reference};
use kinematics::{ArmBranch, ArmGeometry, ElbowBranch, IkBranch, Vector3};
use serde::Deserialize;
use serde::de::DeserializeOwned;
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
    #[error("{file}{}: `{key}` = {value} is out of range: expected {expected}", AtLine(*.line))]
    OutOfRange {
        /// The scenario file.
        file: String,
        /// The line of the file where the key is written (from 1); `None` when it is not
        /// written there (a default, or set by an override).
        line: Option<usize>,
        /// The full key, e.g. `controller.gamma`.
        key: String,
        /// The offending value, as written.
        value: String,
        /// What is allowed.
        expected: String,
    },
    /// A setting the rest of the scenario rules out.
    #[error("{file}{}: `{key}` = {value}: {why}", AtLine(*.line))]
    Incompatible {
        /// The scenario file.
        file: String,
        /// The line of the file where the key is written, as for `OutOfRange`.
        line: Option<usize>,
        /// The full key, e.g. `controller.estimator.kind`.
        key: String,
        /// Its value.
        value: String,
        /// Why it cannot be, and what to change.
        why: String,
    },
    /// The reference leaves what the arm can follow somewhere along its path.
    #[error("{file}: the reference at t = {time_s:.3} s: {why}")]
    Path {
        /// The scenario file.
        file: String,
        /// When along the path (s).
        time_s: f64,
        /// What is wrong there, naming the joint.
        why: PathError,
    },
    /// A `--set key=value` override that does not apply.
    #[error("override `{0}`: {1}")]
    Override(String, String),
}

/// `:line` after a file name, when the line is known.
struct AtLine(Option<usize>);

impl std::fmt::Display for AtLine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            Some(line) => write!(f, ":{line}"),
            None => Ok(()),
        }
    }
}

impl ScenarioError {
    /// Fills in the line of the text where the offending key is written (a range or
    /// compatibility error), unless an override set it.
    fn locate(mut self, text: &str, overrides: &[String]) -> Self {
        if let ScenarioError::OutOfRange { key, line, .. } | ScenarioError::Incompatible { key, line, .. } =
            &mut self
        {
            let overridden = overrides.iter().any(|o| o.split('=').next().is_some_and(|k| k.trim() == key));
            if !overridden {
                *line = line_of(text, key);
            }
        }
        self
    }
}

/// The line (from 1) where the dotted `key` (`controller.gamma`, `plant.motor.v_max_volts`)
/// is written in the TOML `text`, if it is.
pub fn line_of(text: &str, key: &str) -> Option<usize> {
    use toml::de::{DeTable, DeValue};
    let document = DeTable::parse(text).ok()?;
    let mut table = document.get_ref();
    let mut parts = key.split('.').peekable();
    while let Some(part) = parts.next() {
        let value = table.get(part)?;
        if parts.peek().is_none() {
            let start = value.span().start;
            return Some(text[..start.min(text.len())].matches('\n').count() + 1);
        }
        match value.get_ref() {
            DeValue::Table(inner) => table = inner,
            _ => return None,
        }
    }
    None
}

/// A value out of range inside a section: what a section's check reports.
#[derive(Debug, Clone, PartialEq)]
pub struct SectionError {
    /// The key inside the section (`substeps`, `motor.v_max_volts`).
    pub key: String,
    /// The offending value, as text.
    pub value: String,
    /// What is allowed.
    pub expected: String,
}

/// A scenario's `[plant]` section, as one process reads it.
pub trait PlantSection: DeserializeOwned + Clone + std::fmt::Debug {
    /// Takes the start (at rest at `q0`, computed from the reference) and checks the section.
    fn check(&mut self, q0: Vector3) -> Result<(), SectionError>;
    /// The drives, which fix the unit of the commands.
    fn actuation(&self) -> Actuation;
    /// The drives' limit per joint (V or N m), where every process's view of the section
    /// knows it: the voltage limit of voltage drives (a torque drive's depends on its gear
    /// ratio, which only the plant knows, so a torque scenario gives `controller.effort_limit`
    /// itself). The controller's effort is clamped to it unless the file says otherwise.
    fn effort_limit(&self) -> Option<[f64; 3]>;
    /// The joint limits the drive enforces, where this section knows them (the plant's own
    /// configuration does; [`DriveView`] does not).
    fn joint_limits(&self) -> Option<PathLimits> {
        None
    }
    /// A payload the plant picks up during the run, where this section knows it.
    fn pick_up(&self) -> Option<PickUp> {
        None
    }
}

/// A payload picked up during a run (`plant.payload_kg`, `plant.payload_at_s`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PickUp {
    /// Its mass (kg).
    pub mass_kg: f64,
    /// When it is picked up (plant time, s).
    pub at_s: f64,
}

/// The joint limits a reference must keep to over its whole path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathLimits {
    /// Soft position limits `[lowest, highest]` per joint (rad).
    pub q_rad: [[f64; 2]; 3],
    /// Speed limits per joint (rad/s).
    pub qd_rad_s: [f64; 3],
}

/// Where a reference leaves what the arm can follow, and which joint.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PathError {
    /// A task-space point the arm cannot reach on its branch.
    #[error("[{:.4}, {:.4}, {:.4}] m is out of the arm's reach ({why})", pos[0], pos[1], pos[2])]
    Unreachable {
        /// The point (m).
        pos: [f64; 3],
        /// What the inverse kinematics said.
        why: kinematics::KinematicsError,
    },
    /// A joint outside its soft limits.
    #[error("joint {joint} at {q_rad:.4} rad, outside its soft limits [{:.4}, {:.4}] rad", range[0], range[1])]
    OutsideSoftLimits {
        /// The joint, from 1.
        joint: usize,
        /// Where the path puts it (rad).
        q_rad: f64,
        /// Its soft limits (rad).
        range: [f64; 2],
    },
    /// A joint faster than its speed limit (or with no finite speed).
    #[error("joint {joint} at {qd_rad_s:.3} rad/s, beyond its speed limit {limit_rad_s:.3} rad/s")]
    TooFast {
        /// The joint, from 1.
        joint: usize,
        /// Its speed there (rad/s).
        qd_rad_s: f64,
        /// Its speed limit (rad/s).
        limit_rad_s: f64,
    },
}

/// Checks the joint path of `reference` at every `period_s` over `[0, duration_s]`: each
/// point reachable (task space, on `branch`), inside the soft limits, and no faster than the
/// speed limits (task space: the joint path's difference over a period). The first point
/// that is not is returned: its time (s) and what is wrong there.
pub fn check_path(
    reference: &Reference,
    branch: IkBranch,
    duration_s: f64,
    period_s: f64,
    limits: &PathLimits,
) -> Result<(), (f64, PathError)> {
    let joint_at = |t: f64| -> Result<(Vector3, Option<Vector3>), PathError> {
        let p = reference.at(t);
        if reference.is_task_space() {
            let q = ArmGeometry::PUMA560
                .inverse(&p.pos, branch)
                .map_err(|why| PathError::Unreachable { pos: p.pos.into(), why })?;
            Ok((q, None))
        } else {
            Ok((p.pos, Some(p.vel)))
        }
    };
    // The inverse kinematics gives angles in (-pi, pi]: a joint that turns through pi (the
    // waist, round a circle about its axis) moves by the wrapped difference.
    let wrapped =
        |d: f64| (d + core::f64::consts::PI).rem_euclid(core::f64::consts::TAU) - core::f64::consts::PI;
    let n = (duration_s / period_s).ceil() as u64;
    let mut last: Option<Vector3> = None;
    for k in 0..=n {
        let t = (k as f64 * period_s).min(duration_s);
        let at = |e: PathError| (t, e);
        let (q, qd) = joint_at(t).map_err(at)?;
        let qd = qd.unwrap_or_else(|| last.map_or(Vector3::zeros(), |l| (q - l).map(wrapped) / period_s));
        for j in 0..3 {
            let range = limits.q_rad[j];
            if !(range[0]..=range[1]).contains(&q[j]) {
                return Err(at(PathError::OutsideSoftLimits { joint: j + 1, q_rad: q[j], range }));
            }
            if qd[j].is_nan() || qd[j].abs() > limits.qd_rad_s[j] {
                let (qd_rad_s, limit_rad_s) = (qd[j].abs(), limits.qd_rad_s[j]);
                return Err(at(PathError::TooFast { joint: j + 1, qd_rad_s, limit_rad_s }));
            }
        }
        last = Some(q);
    }
    Ok(())
}

/// How the joints are driven, which fixes the unit of the commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Actuation {
    /// Voltage-driven DC motors: commands in volts.
    Voltage,
    /// Ideal torque drives: commands in N m at the joint.
    Torque,
}

/// The part of the `[plant]` section that the processes other than the plant need: the unit
/// of the commands, and the voltage limit the monitor shows the effort against. The rest is
/// the plant's to read and check.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct DriveView {
    /// The drives.
    pub actuation: Actuation,
    /// `[plant.motor]`, as far as the view goes.
    #[serde(default)]
    pub motor: Option<MotorView>,
    /// `plant.payload_kg`: the monitor summarises what its pick-up cost (the plant checks it).
    #[serde(default)]
    pub payload_kg: f64,
    /// `plant.payload_at_s`.
    #[serde(default)]
    pub payload_at_s: f64,
}

/// The voltage limit of `[plant.motor]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct MotorView {
    /// Drive voltage limit (V).
    pub v_max_volts: f64,
}

impl DriveView {
    /// The limit of the commands per joint, where the view knows it: `v_max` of voltage
    /// drives. A torque drive's limit depends on its gear ratio, which is the plant's to know.
    pub fn effort_limit(&self) -> Option<[f64; 3]> {
        match (self.actuation, self.motor) {
            (Actuation::Voltage, Some(m)) => Some([m.v_max_volts; 3]),
            _ => None,
        }
    }
}

impl PlantSection for DriveView {
    fn check(&mut self, _q0: Vector3) -> Result<(), SectionError> {
        Ok(())
    }
    fn effort_limit(&self) -> Option<[f64; 3]> {
        DriveView::effort_limit(self)
    }
    fn actuation(&self) -> Actuation {
        self.actuation
    }
    fn pick_up(&self) -> Option<PickUp> {
        (self.payload_kg > 0.0).then_some(PickUp { mass_kg: self.payload_kg, at_s: self.payload_at_s })
    }
}

/// The IK branch the run starts on, as written in a file.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
enum BranchFile {
    LeftUp,
    LeftDown,
    RightUp,
    RightDown,
}

impl From<BranchFile> for IkBranch {
    fn from(b: BranchFile) -> Self {
        let (arm, elbow) = match b {
            BranchFile::LeftUp => (ArmBranch::Left, ElbowBranch::Up),
            BranchFile::LeftDown => (ArmBranch::Left, ElbowBranch::Down),
            BranchFile::RightUp => (ArmBranch::Right, ElbowBranch::Up),
            BranchFile::RightDown => (ArmBranch::Right, ElbowBranch::Down),
        };
        IkBranch { arm, elbow }
    }
}

/// The file's schema: the components' types, composed.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
#[serde(bound = "P: DeserializeOwned")]
struct ScenarioFile<P> {
    name: String,
    description: String,
    duration_s: f64,
    #[serde(default)]
    start_branch: Option<BranchFile>,
    reference: Reference,
    controller: Config,
    plant: P,
    #[serde(default)]
    events: Vec<EventFile>,
}

/// `[[events]]`: `at_s = 5.0`, `set = { gamma = 40 }`. `set` is read as a table first, so that
/// a key that cannot change while running is refused naming why, not as merely unknown.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct EventFile {
    at_s: f64,
    set: toml::Table,
}

/// A change of the controller's live settings scheduled in the scenario (`[[events]]`): made
/// before the first period whose sample is at or after `at_s` (plant time), in the simulator
/// and in the trio alike.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScheduledChange {
    /// When (plant time, s).
    pub at_s: f64,
    /// What changes.
    pub change: afc::Change,
}

/// A run's scheduled changes and how far it has got: the one place that says when a change is
/// due, for the simulator, the trio's controller and the summary alike.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChangeSchedule {
    events: Vec<ScheduledChange>,
    next: usize,
}

impl ChangeSchedule {
    /// The changes (in time order, as a [`Scenario`] holds them), none made yet.
    pub fn new(events: Vec<ScheduledChange>) -> Self {
        Self { events, next: 0 }
    }

    /// The next change due at the sample at `t_s` (its `at_s` reached), taken off the
    /// schedule; `None` once no other is due. Call it until `None` before the step on that
    /// sample. Allocation-free.
    pub fn next_due(&mut self, t_s: f64) -> Option<ScheduledChange> {
        let due = *self.events.get(self.next).filter(|e| e.at_s <= t_s)?;
        self.next += 1;
        Some(due)
    }
}

/// A checked scenario, ready to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario<P> {
    /// Its name (from the file).
    pub name: String,
    /// One line on what it shows.
    pub description: String,
    /// Where it came from (a built-in file name or a path).
    pub source: String,
    /// Simulated time (s).
    pub duration_s: f64,
    /// The reference.
    pub reference: Reference,
    /// The controller.
    pub controller: Config,
    /// The plant section.
    pub plant: P,
    /// The IK branch the run starts on and on which joint references are computed.
    pub branch: IkBranch,
    /// The start, at rest (rad): on the reference.
    pub q0: Vector3,
    /// The overrides that were applied, as given.
    pub overrides: Vec<String>,
    /// The live changes scheduled, in time order; each one checked on the configuration the
    /// ones before it make.
    pub events: Vec<ScheduledChange>,
}

/// The largest scenario file read (1 MiB; the built-in ones are about 3 kB): a larger file,
/// or one that is not a regular file (a FIFO, `/dev/zero`), is refused at once.
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;

/// Where a built-in scenario (by name) or a file (by path) comes from, and its text: what
/// [`Scenario::load`] parses.
pub fn text_of(name_or_path: &str) -> Result<(String, String), ScenarioError> {
    match BUILT_IN.iter().find(|(name, _, _)| *name == name_or_path) {
        Some((_, file, text)) => Ok((format!("scenarios/{file}"), (*text).to_owned())),
        None => {
            let text =
                safefile::read_to_string(Path::new(name_or_path), MAX_SCENARIO_BYTES).map_err(|e| {
                    ScenarioError::Unknown { name: name_or_path.to_owned(), reason: e.to_string() }
                })?;
            Ok((name_or_path.to_owned(), text))
        }
    }
}

impl<P: PlantSection> Scenario<P> {
    /// Loads a built-in scenario by name, or a file by path, and applies `key=value` overrides.
    pub fn load(name_or_path: &str, overrides: &[String]) -> Result<Self, ScenarioError> {
        let (source, text) = text_of(name_or_path)?;
        Self::parse(&source, &text, overrides)
    }

    /// Parses scenario text; `source` names it in errors.
    pub fn parse(source: &str, text: &str, overrides: &[String]) -> Result<Self, ScenarioError> {
        let parse_error = |message: String| ScenarioError::Parse { file: source.to_owned(), message };
        let file: ScenarioFile<P> = if overrides.is_empty() {
            toml::from_str(text).map_err(|e| parse_error(e.to_string()))?
        } else {
            let mut table: toml::Table = toml::from_str(text).map_err(|e| parse_error(e.to_string()))?;
            for o in overrides {
                apply_override(&mut table, o)?;
            }
            toml::Value::Table(table).try_into().map_err(|e: toml::de::Error| {
                ScenarioError::Override(overrides.join(" "), e.message().to_owned())
            })?
        };
        let mut scenario = build(source, file).map_err(|e| e.locate(text, overrides))?;
        scenario.overrides = overrides.to_vec();
        Ok(scenario)
    }

    /// The same scenario with other DH factors in the controller's model (for sweeps).
    pub fn with_dh_factors(&self, factors: [f64; 4]) -> Self {
        let mut s = self.clone();
        s.controller.dh_factors = factors;
        s
    }
}

/// Sets `a.b.c = value` in the table; the value is parsed as TOML (`20`, `"model"`, `[1, 2]`),
/// or taken as a bare string when it does not parse (`reading=model`). A sub-table the file
/// does not have is created (`controller.estimator.kind=rls` on a file without
/// `[controller.estimator]`); a key that the schema does not know is then refused by the
/// schema itself.
fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), ScenarioError> {
    let fail = |why: &str| ScenarioError::Override(assignment.to_owned(), why.to_owned());
    let (key, raw) =
        assignment.split_once('=').ok_or_else(|| fail("expected key=value, e.g. controller.gamma=30"))?;
    let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").ok_or_else(|| fail("no value"))?,
        Err(_) => toml::Value::String(raw.to_owned()),
    };
    let mut parts: Vec<&str> = key.trim().split('.').collect();
    let last = parts.pop().filter(|k| !k.is_empty()).ok_or_else(|| fail("empty key"))?;
    let mut node = table;
    for (depth, part) in parts.into_iter().enumerate() {
        // A top-level section must exist; a sub-table of one may be created.
        if depth > 0 && !node.contains_key(part) {
            node.insert(part.to_owned(), toml::Value::Table(toml::Table::new()));
        }
        node = node
            .get_mut(part)
            .and_then(|v| v.as_table_mut())
            .ok_or_else(|| fail(&format!("no table `{part}` in the scenario")))?;
    }
    node.insert(last.to_owned(), value);
    Ok(())
}

/// The start, at rest on the reference: a joint reference's `q0_rad`, or a circle's first
/// point on the start branch (which a circle needs and a joint reference must not have).
fn start(
    source: &str,
    reference: &Reference,
    start_branch: Option<BranchFile>,
) -> Result<(IkBranch, Vector3), ScenarioError> {
    let out_of_range = |key: &str, value, expected| range_error(source, key.to_owned(), value, expected);
    match *reference {
        Reference::JointCosine { q0_rad, .. } => {
            if start_branch.is_some() {
                return Err(out_of_range(
                    "start_branch",
                    "(set)".into(),
                    "no start_branch with a joint reference (the start is q0_rad)".into(),
                ));
            }
            let q0 = Vector3::from(q0_rad);
            Ok((ArmGeometry::PUMA560.branch_of(&q0).unwrap_or_default(), q0))
        }
        Reference::Circle { .. } => {
            let branch: IkBranch = start_branch
                .ok_or_else(|| {
                    out_of_range(
                        "start_branch",
                        "(missing)".into(),
                        "left_up, left_down, right_up or right_down: the IK branch of the start".into(),
                    )
                })?
                .into();
            let start = reference.at(0.0).pos;
            let q0 = ArmGeometry::PUMA560.inverse(&start, branch).map_err(|e| {
                out_of_range(
                    "reference",
                    format!("start {:?}", [start.x, start.y, start.z]),
                    format!("a start point the arm can reach ({e})"),
                )
            })?;
            Ok((branch, q0))
        }
    }
}

/// `key` = `value` of the file `source` out of range (its line filled in later).
fn range_error(source: &str, key: String, value: String, expected: String) -> ScenarioError {
    ScenarioError::OutOfRange { file: source.to_owned(), line: None, key, value, expected }
}

/// A component's configuration error as the scenario's, its key under `section` (`controller`,
/// `events[0].set`).
fn component_error(source: &str, section: &str, e: afc::ConfigError) -> ScenarioError {
    let out_of_range = |key, value, expected| range_error(source, key, value, expected);
    match e {
        afc::ConfigError::OutOfRange { key, value, expected } => {
            out_of_range(format!("{section}.{key}"), format!("{value}"), expected.to_owned())
        }
        afc::ConfigError::Kinematics(e) => {
            out_of_range(format!("{section}.dh_factors"), "(see expected)".into(), e.to_string())
        }
        afc::ConfigError::Incompatible { key, value, why } => ScenarioError::Incompatible {
            file: source.to_owned(),
            line: None,
            key: format!("{section}.{key}"),
            value: value.to_owned(),
            why: why.to_owned(),
        },
    }
}

fn build<P: PlantSection>(source: &str, f: ScenarioFile<P>) -> Result<Scenario<P>, ScenarioError> {
    let out_of_range = |key, value, expected| range_error(source, key, value, expected);
    let component = |section: &str, e| component_error(source, section, e);
    if !(f.duration_s.is_finite() && f.duration_s > 0.0 && f.duration_s <= 3600.0) {
        return Err(out_of_range(
            "duration_s".into(),
            format!("{}", f.duration_s),
            "0 < duration <= 3600 s".into(),
        ));
    }
    f.reference.validate().map_err(|e| component("reference", e))?;
    if f.reference.is_task_space() != f.controller.law.is_task_space() {
        return Err(out_of_range(
            "controller.law".into(),
            f.controller.law.name().into(),
            "`joint` with a joint_cosine reference, `inverse_jacobian` or `improved` with a circle".into(),
        ));
    }

    let (branch, q0) = start(source, &f.reference, f.start_branch)?;
    let mut plant = f.plant;
    plant.check(q0).map_err(|e| out_of_range(format!("plant.{}", e.key), e.value, e.expected))?;
    // The controller is checked once, with the effort limit it runs with: its own, or the
    // drives' (which `anti_windup` needs).
    let mut controller = f.controller;
    controller.effort_limit = controller.effort_limit.or_else(|| plant.effort_limit());
    controller.validate().map_err(|e| component("controller", e))?;
    let events = events(source, &f.events, f.duration_s, controller)?;
    if let Some(limits) = plant.joint_limits() {
        check_path(&f.reference, branch, f.duration_s, f.controller.period_s, &limits)
            .map_err(|(time_s, why)| ScenarioError::Path { file: source.to_owned(), time_s, why })?;
    }
    Ok(Scenario {
        name: f.name,
        description: f.description,
        source: source.to_owned(),
        duration_s: f.duration_s,
        reference: f.reference,
        controller,
        plant,
        branch,
        q0,
        overrides: Vec::new(),
        events,
    })
}

/// Checks `[[events]]`: each in `[0, duration)`, in time order, setting only live keys, and
/// each change valid on the configuration the ones before it make (as `Controller::change`
/// checks it).
fn events(
    source: &str,
    files: &[EventFile],
    duration_s: f64,
    mut config: Config,
) -> Result<Vec<ScheduledChange>, ScenarioError> {
    let mut events = Vec::with_capacity(files.len());
    let mut last_s = 0.0;
    for (i, e) in files.iter().enumerate() {
        let key = |k: &str| format!("events[{i}].{k}");
        if !(e.at_s.is_finite() && e.at_s >= last_s && e.at_s < duration_s) {
            return Err(range_error(
                source,
                key("at_s"),
                format!("{}", e.at_s),
                format!("in time order, from {last_s} s to before duration_s = {duration_s} s"),
            ));
        }
        last_s = e.at_s;
        for name in e.set.keys() {
            if let Some(why) = afc::live::fixed_while_running(name) {
                return Err(ScenarioError::Incompatible {
                    file: source.to_owned(),
                    line: None,
                    key: key(&format!("set.{name}")),
                    value: e.set[name].to_string(),
                    why: format!("cannot change while the controller runs: {why}"),
                });
            }
        }
        let change: afc::Change =
            toml::Value::Table(e.set.clone()).try_into().map_err(|err: toml::de::Error| {
                ScenarioError::Parse {
                    file: source.to_owned(),
                    message: format!(
                        "`{}`: {} (live settings: {})",
                        key("set"),
                        err.message(),
                        afc::live::LIVE_KEYS.join(", ")
                    ),
                }
            })?;
        if change.is_empty() {
            return Err(ScenarioError::Parse {
                file: source.to_owned(),
                message: format!(
                    "`{}` sets nothing (live settings: {})",
                    key("set"),
                    afc::live::LIVE_KEYS.join(", ")
                ),
            });
        }
        config = change.applied_to(&config);
        config.validate().map_err(|err| component_error(source, &key("set"), err))?;
        events.push(ScheduledChange { at_s: e.at_s, change });
    }
    Ok(events)
}
