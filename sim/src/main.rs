//! `puma-sim`: run the paper's scenarios offline, faster than real time.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use plant::EffortKind;
use sim::{Scenario, figures, output, sweep, tune};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// Offline simulator of the adaptive fuzzy controller on the PUMA 560: the real controller and
/// plant code in one process, in lockstep, at 1 kHz.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum ReadingArg {
    /// X measured directly (the true position).
    Sensor,
    /// X computed from q through the controller's own (wrong) kinematics.
    Model,
}

#[derive(Subcommand)]
enum Command {
    /// Run one scenario; write summary.json, trace.csv and the figures into --out.
    Run {
        /// A, B, C, D, E, D-torque, or a path to a scenario TOML file.
        scenario: String,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Simulated time (s); the scenario's own by default.
        #[arg(long)]
        duration: Option<f64>,
        /// Where X comes from (overrides controller.reading).
        #[arg(long, value_enum)]
        reading: Option<ReadingArg>,
        /// Override a scenario key, e.g. --set controller.gamma=30 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Skip the figures (faster).
        #[arg(long)]
        no_figures: bool,
    },
    /// Monte Carlo over random DH factors in [0.5, 1.5] (or --factor-range), on every core;
    /// writes sweep.json and figures.
    Sweep {
        /// A, B, C, D, E, D-torque, or a path to a scenario TOML file.
        scenario: String,
        /// The range every factor is drawn from: LOW HIGH, with 0 < LOW < HIGH <= 10.
        #[arg(long, num_args = 2, value_names = ["LOW", "HIGH"], default_values_t = sweep::DEFAULT_FACTOR_RANGE)]
        factor_range: Vec<f64>,
        /// Number of trials.
        #[arg(long, default_value_t = 100)]
        trials: usize,
        /// Seed of the DH-factor draws.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Where X comes from (overrides controller.reading).
        #[arg(long, value_enum)]
        reading: Option<ReadingArg>,
        /// Override a scenario key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Search the adaptation gains (gamma*Q, Q22/Q11, a, b) for success over random DH errors:
    /// random search then a compass search on training draws, validated on held-out draws.
    /// Writes <out>/<name>-tuned.toml, tune.json and the figures.
    Tune {
        /// A, B, C, D, E, D-torque, or a path to a scenario TOML file (its own gains are the start).
        scenario: String,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Training draws of the DH factors.
        #[arg(long, default_value_t = 128)]
        train: usize,
        /// Seed of the training draws and of the random search.
        #[arg(long, default_value_t = 7)]
        seed: u64,
        /// Random candidates.
        #[arg(long, default_value_t = 48)]
        random: usize,
        /// Evaluations of the compass refinement.
        #[arg(long, default_value_t = 48)]
        refine: usize,
        /// Held-out draws (never seen by the search).
        #[arg(long, default_value_t = 1000)]
        holdout: usize,
        /// Seed of the held-out draws (must differ from --seed).
        #[arg(long, default_value_t = 1000)]
        holdout_seed: u64,
    },
}

/// A sweep's progress: a bar with the rate and the time left on a terminal, a plain line every
/// 5 % otherwise (a log, CI).
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    started: std::time::Instant,
    next_line: std::sync::atomic::AtomicU64,
}

impl Progress {
    fn new(total: u64) -> Self {
        use std::io::IsTerminal;
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(total);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "  {bar:40} {pos}/{len} trials, {per_sec}, {elapsed} elapsed, ETA {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar
        });
        Self {
            bar,
            total,
            started: std::time::Instant::now(),
            next_line: std::sync::atomic::AtomicU64::new(0),
        }
    }

    fn set(&self, done: u64) {
        if let Some(bar) = &self.bar {
            bar.set_position(done);
            return;
        }
        let step = (self.total / 20).max(1);
        let due = self.next_line.load(std::sync::atomic::Ordering::Relaxed);
        if done >= due
            && self
                .next_line
                .compare_exchange(
                    due,
                    done + step,
                    std::sync::atomic::Ordering::Relaxed,
                    std::sync::atomic::Ordering::Relaxed,
                )
                .is_ok()
        {
            let elapsed = self.started.elapsed().as_secs_f64();
            let rate = done as f64 / elapsed.max(1e-9);
            let eta = (self.total - done) as f64 / rate.max(1e-9);
            eprintln!("  {done} / {} trials, {rate:.1} trials/s, ETA {eta:.0} s", self.total);
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
    }
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("puma-sim: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn load(scenario: &str, reading: Option<ReadingArg>, set: &[String]) -> Result<Scenario> {
    let mut overrides = set.to_vec();
    if let Some(r) = reading {
        overrides.push(format!(
            "controller.reading={}",
            if matches!(r, ReadingArg::Sensor) { "sensor" } else { "model" }
        ));
    }
    Ok(Scenario::load(scenario, &overrides)?)
}

fn run() -> Result<()> {
    match Cli::parse().command {
        Command::Run { scenario, out, duration, reading, set, no_figures } => {
            if let Some(d) = duration
                && !(d.is_finite() && d > 0.0 && d <= 3600.0)
            {
                bail!("--duration {d}: expected 0 < duration <= 3600 s");
            }
            let scenario = load(&scenario, reading, &set)?;
            let total = duration.unwrap_or(scenario.duration_s);
            eprintln!("puma-sim: {} ({}), {total} s simulated", scenario.name, scenario.description);
            let result = sim::run(&scenario, duration, |t| {
                eprint!("\r  t = {t:5.1} / {total} s");
                std::io::stderr().flush().ok();
            })?;
            eprintln!();
            let task_space = scenario.controller.law.is_task_space();
            let writing = std::time::Instant::now();
            output::write_run(&out, &result, task_space)?;
            let writing_s = writing.elapsed().as_secs_f64();
            let drawing = std::time::Instant::now();
            if !no_figures {
                let unit = if scenario.plant.actuation == EffortKind::Voltage { "V" } else { "N m" };
                let model = scenario.controller.reading == afc::Reading::Model;
                figures::draw_all(&out, &result.trace, task_space, model, unit)
                    .context("drawing the figures")?;
            }
            let drawing_s = drawing.elapsed().as_secs_f64();
            let s = &result.summary;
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
                if no_figures { "skipped".to_string() } else { format!("{drawing_s:.3} s") }
            );
            eprintln!("  wrote {}", out.display());
        }
        Command::Sweep { scenario, factor_range, trials, seed, out, reading, set } => {
            if trials == 0 {
                bail!("--trials must be at least 1");
            }
            let range = [factor_range[0], factor_range[1]];
            if !(range[0].is_finite()
                && range[1].is_finite()
                && 0.0 < range[0]
                && range[0] < range[1]
                && range[1] <= 10.0)
            {
                bail!("--factor-range {} {}: expected 0 < LOW < HIGH <= 10", range[0], range[1]);
            }
            let scenario = load(&scenario, reading, &set)?;
            eprintln!(
                "puma-sim: sweep of {} over {trials} random DH factor sets in [{}, {}], seed {seed}",
                scenario.name, range[0], range[1]
            );
            let progress = Progress::new(trials as u64);
            let summary = sweep::sweep(&scenario, trials, seed, range, |done, _| progress.set(done as u64))?;
            progress.finish();
            safefile::out_dir(&out).context("the output folder")?;
            let path = out.join("sweep.json");
            safefile::write(&path, serde_json::to_string_pretty(&summary)? + "\n")?;
            figures_of_trials(&out, &summary.trial, range, "")?;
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
            if let Some(e) = summary.estimation {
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
        Command::Tune { scenario: name, out, train, seed, random, refine, holdout, holdout_seed } => {
            let scenario = load(&name, None, &[])?;
            let text = match scenario::BUILT_IN.iter().find(|(n, _, _)| *n == name) {
                Some((_, _, text)) => (*text).to_owned(),
                None => safefile::read_to_string(std::path::Path::new(&name), scenario::MAX_SCENARIO_BYTES)?,
            };
            let options = tune::Options { train, seed, random, refine, holdout, holdout_seed };
            let evaluations = 1 + random + refine;
            eprintln!(
                "puma-sim: tuning {} on {train} training draws (seed {seed}): up to {evaluations} candidates, then {holdout} held-out draws (seed {holdout_seed}), on {} threads",
                scenario.name,
                sweep::threads_for(train)
            );
            // A line per candidate, with the time left for the candidates (the held-out runs
            // after them take about 2 * holdout / train candidates' time more).
            let started = std::time::Instant::now();
            let lines = std::cell::Cell::new(0usize);
            let result = tune::tune(&scenario, options, |line| {
                lines.set(lines.get() + 1);
                let done = lines.get();
                if done <= evaluations {
                    let per = started.elapsed().as_secs_f64() / done as f64;
                    eprintln!(
                        "{line} [{done} of {evaluations}, ETA {:.0} s]",
                        per * (evaluations - done) as f64
                    );
                } else {
                    eprintln!("{line}");
                }
            })?;
            safefile::out_dir(&out).context("the output folder")?;
            let command = format!(
                "puma-sim tune {name} --train {train} --seed {seed} --random {random} --refine {refine} --holdout {holdout} --holdout-seed {holdout_seed}"
            );
            let file =
                tune::tuned_file(&text, &result, scenario.controller.gamma, scenario.duration_s, &command)?;
            let scenario_path = out.join(format!("{}-tuned.toml", scenario.name));
            safefile::write(&scenario_path, &file)?;
            // The written file must load as it is.
            Scenario::load(&scenario_path.to_string_lossy(), &[])
                .with_context(|| format!("the written {} does not load", scenario_path.display()))?;
            let path = out.join("tune.json");
            safefile::write(&path, serde_json::to_string_pretty(&result)? + "\n")?;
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
            figures_of_trials(&out, &result.holdout_trials, sweep::DEFAULT_FACTOR_RANGE, "holdout_")?;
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
    }
    Ok(())
}

/// The CDF of the steady error and the success rate against each DH factor and against the
/// steering margin, as `<prefix>sweep_cdf.png`, `<prefix>sweep_factors.png` and
/// `<prefix>sweep_margin.png`.
fn figures_of_trials(
    out: &std::path::Path,
    trials: &[sweep::Trial],
    range: [f64; 2],
    prefix: &str,
) -> Result<()> {
    let mut sorted: Vec<f64> = trials.iter().map(|t| t.outcome.steady_max_m * 1e3).collect();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len() as f64;
    let cdf = figures::Series {
        label: "trials".into(),
        points: sorted.iter().enumerate().map(|(k, e)| (e.max(1e-6).log10(), (k + 1) as f64 / n)).collect(),
    };
    figures::line_chart(
        &out.join(format!("{prefix}sweep_cdf.png")),
        "Steady-state true task error over random DH errors",
        "log10 of the last-2-s max error (mm)",
        "fraction of trials",
        &[cdf],
    )?;
    // Which length hurts most: the success rate in ten bins of each factor, over the range drawn.
    let names = ["a2", "a3", "d3", "d4"];
    let by_factor: Vec<figures::Series> = (0..4)
        .map(|f| figures::Series {
            label: names[f].into(),
            points: success_in_bins(trials, range, 10, |t| t.dh_factors[f]),
        })
        .collect();
    figures::line_chart(
        &out.join(format!("{prefix}sweep_factors.png")),
        "Success (stable, < 0.1 mm) against each DH length factor",
        "factor of the controller's length (true = 1)",
        "fraction of trials that succeed",
        &by_factor,
    )?;
    // Why: success against the steering margin of the model (see sweep::Steering), in bins of
    // 0.125 over [-1, 1.5]; a margin below -1 (a near-singular Jhat reaches -150) counts in the
    // first bin, above 1.5 in the last.
    figures::line_chart(
        &out.join(format!("{prefix}sweep_margin.png")),
        "Success against the model's steering margin, min eig of sym(J Jhat^-1) on the circle",
        "steering margin (1 = exact model, < 0 = some direction steered wrong)",
        "fraction of trials that succeed",
        &[figures::Series {
            label: "trials".into(),
            points: success_in_bins(trials, [-1.0, 1.5], 20, |t| t.steering.gain_margin),
        }],
    )?;
    Ok(())
}

/// The success rate of the trials in `bins` equal bins of `value` over `[lo, hi]` (the last bin
/// closed; values outside clamped into the end bins, NaN left out), as (bin centre, rate) for
/// every bin that holds a trial.
fn success_in_bins(
    trials: &[sweep::Trial],
    [lo, hi]: [f64; 2],
    bins: usize,
    value: impl Fn(&sweep::Trial) -> f64,
) -> Vec<(f64, f64)> {
    let width = (hi - lo) / bins as f64;
    (0..bins)
        .filter_map(|bin| {
            let from = lo + width * bin as f64;
            let in_bin: Vec<&sweep::Trial> = trials
                .iter()
                .filter(|t| {
                    let v = value(t).clamp(lo, hi);
                    v >= from && (v < from + width || bin == bins - 1)
                })
                .collect();
            (!in_bin.is_empty()).then(|| {
                let ok = in_bin.iter().filter(|t| t.outcome.success).count() as f64;
                (from + 0.5 * width, ok / in_bin.len() as f64)
            })
        })
        .collect()
}
