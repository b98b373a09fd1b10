//! Why the trio was late (`puma-monitor --why`): each late event the wire shows gets a cause.
//!
//! - A controller cycle that woke late (the threshold after its deadline, or, woken by its
//!   state, after the state was published), or published its command a whole period after its
//!   deadline: its own compute where its telemetry says so ([`lateness::trio::own_compute`]),
//!   else classified from the controller CPU's events.
//! - A controller cycle without a fresh state: the plant's, with the plant's own cause, where a
//!   late plant tick explains it ([`lateness::trio::peer_of`]).
//! - A plant tick that woke the threshold late: classified from the plant CPU's events.
//! - A command the plant's latch found late (`LATE_COMMAND`): the controller's, with the
//!   controller's own cause, where a late controller cycle explains it
//!   ([`lateness::trio::commander_of`]).
//!
//! The threshold is 100 us by default ([`THRESHOLD_NS`]), as `puma-bench why`'s: lateness
//! well inside a period, which a loaded machine shows long before it misses a deadline.
//!
//! The kernel's events come from the flight recorder ([`lateness::recorder::Flight`], root
//! only), read by a thread of its own off the controller's CPU, and only when a late event
//! waits: the loops' path does not change. Without the recorder (not root, no tracefs) the
//! telemetry's causes are still told, and the rest is `not_recorded`, said in the summary.

use lateness::trio::{ControllerLate, CycleTimes, LateEvent, Lateness, Loop, PlantLate, What};
use lateness::{Attribution, Cause, Late};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use wire::{StateV1, TelemetryV2};

/// A wake-up this late or later is a late event, by default.
pub const THRESHOLD_NS: u64 = 100_000;
/// A plant tick this late or later is kept as the peer's evidence for a stale controller cycle
/// (the controller waits 200 us after the tick by default): classified, but counted only from
/// the threshold.
const PEER_EVIDENCE_NS: u64 = 100_000;
/// The reader's nice value.
const READER_NICE: i32 = -10;
/// How often the reader looks for late events.
const READ_EVERY: Duration = Duration::from_millis(20);
/// The most events kept for `late_events.jsonl` (some 50 MB).
pub const MAX_EVENTS: usize = 100_000;
/// The least time between two reads of the recorder.
const MIN_READ_GAP: Duration = Duration::from_millis(100);
/// How long a stale cycle waits for the plant's late tick that explains it (its state comes
/// after the plant resumes).
const PEER_WAIT: Duration = Duration::from_millis(500);
/// The recorder's tracefs instance: this prefix and the monitor's process id.
const INSTANCE: &str = "puma-monitor-";

/// A late event on its way to the reader.
#[derive(Debug, Clone)]
struct Item {
    event: LateEvent,
    /// Its loop's late wake-up, to classify from the events (none: the cause is known).
    late: Option<(u64, u64)>,
    /// A plant tick kept as the peer's evidence only (less than a period late).
    evidence_only: bool,
}

/// The wire side: turns samples into late events and hands them to the reader thread.
pub struct Why {
    period_ns: u64,
    threshold_ns: u64,
    tx: Option<mpsc::Sender<Item>>,
    reader: Option<std::thread::JoinHandle<(Lateness, Vec<LateEvent>)>>,
    /// Each event as the reader classifies it, for run.mcap.
    found: mpsc::Receiver<LateEvent>,
    last: Option<TelemetryV2>,
    /// The last tick's epoch and deadline.
    last_tick: Option<(u64, u64)>,
    /// The latest states' sequence numbers and publication times, by sequence number modulo
    /// its length: when a state-woken cycle's wake-up was due.
    published: [(u64, u64); PUBLISHED],
}

/// How many states' publication times are kept.
const PUBLISHED: usize = 64;

impl Why {
    /// Starts the reader (and the recorder on the loops' CPUs, where it can) for the trio on
    /// namespace `ns`, counting wake-ups `threshold_ns` late or later.
    /// The recorder starts before this returns, so that it records from the trio's first
    /// tick (the monitor is ready before the loops start).
    pub fn start(ns: &str, period_ns: u64, threshold_ns: u64) -> Self {
        let (tx, rx) = mpsc::channel();
        let (found_tx, found) = mpsc::channel();
        let reader = Reader::new(ns, period_ns, found_tx);
        let reader = std::thread::Builder::new()
            .name("puma-why".into())
            .spawn(move || reader.run(rx))
            .map_err(|e| eprintln!("puma-monitor: --why: no reader thread ({e}); no causes"))
            .ok();
        Why {
            period_ns,
            threshold_ns,
            tx: reader.as_ref().map(|_| tx),
            reader,
            found,
            last: None,
            last_tick: None,
            published: [(u64::MAX, 0); PUBLISHED],
        }
    }

    fn send(&self, item: Item) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(item);
        }
    }

    /// The late events of a batch from the wire.
    pub fn batch(&mut self, batch: &[crate::receiver::Sample]) {
        for sample in batch {
            match sample {
                crate::receiver::Sample::State(s) => self.state(s),
                crate::receiver::Sample::Telemetry(t) => self.telemetry(t),
                _ => {}
            }
        }
    }

    /// A controller cycle: late wake-up, deadline miss or stale state, if it is one.
    pub fn telemetry(&mut self, t: &TelemetryV2) {
        let prev = self.last.replace(*t).filter(|p| p.cycle + 1 == t.cycle);
        if t.flags & wire::faults::SHUTDOWN != 0 {
            return;
        }
        // When the wake-up was due: the deadline (a timer's wake-up, or a state that did not
        // come), else the moment its state was published (woken by the state, before the
        // deadline; its sampling where the state was not seen).
        let published = &self.published;
        let due = |t: &TelemetryV2| match t.wake_ns < t.deadline_ns && t.state_seq != u64::MAX {
            true => match published[(t.state_seq % PUBLISHED as u64) as usize] {
                (seq, publish_ns) if seq == t.state_seq => publish_ns,
                _ => t.state_sampled_ns,
            }
            .min(t.wake_ns),
            false => t.deadline_ns,
        };
        let times =
            |t: &TelemetryV2| CycleTimes { due_ns: due(t), wake_ns: t.wake_ns, published_ns: t.published_ns };
        let this = times(t);
        let due_ns = this.due_ns;
        let woke_late = t.wake_ns >= due_ns + self.threshold_ns;
        let missed = t.published_ns > t.deadline_ns + self.period_ns;
        let stale = prev.is_some_and(|p| t.stale_state_cycles > p.stale_state_cycles);
        let (what, at_ns) = match (woke_late, missed, stale) {
            (true, _, _) => (What::WokeLate, t.wake_ns),
            (_, true, _) => (What::DeadlineMiss, t.published_ns),
            (_, _, true) => (What::StaleState, t.wake_ns),
            _ => return,
        };
        let known =
            lateness::trio::own_compute(what, prev.as_ref().map(times).as_ref(), &this, self.period_ns);
        let late_ns = match what {
            What::DeadlineMiss => t.published_ns - t.deadline_ns - self.period_ns,
            _ => t.wake_ns.saturating_sub(due_ns),
        };
        let late = match (&known, what) {
            (Some(_), _) | (None, What::StaleState | What::LateCommand) => None,
            (None, What::WokeLate) => Some((due_ns, t.wake_ns)),
            // A miss that its own compute does not explain: the wake-up was late, or the loop
            // was held while it ran; its CPU's events from the deadline to the publication.
            (None, What::DeadlineMiss) => Some((t.deadline_ns, t.published_ns)),
        };
        let cause = known.unwrap_or(Cause::NotRecorded);
        self.send(Item {
            event: LateEvent {
                who: Loop::Controller,
                what,
                cycle: t.cycle,
                due_ns: if what == What::DeadlineMiss { t.deadline_ns } else { due_ns },
                at_ns,
                attribution: attribution(cause, late_ns),
            },
            late,
            evidence_only: false,
        });
    }

    /// A plant tick: late, if it woke the threshold or more after it was due (its deadline, or,
    /// where the plant skipped the periods it missed, the first of them); kept as a peer's
    /// evidence only from [`PEER_EVIDENCE_NS`].
    pub fn state(&mut self, s: &StateV1) {
        self.published[(s.seq % PUBLISHED as u64) as usize] = (s.seq, s.publish_ns);
        if s.faults & wire::faults::SHUTDOWN != 0 || s.deadline_ns == 0 {
            return;
        }
        if s.faults & wire::faults::LATE_COMMAND != 0 {
            self.send(Item {
                event: LateEvent {
                    who: Loop::Plant,
                    what: What::LateCommand,
                    cycle: s.seq,
                    // The latch that found it, a period before this state.
                    due_ns: s.deadline_ns.saturating_sub(self.period_ns),
                    at_ns: s.sampled_ns,
                    attribution: attribution(Cause::NotRecorded, 0),
                },
                late: None,
                evidence_only: false,
            });
        }
        let last = self.last_tick.replace((s.tick_epoch_ns, s.deadline_ns));
        let due_ns = match last {
            Some((epoch, deadline))
                if epoch == s.tick_epoch_ns && s.deadline_ns > deadline + self.period_ns =>
            {
                deadline + self.period_ns
            }
            _ => s.deadline_ns,
        };
        let late_ns = s.sampled_ns.saturating_sub(due_ns);
        if late_ns < PEER_EVIDENCE_NS.min(self.threshold_ns) {
            return;
        }
        self.send(Item {
            event: LateEvent {
                who: Loop::Plant,
                what: What::WokeLate,
                cycle: s.seq,
                due_ns,
                at_ns: s.sampled_ns,
                attribution: attribution(Cause::NotRecorded, late_ns),
            },
            late: Some((due_ns, s.sampled_ns)),
            evidence_only: late_ns < self.threshold_ns,
        });
    }

    /// The events classified since the last call.
    pub fn found(&self) -> Vec<LateEvent> {
        self.found.try_iter().collect()
    }

    /// Ends the reader and returns what it found: the summary, every event in time order (at
    /// most [`MAX_EVENTS`]; the summary counts them all), and those not yet taken by
    /// [`Why::found`].
    pub fn finish(mut self) -> Option<(Lateness, Vec<LateEvent>, Vec<LateEvent>)> {
        drop(self.tx.take());
        let (summary, all) = self.reader.take()?.join().ok()?;
        Some((summary, all, self.found()))
    }
}

fn attribution(cause: Cause, late_ns: u64) -> Attribution {
    Attribution { cause, late_us: late_ns as f64 / 1e3, evidence: Vec::new(), events: 0, page_faults: 0 }
}

/// A loop's thread, found in `/proc`.
#[derive(Debug, Clone, Copy)]
struct Thread {
    pid: u32,
    cpu: u32,
}

/// The reader thread's state.
struct Reader {
    ns: String,
    period_ns: u64,
    flight: Option<lateness::recorder::Flight>,
    out: Lateness,
    threads: [Option<Thread>; 2],
    plant_late: Vec<PlantLate>,
    /// The controller's late cycles (woke late, missed), for the late commands.
    controller_late: Vec<ControllerLate>,
    /// Stale cycles and late commands waiting for their explanation, and since when.
    waiting: Vec<(Item, Instant)>,
    /// Late events waiting for a read of the recorder, and since when.
    unread: Vec<(Item, Instant)>,
    last_read: Option<Instant>,
    /// Every event so far.
    events: Vec<LateEvent>,
    found: mpsc::Sender<LateEvent>,
}

impl Reader {
    fn new(ns: &str, period_ns: u64, found: mpsc::Sender<LateEvent>) -> Self {
        lateness::recorder::remove_stale(INSTANCE);
        let cpus = loop_cpus();
        let name = format!("{INSTANCE}{}", std::process::id());
        let mut out = Lateness { started_ns: realtime::clock::monotonic_ns(), ..Lateness::default() };
        let flight = match lateness::recorder::Flight::start(&name, &cpus, 8192, 400_000_000) {
            Ok(f) => {
                out.recorded = true;
                out.missing_events = f.missing().iter().map(|s| s.to_string()).collect();
                Some(f)
            }
            Err(e) => {
                eprintln!("puma-monitor: --why: no flight recorder ({e}): the telemetry's causes only");
                out.not_recorded_because = Some(e.to_string());
                None
            }
        };
        Reader {
            ns: ns.to_owned(),
            period_ns,
            flight,
            out,
            threads: [None; 2],
            plant_late: Vec::new(),
            controller_late: Vec::new(),
            waiting: Vec::new(),
            unread: Vec::new(),
            last_read: None,
            events: Vec::new(),
            found,
        }
    }

    fn run(mut self, rx: mpsc::Receiver<Item>) -> (Lateness, Vec<LateEvent>) {
        // The reads are long system calls: keep them off the controller's CPU.
        if let Some(c) = realtime::RtOptions::CONTROLLER.cpu {
            realtime::options::keep_off(c);
        }
        // Ahead of a load at normal priority (stress-ng), so that its reads keep up with the
        // events; never above the loops.
        realtime::options::nice(READER_NICE);
        let mut ended = false;
        while !ended {
            std::thread::sleep(READ_EVERY);
            let mut batch = Vec::new();
            loop {
                match rx.try_recv() {
                    Ok(item) => batch.push(item),
                    Err(mpsc::TryRecvError::Empty) => break,
                    Err(mpsc::TryRecvError::Disconnected) => {
                        ended = true;
                        break;
                    }
                }
            }
            self.take(batch, ended);
        }
        self.events.sort_by_key(|e| e.at_ns);
        (self.out, self.events)
    }

    /// Looks for the loop threads that are not known or have gone, and records the page faults
    /// of those found. Called when a late event is to be classified (reads are at least
    /// [`MIN_READ_GAP`] apart, which bounds the scans of `/proc`), not before: a process looked
    /// at while it starts has not yet pinned its loop to its CPU, or raised it to its real-time
    /// priority.
    fn find_loops(&mut self) {
        let alive_now = |t: &Option<Thread>| t.is_some_and(|t| alive(t.pid));
        if self.threads.iter().all(alive_now) {
            return;
        }
        let before = self.threads;
        for who in [Loop::Controller, Loop::Plant] {
            if !alive_now(&self.threads[who as usize]) {
                self.threads[who as usize] = find_loop(&self.ns, who);
            }
        }
        let pid = |t: &Option<Thread>| t.map(|t| t.pid);
        if before.iter().map(pid).ne(self.threads.iter().map(pid)) {
            let pids: Vec<u32> = self.threads.iter().flatten().map(|t| t.pid).collect();
            if let Some(Err(e)) = self.flight.as_ref().map(|f| f.page_faults_of(&pids)) {
                eprintln!("puma-monitor: --why: the loops' page faults are not recorded ({e})");
            }
        }
    }

    /// Counts `e` and keeps it.
    fn add(&mut self, e: LateEvent) {
        if e.who == Loop::Controller && matches!(e.what, What::WokeLate | What::DeadlineMiss) {
            self.controller_late
                .push(ControllerLate { due_ns: e.due_ns, cause: e.attribution.cause.clone() });
        }
        let _ = self.found.send(e.clone());
        if self.events.len() < MAX_EVENTS {
            self.events.push(e.clone());
        }
        self.out.add(e);
    }

    /// Takes a batch: reads the recorder where a counted late event waits for its events (at
    /// most every [`MIN_READ_GAP`]: a read holds the CPU it runs on), then explains the stale
    /// cycles by the plant's late ticks. A plant tick kept as evidence only never starts a read
    /// (the reads would make the plant late, and late again).
    fn take(&mut self, batch: Vec<Item>, ended: bool) {
        let now = Instant::now();
        for item in batch {
            match item.late {
                Some(_) => self.unread.push((item, now)),
                None => self.waiting.push((item, now)),
            }
        }
        let wanted = self.unread.iter().any(|(i, _)| !i.evidence_only)
            || self.waiting.iter().any(|(i, _)| matches!(i.event.what, What::StaleState | What::LateCommand));
        let may = ended || self.last_read.is_none_or(|t| t.elapsed() >= MIN_READ_GAP);
        if wanted && may && !self.unread.is_empty() {
            let mut items: Vec<Item> = std::mem::take(&mut self.unread).into_iter().map(|(i, _)| i).collect();
            self.classify(&mut items);
            self.last_read = Some(now);
            for item in items {
                if item.event.who == Loop::Plant {
                    self.plant_late.push(PlantLate {
                        due_ns: item.event.due_ns,
                        sampled_ns: item.event.at_ns,
                        cause: item.event.attribution.cause.clone(),
                    });
                }
                if !item.evidence_only {
                    self.add(item.event);
                }
            }
        }
        // Evidence nothing asked for.
        self.unread.retain(|(i, since)| !i.evidence_only || since.elapsed() < 2 * PEER_WAIT);
        let unread = |who: Loop| self.unread.iter().any(|(i, _)| i.event.who == who);
        let (unread_plant, unread_controller) = (unread(Loop::Plant), unread(Loop::Controller));
        let waiting = std::mem::take(&mut self.waiting);
        for (mut item, since) in waiting {
            let (explained, unread_peer) = match item.event.what {
                What::StaleState => (
                    lateness::trio::peer_of(item.event.at_ns, self.period_ns, &self.plant_late),
                    unread_plant,
                ),
                What::LateCommand => (
                    lateness::trio::commander_of(item.event.at_ns, self.period_ns, &self.controller_late),
                    unread_controller,
                ),
                _ => {
                    self.add(item.event);
                    continue;
                }
            };
            match explained {
                Some(cause) => {
                    item.event.attribution.cause = cause;
                    self.add(item.event);
                }
                None if !unread_peer && (ended || since.elapsed() >= PEER_WAIT)
                    || since.elapsed() >= 4 * PEER_WAIT =>
                {
                    // No late peer explains it: the sample was lost, or late on the way (or,
                    // for a command, the cycle was late by less than the threshold).
                    item.event.attribution.cause = Cause::Unexplained;
                    self.add(item.event);
                }
                None => self.waiting.push((item, since)),
            }
        }
        // The plant's ticks older than any stale cycle can still wait for.
        let horizon = realtime::clock::monotonic_ns().saturating_sub(2_000_000_000);
        self.plant_late.retain(|p| p.sampled_ns >= horizon);
        self.controller_late.retain(|c| c.due_ns >= horizon);
    }

    fn classify(&mut self, items: &mut [Item]) {
        self.find_loops();
        let Some(flight) = self.flight.as_mut() else { return };
        let now_ns = realtime::clock::monotonic_ns();
        let mut lates = Vec::with_capacity(items.len());
        let mut which = Vec::with_capacity(items.len());
        for (k, item) in items.iter().enumerate() {
            let thread = self.threads[item.event.who as usize].filter(|t| alive(t.pid));
            if let (Some(t), Some((due_ns, woke_ns))) = (thread, item.late) {
                lates.push(Late { cpu: t.cpu, pid: t.pid, due_ns, woke_ns });
                which.push(k);
            }
        }
        let keep = std::env::var_os(KEEP_TRACES).map(std::path::PathBuf::from);
        let result = flight.classify(&lates, now_ns, |k, lines, a| {
            let item = &mut items[which[k]];
            if let Some(dir) = &keep {
                keep_trace(dir, &item.event, &lates[k], lines);
            }
            item.event.attribution = a;
        });
        self.out.reads = flight.reads;
        self.out.lost_events = flight.lost_events;
        if let Err(e) = result {
            eprintln!(
                "puma-monitor: --why: reading the flight recorder failed ({e}); no more causes from it"
            );
            self.out.not_recorded_because = Some(e.to_string());
            self.flight = None;
        }
    }
}

/// Where each classified late event's trace goes (`<who>-<cycle>.trace`, the classifier's
/// fixture format), where this variable names a folder.
pub const KEEP_TRACES: &str = "PUMA_WHY_TRACES";

fn keep_trace(dir: &std::path::Path, e: &LateEvent, l: &Late, lines: &[&str]) {
    let text = lateness::fixture_text(l, lines);
    let path = dir.join(format!("{}-{}.trace", e.who.name(), e.cycle));
    if let Err(err) = safefile::out_dir(dir).and_then(|_| safefile::write(&path, text)) {
        eprintln!("puma-monitor: {KEEP_TRACES}: {}: {err}", path.display());
    }
}

/// The trio's loop CPUs (its default pinning), those online.
fn loop_cpus() -> Vec<usize> {
    let online: Vec<usize> = core_ids();
    let mut cpus: Vec<usize> = [realtime::RtOptions::PLANT.cpu, realtime::RtOptions::CONTROLLER.cpu]
        .into_iter()
        .flatten()
        .filter(|c| online.contains(c))
        .collect();
    cpus.dedup();
    if cpus.is_empty() { online } else { cpus }
}

fn core_ids() -> Vec<usize> {
    core_affinity::get_core_ids().unwrap_or_default().into_iter().map(|c| c.id).collect()
}

fn alive(pid: u32) -> bool {
    std::path::Path::new("/proc").join(pid.to_string()).exists()
}

/// The loop thread of `who` on namespace `ns`: the process of that name whose command line
/// names the namespace, and in it the thread of the highest real-time priority (the main thread
/// among equals: without real time, the main thread); its CPU
/// is the one it is pinned to, else the one it last ran on.
fn find_loop(ns: &str, who: Loop) -> Option<Thread> {
    let names: &[&str] = match who {
        Loop::Controller => &["puma-controller"],
        Loop::Plant => &["puma-plant", "plant_bridge"],
    };
    let proc = std::fs::read_dir("/proc").ok()?;
    for e in proc.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|p| p.parse::<u32>().ok()) else { continue };
        let comm = std::fs::read_to_string(e.path().join("comm")).unwrap_or_default();
        if !names.contains(&comm.trim()) {
            continue;
        }
        let cmdline = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
        let mut args = cmdline.split(|b| *b == 0);
        if !args.any(|a| a == b"--ns") || args.next() != Some(ns.as_bytes()) {
            continue;
        }
        let tasks = std::fs::read_dir(e.path().join("task")).ok()?;
        // (rt priority, is the main thread): the loop has the highest, the main thread first.
        let mut best: Option<((u32, bool), Thread)> = None;
        for t in tasks.flatten() {
            let Some(tid) = t.file_name().to_str().and_then(|p| p.parse::<u32>().ok()) else { continue };
            let stat = std::fs::read_to_string(t.path().join("stat")).unwrap_or_default();
            // The fields after the name (which may hold spaces) start at its closing parenthesis,
            // with field 3 (state): processor is field 39, rt_priority 40.
            let fields: Vec<&str> =
                stat.rsplit_once(')').map_or(vec![], |(_, r)| r.split_whitespace().collect());
            let cpu = fields.get(36).and_then(|c| c.parse().ok());
            let rt_priority = fields.get(37).and_then(|p| p.parse().ok()).unwrap_or(0);
            let pinned = std::fs::read_to_string(t.path().join("status")).ok().and_then(|s| {
                s.lines()
                    .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
                    .and_then(|c| c.trim().parse().ok())
            });
            let rank = (rt_priority, tid == pid);
            if best.as_ref().is_none_or(|(r, _)| rank > *r) {
                best = Some((rank, Thread { pid: tid, cpu: pinned.or(cpu).unwrap_or(0) }));
            }
        }
        return best.map(|(_, t)| t);
    }
    None
}
