//! `puma-sim`: run the paper's scenarios offline, faster than real time. This file parses the
//! command line; [`sim::commands`] runs each subcommand.

use clap::Parser;
use sim::{commands, tune};
use std::path::PathBuf;
use std::process::ExitCode;

/// Offline simulator of the adaptive fuzzy controller on the PUMA 560: the real controller and
/// plant code in one process, in lockstep, at 1 kHz.
#[derive(Parser)]
#[command(version, about, long_about = None)]
enum Command {
    /// Run one scenario; write summary.json, trace.csv and the figures into --out.
    Run {
        /// A, B, C, D, E, D-torque, or a path to a scenario TOML file.
        scenario: String,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Simulated time (s), at most an hour; the scenario's own by default.
        #[arg(long, value_parser = commands::duration)]
        duration: Option<f64>,
        /// Where X comes from, sensor or model (overrides controller.reading).
        #[arg(long)]
        reading: Option<afc::Reading>,
        /// Override a scenario key, e.g. --set controller.gamma=30 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Skip the figures (faster).
        #[arg(long)]
        no_figures: bool,
    },
    /// Monte Carlo over random DH factors in [0.5, 1.5] (or --factor-range), on every core;
    /// writes sweep.json and figures.
    Sweep(commands::SweepOptions),
    /// Join the shards of a sweep (`sweep --shard I/N`, a folder each, in any order) into the
    /// sweep it would have been unsharded: the same trials to the bit; writes sweep.json and figures.
    Merge {
        /// The shards' output folders, every shard of the sweep once.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Search the adaptation gains (gamma*Q, Q22/Q11, a, b) for success over random DH errors
    /// (and random payloads and friction, with --payload-range, --friction-range): random
    /// search then a compass search on training draws, validated on held-out draws.
    /// Writes <out>/<name>-tuned.toml, tune.json and the figures.
    Tune {
        /// A, B, C, D, E, D-torque, or a path to a scenario TOML file (its own gains are the start).
        scenario: String,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Training draws of the DH factors.
        #[arg(long, default_value_t = 128, value_parser = commands::at_least_one)]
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
        #[arg(long, default_value_t = 1000, value_parser = commands::at_least_one)]
        holdout: usize,
        /// Seed of the held-out draws (must differ from --seed).
        #[arg(long, default_value_t = 1000)]
        holdout_seed: u64,
        /// Train and hold out on draws of the plant too, as `sweep` draws them.
        #[command(flatten)]
        plant: commands::PlantRanges,
    },
}

fn main() -> ExitCode {
    let done = match Command::parse() {
        Command::Run { scenario, out, duration, reading, set, no_figures } => {
            commands::run(&commands::RunOptions {
                scenario,
                out,
                duration,
                reading,
                set,
                figures: !no_figures,
            })
        }
        Command::Sweep(options) => commands::sweep(&options),
        Command::Merge { shards, out } => commands::merge(&shards, &out),
        Command::Tune { scenario, out, train, seed, random, refine, holdout, holdout_seed, plant } => {
            commands::tune(
                &scenario,
                &out,
                tune::Options {
                    train,
                    seed,
                    random,
                    refine,
                    holdout,
                    holdout_seed,
                    payload_range: plant.payload(),
                    friction_range: plant.friction(),
                },
            )
        }
    };
    match done {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("puma-sim: {e:#}");
            ExitCode::FAILURE
        }
    }
}
