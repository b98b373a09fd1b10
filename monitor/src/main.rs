//! `puma-monitor`: watches a running trio. It streams `trace.csv` and `run.mcap` as the run
//! goes, prints a status line each second (or shows the dashboard with `--tui`), and at the end
//! writes `summary.json` and the latency histograms (`.hgrm`). With the `zenoh` feature it also
//! publishes read-only telemetry, or, without `--out`, shows a remote monitor's.

use anyhow::Result;
use clap::Parser;
use monitor::Endpoints;
use monitor::session::{Options, open_dashboard};
use record::summary::RunMode;
use std::path::PathBuf;
use std::process::ExitCode;

/// Watch the trio on namespace --ns without writing into its loop.
///
/// It writes trace.csv (one row per controller cycle) and run.mcap (every sample of the three
/// channels; open it in Foxglove) as the run goes, in fixed memory, and summary.json and the
/// latency histograms at the end. About once a second it also keeps the controller's learned
/// state in <out>/theta_snapshot.json (atomically), for `puma-controller run --restore`.
///
/// Without --out it records nothing: it shows the dashboard of a remote monitor over Zenoh
/// (`--tui --zenoh-connect tcp/HOST:7447 --ns NAME`; needs the `zenoh` feature).
#[derive(Parser)]
#[command(version, about, long_about)]
struct Cli {
    /// Scenario the trio runs (for the joint references and the summary).
    #[arg(long, default_value = "D")]
    scenario: String,
    /// iceoryx2 namespace (and the Zenoh key prefix puma/<ns>).
    #[arg(long, default_value = "puma")]
    ns: String,
    /// Output folder: trace.csv, run.mcap, summary.json, *.hgrm (plant.json and
    /// controller.json, if the plant and the controller write there, are merged into the
    /// summary).
    #[arg(long)]
    out: Option<PathBuf>,
    /// How the trio is paced (recorded in the summary; sets the default --record-every).
    #[arg(long, value_enum, default_value_t = RunMode::Realtime)]
    mode: RunMode,
    /// Override a scenario key (repeatable), as given to the controller.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Where X comes from, as given to the controller (sensor or model).
    #[arg(long)]
    reading: Option<afc::Reading>,
    /// No status lines.
    #[arg(long)]
    quiet: bool,
    /// Keep the reports already in --out (plant.json, controller.json, theta_snapshot.json): a
    /// monitor restarted by a supervisor. Its summary then covers its own span.
    #[arg(long)]
    keep_reports: bool,
    /// Show the live dashboard on the terminal (q: stop, p: freeze). Without a terminal, the
    /// status lines instead.
    #[arg(long)]
    tui: bool,
    /// With --tui, `q` creates this file instead of ending the monitor: the supervisor
    /// (`run.sh`) watches for it and stops the trio cleanly.
    #[arg(long, value_name = "FILE")]
    stop_file: Option<PathBuf>,
    /// Publish telemetry over Zenoh, listening on this endpoint (repeatable), e.g.
    /// tls/192.168.10.2:7447 on the cell's own network (never a plaintext tcp/ listener on an
    /// address other networks reach). Multicast and gossip scouting stay off: peers name their
    /// endpoints.
    #[arg(long, value_name = "ENDPOINT")]
    zenoh_listen: Vec<String>,
    /// Connect to this Zenoh endpoint (repeatable): a router or a listening monitor.
    #[arg(long, value_name = "ENDPOINT")]
    zenoh_connect: Vec<String>,
    /// Zenoh's own configuration file (JSON5): TLS and mutual TLS certificates, access control
    /// (docs/zenoh-tls.md). The monitor's settings (peer mode, scouting off, the message bound,
    /// the endpoints given above) are applied over it.
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// Rate of the downsampled telemetry (Hz), for Zenoh and the dashboard.
    #[arg(long, default_value_t = 100.0)]
    telemetry_rate: f64,
    /// Record one tick in N in trace.csv and run.mcap (its state, the command answering it, the
    /// telemetry of the cycle that answered it); the summary is over every tick. Default: 5 in
    /// real time (a 10-minute run then leaves some 175 MB, full rate 875 MB), 1 in lockstep (a
    /// replay compared sample for sample). 1 is full rate.
    #[arg(long, value_name = "N")]
    record_every: Option<u64>,
    /// Split run.mcap into files of about this size (MB): run.mcap, run.1.mcap, run.2.mcap...,
    /// each a whole MCAP file with its schemas, channels and summary section.
    #[arg(long, value_name = "MB", default_value_t = 64)]
    mcap_split_mb: u64,
    /// Find why each late event was late: a controller cycle that woke --why-threshold-us late
    /// or published a whole period late, a cycle without a fresh state, a plant tick
    /// --why-threshold-us late. Each gets
    /// a cause (preempted by a named task, an interrupt, the vCPU not running, the loop's own
    /// compute, the plant's lateness and its own cause...) from the kernel's events on the
    /// loops' CPUs (a tracefs flight recorder, as root) and the telemetry; the counts and the
    /// worst events go in summary.json and the final lines. Real time only.
    #[arg(long)]
    why: bool,
    /// With --why: a wake-up this late or later is a late event (us).
    #[arg(long, value_name = "US", default_value_t = monitor::why::THRESHOLD_NS as f64 / 1e3,
          requires = "why", value_parser = realtime::parse::positive_at_most(100_000.0))]
    why_threshold_us: f64,
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("puma-monitor: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    realtime::signals::install();
    let zenoh = Endpoints {
        listen: cli.zenoh_listen.clone(),
        connect: cli.zenoh_connect.clone(),
        config: cli.zenoh_config.clone(),
    };
    let Some(out) = cli.out else { return view_remote(&cli.ns, &zenoh, cli.tui, cli.quiet) };
    let mut overrides = cli.set;
    if let Some(r) = cli.reading {
        overrides.push(format!("controller.reading={}", r.name()));
    }
    monitor::session::run(Options {
        scenario: cli.scenario,
        overrides,
        ns: cli.ns,
        out,
        mode: cli.mode,
        quiet: cli.quiet,
        keep_reports: cli.keep_reports,
        tui: cli.tui,
        stop_file: cli.stop_file,
        zenoh,
        telemetry_rate_hz: cli.telemetry_rate,
        record_every: cli.record_every,
        mcap_split_mb: cli.mcap_split_mb,
        why: cli.why.then_some((cli.why_threshold_us * 1e3).round() as u64),
    })?;
    Ok(())
}

#[cfg(feature = "zenoh")]
fn view_remote(ns: &str, zenoh: &Endpoints, tui: bool, quiet: bool) -> Result<()> {
    monitor::remote::view(ns, zenoh, open_dashboard(tui), quiet)
}

#[cfg(not(feature = "zenoh"))]
fn view_remote(_ns: &str, _zenoh: &Endpoints, _tui: bool, _quiet: bool) -> Result<()> {
    let _ = open_dashboard;
    anyhow::bail!(
        "--out is required (viewing a remote monitor needs the `zenoh` feature: cargo build -p monitor --features zenoh)"
    )
}
