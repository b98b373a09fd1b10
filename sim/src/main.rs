//! `puma-sim`: run the paper's scenarios offline, faster than real time.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use plant::EffortKind;
use sim::{Scenario, figures, output, sweep};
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
    /// Monte Carlo over random DH factors in [0.5, 1.5], on every core; writes sweep.json.
    Sweep {
        /// A, B, C, D, E, D-torque, or a path to a scenario TOML file.
        scenario: String,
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
            })
            .map_err(anyhow::Error::msg)?;
            eprintln!();
            let task_space = scenario.controller.law.is_task_space();
            output::write_run(&out, &result, task_space)?;
            if !no_figures {
                let unit = if scenario.plant.actuation == EffortKind::Voltage { "V" } else { "N m" };
                let model = scenario.controller.reading == afc::Reading::Model;
                figures::draw_all(&out, &result.trace, task_space, model, unit)
                    .context("drawing the figures")?;
            }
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
                "  max |voltage| {:?} V, max |torque| {:?} N m, stable: {} {:?}; {:.0}x real time",
                s.voltage_v.max_abs.map(|v| (v * 10.0).round() / 10.0),
                s.torque_nm.max_abs.map(|v| (v * 10.0).round() / 10.0),
                s.stable,
                s.stability.reasons,
                s.realtime_factor
            );
            eprintln!("  wrote {}", out.display());
        }
        Command::Sweep { scenario, trials, seed, out, reading, set } => {
            if trials == 0 {
                bail!("--trials must be at least 1");
            }
            let scenario = load(&scenario, reading, &set)?;
            eprintln!(
                "puma-sim: sweep of {} over {trials} random DH factor sets, seed {seed}",
                scenario.name
            );
            let progress = Progress::new(trials as u64);
            let summary = sweep::sweep(&scenario, trials, seed, |done, _| progress.set(done as u64))
                .map_err(anyhow::Error::msg)?;
            progress.finish();
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let path = out.join("sweep.json");
            std::fs::write(&path, serde_json::to_string_pretty(&summary)? + "\n")
                .with_context(|| format!("writing {}", path.display()))?;
            let mut sorted: Vec<f64> = summary.trial.iter().map(|t| t.steady_max_m * 1e3).collect();
            sorted.sort_by(f64::total_cmp);
            let n = sorted.len() as f64;
            let cdf = figures::Series {
                label: "trials".into(),
                points: sorted
                    .iter()
                    .enumerate()
                    .map(|(k, e)| (e.max(1e-6).log10(), (k + 1) as f64 / n))
                    .collect(),
            };
            figures::line_chart(
                &out.join("sweep_cdf.png"),
                "Steady-state true task error over random DH errors",
                "log10 of the last-2-s max error (mm)",
                "fraction of trials",
                &[cdf],
            )?;
            // Which length hurts most: the success rate in ten bins of each factor.
            let names = ["a2", "a3", "d3", "d4"];
            let by_factor: Vec<figures::Series> = (0..4)
                .map(|f| figures::Series {
                    label: names[f].into(),
                    points: (0..10)
                        .filter_map(|bin| {
                            let lo = 0.5 + 0.1 * bin as f64;
                            let in_bin: Vec<&sweep::Trial> = summary
                                .trial
                                .iter()
                                .filter(|t| t.dh_factors[f] >= lo && (t.dh_factors[f] < lo + 0.1 || bin == 9))
                                .collect();
                            (!in_bin.is_empty()).then(|| {
                                let ok = in_bin.iter().filter(|t| t.success).count() as f64;
                                (lo + 0.05, ok / in_bin.len() as f64)
                            })
                        })
                        .collect(),
                })
                .collect();
            figures::line_chart(
                &out.join("sweep_factors.png"),
                "Success (stable, < 0.1 mm) against each DH length factor",
                "factor of the controller's length (true = 1)",
                "fraction of trials that succeed",
                &by_factor,
            )?;
            eprintln!(
                "  success (stable, < 0.1 mm): {:.1} %, stable: {:.1} %, median steady error {:.4} mm; {:.1} trials/s on {} threads ({:.2} per thread); wrote {}",
                summary.success_rate * 100.0,
                summary.stable_rate * 100.0,
                summary.steady_error_percentiles_m[2] * 1e3,
                summary.trials_per_second,
                summary.threads,
                summary.trials_per_second_per_thread,
                path.display()
            );
        }
    }
    Ok(())
}
