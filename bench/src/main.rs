//! `puma-bench`: the latency benchmark's tools (`bench.sh` drives them).

use anyhow::{Context, Result, bail};
use bench::files::{CyclictestFile, CyclictestThread, PingFile};
use bench::pingpong::{self, Channel, Wake};
use clap::{Parser, Subcommand};
use realtime::RtArgs;
use std::path::PathBuf;
use std::process::ExitCode;

/// Latency benchmark tools: a raw iceoryx2 ping-pong, cyclictest's histogram as .hgrm, and the
/// report that sets the trio beside both. `./bench.sh` runs them all in turn.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Ping-pong between two processes at 1 kHz with the state sample's payload; writes
    /// OUT (JSON: one-way and round-trip percentiles) and OUT with .hgrm (one-way).
    Pingpong {
        /// Plain iceoryx2 services, or the trio's own state and command channels.
        #[arg(long, value_enum)]
        channel: Channel,
        /// Busy-polling, or woken by iceoryx2 events.
        #[arg(long, value_enum)]
        wake: Wake,
        /// Seconds of pings (one per millisecond).
        #[arg(long, default_value_t = 10.0)]
        duration: f64,
        /// Result file (JSON).
        #[arg(long)]
        out: PathBuf,
        /// CPU of the pong process.
        #[arg(long)]
        pong_cpu: Option<usize>,
        /// Real-time options of the ping process.
        #[command(flatten)]
        rt: RtArgs,
    },
    /// The pong side (started by pingpong).
    #[command(hide = true)]
    Pong {
        #[arg(long)]
        ns: String,
        #[arg(long, value_enum)]
        channel: Channel,
        #[arg(long, value_enum)]
        wake: Wake,
        /// The same real-time options as the ping side, with its own CPU.
        #[command(flatten)]
        rt: RtArgs,
    },
    /// Converts a cyclictest --histfile into OUT (JSON percentiles) and OUT with .hgrm.
    Cyclictest {
        /// cyclictest's histogram file (one column per thread).
        #[arg(long)]
        histfile: PathBuf,
        /// Result file (JSON).
        #[arg(long)]
        out: PathBuf,
        /// Whether cyclictest held PM QoS (`held`: its default, /dev/cpu_dma_latency at 0;
        /// `off`: run with --default-system), recorded beside its figures.
        #[arg(long, value_parser = ["held", "off"], default_value = "held")]
        pm_qos: String,
        /// The interval cyclictest ran at (us), 1 to 1 000 000.
        #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
        interval_us: u64,
    },
    /// Writes bench.json, percentiles.png and table.md from a benchmark folder.
    Report {
        /// The folder with rep-1, rep-2, ...
        #[arg(long)]
        dir: PathBuf,
        /// Settings to record (JSON text).
        #[arg(long, default_value = "{}")]
        settings: String,
    },
    /// Checks a benchmark folder's output, not its figures: bench.json read as its type (a
    /// missing or unknown key names itself), every side-by-side figure measured, the goals,
    /// the runs and the files beside it. CI runs it after a 2-second benchmark.
    Check {
        /// The folder bench.sh wrote.
        #[arg(long)]
        dir: PathBuf,
    },
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("puma-bench: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn write(
    out: &std::path::Path,
    value: &impl serde::Serialize,
    hgrm: &hdrhistogram::Histogram<u64>,
) -> Result<()> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        safefile::out_dir(dir).context("the output folder")?;
    }
    safefile::write(out, serde_json::to_string_pretty(value)? + "\n")?;
    let h = out.with_extension("hgrm");
    safefile::write(&h, record::hgrm::percentile_distribution(hgrm))?;
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Pingpong { channel, wake, duration, out, pong_cpu, rt } => {
            anyhow::ensure!(
                duration.is_finite() && duration > 0.0,
                "--duration {duration}: expected a positive number"
            );
            let ns = format!("bench-{}", std::process::id());
            let count = (duration * 1000.0).round() as u64;
            let (r, report) = pingpong::run(&ns, channel, wake, 1_000_000, count, pong_cpu, &rt)?;
            let file = PingFile {
                channel: pingpong::channel_name(channel).into(),
                wake: pingpong::wake_name(wake).into(),
                pings: count,
                missing: r.missing,
                one_way_us: record::hgrm::percentiles(&r.one_way),
                round_trip_us: record::hgrm::percentiles(&r.round_trip),
                rt_options: report,
            };
            write(&out, &file, &r.one_way)
        }
        Command::Pong { ns, channel, wake, rt } => {
            let (_report, _hold) = rt.apply("puma-bench pong", None).map_err(anyhow::Error::msg)?;
            pingpong::pong(&ns, channel, wake)
        }
        Command::Cyclictest { histfile, out, interval_us, pm_qos } => {
            let text = std::fs::read_to_string(&histfile)
                .with_context(|| format!("reading {}", histfile.display()))?;
            let per_thread = bench::cyclictest::parse_threads(&text, interval_us)?;
            let c = bench::cyclictest::merge(&per_thread)?;
            let threads = per_thread
                .iter()
                .map(|t| CyclictestThread {
                    cycles: t.latency.len(),
                    latency_us: record::hgrm::percentiles(&t.latency),
                    over_one_period: t.over_one_period,
                    over_150_us: t.latency.count_between(150_000, u64::MAX),
                    overflows: t.overflows,
                })
                .collect();
            let file = CyclictestFile {
                cycles: c.latency.len(),
                latency_us: record::hgrm::percentiles(&c.latency),
                over_one_period: c.over_one_period,
                overflows: c.overflows,
                interval_us,
                pm_qos: if pm_qos == "held" {
                    "held at 0 us (cyclictest's default)"
                } else {
                    "off (--default-system)"
                }
                .into(),
                threads,
            };
            write(&out, &file, &c.latency)
        }
        Command::Report { dir, settings } => {
            let settings: serde_json::Value =
                serde_json::from_str(&settings).context("--settings is not JSON")?;
            let bench = bench::report::report(&dir, settings)?;
            print!("{}", bench::report::table(&bench));
            Ok(())
        }
        Command::Check { dir } => {
            let missing = bench::bench_file::check(&dir)?;
            if !missing.is_empty() {
                bail!("{}: {}", dir.display(), missing.join("; "));
            }
            eprintln!("puma-bench: {} is complete", dir.display());
            Ok(())
        }
    }
}
