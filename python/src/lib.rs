//! `puma_afc._core`: the Python module's native part. Every computation is the Rust core's
//! (`afc`, `plant`, `scenario`, `sim`, `record`); this file only converts between Python and
//! it. The Python package (`python/puma_afc`) wraps it in the API a researcher uses.
//!
//! Long calls (a run, a sweep) release the GIL; a sweep runs on its own threads while the
//! calling thread reports progress and answers Ctrl-C.

use afc::{RefPoint, SampleClock};
use kinematics::Vector3;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::ops::Range;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

create_exception!(
    _core,
    ScenarioError,
    PyValueError,
    "A scenario, a key or a value was refused; the message names it."
);
create_exception!(
    _core,
    SimulationError,
    PyRuntimeError,
    "A run could not be done: the plant or the controller refused its configuration, or the plant failed."
);

fn scenario_error(e: impl std::fmt::Display) -> PyErr {
    ScenarioError::new_err(e.to_string())
}

fn simulation_error(e: impl std::fmt::Display) -> PyErr {
    SimulationError::new_err(e.to_string())
}

/// Three numbers: a numpy array (read without a copy) or any sequence of three floats.
#[derive(FromPyObject)]
enum Vec3<'py> {
    Array(PyReadonlyArray1<'py, f64>),
    Seq([f64; 3]),
}

impl Vec3<'_> {
    fn get(&self, what: &str) -> PyResult<Vector3> {
        match self {
            Self::Seq(a) => Ok(Vector3::from(*a)),
            Self::Array(a) => match a.as_slice()? {
                [x, y, z] => Ok(Vector3::new(*x, *y, *z)),
                other => {
                    Err(PyValueError::new_err(format!("{what}: expected 3 values, got {}", other.len())))
                }
            },
        }
    }
}

/// A 1-D float64 numpy array.
type Array<'py> = Bound<'py, PyArray1<f64>>;

fn array<'py>(py: Python<'py>, v: &Vector3) -> Array<'py> {
    PyArray1::from_slice(py, v.as_slice())
}

fn json_loads<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

fn json_dumps(py: Python<'_>, value: &Bound<'_, PyAny>) -> PyResult<String> {
    py.import("json")?.call_method1("dumps", (value,))?.extract()
}

/// A scenario: a built-in one (A, B, C, D, E, D-torque) or a TOML file, with `KEY=VALUE`
/// overrides, validated as `puma-sim` validates it.
#[pyclass(module = "puma_afc._core", frozen)]
#[derive(Clone)]
struct Scenario {
    inner: sim::Scenario,
    text: String,
}

#[pymethods]
impl Scenario {
    /// Loads `name_or_path` and applies `overrides` (`["controller.gamma=30", ...]`).
    #[new]
    #[pyo3(signature = (name_or_path, overrides = Vec::new()))]
    fn new(name_or_path: &str, overrides: Vec<String>) -> PyResult<Self> {
        let (source, text) = scenario::text_of(name_or_path).map_err(scenario_error)?;
        let inner = sim::Scenario::parse(&source, &text, &overrides).map_err(scenario_error)?;
        Ok(Self { inner, text })
    }

    /// A scenario from its TOML text (`source` names it in messages).
    #[staticmethod]
    #[pyo3(signature = (text, overrides = Vec::new(), source = "<text>".to_owned()))]
    fn from_text(text: String, overrides: Vec<String>, source: String) -> PyResult<Self> {
        let inner = sim::Scenario::parse(&source, &text, &overrides).map_err(scenario_error)?;
        Ok(Self { inner, text })
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// One line on what it shows.
    #[getter]
    fn description(&self) -> String {
        self.inner.description.clone()
    }

    /// Where it came from: a built-in file name or a path.
    #[getter]
    fn source(&self) -> String {
        self.inner.source.clone()
    }

    /// Its TOML text, before the overrides.
    #[getter]
    fn text(&self) -> String {
        self.text.clone()
    }

    /// The overrides applied.
    #[getter]
    fn overrides(&self) -> Vec<String> {
        self.inner.overrides.clone()
    }

    /// Simulated time (s).
    #[getter]
    fn duration_s(&self) -> f64 {
        self.inner.duration_s
    }

    /// The controller's period (s).
    #[getter]
    fn period_s(&self) -> f64 {
        self.inner.controller.period_s
    }

    /// Whether the law works in task space (the reference is the wrist centre, m).
    #[getter]
    fn task_space(&self) -> bool {
        self.inner.controller.law.is_task_space()
    }

    /// The drives' limit per joint: volts, or newton metres at the joint for torque drives.
    #[getter]
    fn effort_limits(&self) -> [f64; 3] {
        self.inner.plant.actuators().map(|a| a.limit())
    }

    /// The reference at `t_s`: position, velocity and acceleration (rad or m).
    fn reference_at<'py>(&self, py: Python<'py>, t_s: f64) -> (Array<'py>, Array<'py>, Array<'py>) {
        let r = self.inner.reference.at(t_s);
        (array(py, &r.pos), array(py, &r.vel), array(py, &r.acc))
    }

    fn __repr__(&self) -> String {
        format!("Scenario({:?}, overrides={:?})", self.inner.source, self.inner.overrides)
    }
}

/// A scenario argument: a [`Scenario`], or a built-in name or a path (without overrides).
#[derive(FromPyObject)]
enum ScenarioArg<'py> {
    Loaded(PyRef<'py, Scenario>),
    Name(PathBuf),
}

impl ScenarioArg<'_> {
    fn load(&self) -> PyResult<sim::Scenario> {
        match self {
            Self::Loaded(s) => Ok(s.inner.clone()),
            Self::Name(p) => Scenario::new(&p.to_string_lossy(), Vec::new()).map(|s| s.inner),
        }
    }
}

/// The built-in scenarios' names.
#[pyfunction]
fn builtin_scenarios() -> Vec<&'static str> {
    scenario::BUILT_IN.iter().map(|(n, _, _)| *n).collect()
}

/// A finished run: the trace (one row a period) and the summary, as `puma-sim run` has them.
#[pyclass(module = "puma_afc._core", frozen)]
struct RunResult {
    result: sim::RunResult,
    scenario: sim::Scenario,
}

#[pymethods]
impl RunResult {
    /// summary.json's text.
    fn summary_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.result.summary).map_err(simulation_error)
    }

    /// trace.csv's column names.
    fn columns(&self) -> Vec<String> {
        record::csv::header(self.task_space()).split(',').map(str::to_owned).collect()
    }

    /// The trace as one array, a row a period and a column as [`Self::columns`] names them.
    fn data<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> =
            self.result.trace.iter().map(|r| record::csv::values(r).collect()).collect();
        PyArray2::from_vec2(py, &rows).map_err(simulation_error)
    }

    /// Writes summary.json and trace.csv into `out`, as `puma-sim run` does.
    fn write(&self, py: Python<'_>, out: PathBuf) -> PyResult<()> {
        let task_space = self.task_space();
        py.detach(|| sim::output::write_run(&out, &self.result, task_space)).map_err(simulation_error)
    }

    /// Draws `puma-sim run`'s figures into `out`; returns their paths.
    fn figures(&self, py: Python<'_>, out: PathBuf) -> PyResult<Vec<PathBuf>> {
        let c = &self.scenario.controller;
        let unit = if self.scenario.plant.actuation == plant::EffortKind::Voltage { "V" } else { "N m" };
        let model = c.reading == afc::Reading::Model;
        let task_space = self.task_space();
        py.detach(|| {
            safefile::out_dir(&out)?;
            sim::figures::draw_all(&out, &self.result.trace, task_space, model, unit)
        })
        .map_err(simulation_error)
    }
}

impl RunResult {
    fn task_space(&self) -> bool {
        self.scenario.controller.law.is_task_space()
    }
}

/// Runs `scenario` (for `duration_s`, or its own duration) as `puma-sim run` does, without the
/// GIL.
#[pyfunction]
#[pyo3(signature = (scenario, duration_s = None))]
fn simulate(py: Python<'_>, scenario: &Scenario, duration_s: Option<f64>) -> PyResult<RunResult> {
    if let Some(d) = duration_s
        && !(d > 0.0 && d <= 3600.0)
    {
        return Err(PyValueError::new_err(format!("duration {d}: expected 0 < duration <= 3600 s")));
    }
    let s = scenario.inner.clone();
    let result = py.detach(|| sim::run(&s, duration_s, |_| {})).map_err(simulation_error)?;
    Ok(RunResult { result, scenario: s })
}

/// What the plant's sensors and drives report at a sample.
#[pyclass(module = "puma_afc._core", frozen)]
#[derive(Clone, Copy)]
struct State {
    s: plant::PlantSample,
}

/// State's methods: a numpy getter for each vector named, and the methods given after them.
macro_rules! state_methods {
    ($($name:ident: $doc:literal),* ; $($methods:tt)*) => {
        #[pymethods]
        impl State {
            $(
                #[doc = $doc]
                #[getter]
                fn $name<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
                    array(py, &self.s.$name)
                }
            )*
            $($methods)*
        }
    };
}

state_methods!(
    q: "True joint angles (rad).",
    q_measured: "Joint angles as the encoders report them (rad).",
    qd: "Joint speeds (rad/s).",
    x: "True wrist-centre position (m).",
    x_measured: "Wrist-centre position as the sensor measures it (m).",
    xd: "True wrist-centre velocity (m/s).",
    motor_current_a: "Armature current, motor side (A).",
    motor_voltage_v: "Applied armature voltage, motor side (V).",
    joint_torque_nm: "Torque the drive applies at the joint (N m), before friction.",
    applied_effort: "The command in force, after the drive's saturation (V or N m).";

    /// Plant time (s).
    #[getter]
    fn time_s(&self) -> f64 {
        self.s.time_s
    }

    /// The command in force was clamped at the drive's limit, per joint.
    #[getter]
    fn saturated(&self) -> [bool; 3] {
        self.s.saturated
    }

    /// The joint sits on an end stop, per joint.
    #[getter]
    fn at_end_stop(&self) -> [bool; 3] {
        self.s.at_end_stop
    }

    /// The joint is held by its brake, per joint.
    #[getter]
    fn braked(&self) -> [bool; 3] {
        self.s.braked
    }

    fn __repr__(&self) -> String {
        format!("State(time_s={}, q={:?})", self.s.time_s, self.s.q.as_slice())
    }
);

/// The PUMA 560 emulator of a scenario: its dynamics, drives, friction, sensors and
/// disturbances, one period per `tick`.
#[pyclass(module = "puma_afc._core")]
struct Plant {
    plant: plant::Plant,
}

#[pymethods]
impl Plant {
    /// The plant of `scenario` (a Scenario, a built-in name or a path), at rest at its start.
    #[new]
    fn new(scenario: ScenarioArg<'_>) -> PyResult<Self> {
        plant::Plant::new(scenario.load()?.plant).map(|plant| Self { plant }).map_err(simulation_error)
    }

    /// Holds `effort` (V or N m per joint, as the scenario's drives take it) over one period;
    /// returns the state at its end. Raises SimulationError if the integration fails (the
    /// plant is then as it was).
    fn tick(&mut self, effort: Vec3<'_>) -> PyResult<State> {
        let u = effort.get("effort")?;
        self.plant.tick(&u).map(|s| State { s }).map_err(simulation_error)
    }

    /// The state now.
    fn state(&self) -> State {
        State { s: self.plant.sample() }
    }

    /// Holds (True) or releases the brake of each joint.
    fn brake(&mut self, joints: [bool; 3]) {
        self.plant.set_brake(joints);
    }

    /// Plant time (s).
    #[getter]
    fn time_s(&self) -> f64 {
        self.plant.time_s()
    }

    /// Periods ticked.
    #[getter]
    fn ticks(&self) -> u64 {
        self.plant.ticks()
    }
}

/// The adaptive fuzzy controller of a scenario (its law, gains, partitions and model), with
/// the scenario's reference.
#[pyclass(module = "puma_afc._core")]
struct Controller {
    controller: afc::Controller,
    reference: afc::Reference,
    clock: SampleClock,
    hold: [bool; 3],
    last: Option<afc::Output>,
}

#[pymethods]
impl Controller {
    /// The controller of `scenario` (a Scenario, a built-in name such as a paper's run "A" to
    /// "D", or a path).
    #[new]
    fn new(scenario: ScenarioArg<'_>) -> PyResult<Self> {
        let scenario = scenario.load()?;
        let controller = afc::Controller::new(scenario.controller).map_err(simulation_error)?;
        Ok(Self {
            controller,
            reference: scenario.reference,
            clock: SampleClock::new(),
            hold: [false; 3],
            last: None,
        })
    }

    /// One period: the effort (V or N m per joint) for `state`. The reference is the
    /// scenario's at the state's time unless given as `(pos, vel)` or `(pos, vel, acc)`; `dt_s`
    /// is the time since the previous state unless given. A joint adapts unless it is braked
    /// or held (`hold`).
    #[pyo3(signature = (state, reference = None, dt_s = None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        state: &State,
        reference: Option<Vec<Vec3<'py>>>,
        dt_s: Option<f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let s = &state.s;
        let reference = match reference {
            None => self.reference.at(s.time_s),
            Some(r) => ref_point(&r)?,
        };
        let clocked = self.clock.dt(s.time_s, self.controller.config().period_s);
        let hold = std::array::from_fn(|j| s.braked[j] || self.hold[j]);
        let input = afc::Input {
            dt_s: dt_s.unwrap_or(clocked),
            reference,
            q: s.q_measured,
            qd: s.qd,
            x: s.x_measured,
            xd: s.xd,
            hold_adaptation: hold,
        };
        let out = self.controller.step(&input);
        self.last = Some(out);
        Ok(array(py, &out.effort))
    }

    /// The last step's details: the position used, the task and joint errors, the model's
    /// factors, and its flags (bits of afc::Flags).
    fn last_output<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, pyo3::types::PyDict>>> {
        let Some(o) = self.last else { return Ok(None) };
        let d = pyo3::types::PyDict::new(py);
        d.set_item("effort", array(py, &o.effort))?;
        d.set_item("x_used", array(py, &o.x_used))?;
        d.set_item("task_error", array(py, &o.task_error))?;
        d.set_item("e", array(py, &o.e))?;
        d.set_item("edot", array(py, &o.edot))?;
        d.set_item("factors", o.factors.to_vec())?;
        d.set_item("flags", o.flags.0)?;
        Ok(Some(d))
    }

    /// Per joint: hold its adaptation (True) whatever the plant says.
    #[getter]
    fn get_hold(&self) -> [bool; 3] {
        self.hold
    }

    #[setter]
    fn set_hold(&mut self, hold: [bool; 3]) {
        self.hold = hold;
    }

    /// The rule centres, 3 joints x 9 rules.
    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> = self.controller.theta().iter().map(|t| t.to_vec()).collect();
        PyArray2::from_vec2(py, &rows).map_err(simulation_error)
    }

    /// The model's DH factors (a2, a3, d3, d4).
    #[getter]
    fn factors(&self) -> [f64; 4] {
        self.controller.factors()
    }

    /// Steps taken.
    #[getter]
    fn cycles(&self) -> u64 {
        self.controller.cycles()
    }

    /// The learned state, as a dict (the same fields as the C ABI's afc_snapshot).
    fn snapshot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&self.controller.snapshot()).map_err(simulation_error)?;
        json_loads(py, &text)
    }

    /// Resumes from a snapshot; refused (ValueError, naming why) if it is of another format
    /// or another controller's shape.
    fn restore(&mut self, py: Python<'_>, snapshot: &Bound<'_, PyAny>) -> PyResult<()> {
        let snapshot: afc::Snapshot = serde_json::from_str(&json_dumps(py, snapshot)?)
            .map_err(|e| PyValueError::new_err(format!("not a snapshot: {e}")))?;
        self.controller.restore(&snapshot).map_err(|e| PyValueError::new_err(e.to_string()))?;
        self.clock.restart();
        Ok(())
    }

    /// Back to the initial rule centres and model, as built.
    fn reset(&mut self) {
        self.controller.reset();
        self.clock.restart();
        self.last = None;
    }
}

fn ref_point(r: &[Vec3<'_>]) -> PyResult<RefPoint> {
    match r {
        [pos, vel] => Ok(RefPoint {
            pos: pos.get("reference position")?,
            vel: vel.get("reference velocity")?,
            acc: Vector3::zeros(),
        }),
        [pos, vel, acc] => Ok(RefPoint {
            pos: pos.get("reference position")?,
            vel: vel.get("reference velocity")?,
            acc: acc.get("reference acceleration")?,
        }),
        other => Err(PyValueError::new_err(format!(
            "reference: expected (pos, vel) or (pos, vel, acc), got {} arrays",
            other.len()
        ))),
    }
}

/// A run of a scenario stepped from Python one period at a time (`sim::run::Stepper`, the loop
/// of `simulate`), with an effort of the caller's added to the controller's: the Gymnasium
/// environment's core. With no residual, or a zero one, it is `simulate`'s run to the bit.
#[pyclass(module = "puma_afc._core")]
struct Episode {
    run: Option<sim::run::Stepper<'static>>,
    task_space: bool,
}

impl Episode {
    fn running(&self) -> PyResult<&sim::run::Stepper<'static>> {
        self.run.as_ref().ok_or_else(|| PyRuntimeError::new_err("the episode is over: its summary was taken"))
    }
}

#[pymethods]
impl Episode {
    /// The run of `scenario` over its duration (or `duration_s`), at rest at its start.
    #[new]
    #[pyo3(signature = (scenario, duration_s = None))]
    fn new(scenario: &Scenario, duration_s: Option<f64>) -> PyResult<Self> {
        let run = sim::run::Stepper::new(&scenario.inner, duration_s, None).map_err(simulation_error)?;
        Ok(Self { run: Some(run), task_space: scenario.inner.controller.law.is_task_space() })
    }

    /// The state the next period starts from.
    fn state(&self) -> PyResult<State> {
        Ok(State { s: *self.running()?.sample() })
    }

    /// The next period's reference: position, velocity and acceleration.
    fn reference<'py>(&self, py: Python<'py>) -> PyResult<(Array<'py>, Array<'py>, Array<'py>)> {
        let r = self.running()?.reference();
        Ok((array(py, &r.pos), array(py, &r.vel), array(py, &r.acc)))
    }

    /// One period with `residual` added to the controller's effort. Returns the period's true
    /// tracking error (task space: the wrist centre minus the reference, m; joint space: the
    /// joint angles minus theirs, rad), or None once the run is over.
    #[pyo3(signature = (residual = None))]
    fn step<'py>(&mut self, py: Python<'py>, residual: Option<Vec3<'py>>) -> PyResult<Option<Array<'py>>> {
        let residual = residual.map(|r| r.get("residual")).transpose()?;
        if let Some(r) = residual
            && !r.iter().all(|v| v.is_finite())
        {
            return Err(PyValueError::new_err(format!("residual {:?}: not finite", r.as_slice())));
        }
        let task_space = self.task_space;
        let run = self.run.as_mut().ok_or_else(|| PyRuntimeError::new_err("the episode is over"))?;
        Ok(run.step(residual.as_ref()).map(|row| {
            let error = if task_space { row.x_true - row.reference } else { row.q - row.q_ref };
            array(py, &error)
        }))
    }

    /// Why the run stopped early (the plant failed, or a limit tripped), or None.
    #[getter]
    fn failure(&self) -> PyResult<Option<String>> {
        Ok(self.running()?.failure().map(str::to_owned))
    }

    /// Periods run, and in all.
    #[getter]
    fn periods(&self) -> PyResult<(usize, usize)> {
        let r = self.running()?;
        Ok((r.periods_done(), r.periods()))
    }

    /// Ends the episode: summary.json's text over the periods run.
    fn summary_json(&mut self) -> PyResult<String> {
        let run = self.run.take().ok_or_else(|| PyRuntimeError::new_err("the summary was already taken"))?;
        serde_json::to_string(&run.finish()).map_err(simulation_error)
    }
}

/// Trials `start` to `end - 1` of the sweep of `trials` trials of `scenario`, drawn from
/// `seed` in `factor_range`, on `threads` threads (default: every core) without the GIL; `progress(done)` is called from
/// this thread about ten times a second, and Ctrl-C stops the wait (the trials then finish in
/// the background and are dropped). Returns sweep.json's text for those trials.
#[pyfunction]
#[pyo3(signature = (scenario, trials, seed, factor_range, start = 0, end = None, progress = None, threads = None))]
#[allow(clippy::too_many_arguments)]
fn sweep_range(
    py: Python<'_>,
    scenario: &Scenario,
    trials: usize,
    seed: u64,
    factor_range: [f64; 2],
    start: usize,
    end: Option<usize>,
    progress: Option<Bound<'_, PyAny>>,
    threads: Option<usize>,
) -> PyResult<String> {
    let [low, high] = factor_range;
    if !(low > 0.0 && low < high && high <= 10.0) {
        return Err(PyValueError::new_err(format!(
            "factor_range ({low}, {high}): expected 0 < low < high <= 10"
        )));
    }
    if trials == 0 {
        return Err(PyValueError::new_err("trials: expected at least 1"));
    }
    let indices: Range<usize> = start..end.unwrap_or(trials);
    let s = scenario.inner.clone();
    let id = sim::sweep::SweepId::new(&s, trials, seed, factor_range);
    let done = std::sync::Arc::new(AtomicUsize::new(0));
    let counter = done.clone();
    let worker = std::thread::spawn(move || {
        sim::sweep::sweep_range(&s, id, indices, threads, |d, _| {
            counter.fetch_max(d, Ordering::Relaxed);
        })
    });
    let mut reported = 0;
    while !worker.is_finished() {
        py.detach(|| std::thread::sleep(Duration::from_millis(100)));
        py.check_signals()?;
        let now = done.load(Ordering::Relaxed);
        if let Some(p) = &progress
            && now != reported
        {
            p.call1((now,))?;
            reported = now;
        }
    }
    let summary = worker
        .join()
        .map_err(|_| simulation_error("a bug: the sweep's thread panicked"))?
        .map_err(simulation_error)?;
    if let Some(p) = &progress
        && summary.trial.len() != reported
    {
        p.call1((summary.trial.len(),))?;
    }
    serde_json::to_string(&summary).map_err(simulation_error)
}

/// Joins sweep.json texts of shards (`puma-sim sweep --shard I/N`) into the whole sweep's, as
/// `puma-sim merge` does; raises ValueError naming the problem.
#[pyfunction]
fn merge_shards(shards: Vec<(String, String)>) -> PyResult<String> {
    let mut read = Vec::with_capacity(shards.len());
    for (name, text) in shards {
        let s: sim::sweep::SweepSummary = serde_json::from_str(&text)
            .map_err(|e| PyValueError::new_err(format!("{name}: not a sweep's summary ({e})")))?;
        read.push((name, s));
    }
    let merged = sim::sweep::merge(read).map_err(|e| PyValueError::new_err(e.to_string()))?;
    serde_json::to_string(&merged).map_err(simulation_error)
}

/// The summary of a sweep from its trials (a JSON list of trials, from any batches in any
/// order): what `puma-sim sweep` writes had it run them all. Raises ValueError unless they are
/// every trial of the sweep once, with the sweep's draws.
#[pyfunction]
fn summarise_trials(
    scenario: &Scenario,
    trials: usize,
    seed: u64,
    factor_range: [f64; 2],
    trial_json: &str,
    threads: usize,
    wall_time_s: f64,
) -> PyResult<String> {
    let trial: Vec<sim::sweep::Trial> = serde_json::from_str(trial_json)
        .map_err(|e| PyValueError::new_err(format!("not a list of trials: {e}")))?;
    let id = sim::sweep::SweepId::new(&scenario.inner, trials, seed, factor_range);
    let summary = sim::sweep::gather(id, trial, threads, wall_time_s)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    serde_json::to_string(&summary).map_err(simulation_error)
}

/// The library's version.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add("SimulationError", m.py().get_type::<SimulationError>())?;
    m.add_class::<Scenario>()?;
    m.add_class::<RunResult>()?;
    m.add_class::<State>()?;
    m.add_class::<Plant>()?;
    m.add_class::<Controller>()?;
    m.add_class::<Episode>()?;
    m.add_function(wrap_pyfunction!(builtin_scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_range, m)?)?;
    m.add_function(wrap_pyfunction!(merge_shards, m)?)?;
    m.add_function(wrap_pyfunction!(summarise_trials, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}
