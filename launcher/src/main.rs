//! `puma-launch`: runs the trio (plant emulator, 1 kHz controller, monitor) over iceoryx2 and
//! leaves the summary, the histograms, the recordings and the processes' logs in an output
//! folder. `./run.sh` is this program under the name users type.
//!
//! It builds (unless `--no-build`), starts the monitor, then the plant, then the controller,
//! each once the previous one has said `<name>: ready` on its stdout; then it blocks in one
//! `poll(2)` on the children's pidfds, SIGINT/SIGTERM and the dashboard's stop request until
//! the run's end, a death, or a restart falls due. What to do about a death is the pure state
//! machine of [`supervise`].

mod child;
mod supervise;
mod wait;

use anyhow::{Context, Result};
use child::{Child, Readiness};
use clap::{CommandFactory, FromArgMatches, Parser, ValueEnum};
use record::summary::{Fault, TrioSummary};
use std::collections::HashMap;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::{Duration, Instant};
use supervise::{Decision, Outage, Policy, Process, Supervision, Supervisor};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PlantKind {
    /// puma-plant, the emulator.
    Rust,
    /// examples/c/plant_bridge.c, the wire contract spoken from C (built with cc).
    C,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Respawn {
    Plant,
    Controller,
    Monitor,
    /// The three.
    All,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PmQos {
    Global,
    Cpu,
    Off,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Wake {
    Timer,
    State,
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
struct Args {
    /// A built-in scenario (A, B, C, D, E, D-torque) or a scenario file.
    #[arg(long, default_value = "D")]
    scenario: String,
    /// Seconds to run (simulated time under --lockstep).
    #[arg(long, default_value = "10", allow_hyphen_values = true)]
    duration: String,
    /// The output folder [default: out/run-<date>-<time>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Real-time options (the default; accepted for scripts).
    #[arg(long)]
    rt: bool,
    /// None of the real-time options.
    #[arg(long)]
    no_rt: bool,
    /// The plant advances only when the controller has answered: deterministic, equal to
    /// `puma-sim run` sample for sample.
    #[arg(long)]
    lockstep: bool,
    /// The iceoryx2 namespace [default: puma-<pid>].
    #[arg(long)]
    ns: Option<String>,
    /// How the controller measures the wrist centre (sensor or model).
    #[arg(long)]
    reading: Option<String>,
    /// Who plays the plant.
    #[arg(long, value_enum, default_value = "rust")]
    plant: PlantKind,
    /// Restart this process when it dies (repeatable).
    #[arg(long, value_enum)]
    respawn: Vec<Respawn>,
    /// Restarts allowed within the window.
    #[arg(long, default_value_t = 5)]
    max_restarts: u32,
    /// The restart window (s), at most a day.
    #[arg(long, default_value_t = 60, value_parser = clap::value_parser!(u64).range(1..=86_400))]
    restart_window: u64,
    /// The live dashboard (q stops the trio cleanly, p freezes the view).
    #[arg(long)]
    tui: bool,
    /// The monitor also publishes read-only telemetry over Zenoh, listening here.
    #[arg(long, value_name = "ENDPOINT")]
    zenoh_listen: Vec<String>,
    /// The monitor also publishes read-only telemetry over Zenoh, connecting here.
    #[arg(long, value_name = "ENDPOINT")]
    zenoh_connect: Vec<String>,
    /// Zenoh's own configuration file for the monitor: TLS, mutual TLS, access control
    /// (docs/zenoh-tls.md).
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// Run the binaries next to this one as they are.
    #[arg(long)]
    no_build: bool,
    /// The PM QoS request of the loops (global: /dev/cpu_dma_latency at 0; cpu: only their CPUs).
    #[arg(long, value_enum)]
    pm_qos: Option<PmQos>,
    /// What starts a controller cycle: the plant's state as it arrives, or a timer.
    #[arg(long, value_enum)]
    wake: Option<Wake>,
    /// Record one tick in N in trace.csv and run.mcap [default: 5 in real time, 1 in lockstep];
    /// 1 is full rate (875 MB for 10 minutes). The summary is over every tick.
    #[arg(long, value_name = "N")]
    record_every: Option<u64>,
    /// Split run.mcap into files of about this size (run.mcap, run.1.mcap, ...).
    #[arg(long, value_name = "MB")]
    mcap_split_mb: Option<u64>,
    /// The name the messages carry (run.sh passes its own).
    #[arg(long = "as", hide = true, default_value = "puma-launch")]
    name: String,
}

/// Where the launcher's own messages go: stderr, or (while the dashboard owns the terminal)
/// `run.sh.log` in the output folder.
static MESSAGES: Mutex<Option<File>> = Mutex::new(None);
static NAME: Mutex<String> = Mutex::new(String::new());

fn say(message: impl std::fmt::Display) {
    let name = NAME.lock().map(|n| n.clone()).unwrap_or_default();
    say_raw(&format!("{name}: {message}"));
}

/// The exit status of a run (run.sh's).
const FAILED: i32 = 1;
const BAD_OPTION: i32 = 2;
const INTERRUPTED: i32 = 130;

fn main() {
    // Under run.sh, the usage names run.sh.
    let wrapped = std::env::args().collect::<Vec<_>>().windows(2).any(|w| w[0] == "--as" && w[1] == "run.sh");
    let command = Args::command().bin_name(if wrapped { "run.sh" } else { "puma-launch" });
    let parsed = command.try_get_matches().and_then(|m| Args::from_arg_matches(&m));
    let args = match parsed {
        Ok(args) => args,
        Err(e) => {
            let code = if e.use_stderr() { BAD_OPTION } else { 0 };
            let _ = e.print();
            std::process::exit(code);
        }
    };
    *NAME.lock().expect("not poisoned") = args.name.clone();
    let code = match run(args) {
        Ok(code) => code,
        Err(e) => {
            say(format!("{e:#}"));
            FAILED
        }
    };
    std::process::exit(code);
}

/// The options the processes get, from the launcher's.
struct Plan {
    duration_s: f64,
    out: PathBuf,
    bin: PathBuf,
    ns: String,
    mode: &'static str,
    monitor: Vec<String>,
    plant_cmd: Vec<String>,
    plant: Vec<String>,
    controller: Vec<String>,
    supervised: Vec<Process>,
    stop_file: PathBuf,
}

fn bad_option(message: impl std::fmt::Display) -> Result<i32> {
    say(message);
    Ok(BAD_OPTION)
}

fn run(args: Args) -> Result<i32> {
    let duration_s: f64 = match args.duration.parse() {
        Ok(d) if d > 0.0 && f64::is_finite(d) => d,
        _ => {
            return bad_option(format!(
                "--duration '{}': expected a positive number of seconds",
                args.duration
            ));
        }
    };
    let mut supervised: Vec<Process> = Vec::new();
    for r in &args.respawn {
        let named: &[Process] = match r {
            Respawn::Plant => &[Process::Plant],
            Respawn::Controller => &[Process::Controller],
            Respawn::Monitor => &[Process::Monitor],
            Respawn::All => &Process::ALL,
        };
        for p in named {
            if !supervised.contains(p) {
                supervised.push(*p);
            }
        }
    }
    if args.lockstep && !supervised.is_empty() {
        return bad_option("--respawn is for real-time runs (a lockstep run is a deterministic replay)");
    }
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from(format!("out/run-{}", local_timestamp())));
    if let Err(e) = safefile::out_dir(&out) {
        return bad_option(format!("the output folder: {e}"));
    }
    let bin = std::env::current_exe()
        .context("the launcher's own path")?
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();

    if !args.no_build {
        build(&args, &bin)?;
    }
    for b in ["puma-plant", "puma-controller", "puma-monitor"] {
        if !bin.join(b).is_file() {
            say(format!("missing binary {}", bin.join(b).display()));
            return Ok(FAILED);
        }
    }
    let plan = plan(&args, duration_s, out, bin, supervised);
    launch(&args, &plan)
}

/// `cargo build` of the trio, and the C plant bridge with `cc` for `--plant c`.
fn build(args: &Args, bin: &Path) -> Result<()> {
    let cargo = |a: &[&str]| Command::new("cargo").args(a).status();
    say("building (release)");
    let mut trio = vec!["build", "--release", "-q", "-p", "emulator", "-p", "controller", "-p", "monitor"];
    if !args.zenoh_listen.is_empty() || !args.zenoh_connect.is_empty() || args.zenoh_config.is_some() {
        trio.extend(["--features", "monitor/zenoh"]);
    }
    match cargo(&trio) {
        Err(_) => anyhow::bail!("cargo not found on PATH; install the Rust toolchain (rustup) first"),
        Ok(s) if !s.success() => anyhow::bail!("the build failed"),
        Ok(_) => {}
    }
    if args.plant == PlantKind::C {
        let built = cargo(&["build", "--release", "-q", "-p", "afc-capi", "--features", "full"])
            .is_ok_and(|s| s.success())
            && Command::new("cc")
                .args([
                    "-O2",
                    "examples/c/plant_bridge.c",
                    "-Icapi/include",
                    "-DAFC_FEATURE_SCENARIO",
                    "-DAFC_FEATURE_EMULATOR",
                ])
                .arg("-DAFC_FEATURE_WIRE")
                .arg(bin.join("libafc_capi.a"))
                .args(["-lm", "-lpthread", "-ldl", "-o"])
                .arg(bin.join("plant_bridge"))
                .status()
                .context("--plant c needs a C compiler (cc)")?
                .success();
        anyhow::ensure!(built, "building the C plant bridge failed");
    }
    Ok(())
}

fn plan(args: &Args, duration_s: f64, out: PathBuf, bin: PathBuf, supervised: Vec<Process>) -> Plan {
    let ns = args.ns.clone().unwrap_or_else(|| format!("puma-{}", std::process::id()));
    let s = |v: &[&str]| v.iter().map(|a| a.to_string()).collect::<Vec<_>>();
    let common = s(&["--scenario", &args.scenario, "--ns", &ns]);
    let reading = args.reading.as_ref().map(|r| s(&["--reading", r])).unwrap_or_default();
    let rt = !args.no_rt;
    let c_plant = args.plant == PlantKind::C;
    let pm_qos = args.pm_qos.map(|p| p.to_possible_value().expect("a value").get_name().to_owned());
    // The loop binaries apply their real-time defaults themselves; the C bridge is told them.
    let (mut plant_rt, mut ctrl_rt) = (Vec::new(), Vec::new());
    if !rt {
        ctrl_rt = s(&["--no-rt"]);
        if !c_plant {
            plant_rt = s(&["--no-rt"]);
        }
    } else if c_plant && !args.lockstep {
        // The C bridge has the flags but no defaults: it is given puma-plant's.
        plant_rt = realtime::RtOptions::PLANT.as_args();
        if let Some(p) = &pm_qos {
            plant_rt.extend(s(&["--pm-qos", p]));
        }
    }
    if let (Some(p), true, false) = (&pm_qos, rt, args.lockstep) {
        ctrl_rt.extend(s(&["--pm-qos", p]));
        if !c_plant {
            plant_rt.extend(s(&["--pm-qos", p]));
        }
    }
    if let (Some(w), false) = (args.wake, args.lockstep) {
        ctrl_rt.extend(s(&["--wake", w.to_possible_value().expect("a value").get_name()]));
    }
    let (mode, loop_args) = if args.lockstep {
        ("lockstep", s(&["--lockstep", "--duration", &args.duration]))
    } else {
        ("realtime", Vec::new())
    };
    let out_arg = s(&["--out", &out.to_string_lossy()]);
    let stop_file = out.join("stop.request");
    let mut monitor: Vec<String> = Vec::new();
    for e in &args.zenoh_listen {
        monitor.extend(s(&["--zenoh-listen", e]));
    }
    for e in &args.zenoh_connect {
        monitor.extend(s(&["--zenoh-connect", e]));
    }
    if let Some(f) = &args.zenoh_config {
        monitor.extend(s(&["--zenoh-config", &f.to_string_lossy()]));
    }
    if args.tui {
        monitor.extend(s(&["--tui", "--stop-file", &stop_file.to_string_lossy()]));
    }
    if let Some(n) = args.record_every {
        monitor.extend(s(&["--record-every", &n.to_string()]));
    }
    if let Some(mb) = args.mcap_split_mb {
        monitor.extend(s(&["--mcap-split-mb", &mb.to_string()]));
    }
    let monitor = [common.clone(), reading.clone(), monitor, out_arg.clone(), s(&["--mode", mode])].concat();
    let plant_cmd = if c_plant {
        vec![bin.join("plant_bridge").to_string_lossy().into_owned()]
    } else {
        vec![bin.join("puma-plant").to_string_lossy().into_owned(), "run".into()]
    };
    // The emulator keeps the arm's state and the e-stop latch for a restarted one in its
    // namespace's checkpoint, in the trio's private runtime directory (the C bridge keeps none).
    let plant = [common.clone(), plant_rt, loop_args.clone(), out_arg.clone()].concat();
    let controller = [s(&["run"]), common.clone(), reading, ctrl_rt, loop_args, out_arg].concat();
    Plan { duration_s, out, bin, ns, mode, monitor, plant_cmd, plant, controller, supervised, stop_file }
}

/// The running trio.
struct Trio<'a> {
    plan: &'a Plan,
    tui: bool,
    /// The newest process of each kind; a dead one stays until it is restarted, with its exit
    /// status.
    children: HashMap<Process, Child>,
    starts: HashMap<Process, u32>,
}

impl<'a> Trio<'a> {
    /// Starts `process` (its K-th restart logs into NAME.restartK.log) and waits until it is
    /// ready: 20 s at most.
    fn start(&mut self, process: Process, extra: &[String]) -> Result<bool> {
        let plan = self.plan;
        let n = self.starts.entry(process).or_insert(0);
        let log = if *n == 0 {
            plan.out.join(format!("{process}.log"))
        } else {
            plan.out.join(format!("{process}.restart{n}.log"))
        };
        *n += 1;
        let mut forward: Option<child::Forward> = None;
        let command = match process {
            Process::Monitor => {
                let mut c = Command::new("nice");
                c.args(["-n", "10"]).arg(plan.bin.join("puma-monitor")).args(&plan.monitor).args(extra);
                if !self.tui {
                    // Its status line, on the terminal as it comes (about once a second).
                    forward = Some(Box::new(|line: &str| {
                        if line.starts_with("puma-monitor: t=") {
                            eprintln!("{line}");
                        }
                    }));
                }
                c
            }
            Process::Plant => {
                let mut c = Command::new(&plan.plant_cmd[0]);
                c.args(&plan.plant_cmd[1..]).args(&plan.plant).args(extra);
                c
            }
            Process::Controller => {
                let mut c = Command::new(plan.bin.join("puma-controller"));
                c.args(&plan.controller).args(extra);
                c
            }
        };
        let mut child = Child::spawn(command, &log, forward)?;
        let ready = child.wait_ready(Duration::from_secs(20));
        let ok = match ready {
            Readiness::Ready => true,
            Readiness::Exited => {
                say(format!("{process} exited before it was ready; its log: {}", log.display()));
                print_tail(&log, 20);
                false
            }
            Readiness::TimedOut => {
                say(format!("{process} did not say it was ready within 20 s; its log: {}", log.display()));
                false
            }
        };
        if !ok {
            child.try_status();
        }
        self.children.insert(process, child);
        Ok(ok)
    }

    /// SIGINT to `processes`, then waits 10 s for each; SIGKILL after.
    fn stop(&mut self, processes: &[Process]) {
        for p in processes {
            if let Some(c) = self.children.get_mut(p) {
                c.signal(libc::SIGINT);
            }
        }
        for p in processes {
            if let Some(c) = self.children.get_mut(p)
                && c.wait_until(Instant::now() + Duration::from_secs(10)).is_none()
            {
                say(format!("{p} did not stop within 10 s of SIGINT; killing it"));
                c.signal(libc::SIGKILL);
                c.wait_until(Instant::now() + Duration::from_secs(5));
            }
        }
    }

    fn stop_all(&mut self) {
        self.stop(&[Process::Controller, Process::Plant]);
        self.stop(&[Process::Monitor]);
    }

    fn log_of(&self, p: Process) -> PathBuf {
        self.children.get(&p).map(|c| c.log.clone()).unwrap_or_else(|| self.plan.out.join(format!("{p}.log")))
    }
}

/// The signal that ended a process, from its exit status as a shell reports it.
fn signal_of(exit_status: i32) -> Option<i32> {
    (exit_status > 128).then_some(exit_status - 128)
}

/// The outage of `p`, which died with `exit_status` at `died_ms` into the run: back at `up_ms`
/// with its new log, or (`None`) given up.
fn outage(p: Process, exit_status: i32, died_ms: u64, back: Option<(u64, Option<String>)>) -> Outage {
    Outage {
        process: p.name().into(),
        exit_status,
        signal: signal_of(exit_status),
        at_s: died_ms as f64 * 1e-3,
        down_ms: back.as_ref().map(|(up_ms, _)| up_ms - died_ms),
        restarted: back.is_some(),
        log: back.and_then(|(_, log)| log),
    }
}

fn print_tail(log: &Path, lines: usize) {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let all: Vec<&str> = text.lines().collect();
    for line in &all[all.len().saturating_sub(lines)..] {
        say_raw(line);
    }
}

fn say_raw(line: &str) {
    match MESSAGES.lock().as_deref_mut() {
        Ok(Some(file)) => {
            let _ = writeln!(file, "{line}");
        }
        _ => eprintln!("{line}"),
    }
}

/// How the waiting ended.
#[derive(Debug, PartialEq)]
enum End {
    Duration,
    Interrupted,
    StopAsked,
    /// A process ended the run (an unsupervised one died, or one ran out of restarts), this
    /// many ms into the run.
    Died(Process, u64),
    /// Lockstep: the loops finished.
    Finished,
}

fn launch(args: &Args, plan: &Plan) -> Result<i32> {
    // Before any thread: the copying threads inherit the blocked mask.
    let signals = wait::Signals::block().context("blocking SIGINT and SIGTERM")?;
    pin_off_the_loop_cpus(!args.no_rt);
    let _ = std::fs::remove_file(&plan.stop_file);
    // A fresh run starts the arm at the scenario's q0 (the plant resumes only when it is
    // restarted), with the e-stop as the last plant on the namespace left it.
    let stop_watch = if args.tui {
        Some(wait::Created::watch(&plan.out).context("watching the output folder")?)
    } else {
        None
    };
    let mut trio = Trio { plan, tui: args.tui, children: HashMap::new(), starts: HashMap::new() };
    let interrupted = || signals.take();

    if !trio.start(Process::Monitor, &[])? || interrupted() {
        return start_failed(&mut trio, args.tui);
    }
    if args.tui {
        // The dashboard owns the terminal: the launcher's messages go to its log until the end.
        let log = safefile::append(&plan.out.join("run.sh.log"))?;
        *MESSAGES.lock().expect("not poisoned") = Some(log);
    }
    for p in [Process::Plant, Process::Controller] {
        if !trio.start(p, &[])? || interrupted() {
            return start_failed(&mut trio, args.tui);
        }
    }
    let plant_name = Path::new(&plan.plant_cmd[0])
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    say(format!(
        "scenario {}, {}, {} s, namespace {}, plant: {plant_name}; monitor log: {}",
        args.scenario,
        plan.mode,
        args.duration,
        plan.ns,
        plan.out.join("monitor.log").display()
    ));

    let policy = Policy::new(args.max_restarts, args.restart_window);
    let mut supervisor = Supervisor::new(policy, &plan.supervised);
    let started = Instant::now();
    let ms = |t: Instant| t.duration_since(started).as_millis() as u64;
    let end_at = started + Duration::from_secs_f64(plan.duration_s);
    let mut outages: Vec<Outage> = Vec::new();
    // Restarts due: (process, when, died at, exit status).
    let mut pending: Vec<(Process, Instant, u64, i32)> = Vec::new();
    let end = loop {
        let now = Instant::now();
        if !args.lockstep && now >= end_at {
            break End::Duration;
        }
        if args.lockstep
            && [Process::Plant, Process::Controller]
                .iter()
                .all(|p| trio.children.get_mut(p).is_none_or(|c| c.try_status().is_some()))
        {
            break End::Finished;
        }
        // Restarts that fell due.
        if let Some(i) = pending.iter().position(|&(_, at, ..)| at <= now) {
            let (p, _, died_ms, rc) = pending.remove(i);
            let mut extra = Vec::new();
            if p == Process::Controller && plan.out.join("theta_snapshot.json").exists() {
                // The learned state as it was at the restart (the monitor goes on rewriting it).
                let n = trio.starts.get(&p).copied().unwrap_or(1);
                let copy = plan.out.join(format!("restore.{n}.json"));
                std::fs::copy(plan.out.join("theta_snapshot.json"), &copy).context("copying the snapshot")?;
                extra = vec!["--restore".to_owned(), copy.to_string_lossy().into_owned()];
            }
            if p == Process::Monitor {
                extra = vec!["--keep-reports".to_owned()];
            }
            if p == Process::Plant && args.plant == PlantKind::Rust {
                // The arm is where the dead emulator left it.
                extra = vec!["--resume".to_owned()];
            }
            if !trio.start(p, &extra)? {
                break End::Died(p, ms(Instant::now()));
            }
            supervisor.restarted(p, died_ms);
            let up_ms = ms(Instant::now());
            let log = trio.children[&p].log.file_name().map(|n| n.to_string_lossy().into_owned());
            outages.push(outage(p, rc, died_ms, Some((up_ms, log))));
            say(format!("{p} is back after {} ms", up_ms - died_ms));
            continue;
        }
        let mut fds = vec![signals.fd()];
        if let Some(w) = &stop_watch {
            fds.push(w.fd());
        }
        let live: Vec<(Process, i32)> = trio
            .children
            .iter()
            .filter(|(_, c)| c.exit_status().is_none())
            .map(|(p, c)| (*p, c.pidfd()))
            .collect();
        fds.extend(live.iter().map(|&(_, fd)| fd));
        let next = pending.iter().map(|&(_, at, ..)| at).min();
        let until = if args.lockstep { next } else { Some(next.map_or(end_at, |n| n.min(end_at))) };
        let ready = wait::readable(&fds, until.map(|u| u.saturating_duration_since(Instant::now())));
        if ready.contains(&signals.fd()) && signals.take() {
            break End::Interrupted;
        }
        if let Some(w) = stop_watch.as_ref().filter(|w| ready.contains(&w.fd())) {
            w.drain();
            if plan.stop_file.exists() {
                say("stop asked from the dashboard; stopping the trio");
                break End::StopAsked;
            }
        }
        let mut ended: Option<(Process, u64)> = None;
        for (p, fd) in live {
            if !ready.contains(&fd) {
                continue;
            }
            let Some(rc) = trio.children.get_mut(&p).and_then(Child::try_status) else { continue };
            let died_ms = ms(Instant::now());
            match supervisor.exited(p, died_ms) {
                Decision::Continue => {}
                Decision::EndRun if args.lockstep => {}
                Decision::EndRun => {
                    ended = Some((p, died_ms));
                    break;
                }
                Decision::GiveUp { restarts } => {
                    say(format!(
                        "{p} died again (exit status {rc}) after {restarts} restarts within {} s; giving up",
                        args.restart_window
                    ));
                    outages.push(outage(p, rc, died_ms, None));
                    ended = Some((p, died_ms));
                    break;
                }
                Decision::Restart { at_ms, backoff_ms } => {
                    let signal = signal_of(rc).map_or(String::new(), |s| format!(", signal {s}"));
                    say(format!("{p} died (exit status {rc}{signal}); restarting in {backoff_ms} ms"));
                    pending.push((p, started + Duration::from_millis(at_ms), died_ms, rc));
                }
            }
        }
        if let Some((p, died_ms)) = ended {
            break End::Died(p, died_ms);
        }
    };
    if end == End::Interrupted {
        say("interrupted; stopping the trio");
    }
    trio.stop_all();
    *MESSAGES.lock().expect("not poisoned") = None;

    let mut status = 0;
    for p in [Process::Plant, Process::Controller, Process::Monitor] {
        let rc = trio.children.get(&p).and_then(Child::exit_status).unwrap_or(0);
        if rc != 0 && rc != INTERRUPTED {
            let log = trio.log_of(p);
            say(format!("{p} failed (exit status {rc}); its log: {}", log.display()));
            print_tail(&log, 5);
            status = FAILED;
        }
    }
    if let End::Died(p, _) = end
        && supervisor.supervises(p)
    {
        say(format!("{p}: restarts ran out; its last log: {}", trio.log_of(p).display()));
        status = FAILED;
    }
    if end == End::Interrupted {
        status = INTERRUPTED;
    }
    let summary_path = plan.out.join("summary.json");
    if !summary_path.exists() {
        say(format!("no summary was written (see {})", plan.out.join("monitor.log").display()));
        return Ok(if status == 0 { FAILED } else { status });
    }
    if !plan.supervised.is_empty() {
        add_supervision(&summary_path, plan, args, outages)?;
    }
    if let End::Died(p, died_ms) = end {
        let rc = trio.children.get(&p).and_then(Child::exit_status).unwrap_or(0);
        add_death(&summary_path, p, rc, died_ms)?;
    }
    final_lines(&summary_path);
    say(format!("wrote {}", plan.out.display()));
    Ok(status)
}

fn start_failed(trio: &mut Trio, tui: bool) -> Result<i32> {
    trio.stop_all();
    if tui {
        *MESSAGES.lock().expect("not poisoned") = None;
        print_tail(&trio.plan.out.join("run.sh.log"), 20);
    }
    Ok(FAILED)
}

/// The outages, with what the others did meanwhile, into the summary.
fn add_supervision(path: &Path, plan: &Plan, args: &Args, outages: Vec<Outage>) -> Result<()> {
    let lines: String =
        outages.iter().map(|o| serde_json::to_string(o).expect("serialisable") + "\n").collect();
    safefile::write(&plan.out.join("outages.jsonl"), lines)?;
    let mut summary = TrioSummary::read(path).map_err(anyhow::Error::msg)?;
    let mut respawn: Vec<String> = plan.supervised.iter().map(|p| p.name().to_owned()).collect();
    respawn.sort_unstable();
    summary.supervision = Some(Supervision {
        respawn,
        max_restarts: args.max_restarts,
        restart_window_s: args.restart_window,
        recovered: outages.iter().all(|o| o.restarted),
        outages,
        controller_cycles_held: summary.fault_count("plant_lost"),
        plant_ticks_braked_for_lost_commands: summary.fault_count("command_lost"),
    });
    summary.write(path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// The process whose death ended the run, into the summary's faults.
fn add_death(path: &Path, p: Process, exit_status: i32, died_ms: u64) -> Result<()> {
    let mut summary = TrioSummary::read(path).map_err(anyhow::Error::msg)?;
    let at_s = died_ms as f64 / 1e3;
    summary.faults.push(Fault {
        kind: "process_died".into(),
        count: 1,
        first_s: at_s,
        last_s: at_s,
        process: Some(p.name().into()),
        exit_status: Some(exit_status),
        signal: signal_of(exit_status),
        ..Fault::default()
    });
    summary.write(path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// The run in two lines: the loop's timing and tracking, and what the machine did.
fn final_lines(path: &Path) {
    let s = match TrioSummary::read(path) {
        Ok(s) => s,
        Err(e) => return say(e),
    };
    let c = &s.controller;
    let e = s.tracking.task_error_m.as_ref();
    let (w, what) = if c.state_to_wake_us.count > c.wake_latency_us.count {
        (&c.state_to_wake_us, "state to wake-up")
    } else {
        (&c.wake_latency_us, "wake latency")
    };
    // A counter is missing when its process's report is (it died before writing it).
    let opt =
        |v: Option<u64>, who: &str| v.map_or(format!("unknown ({who} report missing)"), |v| v.to_string());
    say(format!(
        "{} cycles, {} deadline misses, {what} p50/p99/max {:.0}/{:.0}/{:.0} us, lost samples {}; task error rms {:.3} mm, last 2 s max {:.4} mm",
        c.cycles,
        opt(c.deadline_misses, "controller"),
        w.p50,
        w.p99,
        w.max,
        s.monitor.lost_samples,
        e.map_or(f64::NAN, |e| 1e3 * e.rms),
        e.map_or(f64::NAN, |e| 1e3 * e.steady_max),
    ));
    let st = &s.stalls;
    let steal = st.steal_ms.map_or("?".to_owned(), |v| format!("{v:.0}"));
    say(format!(
        "the machine: steal {steal} ms, late wake-ups plant {} controller {}; brakes for lost commands {}, plant lost {}",
        st.plant_late_wakeups,
        st.controller_late_wakeups,
        opt(s.plant.brakes_for_lost_commands, "plant"),
        opt(c.plant_lost_events, "controller"),
    ));
    for f in s.faults.iter().filter(|f| f.kind == "process_died") {
        let how = f
            .signal
            .map_or(format!("exit status {}", f.exit_status.unwrap_or(0)), |sig| format!("signal {sig}"));
        say(format!(
            "{} died {:.1} s into the run ({how}): summary.json's faults say so",
            f.process.as_deref().unwrap_or("?"),
            f.first_s
        ));
    }
}

/// The launcher sleeps in poll(2) nearly all the time; it still keeps off the loops' CPUs
/// (plant 0, controller 1) when the machine has others. On two CPUs there are none.
fn pin_off_the_loop_cpus(rt: bool) {
    if !rt {
        return;
    }
    let Some(cores) = core_affinity::get_core_ids() else { return };
    let others: Vec<_> = cores.into_iter().filter(|c| c.id > 1).collect();
    if let Some(first) = others.first() {
        // One CPU off the loops (the children set their own affinity: the loops pin
        // themselves; the monitor inherits this one, also off the loops).
        core_affinity::set_for_current(*first);
    }
}

/// `YYYYmmdd-HHMMSS` in local time.
fn local_timestamp() -> String {
    // SAFETY: time and localtime_r into a local struct.
    unsafe {
        let t = libc::time(std::ptr::null_mut());
        let mut tm: libc::tm = std::mem::zeroed();
        if libc::localtime_r(&t, &mut tm).is_null() {
            return t.to_string();
        }
        format!(
            "{:04}{:02}{:02}-{:02}{:02}{:02}",
            tm.tm_year + 1900,
            tm.tm_mon + 1,
            tm.tm_mday,
            tm.tm_hour,
            tm.tm_min,
            tm.tm_sec
        )
    }
}
