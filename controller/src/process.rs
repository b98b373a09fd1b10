//! The `puma-controller run` process around the [`Node`]: its options, the scenario and the
//! controller they make, the real-time set-up, the loop, the hold on the way out and the
//! report. `main.rs` only parses the command line.

use crate::{Node, NodeSettings, WakeOn};
use afc::Controller;
use anyhow::{Context, bail};
use clap::Args;
use realtime::{RtArgs, RtOptions, signals};
use record::report::{ControllerReport, ResidentKb, Restored};
use scenario::{Actuation, DriveView, Scenario};
use std::path::PathBuf;
use wire::payload::EffortKindWire;
use wire::{Channels, Role};

/// Options of `puma-controller run`.
#[derive(Args)]
pub struct RunArgs {
    /// The scenario, the namespace, lockstep, the duration.
    #[command(flatten)]
    pub run: realtime::options::LoopArgs,
    /// What starts a cycle: state (the default: as soon as the plant's state for the tick
    /// arrives, its <ns>/state_ready notification; at the latest at the tick plus --offset-us)
    /// or timer (at each plant tick plus --offset-us). Measured in interleaved pairs on the
    /// project machine (docs/trio.md), state wake-ups answer 60 us after the sample at p99 instead of a fixed
    /// 100 us, and miss the plant's latch less often (docs/trio.md, "A real run").
    #[arg(long, value_enum, default_value_t = WakeOn::State)]
    pub wake: WakeOn,
    /// The cycle's deadline after each plant tick (us): when a timer cycle wakes, and the latest
    /// a state-woken cycle waits for its state. Default: 100 (timer), 200 (state). The state
    /// must be there (the plant publishes it at the tick plus its own wake-up latency) and the
    /// command must reach the plant before its output latch (plant.latch_substeps: 250 us by
    /// default). Timer: measured on the project machine (docs/trio.md) under the default real-time options,
    /// 10 s of D (2026-12-14), the plant published 47 / 210 us after the tick (p50 / p99); the
    /// controller woke 48 / 112 / 1093 us late (p50 / p99 / p99.9) and took 5 us to compute
    /// and publish. At 100 us the state was there in 99 % of the cycles and the command made
    /// the latch up to a wake-up 145 us late (p99.5). State: the cycle starts when the state
    /// comes, so the bound only needs to leave the compute and the publish before the latch.
    /// At most 1 000 000 (a second, the longest period a scenario allows).
    #[arg(long, value_parser = clap::value_parser!(u64).range(0..=1_000_000))]
    pub offset_us: Option<u64>,
    /// Declare the plant lost after this long without a fresh state (ms): then hold commands
    /// and PLANT_LOST. Until then the last effort goes out again and the adaptation waits. On
    /// a hypervisor guest a plant's vCPU is taken for a few milliseconds now and then; that is
    /// not a lost plant. The default is twice the longest such gap measured in quiet runs on the
    /// project machine (docs/trio.md) (2026-12-15), as the plant's --command-timeout-ms.
    #[arg(long, default_value_t = 30.0, value_parser = realtime::parse::positive_at_most(1000.0))]
    pub state_timeout_ms: f64,
    /// Give up when no plant publishes within this long at start (s).
    #[arg(long, default_value_t = 30.0, value_parser = realtime::parse::positive)]
    pub startup_timeout: f64,
    /// Artificial compute load per cycle (us of busy work), for overload tests; at most
    /// 1 000 000.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u64).range(0..=1_000_000))]
    pub extra_load_us: u64,
    /// Real-time options.
    #[command(flatten)]
    pub rt: RtArgs,
    /// Where X comes from: sensor or model (overrides the scenario).
    #[arg(long)]
    pub reading: Option<afc::Reading>,
    /// Override a scenario key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Folder for controller.json.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Resume from this learned state (the monitor keeps it in <out>/theta_snapshot.json). A
    /// missing, corrupt or mismatched file (another law, a non-finite value) is refused with a
    /// message, and the controller starts from theta0.
    #[arg(long, value_name = "FILE")]
    pub restore: Option<PathBuf>,
}

/// Restores the learned state from `path`, or says why not and leaves theta0. The file must
/// be this user's (`record::snapshot::read`) and its values within the drive's bounds.
fn restore(controller: &mut Controller, path: &std::path::Path, limits: Option<[f64; 3]>) -> Restored {
    let from = path.display().to_string();
    let snapshot = record::snapshot::read(path).map_err(|e| e.to_string()).and_then(|s| {
        crate::restore::check_bounds(&s, limits).map_err(|e| e.to_string())?;
        controller.restore(&s).map(|()| s).map_err(|e| e.to_string())
    });
    match snapshot {
        Ok(s) => {
            eprintln!("puma-controller: restored the learned state of {from} ({} cycles)", s.cycles);
            Restored { from, ok: true, cycles: Some(s.cycles), refused: None }
        }
        Err(why) => {
            eprintln!("puma-controller: --restore {from} refused: {why}; starting from theta0");
            Restored { from, ok: false, cycles: None, refused: Some(why) }
        }
    }
}

/// The node's settings from the options.
fn settings(args: &RunArgs, offset_us: u64, scenario: &Scenario<DriveView>) -> NodeSettings {
    let period_s = scenario.controller.period_s;
    NodeSettings {
        wake: args.wake,
        offset_ns: offset_us * 1000,
        state_timeout_ns: (args.state_timeout_ms * 1e6).round() as u64,
        max_cycles: args.run.duration.map(|d| (d / period_s).round() as u64),
        startup_timeout_ns: (args.startup_timeout * 1e9) as u64,
        kind: match scenario.plant.actuation {
            Actuation::Voltage => EffortKindWire::Voltage,
            Actuation::Torque => EffortKindWire::Torque,
        },
        extra_load_ns: args.extra_load_us * 1000,
        events: scenario.events.clone(),
    }
}

/// `controller.json` in `dir`.
fn write_report(dir: &std::path::Path, file: &ControllerReport) -> anyhow::Result<()> {
    safefile::out_dir(dir).context("the output folder")?;
    let path = dir.join(record::files::CONTROLLER_REPORT);
    record::report::write(&path, file).with_context(|| format!("writing {}", path.display()))
}

/// `puma-controller run`: the node on the scenario, until its duration or a signal.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    signals::install();
    let offset_us = args.offset_us.unwrap_or(match args.wake {
        WakeOn::Timer => 100,
        WakeOn::State => 200,
    });
    let mut overrides = args.set.clone();
    if let Some(r) = args.reading {
        overrides.push(format!("controller.reading={}", r.name()));
    }
    // The controller reads its own sections; of the plant's, only the unit of its commands.
    let scenario = Scenario::<DriveView>::load(&args.run.scenario, &overrides)?;
    let period_s = scenario.controller.period_s;
    if offset_us * 1000 >= (period_s * 1e9) as u64 {
        bail!("--offset-us {offset_us}: must be shorter than the period ({} us)", (period_s * 1e6) as u64);
    }
    let mut controller =
        Controller::new(scenario.controller).with_context(|| format!("scenario {}", scenario.source))?;
    let limits = scenario.plant.effort_limit();
    let restored = args.restore.as_deref().map(|path| restore(&mut controller, path, limits));
    // Real time by default (RtOptions::CONTROLLER, above the plant); a lockstep run needs none
    // of it.
    let defaults = (!args.run.lockstep).then_some(RtOptions::CONTROLLER);
    let (rt, _rt_hold) = args.rt.apply("puma-controller", defaults).map_err(anyhow::Error::msg)?;
    let channels = Channels::open(&args.run.ns, Role::Controller)?;
    let settings = settings(&args, offset_us, &scenario);
    let mut node = Node::new(&channels, controller, scenario.reference, settings)?;
    if restored.as_ref().is_some_and(|r| r.ok) {
        // A restarted controller: the arm is wherever the last one left it.
        node.rephase_at_entry();
    }
    let lockstep_ports = match args.run.lockstep {
        true => Some((channels.state_ready_listener()?, channels.command_ready_notifier()?)),
        false => None,
    };
    realtime::ready("puma-controller");
    eprintln!(
        "puma-controller: scenario {} on namespace `{}`, {}",
        scenario.name,
        args.run.ns,
        if args.run.lockstep {
            "lockstep".to_owned()
        } else {
            format!("real time, woken by the {:?}, deadline {offset_us} us after the tick", args.wake)
                .to_lowercase()
        }
    );
    let rss_start = realtime::memory::resident_kb();
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match &lockstep_ports {
        Some((listener, notifier)) => node.run_lockstep(listener, notifier),
        None => node.run_realtime(),
    }));
    // However it stops in real time, the drives are told to hold before the process goes: an
    // orderly end, not a lost command (the plant runs on until the launcher stops it). A
    // lockstep run that ends by its --duration stops with the plant, which waits for no more.
    let stopped =
        lockstep_ports.is_none() || signals::termination_requested() || !matches!(result, Ok(Ok(())));
    if stopped && let Err(e) = node.publish_hold() {
        eprintln!("puma-controller: {e}");
    }
    let result = result.unwrap_or_else(|panic| std::panic::resume_unwind(panic));
    let report = node.report();
    if let Some(dir) = &args.out {
        let resident_kb = ResidentKb { start: rss_start, end: realtime::memory::resident_kb() };
        let file = ControllerReport {
            scenario: scenario.name.clone(),
            rt_options: rt,
            report,
            offset_us,
            wake: args.wake,
            restored,
            resident_kb,
        };
        write_report(dir, &file)?;
    }
    let c = report.link;
    eprintln!(
        "puma-controller: {} cycles, {} deadline misses, {} periods skipped, {} without a fresh state",
        c.cycles, c.deadline_misses, c.skipped_periods, c.stale_state_cycles
    );
    result.map_err(anyhow::Error::from)
}
