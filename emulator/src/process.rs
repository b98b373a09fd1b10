//! The `puma-plant run` process around the [`Emulator`]: its options, the scenario, the
//! real-time set-up, what it takes over from the last plant on the namespace (the checkpoint),
//! the loop and the report. `main.rs` only parses the command line.

use crate::checkpoint::CheckpointFile;
use crate::{Emulator, EmulatorSettings};
use anyhow::Context;
use clap::Args;
use plant::PlantConfig;
use realtime::{RtArgs, RtOptions, signals};
use record::report::{ResidentKb, Resumed};
use std::path::PathBuf;
use wire::{Channels, Role};

/// Options of `puma-plant run`.
#[derive(Args)]
pub struct RunArgs {
    /// The scenario, the namespace, lockstep, the duration.
    #[command(flatten)]
    pub run: realtime::options::LoopArgs,
    /// The grace window (ms): hold the command in force while the plant runs this long of
    /// periods in a row without a fresh command, then brake. Counted in periods the plant ran,
    /// so its own late wake-ups never count. A drive rides out short gaps the same way (an
    /// EtherCAT SyncManager watchdog defaults to about 100 ms). The default is twice the longest
    /// gap measured in quiet runs on the project machine (docs/trio.md) (15 ms without a command, in 10 runs
    /// of 60 s and 70 of 10 s, 2026-12-15), so that a quiet run never brakes, and it still brakes
    /// within 30 ms of a controller that died. At most 50: an arm coasting on its last command
    /// for longer is not safe.
    #[arg(long, default_value_t = 30.0, value_parser = realtime::parse::positive_at_most(50.0))]
    pub command_timeout_ms: f64,
    /// Real-time options.
    #[command(flatten)]
    pub rt: RtArgs,
    /// Override a scenario key (repeatable), e.g. --set plant.substeps=8.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Folder for plant.json (counters and real-time options in force).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Keep the arm's state and the e-stop latch in this file, every tick (a memory-mapped
    /// file: it outlives a killed process), for a restarted emulator. Default: `<ns>.checkpoint`
    /// in the trio's private runtime directory. An engaged e-stop found there is kept engaged,
    /// with or without --resume; the file is removed at an orderly end with the e-stop released.
    #[arg(long, value_name = "FILE")]
    pub checkpoint: Option<PathBuf>,
    /// Resume the arm from the checkpoint, where the previous emulator left it (standing,
    /// braked until the first command); without a file, start at the scenario's q0.
    #[arg(long)]
    pub resume: bool,
}

/// `puma-plant run`: the emulator on the scenario, until its duration or a signal.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    signals::install();
    let scenario = scenario::Scenario::<PlantConfig>::load(&args.run.scenario, &args.set)?;
    let config = scenario.plant.clone();
    let period_ns = (config.period_s * 1e9).round() as u64;
    // Real time by default (RtOptions::PLANT); a lockstep run needs none of it.
    let defaults = (!args.run.lockstep).then_some(RtOptions::PLANT);
    let (rt, _rt_hold) = args.rt.apply("puma-plant", defaults).map_err(anyhow::Error::msg)?;
    let channels = Channels::open(&args.run.ns, Role::Plant)?;
    let settings = EmulatorSettings {
        period_ns,
        command_timeout_ns: (args.command_timeout_ms * 1e6) as u64,
        lockstep: args.run.lockstep,
        max_ticks: args.run.duration.map(|d| (d / config.period_s).round() as u64 + 1),
        lockstep_timeout_ns: 10_000_000_000,
    };
    let mut emulator = Emulator::new(&channels, config, settings)?;
    let checkpoint = match &args.checkpoint {
        Some(path) => path.clone(),
        None => wire::root::runtime_dir()?.join(format!("{}.checkpoint", args.run.ns)),
    };
    let resumed = take_over(&mut emulator, &checkpoint, args.resume)?;
    let file = CheckpointFile::create(&checkpoint)
        .with_context(|| format!("creating the checkpoint {}", checkpoint.display()))?;
    emulator.keep_checkpoint(file);
    let lockstep_ports = match args.run.lockstep {
        true => Some(channels.command_ready_listener()?),
        false => None,
    };
    realtime::ready("puma-plant");
    eprintln!(
        "puma-plant: scenario {} on namespace `{}`, {}, period {} us",
        scenario.name,
        args.run.ns,
        if args.run.lockstep { "lockstep" } else { "real time" },
        period_ns / 1000
    );
    let rss_start = realtime::memory::resident_kb();
    let result = match &lockstep_ports {
        Some(listener) => emulator.run_lockstep(listener),
        None => emulator.run_realtime(),
    };
    emulator.publish_shutdown().ok();
    // An orderly end leaves nothing to take over, unless the e-stop is engaged or a limit
    // tripped: then the next plant on this namespace must start so.
    if result.is_ok() && !emulator.estop_engaged() && !emulator.limit_trips().any() {
        let _ = std::fs::remove_file(&checkpoint);
    }
    let report = emulator.report();
    if let Some(dir) = &args.out {
        safefile::out_dir(dir).context("the output folder")?;
        let file = record::report::PlantReport {
            scenario: scenario.name.clone(),
            rt_options: rt,
            report,
            resident_kb: ResidentKb { start: rss_start, end: realtime::memory::resident_kb() },
            resumed,
        };
        let path = dir.join(record::files::PLANT_REPORT);
        record::report::write(&path, &file).with_context(|| format!("writing {}", path.display()))?;
    }
    eprintln!(
        "puma-plant: {} ticks, {} without a fresh command, {} commands rejected",
        report.ticks, report.stale_command_ticks, report.rejected_commands
    );
    Ok(result?)
}

/// What this emulator takes over from the last one on the namespace (its checkpoint): the
/// e-stop latch always, the arm's pose with `resume`. A checkpoint that cannot be read leaves
/// the e-stop unknown, so the arm starts e-stopped (said, and released as any e-stop); one
/// whose pose cannot be resumed (beyond an end stop, an impossible time) is refused.
fn take_over(
    emulator: &mut Emulator,
    path: &std::path::Path,
    resume: bool,
) -> anyhow::Result<Option<Resumed>> {
    let c = match CheckpointFile::read(path) {
        Ok(Some(c)) => c,
        Ok(None) => {
            if resume {
                eprintln!("puma-plant: no checkpoint at {}; starting at the scenario's q0", path.display());
            }
            return Ok(None);
        }
        Err(e) => {
            eprintln!(
                "puma-plant: {e}; the e-stop it may hold is unknown, so it starts engaged (puma-estop --release to release it)"
            );
            emulator.restore_estop(true);
            return Ok(None);
        }
    };
    if c.estop {
        emulator.restore_estop(true);
        eprintln!(
            "puma-plant: the e-stop was engaged when the last plant on this namespace stopped ({}): it stays engaged until puma-estop --release",
            path.display()
        );
    }
    if c.limits.any() {
        emulator.restore_limit_trips(c.limits);
        eprintln!(
            "puma-plant: a limit had tripped when the last plant on this namespace stopped ({}: {}): the arm stays braked until puma-estop --release",
            path.display(),
            c.limits
        );
    }
    if !resume {
        return Ok(None);
    }
    emulator.resume(&c).with_context(|| format!("resuming from the checkpoint {}", path.display()))?;
    eprintln!(
        "puma-plant: resumed the arm from {} at t = {:.3} s, q = [{:.4}, {:.4}, {:.4}] rad, standing and braked",
        path.display(),
        c.time_s,
        c.q[0],
        c.q[1],
        c.q[2]
    );
    Ok(Some(Resumed { time_s: c.time_s, ticks: c.ticks, q: c.q, qd_at_checkpoint: c.qd }))
}
