//! A recording session: [`Session::open`] the outputs and the receiver, [`Session::pump`] the
//! wire until it ends (with the once-a-second work and the dashboard's frames between
//! batches), then [`Session::finish`] into `summary.json`. `puma-monitor --out` is [`run`].

use crate::Endpoints;
use crate::Recorder;
use crate::live::{LiveView, Stalls, Status};
use crate::mcap_out::McapSink;
use crate::receiver::{Next, Receiver, Sample};
use crate::summary::{RunEnd, final_lines, trio_summary};
use crate::tui::{Dashboard, Header, Key};
use crate::{point_of, snapshot_of};
use anyhow::{Context, Result, bail, ensure};
use realtime::signals;
use record::csv::CsvStream;
use record::report::{ControllerReport, PlantReport, ResidentKb};
use record::summary::{Recording, RunMode, TrioSummary};
use record::{Summariser, hgrm, snapshot};
use scenario::{Actuation, DriveView, Scenario};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What a session records, and how: `puma-monitor`'s flags.
#[derive(Debug, Clone)]
pub struct Options {
    /// The scenario the trio runs (a built-in name or a file).
    pub scenario: String,
    /// Scenario overrides (`key=value`), as given to the controller.
    pub overrides: Vec<String>,
    /// The iceoryx2 namespace.
    pub ns: String,
    /// The output folder.
    pub out: PathBuf,
    /// How the trio is paced (sets the default recording rate and the receiver's queue).
    pub mode: RunMode,
    /// No status lines.
    pub quiet: bool,
    /// Keep the reports already in the output folder (a restarted monitor).
    pub keep_reports: bool,
    /// Show the dashboard (if there is a terminal).
    pub tui: bool,
    /// The dashboard's `q` creates this file instead of ending the monitor.
    pub stop_file: Option<PathBuf>,
    /// Zenoh telemetry, if any endpoint is named.
    pub zenoh: Endpoints,
    /// Rate of the downsampled telemetry (Hz).
    pub telemetry_rate_hz: f64,
    /// One tick in this many recorded; default 5 in real time, 1 in lockstep.
    pub record_every: Option<u64>,
    /// run.mcap's split size (MB).
    pub mcap_split_mb: u64,
    /// Find why each late event was late (the flight recorder, root only), counting wake-ups
    /// this late or later (ns).
    pub why: Option<u64>,
}

/// Records the run on `opts.ns` into `opts.out` until the wire ends or a termination is
/// requested, and writes its summary.
pub fn run(opts: Options) -> Result<TrioSummary> {
    let mut session = Session::open(opts)?;
    while session.pump()? {
        session.between_batches();
    }
    session.finish()
}

/// An open recording.
pub struct Session {
    opts: Options,
    scenario: Scenario<DriveView>,
    task_space: bool,
    receiver: Receiver,
    rec: Recorder,
    rows: Rows,
    mcap: McapFiles,
    trace_path: PathBuf,
    record_every: u64,
    dashboard: Option<Dashboard>,
    estop_sender: Option<wire::estop::Sender>,
    snapshots: SnapshotWriter,
    steal: Option<realtime::steal::StealClock>,
    why: Option<crate::why::Why>,
    started: Instant,
    next_status: Instant,
    next_frame: Instant,
    rss_start_kb: Option<u64>,
    stop_asked: bool,
    stopping: bool,
}

/// The dashboard's refresh period.
const FRAME_EVERY: Duration = Duration::from_millis(66);

impl Session {
    /// Loads the scenario, prepares the output folder, and opens the receiver, the recordings,
    /// the telemetry outlet and (if asked and there is a terminal) the dashboard.
    pub fn open(opts: Options) -> Result<Self> {
        if !(opts.telemetry_rate_hz.is_finite() && opts.telemetry_rate_hz > 0.0) {
            bail!("--telemetry-rate {}: expected a positive rate in Hz", opts.telemetry_rate_hz);
        }
        let lockstep = opts.mode == RunMode::Lockstep;
        let record_every = opts.record_every.unwrap_or(if lockstep { 1 } else { 5 });
        ensure!(record_every >= 1, "--record-every 0: expected 1 (full rate) or more");
        ensure!(opts.mcap_split_mb >= 1, "--mcap-split-mb 0: expected 1 MB or more");
        let scenario = Scenario::<DriveView>::load(&opts.scenario, &opts.overrides)?;
        let task_space = scenario.controller.law.is_task_space();
        prepare_out(&opts)?;
        // About 480 B a sample: 16 MB of backlog at most in real time (a stall of 10 s at 1 kHz),
        // 256 MB in lockstep, which outruns the recorder (see monitor::receiver).
        let receiver = Receiver::spawn(&opts.ns, if lockstep { 1 << 19 } else { 1 << 15 })?;
        let trace_path = opts.out.join(record::files::TRACE);
        let csv = CsvStream::create(&trace_path, task_space)
            .with_context(|| format!("creating {}", trace_path.display()))?;
        let mcap = McapFiles::create(&opts.out, &scenario.name, &opts.ns, opts.mcap_split_mb)?;
        let outlet = Outlet::open(&opts)?;
        let dashboard = open_dashboard(opts.tui);
        // The dashboard's e-stop keys send through a sender of its own, opened with it.
        let estop_sender = dashboard.as_ref().and_then(|_| {
            wire::estop::Sender::open(&opts.ns, wire::EstopSource::Dashboard)
                .map_err(|e| eprintln!("puma-monitor: the dashboard cannot send an e-stop: {e}"))
                .ok()
        });
        let period_s = scenario.controller.period_s;
        let rec = Recorder::new(scenario.branch, task_space, (period_s * 1e9).round() as u64);
        let every = ((1.0 / (opts.telemetry_rate_hz * period_s)).round() as u64).max(1);
        let rows = Rows {
            csv,
            record_every,
            summariser: Summariser::new(&scenario),
            outlet,
            view: LiveView::default(),
            every,
            task_space,
            points: 0,
        };
        // The snapshot is fsync'ed (a restarted controller must find a whole file), which can
        // take tens of milliseconds here: long enough for a lockstep run to overflow the
        // subscribers' buffers. A thread of its own writes it.
        let snapshots = SnapshotWriter::start(opts.out.join(snapshot::FILE_NAME));
        let why = opts.why.filter(|_| !lockstep).map(|threshold_ns| {
            crate::why::Why::start(&opts.ns, (period_s * 1e9).round() as u64, threshold_ns)
        });
        realtime::ready("puma-monitor");
        let started = Instant::now();
        let mut session = Self {
            opts,
            scenario,
            task_space,
            receiver,
            rec,
            rows,
            mcap,
            trace_path,
            record_every,
            dashboard,
            estop_sender,
            snapshots,
            // The hypervisor's steal time over the run: what the machine, not the loop, cost.
            steal: realtime::steal::StealClock::start(),
            why,
            started,
            next_status: started + Duration::from_secs(1),
            next_frame: started,
            rss_start_kb: None,
            stop_asked: false,
            stopping: false,
        };
        // The scenario, the unit and the limits are known before the first sample.
        let status = session.status(0.0);
        session.rows.view.status(status);
        Ok(session)
    }

    /// Takes what arrives for up to 20 ms, joining rows as they complete. `Ok(false)` once
    /// the wire has ended (every publisher gone, or, after a termination request, drained).
    pub fn pump(&mut self) -> Result<bool> {
        if signals::termination_requested() && !self.stopping {
            // Drain what the loops published up to now, then end.
            self.receiver.stop();
            self.stopping = true;
        }
        let until = Instant::now() + Duration::from_millis(20);
        let mut ended = false;
        let mut wait = Duration::from_millis(1);
        while Instant::now() < until {
            match self.receiver.next(wait) {
                Next::Batch(batch) => {
                    take_batch(&batch, &mut self.rec, &mut self.mcap, self.record_every)?;
                    if let Some(why) = self.why.as_mut() {
                        why.batch(&batch);
                    }
                    wait = Duration::ZERO;
                }
                Next::Nothing => break,
                Next::Ended => {
                    ended = true;
                    break;
                }
            }
            self.rec.drain_rows(false, |j| self.rows.push(j))?;
        }
        self.rec.drain_rows(ended, |j| self.rows.push(j))?;
        if !ended {
            self.mcap.rotate_if_full()?;
            if self.rss_start_kb.is_none() && self.rec.samples() > 0 {
                self.rss_start_kb = realtime::memory::resident_kb();
            }
        }
        Ok(!ended)
    }

    /// The work between batches: once a second the learned state's snapshot, the heap's
    /// trim and the status (line, dashboard, Zenoh); a dashboard frame every 66 ms.
    pub fn between_batches(&mut self) {
        let now = Instant::now();
        if now >= self.next_status {
            self.next_status += Duration::from_secs(1);
            self.each_second();
        }
        if self.dashboard.is_some() && now >= self.next_frame {
            self.next_frame = now + FRAME_EVERY;
            self.frame();
        }
    }

    fn each_second(&mut self) {
        if let Some(why) = &self.why {
            for e in why.found() {
                if let Err(err) = self.mcap.sink().late_event(&e) {
                    eprintln!("puma-monitor: writing a late event to run.mcap: {err}");
                }
            }
        }
        self.save_snapshot();
        trim_heap();
        let status = self.status(self.started.elapsed().as_secs_f64());
        self.rows.outlet.status(&status);
        if !self.opts.quiet && (self.dashboard.is_none() || self.opts.stop_file.is_some()) {
            // Under run.sh the log keeps the status lines even while the dashboard shows.
            eprintln!("{}", status_line(&status));
        }
        self.rows.view.status(status);
    }

    fn frame(&mut self) {
        let header = Header {
            source: format!("namespace {}", self.opts.ns),
            elapsed_s: self.started.elapsed().as_secs_f64(),
            estop: Some(self.rec.estop_engaged()),
        };
        let Some(d) = self.dashboard.as_mut() else { return };
        let keys = Keys { stop_file: self.opts.stop_file.as_deref(), estop: self.estop_sender.as_mut() };
        if let Err(e) = dashboard_frame(d, keys, &mut self.rows.view, &mut self.stop_asked, header) {
            eprintln!("puma-monitor: the dashboard failed ({e}); status lines from now on");
            self.dashboard = None;
        }
    }

    fn save_snapshot(&self) {
        if let Some(t) = self.rec.last_telemetry() {
            self.snapshots.offer(snapshot_of(self.scenario.controller.law, t));
        }
    }

    fn stalls(&self) -> Stalls {
        Stalls {
            steal_ms: self.steal.as_ref().and_then(|c| c.per_cpu_ms()).map(|v| v.iter().sum()),
            plant_late_wakeups: self.rec.plant_late_ticks,
            controller_late_wakeups: self.rec.controller_late_cycles,
        }
    }

    fn status(&self, elapsed_s: f64) -> Status {
        let rec = &self.rec;
        Status {
            scenario: self.scenario.name.clone(),
            namespace: self.opts.ns.clone(),
            elapsed_s,
            task_space: self.task_space,
            effort_unit: match self.scenario.plant.actuation {
                Actuation::Voltage => "V",
                Actuation::Torque => "N m",
            }
            .into(),
            effort_limit: self.scenario.plant.effort_limit(),
            samples: rec.samples(),
            lost: rec.lost(),
            rows: rec.rows(),
            wake_us: hgrm::percentiles(&rec.wake),
            state_wake_us: hgrm::percentiles(&rec.state_wake),
            deadline_misses: rec.last_telemetry().map_or(0, |t| t.late_cycles),
            error: rec.latest_error(),
            faults: rec.faults(),
            stalls: self.stalls(),
        }
    }

    /// Closes the recordings, writes the histograms and `summary.json` (with the plant's and
    /// the controller's reports, waited for up to 3 s), publishes it, and prints the last
    /// lines.
    pub fn finish(self) -> Result<TrioSummary> {
        trim_heap();
        let rss_end_kb = realtime::memory::resident_kb();
        self.save_snapshot();
        let Self {
            opts, scenario, receiver, rec, rows, mut mcap, trace_path, dashboard, snapshots, why, ..
        } = self;
        let lateness = match why.and_then(crate::why::Why::finish) {
            Some((summary, events, unsent)) => {
                write_late_events(&opts.out, &events)?;
                for e in &unsent {
                    mcap.sink().late_event(e).context("writing run.mcap")?;
                }
                Some(summary)
            }
            None => None,
        };
        snapshots.finish();
        let Rows { csv, summariser, outlet, points, .. } = rows;
        let trace_rows = csv.rows();
        csv.finish().with_context(|| format!("writing {}", trace_path.display()))?;
        let (mcap_files, mcap_bytes) = mcap.finish()?;
        let theta_final = rec.last_telemetry().map_or([[0.0; 9]; 3], |t| t.theta);
        let duration_s = summariser.simulated_s();
        let started = self.started;
        let steal = self.steal.as_ref();
        let end = RunEnd {
            scenario: scenario.name.clone(),
            mode: opts.mode,
            namespace: opts.ns.clone(),
            period_s: scenario.controller.period_s,
            duration_s,
            tracking: summariser.summary(theta_final, None, duration_s, started.elapsed().as_secs_f64()),
            trace_rows,
            recording: Recording {
                every: self.record_every,
                mcap_files,
                mcap_bytes,
                mcap_split_mb: opts.mcap_split_mb,
                trace_bytes: std::fs::metadata(&trace_path).map_or(0, |m| m.len()),
            },
            telemetry_points: points,
            telemetry_rate_hz: opts.telemetry_rate_hz,
            zenoh: opts.zenoh.any(),
            receive_queue_peak: receiver.peak_queued,
            monitor_kb: ResidentKb { start: self.rss_start_kb, end: rss_end_kb },
            cpu_s: cpu_seconds(),
            steal_ms_per_cpu: steal.and_then(|c| c.per_cpu_ms()),
            steal_resolution_ms: steal.map(|c| c.resolution_ms()),
            stalls: Stalls {
                steal_ms: steal.and_then(|c| c.per_cpu_ms()).map(|v| v.iter().sum()),
                plant_late_wakeups: rec.plant_late_ticks,
                controller_late_wakeups: rec.controller_late_cycles,
            },
        };
        write_histograms(&opts.out, &rec)?;
        let plant: Option<PlantReport> = read_report(&opts.out.join(record::files::PLANT_REPORT));
        let ctrl: Option<ControllerReport> = read_report(&opts.out.join(record::files::CONTROLLER_REPORT));
        let summary = TrioSummary { lateness, ..trio_summary(&rec, &end, plant.as_ref(), ctrl.as_ref()) };
        let path = opts.out.join(record::files::SUMMARY);
        summary.write(&path).with_context(|| format!("writing {}", path.display()))?;
        outlet.summary(&serde_json::to_value(&summary)?);
        let lines = final_lines(&rec, &summary, &end.stalls);
        if let Some(d) = dashboard {
            d.close(&lines);
        }
        if !opts.quiet {
            for l in &lines {
                eprintln!("{l}");
            }
            eprintln!(
                "puma-monitor: {} samples, {} lost; wrote {}",
                rec.samples(),
                rec.lost(),
                opts.out.display()
            );
        }
        Ok(summary)
    }
}

/// `late_events.jsonl`: every late event and its cause, a line each.
fn write_late_events(out: &Path, events: &[lateness::trio::LateEvent]) -> Result<()> {
    let mut text = String::new();
    for e in events {
        text += &serde_json::to_string(e)?;
        text.push('\n');
    }
    let path = out.join(record::files::LATE_EVENTS);
    safefile::write(&path, text).with_context(|| format!("writing {}", path.display()))
}

/// The status line printed once a second.
pub fn status_line(s: &Status) -> String {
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
pub fn open_dashboard(tui: bool) -> Option<Dashboard> {
    if !tui {
        return None;
    }
    Dashboard::open()
        .map_err(|e| eprintln!("puma-monitor: --tui: no terminal ({e}); printing status lines instead"))
        .ok()
}

/// Where the downsampled telemetry and the status go besides the dashboard.
struct Outlet {
    #[cfg(feature = "zenoh")]
    zenoh: Option<crate::remote::Publisher>,
}

impl Outlet {
    fn open(opts: &Options) -> Result<Self> {
        #[cfg(feature = "zenoh")]
        {
            let zenoh = match opts.zenoh.any() {
                false => None,
                true => Some(crate::remote::Publisher::open(&opts.ns, &opts.zenoh)?),
            };
            Ok(Self { zenoh })
        }
        #[cfg(not(feature = "zenoh"))]
        {
            if opts.zenoh.any() {
                bail!(
                    "--zenoh-listen/--zenoh-connect/--zenoh-config need the `zenoh` feature: cargo build -p monitor --features zenoh"
                );
            }
            Ok(Self {})
        }
    }

    fn point(&self, _p: &crate::live::TelemetryPoint) {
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
    fn push(&mut self, j: &crate::Joined) -> Result<()> {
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
            if std::fs::remove_file(out.join(record::files::mcap_part(k))).is_err() {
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
        let name = record::files::mcap_part(self.files.len());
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
        let path = out.join(record::files::histogram(name));
        safefile::write(&path, hgrm::percentile_distribution(h))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    // The wake-ups per CPU, bin by bin, for the benchmark's histograms.
    for (name, h) in [
        ("controller_wake_latency", &rec.wake),
        ("controller_state_to_wake", &rec.state_wake),
        ("plant_tick_latency", &rec.tick),
    ] {
        let path = out.join(record::files::counts(name));
        safefile::write(&path, hgrm::counts_per_us(h))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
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

/// What the dashboard's keys act on.
struct Keys<'a> {
    /// run.sh's stop file, if the monitor runs under it.
    stop_file: Option<&'a Path>,
    /// The e-stop sender, if it opened.
    estop: Option<&'a mut wire::estop::Sender>,
}

/// One frame of the dashboard: its keys (freeze; `e` and `R` engage and release the plant's
/// e-stop; `q` asks the run to stop, once: through run.sh's stop file when there is one, else
/// as a termination signal would), then the drawing under `header`.
fn dashboard_frame(
    d: &mut Dashboard,
    mut keys: Keys,
    view: &mut LiveView,
    stop_asked: &mut bool,
    mut header: Header,
) -> std::io::Result<()> {
    for key in d.keys().unwrap_or_default() {
        match key {
            Key::Freeze => view.toggle_freeze(),
            Key::Estop | Key::Release => {
                let action =
                    if key == Key::Estop { wire::EstopAction::Engage } else { wire::EstopAction::Release };
                // The plant's answer and its states show what came of it (the header's E-STOP).
                match keys.estop.as_deref_mut().map(|s| s.send(action)) {
                    Some(Ok(_)) => {}
                    Some(Err(e)) => eprintln!("puma-monitor: e-stop {}: {e}", action.name()),
                    None => eprintln!("puma-monitor: e-stop {}: no sender (see above)", action.name()),
                }
            }
            Key::Quit if !*stop_asked => {
                *stop_asked = true;
                match keys.stop_file {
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
fn prepare_out(opts: &Options) -> Result<()> {
    let out = &opts.out;
    safefile::out_dir(out).context("the output folder")?;
    if !opts.keep_reports {
        use record::files::{CONTROLLER_REPORT, PLANT_REPORT, SUMMARY};
        for name in [PLANT_REPORT, CONTROLLER_REPORT, SUMMARY, snapshot::FILE_NAME] {
            let _ = std::fs::remove_file(out.join(name));
        }
    }
    if let Some(f) = &opts.stop_file {
        let _ = std::fs::remove_file(f);
    }
    Ok(())
}
