//! `puma-bench why`: a 1 kHz timer loop with the controller's real-time settings, under the
//! flight recorder, and every late wake-up classified (`lateness::classify`) with its evidence.
//! It answers "why is this machine late" for the loop's own pattern, and, with an injection (a
//! SCHED_FIFO hog above the loop, loopback network load pinned to its CPU, network receive
//! softirqs steered to it), it proves the
//! attribution: the tests assert that the injected cause is the one named.
//!
//! The loop records each late wake-up in a fixed queue (no allocation on its path); the
//! reader, on another CPU, looks at the queue every 20 ms and, where a late wake-up waits,
//! drains the recorder and classifies the wake-ups from its events.

use anyhow::{Context, Result};
use lateness::recorder::Flight;
use lateness::{Attribution, Late};
use realtime::RtOptions;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A load to inject while the loop runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "inject")]
pub enum Inject {
    /// A thread on the loop's CPU at SCHED_FIFO `fifo` (above the loop's) that spins for
    /// `burst_ms` every `every_ms`.
    Hog {
        /// Its priority.
        fifo: i32,
        /// How long each burst spins (ms).
        burst_ms: f64,
        /// How often a burst starts (ms).
        every_ms: f64,
    },
    /// Two threads on the loop's CPU (not real time) streaming TCP to each other over loopback
    /// without pause: the network's receive softirq runs on that CPU.
    Loopback,
    /// UDP sent over loopback without pause from a thread off the loop's CPU, its receive path
    /// steered to the loop's CPU (Receive Packet Steering, `rps_cpus` of `lo`, restored after):
    /// the loop's CPU runs the packets' NET_RX softirq in softirq context, after the IPI that
    /// hands them over, and in `ksoftirqd` when they come faster than it keeps up.
    Softirq,
    /// The loop itself touches `mb` of memory new to it every 500 ms, after its wake-up (the
    /// memory unlocked, and given back before each touch): the page faults hold it past its
    /// next deadline.
    PageFaults {
        /// How much memory each touch faults in (MB).
        mb: usize,
    },
}

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct WhyOptions {
    /// The loop's CPU.
    pub cpu: usize,
    /// The loop's SCHED_FIFO priority.
    pub fifo: i32,
    /// How long (s).
    pub duration_s: f64,
    /// A wake-up this late or later is classified (us).
    pub threshold_us: f64,
    /// The injected load, if any.
    pub inject: Option<Inject>,
    /// Whether the flight recorder runs (off: the same loop without it, for its cost).
    pub record: bool,
    /// Where to keep each late wake-up's events as tracefs printed them (`cycle-N.trace`, the
    /// late wake-up in its first line): the classifier's test fixtures are such files.
    pub keep_traces: Option<std::path::PathBuf>,
}

impl WhyOptions {
    /// The controller's CPU and priority (`RtOptions::CONTROLLER`), 10 s, 100 us.
    pub fn controller() -> Self {
        WhyOptions {
            cpu: RtOptions::CONTROLLER.cpu.unwrap_or(1),
            fifo: RtOptions::CONTROLLER.fifo.unwrap_or(81),
            duration_s: 10.0,
            threshold_us: 100.0,
            inject: None,
            record: true,
            keep_traces: None,
        }
    }
}

/// A late wake-up and its classification.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LateWake {
    /// The cycle.
    pub cycle: u64,
    /// When it was due (CLOCK_MONOTONIC ns).
    pub due_ns: u64,
    /// The classification.
    #[serde(flatten)]
    pub attribution: Attribution,
}

/// What `why` found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WhyReport {
    /// The loop's CPU.
    pub cpu: usize,
    /// The loop's thread id.
    pub pid: u32,
    /// The injected load's thread id, where one ran.
    pub inject_pid: Option<u32>,
    /// The injection.
    pub inject: Option<Inject>,
    /// Cycles run.
    pub cycles: u64,
    /// Whether the flight recorder ran.
    pub recorded: bool,
    /// Every wake-up's lateness (us): p50, p99, p99.9, max.
    pub wake_latency_us: [f64; 4],
    /// Wake-ups at or above the threshold (classified where the recorder ran).
    pub late_wakeups: u64,
    /// The injection's bursts, the hog's or the softirq's (CLOCK_MONOTONIC ns, from and to).
    pub bursts_ns: Vec<(u64, u64)>,
    /// The threshold (us).
    pub threshold_us: f64,
    /// Late wake-ups per cause kind.
    pub by_cause: BTreeMap<String, usize>,
    /// Late wake-ups the queue could not hold (the reader fell behind).
    pub dropped: u64,
    /// Events this kernel does not have, recorded without.
    pub missing_events: Vec<String>,
    /// How many times the recorder was read.
    pub reads: usize,
    /// Events the ring buffer overwrote before they were read (a late wake-up among them is
    /// not recorded).
    pub lost_events: u64,
    /// Every late wake-up, in order.
    pub late: Vec<LateWake>,
}

impl WhyReport {
    /// The fraction of late wake-ups whose cause satisfies `pred` (NaN with none).
    pub fn share(&self, pred: impl Fn(&lateness::Cause) -> bool) -> f64 {
        self.late.iter().filter(|l| pred(&l.attribution.cause)).count() as f64 / self.late.len() as f64
    }

    /// The report's text: the counts, then the worst wake-ups with their evidence.
    pub fn text(&self) -> String {
        let mut out = format!(
            "puma-bench why: {} cycles on CPU {} (pid {}), {} woke {} us late or more",
            self.cycles, self.cpu, self.pid, self.late_wakeups, self.threshold_us
        );
        let [p50, p99, p999, max] = self.wake_latency_us;
        out += &format!(
            "; wake-up lateness p50/p99/p99.9/max {p50:.1}/{p99:.1}/{p999:.1}/{max:.1} us{}",
            if self.recorded { "" } else { " (no recorder)" }
        );
        if let (Some(i), Some(p)) = (&self.inject, self.inject_pid) {
            out += &format!(", injected {} (pid {p})", serde_json::to_string(i).unwrap_or_default());
        }
        out += "\n";
        for (cause, n) in &self.by_cause {
            out += &format!("  {cause:<18}{n}\n");
        }
        let mut worst: Vec<&LateWake> = self.late.iter().collect();
        worst.sort_by(|a, b| b.attribution.late_us.total_cmp(&a.attribution.late_us));
        for w in worst.iter().take(5) {
            let evidence: Vec<String> = w
                .attribution
                .evidence
                .iter()
                .map(|s| format!("{} {:.0} us", serde_json::to_string(&s.what).unwrap_or_default(), s.us))
                .collect();
            out += &format!(
                "  cycle {}: {:.0} us late: {} ({})\n",
                w.cycle,
                w.attribution.late_us,
                w.attribution.cause.kind(),
                evidence.join(", ")
            );
        }
        if self.dropped > 0 {
            out += &format!("  {} late wake-ups not classified: the reader fell behind\n", self.dropped);
        }
        out
    }
}

/// How many late wake-ups the loop can hand over between two reads.
const QUEUE: usize = 1024;
/// How often the reader freezes the recorder.
/// Often enough that the ring buffer still holds a late wake-up's events under heavy load
/// (loopback TCP fills 8 MB in some 80 ms here).
const READ_EVERY: Duration = Duration::from_millis(20);

fn gettid() -> u32 {
    // SAFETY: gettid has no preconditions.
    unsafe { libc::gettid() as u32 }
}

/// The recorder's tracefs instance: this prefix and the process's id.
const INSTANCE: &str = "puma-why-";

/// What the loop hands the reader: each late wake-up and its cycle.
type LateQueue = heapless::spsc::Queue<(u64, Late), QUEUE>;

/// What the loop reports when it ends.
struct LoopEnd {
    /// The cycles run (fewer than asked where a signal ended the loop).
    cycles: u64,
    pid: u32,
    dropped: u64,
    late_wakeups: u64,
    wake: hdrhistogram::Histogram<u64>,
    /// The page-fault injection's touches (from, to; ns).
    touched: Vec<(u64, u64)>,
}

/// How often the page-fault injection touches its memory (ns).
const FAULTS_EVERY_NS: u64 = 500_000_000;

/// Anonymous memory the loop's locking leaves out, given back to the kernel before each touch,
/// so that each touch takes a page fault a page.
struct Untouched {
    at: *mut u8,
    len: usize,
}

impl Untouched {
    fn new(mb: usize) -> Result<Self> {
        let len = mb << 20;
        // SAFETY: a new private anonymous mapping; no address given.
        let at = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                len,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
                -1,
                0,
            )
        };
        anyhow::ensure!(at != libc::MAP_FAILED, "mapping {mb} MB: {}", std::io::Error::last_os_error());
        let region = Untouched { at: at.cast(), len };
        // SAFETY: the mapping just made. mlockall(MCL_FUTURE) locked it, faulting it in:
        // unlocked, its pages can be given back.
        anyhow::ensure!(
            unsafe { libc::munlock(at, len) } == 0,
            "unlocking {mb} MB: {}",
            std::io::Error::last_os_error()
        );
        Ok(region)
    }

    /// Gives the pages back, then writes a byte a page: a page fault each.
    fn touch(&mut self) {
        // SAFETY: the mapping is ours, unlocked, and nothing holds a reference into it.
        unsafe { libc::madvise(self.at.cast(), self.len, libc::MADV_DONTNEED) };
        for off in (0..self.len).step_by(4096) {
            // SAFETY: within the mapping, which is readable and writable.
            unsafe { self.at.add(off).write_volatile(1) };
        }
    }
}

impl Drop for Untouched {
    fn drop(&mut self) {
        // SAFETY: the mapping made in `new`, unmapped once.
        unsafe { libc::munmap(self.at.cast(), self.len) };
    }
}

/// Runs the loop, the injection and the recorder; classifies every late wake-up.
pub fn run(o: &WhyOptions) -> Result<WhyReport> {
    // Ctrl-C ends the loop at its next cycle, and the recorder is removed as at the end.
    realtime::signals::install();
    lateness::recorder::remove_stale(INSTANCE);
    let name = format!("{INSTANCE}{}", std::process::id());
    let mut recorder = o
        .record
        .then(|| Flight::start(&name, &[o.cpu], 8192, lateness::window::BEFORE_NS))
        .transpose()
        .context("starting the flight recorder")?;
    let bursts = Arc::new(Mutex::new(Vec::new()));
    let stop = Arc::new(AtomicBool::new(false));
    let inject_pid = Arc::new(Mutex::new(None));
    let injector = o
        .inject
        .filter(|i| !matches!(i, Inject::PageFaults { .. }))
        .map(|i| spawn_injection(i, o.cpu, stop.clone(), inject_pid.clone(), bursts.clone()))
        .transpose()?;
    let queue: &'static mut LateQueue = Box::leak(Box::new(heapless::spsc::Queue::new()));
    let (producer, consumer) = queue.split();
    let loop_done = Arc::new(AtomicBool::new(false));
    let loop_pid = Arc::new(std::sync::atomic::AtomicU32::new(0));
    let looper = spawn_loop(o, producer, loop_done.clone(), loop_pid.clone())?;
    let late = read_and_classify(o, recorder.as_mut(), consumer, &loop_done, &loop_pid)?;
    stop.store(true, Ordering::Release);
    if let Some(handle) = injector {
        handle.join().map_err(|_| anyhow::anyhow!("the injection thread panicked"))??;
    }
    let end = looper.join().map_err(|_| anyhow::anyhow!("the loop panicked"))??;
    if let Ok(mut b) = bursts.lock() {
        b.extend_from_slice(&end.touched);
    }
    let mut by_cause = BTreeMap::new();
    for l in &late {
        *by_cause.entry(l.attribution.cause.kind().to_owned()).or_insert(0) += 1;
    }
    let inject_pid = *inject_pid.lock().map_err(|_| anyhow::anyhow!("poisoned"))?;
    Ok(WhyReport {
        cpu: o.cpu,
        pid: end.pid,
        inject_pid,
        inject: o.inject,
        cycles: end.cycles,
        threshold_us: o.threshold_us,
        by_cause,
        dropped: end.dropped,
        missing_events: recorder.iter().flat_map(|r| r.missing()).map(|s| s.to_string()).collect(),
        recorded: recorder.is_some(),
        wake_latency_us: [50.0, 99.0, 99.9, 100.0]
            .map(|q| end.wake.value_at_quantile(q / 100.0) as f64 / 1e3),
        late_wakeups: end.late_wakeups,
        bursts_ns: bursts.lock().map(|b| b.clone()).unwrap_or_default(),
        reads: recorder.as_ref().map_or(0, |r| r.reads),
        lost_events: recorder.as_ref().map_or(0, |r| r.lost_events),
        late,
    })
}

/// The 1 kHz loop on its CPU: absolute deadlines, each wake-up's lateness in a histogram, the
/// late ones handed over (allocation-free: the histogram is made before, the queue is fixed).
fn spawn_loop(
    o: &WhyOptions,
    mut producer: heapless::spsc::Producer<'static, (u64, Late)>,
    done: Arc<AtomicBool>,
    loop_pid: Arc<std::sync::atomic::AtomicU32>,
) -> Result<std::thread::JoinHandle<Result<LoopEnd>>> {
    let (cpu, fifo, threshold_ns) = (o.cpu, o.fifo, (o.threshold_us * 1e3) as u64);
    let cycles = (o.duration_s * 1000.0).round() as u64;
    let fault_mb = match o.inject {
        Some(Inject::PageFaults { mb }) => Some(mb),
        _ => None,
    };
    Ok(std::thread::Builder::new().name("puma-why-loop".into()).spawn(move || -> Result<LoopEnd> {
        let rt = RtOptions {
            fifo: Some(fifo),
            cpu: Some(cpu),
            mlock: true,
            strict: true,
            ..RtOptions::CONTROLLER
        };
        let (_report, _hold) = rt.apply().context("the loop's real-time settings")?;
        let mut faults = fault_mb.map(Untouched::new).transpose()?;
        let every = (FAULTS_EVERY_NS / 1_000_000).max(1);
        // Made before the loop, as long as it needs (no allocation on its path).
        let mut touched = Vec::with_capacity((cycles / every + 1) as usize);
        let pid = gettid();
        loop_pid.store(pid, Ordering::Release);
        let (mut dropped, mut late_wakeups) = (0, 0);
        let mut wake = hdrhistogram::Histogram::<u64>::new_with_bounds(1, 1_000_000_000, 3)?;
        let period = 1_000_000;
        let mut due = realtime::clock::monotonic_ns() + period;
        for cycle in 0..cycles {
            if realtime::signals::termination_requested() {
                break;
            }
            realtime::clock::sleep_until(due);
            let woke = realtime::clock::monotonic_ns();
            wake.saturating_record(woke.saturating_sub(due).max(1));
            if woke >= due + threshold_ns {
                late_wakeups += 1;
                let late = Late { cpu: cpu as u32, pid, due_ns: due, woke_ns: woke };
                dropped += u64::from(producer.enqueue((cycle, late)).is_err());
            }
            due += period;
            while due <= woke {
                due += period;
            }
            if let Some(f) = faults.as_mut().filter(|_| cycle % every == every - 1) {
                let from = realtime::clock::monotonic_ns();
                f.touch();
                if touched.len() < touched.capacity() {
                    touched.push((from, realtime::clock::monotonic_ns()));
                }
            }
        }
        done.store(true, Ordering::Release);
        Ok(LoopEnd { cycles: wake.len(), pid, dropped, late_wakeups, wake, touched })
    })?)
}

/// The reader, off the loop's CPU: every [`READ_EVERY`], where late wake-ups wait, drains the
/// recorder and classifies them from the events in their windows.
fn read_and_classify(
    o: &WhyOptions,
    mut recorder: Option<&mut Flight>,
    mut consumer: heapless::spsc::Consumer<'static, (u64, Late)>,
    loop_done: &AtomicBool,
    loop_pid: &std::sync::atomic::AtomicU32,
) -> Result<Vec<LateWake>> {
    // The reader's own reads are long system calls (the kernel formats megabytes of events): on a
    // kernel without full preemption they would hold the loop's CPU. Keep it off that CPU.
    realtime::options::keep_off(o.cpu);
    // Ahead of a load at normal priority, so that its reads keep up; never above the loop.
    realtime::options::nice(-10);
    let mut out = Vec::new();
    let mut faults_of = 0;
    loop {
        let finished = loop_done.load(Ordering::Acquire);
        let pid = loop_pid.load(Ordering::Acquire);
        if let Some(flight) = recorder.as_deref().filter(|_| pid != faults_of) {
            flight.page_faults_of(&[pid]).context("recording the loop's page faults")?;
            faults_of = pid;
        }
        std::thread::sleep(READ_EVERY);
        let dequeued_ns = realtime::clock::monotonic_ns();
        let mut cycles = Vec::new();
        let mut pending = Vec::new();
        while let Some((cycle, late)) = consumer.dequeue() {
            cycles.push(cycle);
            pending.push(late);
        }
        if let Some(flight) = recorder.as_deref_mut().filter(|_| !pending.is_empty()) {
            let mut kept = Ok(());
            flight
                .classify(&pending, dequeued_ns, |k, lines, attribution| {
                    if let (Some(dir), Ok(())) = (&o.keep_traces, &kept) {
                        kept = keep(dir, cycles[k], &pending[k], lines);
                    }
                    out.push(LateWake { cycle: cycles[k], due_ns: pending[k].due_ns, attribution });
                })
                .context("reading the flight recorder")?;
            kept?;
        }
        if finished {
            return Ok(out);
        }
    }
}

/// Writes a late wake-up's events, on its CPU, as tracefs printed them.
fn keep(dir: &std::path::Path, cycle: u64, l: &Late, lines: &[&str]) -> Result<()> {
    safefile::out_dir(dir).context("the traces' folder")?;
    let path = dir.join(format!("cycle-{cycle}.trace"));
    safefile::write(&path, lateness::fixture_text(l, lines))
        .with_context(|| format!("writing {}", path.display()))
}

/// How long each burst of the softirq injection sends, and how often one starts (ns).
const SOFTIRQ_BURST_NS: u64 = 10_000_000;
const SOFTIRQ_EVERY_NS: u64 = 50_000_000;

/// Receive Packet Steering of loopback's receive queue to one CPU, for as long as it lives: the
/// mask it found is written back when it drops (also when the run ends on Ctrl-C).
struct Steering {
    old: String,
}

impl Steering {
    const RPS_CPUS: &'static str = "/sys/class/net/lo/queues/rx-0/rps_cpus";

    fn to(cpu: usize) -> Result<Steering> {
        anyhow::ensure!(cpu < 32, "CPU {cpu}: steering takes CPUs 0 to 31");
        let old = std::fs::read_to_string(Self::RPS_CPUS)
            .with_context(|| format!("reading {} (a kernel without CONFIG_RPS has none)", Self::RPS_CPUS))?;
        std::fs::write(Self::RPS_CPUS, format!("{:x}", 1u32 << cpu))
            .with_context(|| format!("writing {} (needs root)", Self::RPS_CPUS))?;
        Ok(Steering { old: old.trim().to_owned() })
    }
}

impl Drop for Steering {
    fn drop(&mut self) {
        if let Err(e) = std::fs::write(Self::RPS_CPUS, &self.old) {
            eprintln!("puma-bench why: could not restore {} to {}: {e}", Self::RPS_CPUS, self.old);
        }
    }
}

/// Runs `work` over and over for `burst_ns` every `every_ns` until `stop`, each burst's span
/// kept in `bursts`.
fn in_bursts(
    stop: &AtomicBool,
    every_ns: u64,
    burst_ns: u64,
    bursts: &Mutex<Vec<(u64, u64)>>,
    mut work: impl FnMut() -> Result<()>,
) -> Result<()> {
    let mut next = realtime::clock::monotonic_ns() + every_ns;
    while !stop.load(Ordering::Acquire) {
        realtime::clock::sleep_until(next);
        let from = realtime::clock::monotonic_ns();
        let until = from + burst_ns;
        while realtime::clock::monotonic_ns() < until {
            work()?;
        }
        if let Ok(mut b) = bursts.lock() {
            b.push((from, until));
        }
        next += every_ns;
    }
    Ok(())
}

fn spawn_injection(
    inject: Inject,
    cpu: usize,
    stop: Arc<AtomicBool>,
    pid: Arc<Mutex<Option<u32>>>,
    bursts: Arc<Mutex<Vec<(u64, u64)>>>,
) -> Result<std::thread::JoinHandle<Result<()>>> {
    Ok(std::thread::Builder::new().name("puma-why-inject".into()).spawn(move || -> Result<()> {
        if let Ok(mut p) = pid.lock() {
            *p = Some(gettid());
        }
        match inject {
            Inject::Hog { fifo, burst_ms, every_ms } => {
                let rt = RtOptions {
                    fifo: Some(fifo),
                    cpu: Some(cpu),
                    mlock: false,
                    strict: true,
                    ..RtOptions::default()
                };
                let (_report, _hold) = rt.apply().context("the hog's real-time settings")?;
                let (burst, every) = ((burst_ms * 1e6) as u64, (every_ms * 1e6) as u64);
                in_bursts(&stop, every, burst, &bursts, || {
                    std::hint::spin_loop();
                    Ok(())
                })?;
            }
            Inject::Softirq => {
                let _steered = Steering::to(cpu).context("steering loopback's receive path")?;
                realtime::options::keep_off(cpu);
                // To a port nothing listens on (one bound a moment, then closed): the softirq
                // answers each packet with an ICMP port unreachable, itself received there (the
                // kernel does not rate-limit ICMP on loopback). Bursts, so that the late wake-ups
                // they cause are known (and the ring buffer keeps up between them).
                let closed = std::net::UdpSocket::bind("127.0.0.1:0")
                    .context("a loopback UDP socket")?
                    .local_addr()?;
                let sender = std::net::UdpSocket::bind("127.0.0.1:0").context("a loopback UDP socket")?;
                let payload = [0u8; 64];
                // Unconnected: the ICMP answers are not reported to it, and UDP refuses nothing;
                // an error here is the socket's own.
                in_bursts(&stop, SOFTIRQ_EVERY_NS, SOFTIRQ_BURST_NS, &bursts, || {
                    sender.send_to(&payload, closed).context("sending over loopback").map(|_| ())
                })?;
            }
            // The loop takes its own page faults: no thread of its own.
            Inject::PageFaults { .. } => {}
            Inject::Loopback => {
                let rt = RtOptions { cpu: Some(cpu), strict: true, ..RtOptions::default() };
                let (_report, _hold) = rt.apply().context("pinning the loopback sender")?;
                let listener = std::net::TcpListener::bind("127.0.0.1:0").context("a loopback listener")?;
                let mut sender = std::net::TcpStream::connect(listener.local_addr()?)?;
                let (mut receiver, _) = listener.accept()?;
                // The receiver on the same CPU: the receive path runs there, in the NET_RX
                // softirq and in the receiver's own system calls (a socket its owner holds
                // takes the packets in its backlog); without full preemption both hold the loop.
                let reader = std::thread::Builder::new().name("puma-why-recv".into()).spawn(
                    move || -> Result<()> {
                        let (_report, _hold) = rt.apply().context("pinning the loopback receiver")?;
                        let mut sink = vec![0u8; 1 << 20];
                        // Until the sender closes: it stops when told.
                        while std::io::Read::read(&mut receiver, &mut sink)? > 0 {}
                        Ok(())
                    },
                )?;
                let payload = vec![0u8; 1 << 18];
                while !stop.load(Ordering::Acquire) {
                    std::io::Write::write_all(&mut sender, &payload)?;
                }
                drop(sender);
                reader.join().map_err(|_| anyhow::anyhow!("the loopback receiver panicked"))??;
            }
        }
        Ok(())
    })?)
}
