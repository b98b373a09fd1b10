//! `puma-sim`'s subcommands as functions: `run`, `sweep` and `tune`, each loading its scenario,
//! running, writing its files and figures, and saying what it found. `main.rs` parses the
//! command line and calls these; `sweep`'s options and the plant's ranges are clap arguments
//! here, whole (with the range checks in their value parsers).

use crate::progress::Progress;
use crate::{Scenario, figures, output, sweep, tune};
use anyhow::{Context, Result, ensure};
use plant::EffortKind;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The scenario, with `--reading` and `--set` applied.
pub fn load(scenario: &str, reading: Option<afc::Reading>, set: &[String]) -> Result<Scenario> {
    let mut overrides = set.to_vec();
    if let Some(r) = reading {
        overrides.push(format!("controller.reading={}", r.name()));
    }
    Ok(Scenario::load(scenario, &overrides)?)
}

/// `puma-sim run`.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// A built-in scenario or a file.
    pub scenario: String,
    /// The output folder.
    pub out: PathBuf,
    /// Simulated time (s), instead of the scenario's.
    pub duration: Option<f64>,
    /// Where X comes from, instead of the scenario's.
    pub reading: Option<afc::Reading>,
    /// `KEY=VALUE` overrides.
    pub set: Vec<String>,
    /// Whether to draw the figures.
    pub figures: bool,
}

/// Runs one scenario; writes summary.json, trace.csv and the figures into `out`.
pub fn run(o: &RunOptions) -> Result<()> {
    let scenario = load(&o.scenario, o.reading, &o.set)?;
    let total = o.duration.unwrap_or(scenario.duration_s);
    eprintln!("puma-sim: {} ({}), {total} s simulated", scenario.name, scenario.description);
    if scenario.plant.beyond_rated_payload() {
        eprintln!(
            "puma-sim: note: plant.payload_kg = {} is beyond the PUMA 560's rated {} kg (the drives still hold it)",
            scenario.plant.payload_kg,
            plant::params::RATED_PAYLOAD_KG
        );
    }
    let result = crate::run(&scenario, o.duration, |t| {
        eprint!("\r  t = {t:5.1} / {total} s");
        std::io::stderr().flush().ok();
    })?;
    eprintln!();
    let task_space = scenario.controller.law.is_task_space();
    let writing = std::time::Instant::now();
    output::write_run(&o.out, &result, task_space)?;
    let writing_s = writing.elapsed().as_secs_f64();
    let drawing = std::time::Instant::now();
    if o.figures {
        let unit = if scenario.plant.actuation == EffortKind::Voltage { "V" } else { "N m" };
        let model = scenario.controller.reading == afc::Reading::Model;
        figures::draw_all(&o.out, &result.trace, task_space, model, unit).context("drawing the figures")?;
        if let Some(p) = result.summary.pick_up {
            figures::pick_up_figure(&o.out, &result.trace, p.at_s).context("drawing the pick-up")?;
        }
    }
    let figures_took = o.figures.then(|| drawing.elapsed().as_secs_f64());
    report_run(&scenario, &result.summary, writing_s, figures_took);
    eprintln!("  wrote {}", o.out.display());
    Ok(())
}

/// A run's lines: the tracking, the effort and stability, the speed.
fn report_run(scenario: &Scenario, s: &record::Summary, writing_s: f64, drawing_s: Option<f64>) {
    match s.task_error_m {
        Some(e) => eprintln!(
            "  task error (true): rms {:.3} mm, max {:.3} mm, last 2 s max {:.5} mm",
            e.rms * 1e3,
            e.max * 1e3,
            e.steady_max * 1e3
        ),
        None => eprintln!("  joint error, last 2 s max (rad): {:?}", s.joint_error_rad.steady_max),
    }
    if let Some(e) = s.task_error_model_m {
        eprintln!("  task error (model coordinates): last 2 s max {:.5} mm", e.steady_max * 1e3);
    }
    if let Some(p) = s.pick_up {
        let back = match p.recovered_after_s {
            Some(0.0) => "never above 0.1 mm".to_owned(),
            Some(t) => format!("back under 0.1 mm {t:.3} s after"),
            None => "not back under 0.1 mm at the end".to_owned(),
        };
        eprintln!(
            "  pick-up: {} kg at {} s: peak task error {:.4} mm after it, {back}",
            p.payload_kg,
            p.at_s,
            p.peak_error_m * 1e3
        );
    }
    for c in &s.parameter_changes {
        eprintln!("  live change at cycle {} (t = {:.3} s): {}", c.cycle, c.t_s, c.set);
    }
    eprintln!(
        "  max |voltage| {:?} V, max |torque| {:?} N m, stable: {} {:?}",
        s.voltage_v.max_abs.map(|v| (v * 10.0).round() / 10.0),
        s.torque_nm.max_abs.map(|v| (v * 10.0).round() / 10.0),
        s.stable,
        s.stability.reasons,
    );
    eprintln!(
        "  speed: simulation {:.3} s wall for {:.1} s, {:.0}x real time on one core ({:.2} us per period, integrator {}); trace.csv and summary.json {:.3} s; figures {}",
        s.wall_time_s,
        s.simulated_s,
        s.realtime_factor,
        s.wall_time_s / (s.simulated_s / scenario.controller.period_s).max(1.0) * 1e6,
        scenario.plant.integrator.name(),
        writing_s,
        drawing_s.map_or("skipped".to_string(), |d| format!("{d:.3} s"))
    );
}

/// `puma-sim sweep`, as its command line gives it.
#[derive(Debug, Clone, clap::Args)]
pub struct SweepOptions {
    /// A, B, C, D, E, D-torque, or a path to a scenario TOML file.
    pub scenario: String,
    /// The range every factor is drawn from: LOW HIGH, with 0 < LOW < HIGH <= 10.
    #[arg(long, num_args = 2, value_names = ["LOW", "HIGH"], value_parser = factor,
          default_values_t = sweep::DEFAULT_FACTOR_RANGE)]
    factor_range: Vec<f64>,
    /// The plant's draws, if any.
    #[command(flatten)]
    pub plant: PlantRanges,
    /// Number of trials.
    #[arg(long, default_value_t = 100, value_parser = at_least_one)]
    pub trials: usize,
    /// Seed of the DH-factor draws.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Where X comes from, sensor or model (overrides controller.reading).
    #[arg(long)]
    pub reading: Option<afc::Reading>,
    /// Override a scenario key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Run only shard I of N (1-based: a contiguous slice of the trials, the same trials
    /// whatever N is), for `puma-sim merge` to join; writes sweep.json without figures.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<sweep::Shard>,
}

impl SweepOptions {
    /// The range every DH factor is drawn from.
    pub fn factor_range(&self) -> [f64; 2] {
        pair(&self.factor_range)
    }
}

/// The plant's draws of `sweep` and `tune`: `--payload-range`, `--friction-range`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct PlantRanges {
    /// Also draw each trial's payload (kg, at the wrist centre), picked up at a random time
    /// in the run's second half: LOW HIGH, from 0 to 10.
    #[arg(long, num_args = 2, value_names = ["LOW", "HIGH"], value_parser = payload)]
    payload_range: Option<Vec<f64>>,
    /// Also draw each trial's friction scale (viscous and Coulomb together, every joint):
    /// LOW HIGH, from 0 to 10.
    #[arg(long, num_args = 2, value_names = ["LOW", "HIGH"], value_parser = friction)]
    friction_range: Option<Vec<f64>>,
}

impl PlantRanges {
    /// The payload's range (kg), if drawn.
    pub fn payload(&self) -> Option<[f64; 2]> {
        self.payload_range.as_deref().map(pair)
    }

    /// The friction scale's range, if drawn.
    pub fn friction(&self) -> Option<[f64; 2]> {
        self.friction_range.as_deref().map(pair)
    }
}

/// `--payload-range` and `--friction-range`, each LOW < HIGH (their bounds are the parsers').
fn check_plant_ranges(payload: Option<[f64; 2]>, friction: Option<[f64; 2]>) -> Result<()> {
    for (flag, range) in [("--payload-range", payload), ("--friction-range", friction)] {
        if let Some([lo, hi]) = range {
            ensure!(lo < hi, "{flag} {lo} {hi}: expected LOW < HIGH");
        }
    }
    Ok(())
}

/// `[LOW, HIGH]` of a two-valued flag (clap gives exactly two).
fn pair(v: &[f64]) -> [f64; 2] {
    [v[0], v[1]]
}

/// Monte Carlo over random DH factors, on every core; writes sweep.json and the figures (a
/// shard's: its sweep.json only, the figures come with the merge).
pub fn sweep(o: &SweepOptions) -> Result<()> {
    let [low, high] = o.factor_range();
    ensure!(low < high, "--factor-range {low} {high}: expected LOW < HIGH");
    if let Some(shard) = o.shard {
        ensure!(shard.count <= o.trials, "--shard {shard}: more shards than the {} trials", o.trials);
    }
    check_plant_ranges(o.plant.payload(), o.plant.friction())?;
    let scenario = load(&o.scenario, o.reading, &o.set)?;
    let id = sweep::SweepId::new(&scenario, o.trials, o.seed, [low, high]).with_plant(
        o.plant.payload(),
        o.plant.friction(),
        scenario.duration_s,
    );
    let slice = o.shard.map_or(0..o.trials, |s| s.trials(o.trials));
    eprintln!(
        "puma-sim: sweep of {} over {} random DH factor sets in [{low}, {high}]{}, seed {}{}",
        scenario.name,
        o.trials,
        id.plant_phrase(),
        o.seed,
        o.shard.map_or(String::new(), |s| format!(
            ", shard {s}: trials {} to {}",
            slice.start,
            slice.end - 1
        ))
    );
    let progress = Progress::new(slice.len() as u64);
    let summary = sweep::sweep(&scenario, id, o.shard, |done, _| progress.set(done as u64))?;
    progress.finish();
    write_sweep(&summary, &o.out, o.shard.is_none())
}

/// `puma-sim merge`: the shards' sweep.json files (a folder each), joined into one sweep.
pub fn merge(shards: &[PathBuf], out: &Path) -> Result<()> {
    let mut read = Vec::with_capacity(shards.len());
    for dir in shards {
        let path = dir.join("sweep.json");
        let text = safefile::read_to_string(&path, MAX_SWEEP_BYTES)
            .with_context(|| format!("reading {}", path.display()))?;
        let summary: sweep::SweepSummary = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a sweep's summary", path.display()))?;
        read.push((path.display().to_string(), summary));
    }
    let merged = sweep::merge(read)?;
    eprintln!(
        "puma-sim: merged {} shards of the sweep of {} over {} trials, seed {}",
        merged.merged_from.len(),
        merged.id.scenario,
        merged.id.trials,
        merged.id.seed
    );
    write_sweep(&merged, out, true)
}

/// The largest sweep.json `merge` reads (1 GiB; a trial takes about 400 bytes).
pub const MAX_SWEEP_BYTES: u64 = 1 << 30;

/// Writes sweep.json into `out` and, if `figures`, the sweep's figures; then its lines.
fn write_sweep(summary: &sweep::SweepSummary, out: &Path, figures: bool) -> Result<()> {
    safefile::out_dir(out).context("the output folder")?;
    let path = out.join("sweep.json");
    safefile::write(&path, serde_json::to_string_pretty(summary)? + "\n")?;
    if figures {
        figures::sweep_figures(out, &summary.trial, summary.id.factor_range, "")?;
        if summary.trial.iter().any(|t| t.plant.is_some()) {
            let mut what = summary.id.scenario.clone();
            for o in &summary.id.overrides {
                what += &format!(", {o}");
            }
            figures::sweep_plant_figure(out, &summary.trial, "", &what)?;
        }
    }
    report_sweep(summary, &path);
    Ok(())
}

/// A sweep's lines: success and stability, the speed, the estimator if there is one.
fn report_sweep(summary: &sweep::SweepSummary, path: &Path) {
    eprintln!(
        "  success (stable, < 0.1 mm, no saturation after {} s): {:.1} %, stable: {:.1} %, median steady error {:.4} mm; {:.1} trials/s on {} threads ({:.2} per thread); wrote {}",
        sweep::TRANSIENT_S,
        summary.success_rate * 100.0,
        summary.stable_rate * 100.0,
        summary.steady_error_percentiles_m[2] * 1e3,
        summary.trials_per_second,
        summary.threads,
        summary.trials_per_second_per_thread,
        path.display()
    );
    if let Some(p) = &summary.pick_up {
        eprintln!(
            "  pick-up ({} trials): back under 0.1 mm in {:.1} %, after p50/p90/max {} s; peak error p50/p90/max {:.4}/{:.4}/{:.4} mm",
            p.trials,
            p.recovered_rate * 100.0,
            p.recovery_s.map_or("-".to_owned(), |[a, b, c]| format!("{a:.3}/{b:.3}/{c:.3}")),
            p.peak_error_m[0] * 1e3,
            p.peak_error_m[1] * 1e3,
            p.peak_error_m[2] * 1e3
        );
    }
    if let Some(e) = &summary.estimation {
        eprintln!(
            "  estimator: every factor within 1 % at the end in {:.1} % of the trials (median from {} s), the model's wrist centre within 0.1 mm in {:.1} % (median from {} s); steering margin of the learned models: min {:.3}, median {:.3}, negative in {:.1} %",
            e.factors_within_1pct_rate * 100.0,
            e.factors_within_1pct_median_s.map_or("-".into(), |t| format!("{t:.3}")),
            e.fit_within_0p1mm_rate * 100.0,
            e.fit_within_0p1mm_median_s.map_or("-".into(), |t| format!("{t:.3}")),
            e.steering_margin_end_min,
            e.steering_margin_end_median,
            e.negative_margin_end_rate * 100.0
        );
    }
}

/// `puma-sim tune`: the scenario, the output folder and the search's options.
pub fn tune(name: &str, out: &Path, options: tune::Options) -> Result<()> {
    let scenario = load(name, None, &[])?;
    let text = match scenario::BUILT_IN.iter().find(|(n, _, _)| *n == name) {
        Some((_, _, text)) => (*text).to_owned(),
        None => safefile::read_to_string(Path::new(name), scenario::MAX_SCENARIO_BYTES)?,
    };
    let tune::Options { train, seed, random, refine, holdout, holdout_seed, payload_range, friction_range } =
        options;
    check_plant_ranges(payload_range, friction_range)?;
    let evaluations = 1 + random + refine;
    eprintln!(
        "puma-sim: tuning {} on {train} training draws{} (seed {seed}): up to {evaluations} candidates, then {holdout} held-out draws (seed {holdout_seed}), on {} threads",
        scenario.name,
        sweep::plant_phrase(payload_range, friction_range),
        sweep::threads_for(train)
    );
    // A line per candidate, with the time left for the candidates (the held-out runs after
    // them take about 2 * holdout / train candidates' time more).
    let started = std::time::Instant::now();
    let lines = std::cell::Cell::new(0usize);
    let result = tune::tune(&scenario, options, |line| {
        lines.set(lines.get() + 1);
        let done = lines.get();
        if done <= evaluations {
            let per = started.elapsed().as_secs_f64() / done as f64;
            eprintln!("{line} [{done} of {evaluations}, ETA {:.0} s]", per * (evaluations - done) as f64);
        } else {
            eprintln!("{line}");
        }
    })?;
    safefile::out_dir(out).context("the output folder")?;
    let mut command = format!(
        "puma-sim tune {name} --train {train} --seed {seed} --random {random} --refine {refine} --holdout {holdout} --holdout-seed {holdout_seed}"
    );
    for (flag, range) in [("--payload-range", payload_range), ("--friction-range", friction_range)] {
        if let Some([lo, hi]) = range {
            command += &format!(" {flag} {lo} {hi}");
        }
    }
    let file = tune::tuned_file(&text, &result, scenario.controller.gamma, scenario.duration_s, &command)?;
    let scenario_path = out.join(format!("{}-tuned.toml", scenario.name));
    safefile::write(&scenario_path, &file)?;
    // The written file must load as it is.
    Scenario::load(&scenario_path.to_string_lossy(), &[])
        .with_context(|| format!("the written {} does not load", scenario_path.display()))?;
    let path = out.join("tune.json");
    safefile::write(&path, serde_json::to_string_pretty(&result)? + "\n")?;
    tune_figures(out, &result)?;
    report_tune(&result, &scenario_path, &path);
    Ok(())
}

/// The search's cost per candidate, and the held-out trials' sweep figures.
fn tune_figures(out: &Path, result: &tune::TuneResult) -> Result<()> {
    let curve = |label: &str, f: &dyn Fn(&tune::Evaluation) -> f64| figures::Series {
        label: label.into(),
        points: result.evaluations.iter().map(|e| (e.index as f64, f(e))).collect(),
    };
    figures::line_chart(
        &out.join("tune_cost.png"),
        "Gain search: training cost per candidate (random, then compass)",
        "candidate",
        "cost (failure fraction + 0.1 x error score)",
        &[curve("candidate", &|e| e.score.cost), curve("best so far", &|e| e.best_cost)],
    )?;
    figures::sweep_figures(out, &result.holdout_trials, sweep::DEFAULT_FACTOR_RANGE, "holdout_")?;
    if result.holdout_trials.iter().any(|t| t.plant.is_some()) {
        let what = format!("{}, tuned gains, held-out draws", result.scenario);
        figures::sweep_plant_figure(out, &result.holdout_trials, "holdout_", &what)?;
    }
    Ok(())
}

/// The chosen gains, against the scenario's own, in training and on the held-out draws.
fn report_tune(result: &tune::TuneResult, scenario_path: &Path, path: &Path) {
    let g = &result.best.gains;
    eprintln!(
        "  chosen: gamma*q11 {:.4e}, q22/q11 {:.4e}, a {:.5}, b {:.5}\n  training success {:.1} % (own gains {:.1} %); held-out success {:.1} % (own gains {:.1} %), stable {:.1} %, saturated after {} s {:.1} %\n  {:.1} trials/s, {:.0} s; wrote {} and {}",
        g.gamma_q11,
        g.q_ratio,
        g.a_rad,
        g.b_rad_s,
        result.best.score.success_rate * 100.0,
        result.start.score.success_rate * 100.0,
        result.holdout.success_rate * 100.0,
        result.holdout_start.success_rate * 100.0,
        result.holdout.stable_rate * 100.0,
        sweep::TRANSIENT_S,
        result.holdout.late_saturation_rate * 100.0,
        result.trials_per_second,
        result.wall_time_s,
        scenario_path.display(),
        path.display()
    );
}

// The value parsers of the command line: clap refuses a value out of range, naming the option.

/// `--duration`: 0 < d <= 3600 s.
pub fn duration(s: &str) -> Result<f64, &'static str> {
    match s.parse::<f64>() {
        Ok(d) if d.is_finite() && d > 0.0 && d <= 3600.0 => Ok(d),
        _ => Err("expected 0 < duration <= 3600 s"),
    }
}

/// A DH factor's bound: 0 < f <= 10.
pub fn factor(s: &str) -> Result<f64, &'static str> {
    match s.parse::<f64>() {
        Ok(f) if f.is_finite() && f > 0.0 && f <= 10.0 => Ok(f),
        _ => Err("expected a factor in (0, 10]"),
    }
}

/// A payload (kg) for `--payload-range`: 0 to 10.
pub fn payload(s: &str) -> Result<f64, &'static str> {
    match s.parse::<f64>() {
        Ok(m) if m.is_finite() && (0.0..=10.0).contains(&m) => Ok(m),
        _ => Err("expected a payload from 0 to 10 kg"),
    }
}

/// A friction scale for `--friction-range`: 0 to 10.
pub fn friction(s: &str) -> Result<f64, &'static str> {
    match s.parse::<f64>() {
        Ok(f) if f.is_finite() && (0.0..=10.0).contains(&f) => Ok(f),
        _ => Err("expected a friction scale from 0 to 10"),
    }
}

/// A count of at least 1.
pub fn at_least_one(s: &str) -> Result<usize, &'static str> {
    match s.parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err("expected a whole number of at least 1"),
    }
}
