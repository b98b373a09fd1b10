//! `puma-plant`: the PUMA 560 emulator's command line.

use anyhow::{Context, bail};
use clap::{Args, Parser, Subcommand};
use emulator::checkpoint::CheckpointFile;
use emulator::{Emulator, EmulatorSettings};
use plant::PlantConfig;
use realtime::{RtArgs, RtOptions, signals};
use record::report::{ResidentKb, Resumed};
use std::io::{self, BufWriter};
use std::path::PathBuf;
use std::process::ExitCode;
use wire::{Channels, Role};

/// PUMA 560 plant: arm dynamics (first three joints, wrist locked), gears, friction and motors.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Query the model: one JSON object per line on stdin, one answer per line on stdout.
    ///
    /// Input:  {"q":[q1,q2,q3], "qd":[..], "qdd":[..]}  with an optional "tau":[..]   (SI units)
    ///
    /// Output: tau_rigid (rigid-body inverse dynamics), tau (full model: M qdd + coriolis +
    /// gravity - friction), mass_matrix (with diag(Jm G^2)), mass_matrix_rigid, gravity (torque
    /// that holds the arm), coriolis (C(q,qd) qd), friction (torque acting on each joint,
    /// opposing the motion), wrist_position (shoulder frame), jacobian (row-major), and qdd
    /// (forward dynamics) when tau is given.
    ///
    /// A bad line is reported on stderr with its line number; the other lines are still
    /// answered, and the exit status is 1 once input ends.
    ///
    /// Example: echo '{"q":[0,0,0],"qd":[0,0,0],"qdd":[0,0,0]}' | puma-plant model
    Model,
    /// Run the emulator: publish state at a fixed rate on <ns>/state, apply <ns>/command.
    ///
    /// Real time by default: absolute 1 kHz deadlines, the newest command applied at each tick
    /// (zero-order hold), the brake on when no fresh command arrives within the timeout.
    /// With --lockstep the plant advances only when the command for its last state arrives.
    /// SIGINT/SIGTERM end the run cleanly; --out DIR receives plant.json.
    Run(RunArgs),
}

/// Options of `puma-plant run`.
#[derive(Args)]
struct RunArgs {
    /// Scenario: A, B, C, D, E, D-torque, or a TOML file.
    #[arg(long, default_value = "D")]
    scenario: String,
    /// iceoryx2 namespace: services are <ns>/state, <ns>/command, ...
    #[arg(long, default_value = "puma")]
    ns: String,
    /// Lockstep with the controller instead of real time.
    #[arg(long)]
    lockstep: bool,
    /// Stop after this many seconds of plant time (default: until SIGINT/SIGTERM).
    #[arg(long)]
    duration: Option<f64>,
    /// The grace window (ms): hold the command in force while the plant runs this long of
    /// periods in a row without a fresh command, then brake. Counted in periods the plant ran,
    /// so its own late wake-ups never count. A drive rides out short gaps the same way (an
    /// EtherCAT SyncManager watchdog defaults to about 100 ms). The default is twice the longest
    /// gap measured in quiet runs on the project machine (docs/trio.md) (15 ms without a command, in 10 runs
    /// of 60 s and 70 of 10 s, 2026-12-15), so that a quiet run never brakes, and it still brakes
    /// within 30 ms of a controller that died. At most 50.
    #[arg(long, default_value_t = 30.0)]
    command_timeout_ms: f64,
    /// Real-time options.
    #[command(flatten)]
    rt: RtArgs,
    /// Override a scenario key (repeatable), e.g. --set plant.substeps=8.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Folder for plant.json (counters and real-time options in force).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Keep the arm's state and the e-stop latch in this file, every tick (a memory-mapped
    /// file: it outlives a killed process), for a restarted emulator. Default: `<ns>.checkpoint`
    /// in the trio's private runtime directory. An engaged e-stop found there is kept engaged,
    /// with or without --resume; the file is removed at an orderly end with the e-stop released.
    #[arg(long, value_name = "FILE")]
    checkpoint: Option<PathBuf>,
    /// Resume the arm from the checkpoint, where the previous emulator left it (standing,
    /// braked until the first command); without a file, start at the scenario's q0.
    #[arg(long)]
    resume: bool,
}

fn main() -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("puma-plant: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> anyhow::Result<ExitCode> {
    match Cli::parse().command {
        Command::Model => {
            let rejected = emulator::model_tool::run(
                io::stdin().lock(),
                BufWriter::new(io::stdout().lock()),
                io::stderr(),
            )
            .context("reading queries from stdin or writing answers to stdout")?;
            if rejected > 0 {
                eprintln!("puma-plant model: {rejected} line(s) rejected");
                return Ok(ExitCode::FAILURE);
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Run(args) => run_emulator(args),
    }
}

fn run_emulator(args: RunArgs) -> anyhow::Result<ExitCode> {
    signals::install();
    if !(args.command_timeout_ms.is_finite()
        && args.command_timeout_ms > 0.0
        && args.command_timeout_ms <= 50.0)
    {
        bail!(
            "--command-timeout-ms {}: expected a number of milliseconds above 0 and at most 50 (an arm coasting on its last command for longer is not safe)",
            args.command_timeout_ms
        );
    }
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--duration {d}: expected a positive number of seconds");
    }
    let scenario = scenario::Scenario::<PlantConfig>::load(&args.scenario, &args.set)?;
    let config = scenario.plant.clone();
    let period_ns = (config.period_s * 1e9).round() as u64;
    // Real time by default (RtOptions::PLANT); a lockstep run needs none of it.
    let defaults = (!args.lockstep).then_some(RtOptions::PLANT);
    let (rt, _rt_hold) = args.rt.apply("puma-plant", defaults).map_err(anyhow::Error::msg)?;
    let channels = Channels::open(&args.ns, Role::Plant)?;
    let settings = EmulatorSettings {
        period_ns,
        command_timeout_ns: (args.command_timeout_ms * 1e6) as u64,
        lockstep: args.lockstep,
        max_ticks: args.duration.map(|d| (d / config.period_s).round() as u64 + 1),
        lockstep_timeout_ns: 10_000_000_000,
    };
    let mut emulator = Emulator::new(&channels, config, settings)?;
    let checkpoint = match &args.checkpoint {
        Some(path) => path.clone(),
        None => wire::root::runtime_dir()?.join(format!("{}.checkpoint", args.ns)),
    };
    let resumed = take_over(&mut emulator, &checkpoint, args.resume)?;
    let file = CheckpointFile::create(&checkpoint)
        .with_context(|| format!("creating the checkpoint {}", checkpoint.display()))?;
    emulator.keep_checkpoint(file);
    let lockstep_ports = match args.lockstep {
        true => Some(channels.command_ready_listener()?),
        false => None,
    };
    realtime::ready("puma-plant");
    eprintln!(
        "puma-plant: scenario {} on namespace `{}`, {}, period {} us",
        scenario.name,
        args.ns,
        if args.lockstep { "lockstep" } else { "real time" },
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
        let path = dir.join("plant.json");
        record::report::write(&path, &file).with_context(|| format!("writing {}", path.display()))?;
    }
    eprintln!(
        "puma-plant: {} ticks, {} without a fresh command, {} commands rejected",
        report.ticks, report.stale_command_ticks, report.rejected_commands
    );
    result?;
    Ok(ExitCode::SUCCESS)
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
