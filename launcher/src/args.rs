//! The launcher's command line: what a user of `./run.sh` types.

use crate::supervise::Process;
use clap::{Parser, ValueEnum};
use realtime::PmQos;
use record::report::WakeOn;
use std::path::PathBuf;

/// Who plays the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PlantKind {
    /// puma-plant, the emulator.
    Rust,
    /// examples/c/plant_bridge.c, the wire contract spoken from C (built with cc).
    C,
}

/// A process to restart when it dies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Respawn {
    /// The plant (the emulator resumes the arm where the dead one left it).
    Plant,
    /// The controller (it resumes from the monitor's snapshot of the learned state).
    Controller,
    /// The monitor (it keeps the reports it has).
    Monitor,
    /// The three.
    All,
}

impl Respawn {
    fn processes(self) -> &'static [Process] {
        match self {
            Self::Plant => &[Process::Plant],
            Self::Controller => &[Process::Controller],
            Self::Monitor => &[Process::Monitor],
            Self::All => &Process::ALL,
        }
    }
}

/// Runs the trio (plant emulator, 1 kHz controller, monitor) over iceoryx2 and leaves the
/// summary (JSON), histograms (.hgrm), recordings (trace.csv, run.mcap) and the processes'
/// logs in an output folder.
#[derive(Debug, Parser)]
#[command(
    name = "run.sh",
    after_help = "Real-time options are the default (as ros2_control_node does): SCHED_FIFO (plant 80, controller 81), \
mlockall, plant on CPU 0 and controller on CPU 1, and a PM QoS request that keeps the CPUs polling when idle (polling \
burns an idle CPU's core while the trio runs). What the OS refuses is reported and the run goes on; summary.json says \
what was granted. The monitor runs at nice 10.\n\nA supervised process (--respawn) that dies is restarted while the \
others go on, after 100 ms, doubling per restart up to 2 s; at most --max-restarts within --restart-window s, then the \
run ends, naming it. A restarted controller resumes from the monitor's theta_snapshot.json. The outages are in \
summary.json under \"supervision\".\n\nExit status: 0 when every process succeeded; 1 naming the process that failed; \
2 for a bad option; 130 when interrupted."
)]
pub struct Args {
    /// A built-in scenario (A, B, C, D, E, D-torque) or a scenario file.
    #[arg(long, default_value = "D")]
    pub scenario: String,
    /// Seconds to run (simulated time under --lockstep).
    #[arg(long, default_value = "10", allow_hyphen_values = true, value_parser = realtime::parse::positive)]
    pub duration: f64,
    /// The output folder [default: out/run-<date>-<time>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Real-time options (the default; accepted for scripts).
    #[arg(long)]
    pub rt: bool,
    /// None of the real-time options.
    #[arg(long)]
    pub no_rt: bool,
    /// The plant advances only when the controller has answered: deterministic, equal to
    /// `puma-sim run` sample for sample.
    #[arg(long)]
    pub lockstep: bool,
    /// The iceoryx2 namespace [default: puma-<pid>].
    #[arg(long)]
    pub ns: Option<String>,
    /// How the controller measures the wrist centre (sensor or model).
    #[arg(long)]
    pub reading: Option<afc::Reading>,
    /// Who plays the plant.
    #[arg(long, value_enum, default_value = "rust")]
    pub plant: PlantKind,
    /// Restart this process when it dies (repeatable).
    #[arg(long, value_enum)]
    pub respawn: Vec<Respawn>,
    /// Restarts allowed within the window.
    #[arg(long, default_value_t = 5)]
    pub max_restarts: u32,
    /// The restart window (s), at most a day.
    #[arg(long, default_value_t = 60, value_parser = clap::value_parser!(u64).range(1..=86_400))]
    pub restart_window: u64,
    /// The live dashboard (q stops the trio cleanly, p freezes the view).
    #[arg(long)]
    pub tui: bool,
    /// The monitor also publishes read-only telemetry over Zenoh, listening here.
    #[arg(long, value_name = "ENDPOINT")]
    pub zenoh_listen: Vec<String>,
    /// The monitor also publishes read-only telemetry over Zenoh, connecting here.
    #[arg(long, value_name = "ENDPOINT")]
    pub zenoh_connect: Vec<String>,
    /// Zenoh's own configuration file for the monitor: TLS, mutual TLS, access control
    /// (docs/zenoh-tls.md).
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Run the binaries next to this one as they are.
    #[arg(long)]
    pub no_build: bool,
    /// The PM QoS request of the loops (global: /dev/cpu_dma_latency at 0; cpu: only their CPUs).
    #[arg(long, value_enum)]
    pub pm_qos: Option<PmQos>,
    /// What starts a controller cycle: the plant's state as it arrives, or a timer.
    #[arg(long, value_enum)]
    pub wake: Option<WakeOn>,
    /// Record one tick in N in trace.csv and run.mcap [default: 5 in real time, 1 in lockstep];
    /// 1 is full rate (875 MB for 10 minutes). The summary is over every tick.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub record_every: Option<u64>,
    /// Split run.mcap into files of about this size (run.mcap, run.1.mcap, ...).
    #[arg(long, value_name = "MB", value_parser = clap::value_parser!(u64).range(1..))]
    pub mcap_split_mb: Option<u64>,
    /// Find why each late event was late (the monitor's flight recorder, as root): the causes
    /// go in summary.json and the final lines. Off by default (docs/benchmark.md measures its
    /// cost); ./bench.sh turns it on.
    #[arg(long)]
    pub why: bool,
    /// With --why: a wake-up this late or later is a late event (us; the monitor's default is
    /// 100).
    #[arg(long, value_name = "US", requires = "why", value_parser = realtime::parse::positive_at_most(100_000.0))]
    pub why_threshold_us: Option<f64>,
    /// The name the messages carry (run.sh passes its own).
    #[arg(long = "as", hide = true, default_value = "puma-launch")]
    pub name: String,
}

impl Args {
    /// The processes `--respawn` names, each once, in the order first named.
    pub fn supervised(&self) -> Vec<Process> {
        let mut supervised: Vec<Process> = Vec::new();
        for p in self.respawn.iter().flat_map(|r| r.processes()) {
            if !supervised.contains(p) {
                supervised.push(*p);
            }
        }
        supervised
    }

    /// Whether the monitor needs its Zenoh feature.
    pub fn zenoh(&self) -> bool {
        !self.zenoh_listen.is_empty() || !self.zenoh_connect.is_empty() || self.zenoh_config.is_some()
    }
}
