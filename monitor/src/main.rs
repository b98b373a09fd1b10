//! `puma-monitor`: watches a running trio. It streams `trace.csv` and `run.mcap` as the run
//! goes, prints a status line each second (or shows the dashboard with `--tui`), and at the end
//! writes `summary.json` and the latency histograms (`.hgrm`). With the `zenoh` feature it also
//! publishes read-only telemetry, or, without `--out`, shows a remote monitor's.

use anyhow::{Context, Result, bail};
use clap::Parser;
use monitor::live::{LiveView, Stalls, Status};
use monitor::mcap_out::McapSink;
use monitor::receiver::{Next, Receiver, Sample};
use monitor::tui::{Dashboard, Header, Key};
use monitor::{Recorder, point_of, snapshot_of};
use realtime::signals;
use record::csv::CsvStream;
use record::report::{ControllerReport, PlantReport, ResidentKb};
use record::summary::{
    Channels, ControllerSection, Latency, Memory, MonitorSection, PlantSection, Recording, RtOptions,
    TrioSummary,
};
use record::{Summariser, hgrm, snapshot};
use scenario::{Actuation, DriveView, Scenario};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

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
    /// Mode recorded in the summary: realtime or lockstep.
    #[arg(long, default_value = "realtime")]
    mode: String,
    /// Override a scenario key (repeatable), as given to the controller.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Where X comes from, as given to the controller.
    #[arg(long)]
    reading: Option<String>,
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

/// Reads a report the plant or the controller writes at exit; waits up to 3 s for it. A
/// missing one is null in the summary; a malformed one is said and null.
fn read_report<T: serde::de::DeserializeOwned>(path: &Path) -> Option<T> {
    match record::report::read(path, Duration::from_secs(3)) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("puma-monitor: ignoring a malformed report: {e}");
            None
        }
    }
}

/// The dashboard, or why there is none.
fn open_dashboard(cli: &Cli) -> Option<Dashboard> {
    if !cli.tui {
        return None;
    }
    match Dashboard::open() {
        Ok(d) => Some(d),
        Err(e) => {
            eprintln!("puma-monitor: --tui: no terminal ({e}); printing status lines instead");
            None
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    signals::install();
    if !(cli.telemetry_rate.is_finite() && cli.telemetry_rate > 0.0) {
        bail!("--telemetry-rate {}: expected a positive rate in Hz", cli.telemetry_rate);
    }
    match cli.out.clone() {
        Some(out) => record_run(&cli, &out),
        None => view_remote(&cli),
    }
}

#[cfg(feature = "zenoh")]
fn view_remote(cli: &Cli) -> Result<()> {
    monitor::remote::view(&cli.ns, &zenoh_endpoints(cli), open_dashboard(cli), cli.quiet)
}

#[cfg(feature = "zenoh")]
fn zenoh_endpoints(cli: &Cli) -> monitor::remote::Endpoints {
    monitor::remote::Endpoints {
        listen: cli.zenoh_listen.clone(),
        connect: cli.zenoh_connect.clone(),
        config: cli.zenoh_config.clone(),
    }
}

/// Whether any Zenoh flag is given.
fn zenoh_asked(cli: &Cli) -> bool {
    !cli.zenoh_listen.is_empty() || !cli.zenoh_connect.is_empty() || cli.zenoh_config.is_some()
}

#[cfg(not(feature = "zenoh"))]
fn view_remote(_cli: &Cli) -> Result<()> {
    bail!(
        "--out is required (viewing a remote monitor needs the `zenoh` feature: cargo build -p monitor --features zenoh)"
    )
}

/// Where the downsampled telemetry and the status go besides the dashboard.
struct Outlet {
    #[cfg(feature = "zenoh")]
    zenoh: Option<monitor::remote::Publisher>,
}

impl Outlet {
    fn open(cli: &Cli) -> Result<Self> {
        #[cfg(feature = "zenoh")]
        {
            let zenoh = match zenoh_asked(cli) {
                false => None,
                true => Some(monitor::remote::Publisher::open(&cli.ns, &zenoh_endpoints(cli))?),
            };
            Ok(Self { zenoh })
        }
        #[cfg(not(feature = "zenoh"))]
        {
            if zenoh_asked(cli) {
                bail!(
                    "--zenoh-listen/--zenoh-connect/--zenoh-config need the `zenoh` feature: cargo build -p monitor --features zenoh"
                );
            }
            Ok(Self {})
        }
    }

    fn point(&self, _p: &monitor::live::TelemetryPoint) {
        #[cfg(feature = "zenoh")]
        if let Some(z) = &self.zenoh {
            z.telemetry(_p);
        }
    }

    fn status(&self, _s: &Status) {
        #[cfg(feature = "zenoh")]
        if let Some(z) = &self.zenoh {
            z.status(_s);
        }
    }

    fn summary(&self, _s: &serde_json::Value) {
        #[cfg(feature = "zenoh")]
        if let Some(z) = &self.zenoh {
            z.summary(_s);
        }
    }
}

fn status_line(s: &Status) -> String {
    let faults: Vec<String> = s.faults.iter().map(|f| format!("{}x{}", f.label(), f.count)).collect();
    let unit = if s.task_space { "mm" } else { "mrad" };
    let (what, wake) = s.pacing_wake();
    format!(
        "puma-monitor: t={:6.1}s  task error {:8.3} {unit}  {what} p50/p99/max {:.0}/{:.0}/{:.0} us  misses {}  lost {}  {}  faults [{}]",
        s.elapsed_s,
        s.error.unwrap_or(f64::NAN) * 1e3,
        wake.p50,
        wake.p99,
        wake.max,
        s.deadline_misses,
        s.lost,
        s.stalls,
        faults.join(" ")
    )
}

/// Where the joined rows go: trace.csv, the summary, and (downsampled) the dashboard and Zenoh.
struct Rows {
    csv: CsvStream,
    /// One tick in this many goes to trace.csv.
    record_every: u64,
    summariser: Summariser,
    outlet: Outlet,
    view: LiveView,
    every: u64,
    task_space: bool,
    points: u64,
}

impl Rows {
    fn push(&mut self, j: &monitor::Joined) -> Result<()> {
        if recorded(j.telemetry.state_seq, j.telemetry.cycle, self.record_every) {
            self.csv.push(&j.row).context("writing trace.csv")?;
        }
        self.summariser.push(&j.row);
        if j.telemetry.cycle.is_multiple_of(self.every) {
            let p = point_of(j, self.task_space);
            self.points += 1;
            self.outlet.point(&p);
            self.view.point(p);
        }
        Ok(())
    }
}

/// Writes the newest learned state to disk on a thread of its own; an offer made while a write
/// is under way replaces the one waiting.
struct SnapshotWriter {
    newest: std::sync::Arc<(std::sync::Mutex<Option<afc::Snapshot>>, std::sync::Condvar)>,
    done: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl SnapshotWriter {
    fn start(path: PathBuf) -> Self {
        let newest =
            std::sync::Arc::new((std::sync::Mutex::new(None::<afc::Snapshot>), std::sync::Condvar::new()));
        let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (n, d) = (newest.clone(), done.clone());
        let thread = std::thread::Builder::new()
            .name("snapshot".into())
            .spawn(move || {
                loop {
                    let next = {
                        let (lock, ready) = &*n;
                        let mut slot = lock.lock().unwrap_or_else(|p| p.into_inner());
                        while slot.is_none() && !d.load(std::sync::atomic::Ordering::SeqCst) {
                            slot = ready.wait(slot).unwrap_or_else(|p| p.into_inner());
                        }
                        slot.take()
                    };
                    match next {
                        Some(s) => {
                            if let Err(e) = snapshot::write_atomically(&path, &s) {
                                eprintln!("puma-monitor: writing {}: {e}", path.display());
                            }
                        }
                        None => return,
                    }
                }
            })
            .ok();
        Self { newest, done, thread }
    }

    fn offer(&self, s: afc::Snapshot) {
        let (lock, ready) = &*self.newest;
        *lock.lock().unwrap_or_else(|p| p.into_inner()) = Some(s);
        ready.notify_one();
    }

    /// Writes what is waiting, then stops the thread.
    fn finish(mut self) {
        self.done.store(true, std::sync::atomic::Ordering::SeqCst);
        self.newest.1.notify_one();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// CPU time this process has used, user and system, all threads (s).
fn cpu_seconds() -> Option<f64> {
    let mut usage = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: getrusage writes the struct it is given.
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, usage.as_mut_ptr()) } != 0 {
        return None;
    }
    // SAFETY: initialised by the successful call.
    let u = unsafe { usage.assume_init() };
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    Some(s(u.ru_utime) + s(u.ru_stime))
}

/// Gives the heap's free pages back to the OS. The recorder's live memory is fixed, but the MCAP
/// writer frees and allocates a chunk's worth of buffers per chunk, and glibc keeps what was
/// freed: without this, the resident size creeps up by megabytes over an hour.
fn trim_heap() {
    // SAFETY: malloc_trim only walks the allocator's own free lists.
    unsafe {
        libc::malloc_trim(0);
    }
}

/// Whether the tick of state `seq` is recorded (telemetry that answered no state goes by its
/// `cycle`).
fn recorded(seq: u64, cycle: u64, every: u64) -> bool {
    if seq == u64::MAX { cycle.is_multiple_of(every) } else { seq.is_multiple_of(every) }
}

/// run.mcap, split into numbered files of about `split_bytes`.
struct McapFiles {
    out: PathBuf,
    scenario: String,
    namespace: String,
    split_bytes: u64,
    sink: Option<McapSink>,
    files: Vec<String>,
}

impl McapFiles {
    fn create(out: &Path, scenario: &str, namespace: &str, split_mb: u64) -> Result<Self> {
        // An earlier run's continuation files in the same folder are not this run's.
        for k in 1.. {
            if std::fs::remove_file(out.join(format!("run.{k}.mcap"))).is_err() {
                break;
            }
        }
        let mut files = Self {
            out: out.to_path_buf(),
            scenario: scenario.to_owned(),
            namespace: namespace.to_owned(),
            split_bytes: split_mb.saturating_mul(1 << 20),
            sink: None,
            files: Vec::new(),
        };
        files.open_next()?;
        Ok(files)
    }

    fn open_next(&mut self) -> Result<()> {
        let name = match self.files.len() {
            0 => "run.mcap".to_owned(),
            k => format!("run.{k}.mcap"),
        };
        let path = self.out.join(&name);
        self.sink = Some(
            McapSink::create(&path, &self.scenario, &self.namespace)
                .with_context(|| format!("creating {}", path.display()))?,
        );
        self.files.push(name);
        Ok(())
    }

    fn sink(&mut self) -> &mut McapSink {
        self.sink.as_mut().expect("a file is open until finish")
    }

    /// Closes the current file and opens the next once it has reached the split size (its
    /// size on disk lags by at most a chunk, about 1 MB).
    fn rotate_if_full(&mut self) -> Result<()> {
        let current = self.out.join(self.files.last().expect("a file"));
        if std::fs::metadata(&current).map(|m| m.len()).unwrap_or(0) >= self.split_bytes {
            self.finish_current()?;
            self.open_next()?;
        }
        Ok(())
    }

    fn finish_current(&mut self) -> Result<()> {
        if let Some(sink) = self.sink.take() {
            let name = self.files.last().expect("a file");
            sink.finish().with_context(|| format!("writing {}", self.out.join(name).display()))?;
        }
        Ok(())
    }

    /// Finishes the last file; the files and their total size.
    fn finish(mut self) -> Result<(Vec<String>, u64)> {
        self.finish_current()?;
        let bytes =
            self.files.iter().map(|f| std::fs::metadata(self.out.join(f)).map_or(0, |m| m.len())).sum();
        Ok((self.files, bytes))
    }
}

/// The latency histograms, as `*.hgrm` in HdrHistogram's percentile format.
fn write_histograms(out: &Path, rec: &Recorder) -> Result<()> {
    for (name, h) in [
        ("controller_wake_latency", &rec.wake),
        ("controller_state_to_wake", &rec.state_wake),
        ("controller_drain", &rec.drain),
        ("controller_compute", &rec.compute),
        ("controller_publish", &rec.publish),
        ("controller_state_age", &rec.state_age),
        ("plant_tick_latency", &rec.tick),
        ("sensor_to_actuator", &rec.sensor_to_actuator),
    ] {
        let path = out.join(format!("{name}.hgrm"));
        safefile::write(&path, hgrm::percentile_distribution(h))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// What a run ended with, for its summary.
struct RunEnd<'a> {
    scenario: &'a str,
    period_s: f64,
    duration_s: f64,
    rec: &'a Recorder,
    tracking: &'a record::Summary,
    trace_rows: u64,
    recording: Recording,
    telemetry_points: u64,
    receive_queue_peak: usize,
    monitor_kb: ResidentKb,
    steal: Option<&'a realtime::steal::StealClock>,
    stalls: Stalls,
}

/// The summary of a run: the monitor's own figures, with the plant's and the controller's
/// reports merged in (a missing report leaves its counters null).
fn summary_of(cli: &Cli, out: &Path, end: &RunEnd) -> TrioSummary {
    let plant: Option<PlantReport> = read_report(&out.join("plant.json"));
    let ctrl: Option<ControllerReport> = read_report(&out.join("controller.json"));
    let (rec, stalls, steal) = (end.rec, &end.stalls, end.steal);
    let last = rec.last_telemetry().copied();
    let c = ctrl.as_ref().map(|c| c.report.link);
    let p = plant.as_ref().map(|p| p.report);
    let steal_per_cpu = steal.and_then(|c| c.per_cpu_ms());
    TrioSummary {
        scenario: end.scenario.to_owned(),
        mode: cli.mode.clone(),
        namespace: cli.ns.clone(),
        duration_s: end.duration_s,
        rt_options: RtOptions {
            plant: plant.as_ref().map(|p| p.rt_options.clone()),
            controller: ctrl.as_ref().map(|c| c.rt_options.clone()),
        },
        controller: ControllerSection {
            cycles: c.map_or(rec.telemetry_gaps.received, |c| c.cycles),
            deadline_misses: c.map(|c| c.deadline_misses).or(last.map(|t| t.late_cycles)),
            skipped_periods: c.map(|c| c.skipped_periods).or(last.map(|t| t.skipped_periods)),
            stale_state_cycles: c.map(|c| c.stale_state_cycles),
            rejected_states: c.map(|c| c.rejected_states),
            plant_lost_events: c.map(|c| c.plant_lost_events),
            late_wakeups: c.map_or(stalls.controller_late_wakeups, |c| c.late_wakeups),
            offset_us: ctrl.as_ref().map(|c| c.offset_us),
            wake: ctrl.as_ref().map(|c| c.wake),
            wake_latency_us: hgrm::percentiles(&rec.wake),
            woken_by_state: rec.woken_by_state,
            state_to_wake_us: hgrm::percentiles(&rec.state_wake),
            drain_us: hgrm::percentiles(&rec.drain),
            compute_us: hgrm::percentiles(&rec.compute),
            publish_us: hgrm::percentiles(&rec.publish),
            state_age_us: hgrm::percentiles(&rec.state_age),
        },
        plant: PlantSection {
            ticks: p.map_or(rec.state_gaps.received, |p| p.ticks),
            stale_command_ticks: p.map(|p| p.stale_command_ticks),
            rejected_commands: p.map(|p| p.rejected_commands),
            skipped_periods: p.map(|p| p.skipped_periods),
            late_commands: p.map(|p| p.late_commands),
            brakes_for_lost_commands: p.map(|p| p.command_lost_events),
            late_wakeups: p.map_or(stalls.plant_late_wakeups, |p| p.late_wakeups),
            tick_latency_us: hgrm::percentiles(&rec.tick),
        },
        latency: Latency { sensor_to_actuator_us: hgrm::percentiles(&rec.sensor_to_actuator) },
        stalls: record::summary::Stalls {
            steal_ms: stalls.steal_ms,
            steal_ms_per_cpu: steal_per_cpu,
            steal_resolution_ms: steal.map(|c| c.resolution_ms()),
            plant_late_wakeups: p.map_or(stalls.plant_late_wakeups, |p| p.late_wakeups),
            controller_late_wakeups: c.map_or(stalls.controller_late_wakeups, |c| c.late_wakeups),
            plant_skipped_periods: p.map(|p| p.skipped_periods),
            controller_skipped_periods: c.map(|c| c.skipped_periods),
            // The longest gaps the loops rode out: periods the plant ran without a fresh command
            // (its grace window must be longer), and the controller's longest time without a
            // fresh state (its state timeout must be longer).
            plant_longest_command_gap_ms: p.map(|p| p.longest_command_gap as f64 * end.period_s * 1e3),
            controller_longest_state_gap_ms: c.map(|c| c.longest_silence_ns as f64 * 1e-6),
        },
        monitor: MonitorSection {
            samples: rec.samples(),
            lost_samples: rec.lost(),
            channels: Channels {
                state: rec.state_gaps.count(),
                command: rec.command_gaps.count(),
                telemetry: rec.telemetry_gaps.count(),
            },
            trace_rows: end.trace_rows,
            recording: end.recording.clone(),
            telemetry_points: end.telemetry_points,
            telemetry_rate_hz: cli.telemetry_rate,
            plant_restarts: rec.plant_restarts(),
            receive_queue_peak: end.receive_queue_peak,
            resident_kb: end.monitor_kb,
            cpu_s: cpu_seconds(),
            zenoh: zenoh_asked(cli),
        },
        memory_kb: Memory {
            plant: plant.as_ref().map(|p| p.resident_kb),
            controller: ctrl.as_ref().map(|c| c.resident_kb),
            monitor: end.monitor_kb,
        },
        tracking: end.tracking.clone(),
        faults: rec.faults(),
        estop: rec.estop_records().to_vec(),
        supervision: None,
    }
}

/// The two lines a run ends with, on the terminal and the dashboard.
fn final_lines(
    rec: &Recorder,
    tracking: &record::Summary,
    summary: &TrioSummary,
    stalls: &Stalls,
) -> [String; 2] {
    let wake = hgrm::percentiles(&rec.wake);
    let e = tracking.task_error_m.as_ref();
    [
        format!(
            "puma-monitor: final: {} cycles, task error rms {:.3} mm, last 2 s max {:.4} mm",
            rec.telemetry_gaps.received,
            e.map_or(f64::NAN, |e| e.rms * 1e3),
            e.map_or(f64::NAN, |e| e.steady_max * 1e3)
        ),
        format!(
            "puma-monitor: final: wake-up p50/p99/max {:.0}/{:.0}/{:.0} us, deadline misses {}, lost samples {}, {}{}, faults {}",
            wake.p50,
            wake.p99,
            wake.max,
            summary.controller.deadline_misses.map_or("null".to_owned(), |d| d.to_string()),
            rec.lost(),
            stalls,
            match hgrm::percentiles(&rec.state_wake) {
                w if w.count > 0 => format!(
                    ", {} cycles woken by the state: state to wake-up p50/p99/max {:.0}/{:.0}/{:.0} us",
                    w.count, w.p50, w.p99, w.max
                ),
                _ => String::new(),
            },
            rec.faults().iter().map(|f| format!("{}x{}", f.label(), f.count)).collect::<Vec<_>>().join(" ")
        ),
    ]
}

/// Hands a batch's samples to the recorder, and those recorded to the MCAP file.
fn take_batch(batch: &[Sample], rec: &mut Recorder, mcap: &mut McapFiles, record_every: u64) -> Result<()> {
    for sample in batch {
        match sample {
            Sample::State(s) => {
                rec.state(s);
                if recorded(s.seq, s.seq, record_every) {
                    mcap.sink().state(s).context("writing run.mcap")?;
                }
            }
            Sample::Command(c) => {
                rec.command(c);
                if recorded(c.state_seq, c.seq, record_every) {
                    mcap.sink().command(c).context("writing run.mcap")?;
                }
            }
            Sample::Telemetry(t) => {
                rec.telemetry(t);
                if recorded(t.state_seq, t.cycle, record_every) {
                    mcap.sink().telemetry(t).context("writing run.mcap")?;
                }
            }
            // Every one, whatever the recording's rate.
            Sample::Estop(r) => {
                rec.estop_request(r);
                mcap.sink().estop(r).context("writing run.mcap")?;
            }
            Sample::EstopAck(a) => {
                rec.estop_ack(a);
                mcap.sink().estop_ack(a).context("writing run.mcap")?;
            }
        }
    }
    Ok(())
}

/// One frame of the dashboard: its keys (freeze; `e` and `R` engage and release the plant's
/// e-stop; `q` asks the run to stop, once: through run.sh's stop file when there is one, else
/// as a termination signal would), then the drawing under `header`.
fn dashboard_frame(
    d: &mut Dashboard,
    cli: &Cli,
    view: &mut LiveView,
    stop_asked: &mut bool,
    mut estop: Option<&mut wire::estop::Sender>,
    mut header: Header,
) -> std::io::Result<()> {
    for key in d.keys().unwrap_or_default() {
        match key {
            Key::Freeze => view.toggle_freeze(),
            Key::Estop | Key::Release => {
                let action =
                    if key == Key::Estop { wire::EstopAction::Engage } else { wire::EstopAction::Release };
                // The plant's answer and its states show what came of it (the header's E-STOP).
                match estop.as_deref_mut().map(|s| s.send(action)) {
                    Some(Ok(_)) => {}
                    Some(Err(e)) => eprintln!("puma-monitor: e-stop {}: {e}", action.name()),
                    None => eprintln!("puma-monitor: e-stop {}: no sender (see above)", action.name()),
                }
            }
            Key::Quit if !*stop_asked => {
                *stop_asked = true;
                match &cli.stop_file {
                    Some(f) => {
                        if let Err(e) = safefile::write(f, "q pressed on the dashboard\n") {
                            eprintln!("puma-monitor: writing {}: {e}", f.display());
                        }
                    }
                    None => signals::request_termination(),
                }
            }
            Key::Quit => {}
        }
    }
    if *stop_asked {
        header.source.push_str("  (stopping)");
    }
    d.draw(view, &header)
}

/// Creates the output folder, and removes what an earlier run left that could be taken for
/// this one's: its reports (unless --keep-reports), a stop request.
fn prepare_out(cli: &Cli, out: &Path) -> Result<()> {
    safefile::out_dir(out).context("the output folder")?;
    if !cli.keep_reports {
        for name in ["plant.json", "controller.json", "summary.json", snapshot::FILE_NAME] {
            let _ = std::fs::remove_file(out.join(name));
        }
    }
    if let Some(f) = &cli.stop_file {
        let _ = std::fs::remove_file(f);
    }
    Ok(())
}

fn record_run(cli: &Cli, out: &Path) -> Result<()> {
    let mut overrides = cli.set.clone();
    if let Some(r) = &cli.reading {
        overrides.push(format!("controller.reading={r}"));
    }
    let scenario = Scenario::<DriveView>::load(&cli.scenario, &overrides)?;
    let law = scenario.controller.law;
    let task_space = law.is_task_space();
    prepare_out(cli, out)?;
    // About 480 B a sample: 16 MB of backlog at most in real time (a stall of 10 s at 1 kHz),
    // 256 MB in lockstep, which outruns the recorder (see monitor::receiver).
    let max_queued = if cli.mode == "lockstep" { 1 << 19 } else { 1 << 15 };
    let mut receiver = Receiver::spawn(&cli.ns, max_queued)?;
    let trace_path = out.join("trace.csv");
    let csv = CsvStream::create(&trace_path, task_space)
        .with_context(|| format!("creating {}", trace_path.display()))?;
    let record_every = cli.record_every.unwrap_or(if cli.mode == "lockstep" { 1 } else { 5 });
    anyhow::ensure!(record_every >= 1, "--record-every 0: expected 1 (full rate) or more");
    anyhow::ensure!(cli.mcap_split_mb >= 1, "--mcap-split-mb 0: expected 1 MB or more");
    let mut mcap = McapFiles::create(out, &scenario.name, &cli.ns, cli.mcap_split_mb)?;
    let outlet = Outlet::open(cli)?;
    let mut dashboard = open_dashboard(cli);
    realtime::ready("puma-monitor");

    let period_s = scenario.controller.period_s;
    let mut rec = Recorder::new(scenario.branch, task_space, (period_s * 1e9).round() as u64);
    let summariser = Summariser::new(&scenario);
    let every = ((1.0 / (cli.telemetry_rate * period_s)).round() as u64).max(1);
    let view = LiveView::default();
    let effort_unit = match scenario.plant.actuation {
        Actuation::Voltage => "V",
        Actuation::Torque => "N m",
    };
    // The hypervisor's steal time over the run: what the machine, not the loop, cost.
    let steal = realtime::steal::StealClock::start();
    let stalls_of = |rec: &Recorder| Stalls {
        steal_ms: steal.as_ref().and_then(|c| c.per_cpu_ms()).map(|v| v.iter().sum()),
        plant_late_wakeups: rec.plant_late_ticks,
        controller_late_wakeups: rec.controller_late_cycles,
    };
    let status_of = |rec: &Recorder, elapsed_s: f64| Status {
        scenario: scenario.name.clone(),
        namespace: cli.ns.clone(),
        elapsed_s,
        task_space,
        effort_unit: effort_unit.into(),
        effort_limit: scenario.plant.effort_limit(),
        samples: rec.samples(),
        lost: rec.lost(),
        rows: rec.rows(),
        wake_us: hgrm::percentiles(&rec.wake),
        state_wake_us: hgrm::percentiles(&rec.state_wake),
        deadline_misses: rec.last_telemetry().map_or(0, |t| t.late_cycles),
        error: rec.latest_error(),
        faults: rec.faults(),
        stalls: stalls_of(rec),
    };
    let header = |elapsed_s: f64, rec: &Recorder| Header {
        source: format!("namespace {}", cli.ns),
        elapsed_s,
        estop: Some(rec.estop_engaged()),
    };
    // The dashboard's e-stop keys send through a sender of its own, opened with the dashboard.
    let mut estop_sender = match &dashboard {
        Some(_) => match wire::estop::Sender::open(&cli.ns, wire::EstopSource::Dashboard) {
            Ok(s) => Some(s),
            Err(e) => {
                eprintln!("puma-monitor: the dashboard cannot send an e-stop: {e}");
                None
            }
        },
        None => None,
    };
    // The snapshot is fsync'ed (a restarted controller must find a whole file), which can take
    // tens of milliseconds here: long enough for a lockstep run to overflow the subscribers'
    // buffers. A thread of its own writes it.
    let snapshots = SnapshotWriter::start(out.join(snapshot::FILE_NAME));
    let save_snapshot = |rec: &Recorder| {
        if let Some(t) = rec.last_telemetry() {
            snapshots.offer(snapshot_of(law, t));
        }
    };
    let started = Instant::now();
    let mut next_status = started + Duration::from_secs(1);
    let frame_every = Duration::from_millis(66);
    let mut next_frame = started;
    let mut rss_start_kb = None;
    let mut stop_asked = false;
    let mut rows = Rows { csv, record_every, summariser, outlet, view, every, task_space, points: 0 };
    // The scenario, the unit and the limits are known before the first sample.
    rows.view.status(status_of(&rec, 0.0));
    let mut stopping = false;
    loop {
        if signals::termination_requested() && !stopping {
            // Drain what the loops published up to now, then end.
            receiver.stop();
            stopping = true;
        }
        // Batches for up to 20 ms, then the once-a-second and per-frame work.
        let until = Instant::now() + Duration::from_millis(20);
        let mut ended = false;
        let mut wait = Duration::from_millis(1);
        while Instant::now() < until {
            match receiver.next(wait) {
                Next::Batch(batch) => {
                    take_batch(&batch, &mut rec, &mut mcap, record_every)?;
                    wait = Duration::ZERO;
                }
                Next::Nothing => break,
                Next::Ended => {
                    ended = true;
                    break;
                }
            }
            rec.drain_rows(false, |j| rows.push(j))?;
        }
        rec.drain_rows(ended, |j| rows.push(j))?;
        if ended {
            break;
        }
        mcap.rotate_if_full()?;
        if rss_start_kb.is_none() && rec.samples() > 0 {
            rss_start_kb = realtime::memory::resident_kb();
        }
        let now = Instant::now();
        if now >= next_status {
            next_status += Duration::from_secs(1);
            save_snapshot(&rec);
            trim_heap();
            let status = status_of(&rec, started.elapsed().as_secs_f64());
            rows.outlet.status(&status);
            if !cli.quiet && (dashboard.is_none() || cli.stop_file.is_some()) {
                // Under run.sh the log keeps the status lines even while the dashboard shows.
                eprintln!("{}", status_line(&status));
            }
            rows.view.status(status);
        }
        if let Some(d) = dashboard.as_mut()
            && now >= next_frame
        {
            next_frame = now + frame_every;
            let h = header(started.elapsed().as_secs_f64(), &rec);
            if let Err(e) = dashboard_frame(d, cli, &mut rows.view, &mut stop_asked, estop_sender.as_mut(), h)
            {
                eprintln!("puma-monitor: the dashboard failed ({e}); status lines from now on");
                dashboard = None;
            }
        }
    }
    let Rows { csv, summariser, outlet, points, .. } = rows;
    trim_heap();
    let rss_end_kb = realtime::memory::resident_kb();
    save_snapshot(&rec);
    snapshots.finish();
    let trace_rows = csv.rows();
    csv.finish().with_context(|| format!("writing {}", trace_path.display()))?;
    let (mcap_files, mcap_bytes) = mcap.finish()?;
    let trace_bytes = std::fs::metadata(&trace_path).map_or(0, |m| m.len());

    let theta_final = rec.last_telemetry().map_or([[0.0; 9]; 3], |t| t.theta);
    let duration_s = summariser.simulated_s();
    let tracking = summariser.summary(theta_final, None, duration_s, started.elapsed().as_secs_f64());
    write_histograms(out, &rec)?;
    let end = RunEnd {
        scenario: &scenario.name,
        period_s,
        duration_s,
        rec: &rec,
        tracking: &tracking,
        trace_rows,
        recording: Recording {
            every: record_every,
            mcap_files,
            mcap_bytes,
            mcap_split_mb: cli.mcap_split_mb,
            trace_bytes,
        },
        telemetry_points: points,
        receive_queue_peak: receiver.peak_queued,
        monitor_kb: ResidentKb { start: rss_start_kb, end: rss_end_kb },
        steal: steal.as_ref(),
        stalls: stalls_of(&rec),
    };
    let summary = summary_of(cli, out, &end);
    let path = out.join("summary.json");
    summary.write(&path).with_context(|| format!("writing {}", path.display()))?;
    outlet.summary(&serde_json::to_value(&summary)?);
    let final_lines = final_lines(&rec, &tracking, &summary, &end.stalls);
    if let Some(d) = dashboard {
        d.close(&final_lines);
    }
    if !cli.quiet {
        for l in &final_lines {
            eprintln!("{l}");
        }
        eprintln!("puma-monitor: {} samples, {} lost; wrote {}", rec.samples(), rec.lost(), out.display());
    }
    Ok(())
}
