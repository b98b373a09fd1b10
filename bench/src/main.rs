//! `puma-bench`: the latency benchmark's tools (`bench.sh` drives them).

use anyhow::{Context, Result, bail};
use bench::files::{self, CyclictestFile, PingFile};
use bench::pingpong::{self, Channel, Wake};
use clap::Parser;
use realtime::RtArgs;
use std::path::PathBuf;
use std::process::ExitCode;

/// Latency benchmark tools: a raw iceoryx2 ping-pong, cyclictest's histogram as .hgrm, and the
/// report that sets the trio beside both. `./bench.sh` runs them all in turn.
#[derive(Parser)]
#[command(version, about, long_about = None)]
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
        #[arg(long, default_value_t = 10.0, value_parser = realtime::parse::positive)]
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
    /// Checks this machine's real-time readiness for the trio's loops (kernel, CPUs, memory,
    /// interrupts, hypervisor, tracing) and says what to change. Prints one block a check, or
    /// the JSON report with --json; --out writes the JSON report as well (bench.sh keeps it in
    /// bench.json). Run it as root: some files are root's alone.
    Doctor {
        /// Print the JSON report instead of the text.
        #[arg(long)]
        json: bool,
        /// Write the JSON report to this file too.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Seconds over which to sample the steal time (0: not sampled), at most 60.
        #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u64).range(0..=60))]
        steal_seconds: u64,
        /// Seconds of `rtla timerlat top` on the controller's CPU, where the kernel has the
        /// tracer (0: not run), at most 600.
        #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(0..=600))]
        rtla_seconds: u64,
        /// Check the facts of an earlier report (its JSON) instead of reading this machine.
        #[arg(long)]
        facts: Option<PathBuf>,
    },
    /// A 1 kHz timer loop with the controller's CPU and priority under the flight recorder
    /// (a tracefs instance on its CPU): every wake-up later than --threshold-us is classified
    /// by what held the CPU (a task by name and pid, an interrupt, a softirq, the vCPU not
    /// running), with the evidence. --hog, --loopback, --softirq and --page-faults inject a known cause. Needs root.
    Why {
        /// Seconds to run, at most 600.
        #[arg(long, default_value_t = 10.0, value_parser = realtime::parse::positive_at_most(600.0))]
        duration: f64,
        /// Classify wake-ups this late or later (us), at most 100 000.
        #[arg(long, default_value_t = 100.0, value_parser = realtime::parse::positive_at_most(100_000.0))]
        threshold_us: f64,
        /// Inject a SCHED_FIFO 90 thread on the loop's CPU that spins for BURST_MS every 500 ms.
        #[arg(long, value_name = "BURST_MS", value_parser = realtime::parse::positive_at_most(100.0))]
        hog: Option<f64>,
        /// Inject loopback TCP traffic between two threads pinned to the loop's CPU (its
        /// network softirqs).
        #[arg(long, conflicts_with = "hog")]
        loopback: bool,
        /// Inject loopback UDP from another CPU, its receive path steered to the loop's CPU
        /// (Receive Packet Steering, restored after): NET_RX softirqs in softirq context.
        #[arg(long, conflicts_with_all = ["hog", "loopback"])]
        softirq: bool,
        /// Inject the loop's own page faults: every 500 ms, after its wake-up, it touches MB of
        /// memory new to it (unlocked, and given back before each touch).
        #[arg(long, value_name = "MB", conflicts_with_all = ["hog", "loopback", "softirq"],
              value_parser = clap::value_parser!(u64).range(1..=1024))]
        page_faults: Option<u64>,
        /// Print the JSON report instead of the text.
        #[arg(long)]
        json: bool,
        /// Write the JSON report to this file too.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run the same loop without the recorder (for the recorder's cost: compare the
        /// wake-up percentiles of runs with and without it, interleaved).
        #[arg(long, conflicts_with = "keep_traces")]
        no_recorder: bool,
        /// Keep each late wake-up's events in this folder (cycle-N.trace, as tracefs printed
        /// them, the wake-up in the first line).
        #[arg(long)]
        keep_traces: Option<PathBuf>,
    },
    /// Benchmark folders side by side, the first the baseline: the figures with their ratios,
    /// the configurations' differences (machine, settings, the doctor's verdicts), the causes'
    /// differences, and the percentile curves overlaid. Writes compare.md and compare.png into
    /// --out and prints compare.md.
    Compare {
        /// Two or more folders bench.sh wrote (other machines, kernels or settings).
        #[arg(required = true, num_args = 2..)]
        dirs: Vec<PathBuf>,
        /// Where compare.md and compare.png go.
        #[arg(long, default_value = "out/compare")]
        out: PathBuf,
    },
    /// Prints bench.json's JSON Schema, generated from its type (bench/bench.schema.json).
    Schema,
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
    match run(Command::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("puma-bench: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(command: Command) -> Result<()> {
    match command {
        Command::Pingpong { channel, wake, duration, out, pong_cpu, rt } => {
            let ns = format!("bench-{}", std::process::id());
            let count = (duration * 1000.0).round() as u64;
            let (r, report) = pingpong::run(&ns, channel, wake, 1_000_000, count, pong_cpu, &rt)?;
            let file = PingFile::of(channel, wake, count, &r, report);
            files::write(&out, &file, &r.one_way)
        }
        Command::Pong { ns, channel, wake, rt } => {
            let (_report, _hold) = rt.apply("puma-bench pong", None).map_err(anyhow::Error::msg)?;
            pingpong::pong(&ns, channel, wake)
        }
        Command::Cyclictest { histfile, out, interval_us, pm_qos } => {
            let text = std::fs::read_to_string(&histfile)
                .with_context(|| format!("reading {}", histfile.display()))?;
            let (file, latency) = CyclictestFile::of_histogram(&text, interval_us, pm_qos == "held")?;
            files::write(&out, &file, &latency)
        }
        Command::Report { dir, settings } => {
            let settings: serde_json::Value =
                serde_json::from_str(&settings).context("--settings is not JSON")?;
            let bench = bench::report::report(&dir, settings)?;
            print!("{}", bench::report::table(&bench));
            Ok(())
        }
        Command::Doctor { json, out, steal_seconds, rtla_seconds, facts } => {
            let loops = bench::doctor::Loops::trio();
            let facts = match facts {
                Some(path) => files::read::<bench::doctor::Doctor>(&path)?.facts,
                None => bench::doctor::Facts::read(steal_seconds as f64, loops.controller_cpu, rtla_seconds),
            };
            let report = bench::doctor::Doctor::of(facts, loops);
            let text = serde_json::to_string_pretty(&report)? + "\n";
            if let Some(out) = out {
                safefile::write(&out, &text).with_context(|| format!("writing {}", out.display()))?;
            }
            print!("{}", if json { text } else { report.text() });
            Ok(())
        }
        Command::Why {
            duration,
            threshold_us,
            hog,
            loopback,
            softirq,
            page_faults,
            json,
            out,
            no_recorder,
            keep_traces,
        } => {
            let inject = match (hog, loopback, softirq, page_faults) {
                (Some(burst_ms), ..) => Some(bench::why::Inject::Hog { fifo: 90, burst_ms, every_ms: 500.0 }),
                (None, true, ..) => Some(bench::why::Inject::Loopback),
                (None, false, true, _) => Some(bench::why::Inject::Softirq),
                (None, false, false, Some(mb)) => Some(bench::why::Inject::PageFaults { mb: mb as usize }),
                (None, false, false, None) => None,
            };
            let options = bench::why::WhyOptions {
                duration_s: duration,
                threshold_us,
                inject,
                keep_traces,
                record: !no_recorder,
                ..bench::why::WhyOptions::controller()
            };
            let report = bench::why::run(&options)?;
            let text = serde_json::to_string_pretty(&report)? + "\n";
            if let Some(out) = out {
                safefile::write(&out, &text).with_context(|| format!("writing {}", out.display()))?;
            }
            print!("{}", if json { text } else { report.text() });
            Ok(())
        }
        Command::Schema => {
            print!("{}", bench::bench_file::schema());
            Ok(())
        }
        Command::Compare { dirs, out } => {
            print!("{}", bench::compare::compare(&dirs, &out)?);
            eprintln!(
                "puma-bench: wrote {}, {}",
                out.join("compare.md").display(),
                out.join("compare.png").display()
            );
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
