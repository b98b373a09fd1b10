//! The flight recorder: a tracefs instance of its own (`/sys/kernel/tracing/instances/NAME`)
//! that keeps the loop CPUs' scheduler, interrupt, IPI and page-fault events in the kernel's ring
//! buffer, stamped with CLOCK_MONOTONIC (`trace_clock mono`) as the loops are. Nothing runs on the
//! loops' path: the kernel writes the events, and the reader drains them when a late cycle is
//! known, without stopping the recording (a frozen buffer, as this kernel has no snapshot one,
//! stopped it for 40 ms a read on this machine: late cycles in those stretches had no events).
//! Needs root.

use std::io;
use std::path::{Path, PathBuf};

/// Where tracefs mounts.
pub const TRACEFS: &str = "/sys/kernel/tracing";

/// The events recorded: what can hold a CPU, and how a task came to run.
pub const EVENTS: [&str; 14] = [
    "sched/sched_switch",
    "sched/sched_wakeup",
    "irq/irq_handler_entry",
    "irq/irq_handler_exit",
    "irq/softirq_entry",
    "irq/softirq_exit",
    "irq_vectors/local_timer_entry",
    "irq_vectors/local_timer_exit",
    "irq_vectors/reschedule_entry",
    "irq_vectors/reschedule_exit",
    "irq_vectors/call_function_single_entry",
    "irq_vectors/call_function_single_exit",
    "ipi/ipi_send_cpu",
    PAGE_FAULTS,
];

/// The page-fault event, filtered to the loops' threads ([`Recorder::page_faults_of`]).
const PAGE_FAULTS: &str = "exceptions/page_fault_user";

/// Removes the instances `PREFIX<pid>` whose process is gone (a recorder killed before it could
/// remove its own).
pub fn remove_stale(prefix: &str) {
    let Ok(entries) = std::fs::read_dir(Path::new(TRACEFS).join("instances")) else { return };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = name.strip_prefix(prefix).and_then(|p| p.parse::<u32>().ok()) else { continue };
        if !Path::new("/proc").join(pid.to_string()).exists() {
            let _ = std::fs::remove_dir(e.path());
        }
    }
}

/// A recording tracefs instance; removed when dropped.
#[derive(Debug)]
pub struct Recorder {
    dir: PathBuf,
    /// The most one read takes (bytes of text): what the ring buffers hold, as text.
    read_limit: usize,
    /// Events this kernel lacks (the architecture's vectors off x86, say): recorded without them.
    pub missing: Vec<&'static str>,
}

fn write(path: &Path, value: &str) -> io::Result<()> {
    std::fs::write(path, value).map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", path.display())))
}

/// Mounts tracefs where it belongs (root only), as `mount -t tracefs nodev /sys/kernel/tracing`.
fn mount_tracefs() -> io::Result<()> {
    let c = |s: &str| std::ffi::CString::new(s).map_err(io::Error::other);
    let (source, target, kind) = (c("nodev")?, c(TRACEFS)?, c("tracefs")?);
    // SAFETY: valid NUL-terminated strings; no data argument.
    let rc = unsafe { libc::mount(source.as_ptr(), target.as_ptr(), kind.as_ptr(), 0, std::ptr::null()) };
    if rc == 0 { Ok(()) } else { Err(io::Error::last_os_error()) }
}

/// `tracing_cpumask`'s hexadecimal form of a CPU set.
pub fn cpumask(cpus: &[usize]) -> String {
    let top = cpus.iter().copied().max().unwrap_or(0);
    let mut words = vec![0u32; top / 32 + 1];
    for &c in cpus {
        words[c / 32] |= 1 << (c % 32);
    }
    words.iter().rev().map(|w| format!("{w:08x}")).collect::<Vec<_>>().join(",")
}

impl Recorder {
    /// Creates the instance `name` on `cpus` with `buffer_kb` of ring buffer per CPU, and starts it.
    pub fn start(name: &str, cpus: &[usize], buffer_kb: u32) -> io::Result<Self> {
        let root = Path::new(TRACEFS);
        if !root.join("instances").is_dir() {
            mount_tracefs().map_err(|e| {
                io::Error::new(e.kind(), format!("{TRACEFS} is not mounted, and mounting it failed: {e}"))
            })?;
        }
        let dir = root.join("instances").join(name);
        if dir.exists() {
            // A recorder of an earlier run that did not end: its name is ours.
            let _ = std::fs::remove_dir(&dir);
        }
        std::fs::create_dir(&dir).map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", dir.display())))?;
        // Made first, so that a configuration that fails still removes the instance (on drop).
        let read_limit = TEXT_PER_BUFFER_BYTE * 1024 * buffer_kb as usize * cpus.len().max(1);
        let mut recorder = Recorder { dir, read_limit, missing: Vec::new() };
        recorder.missing = recorder.configure(cpus, buffer_kb)?;
        Ok(recorder)
    }

    fn configure(&self, cpus: &[usize], buffer_kb: u32) -> io::Result<Vec<&'static str>> {
        write(&self.dir.join("tracing_on"), "0")?;
        write(&self.dir.join("trace_clock"), "mono")?;
        write(&self.dir.join("tracing_cpumask"), &cpumask(cpus))?;
        write(&self.dir.join("buffer_size_kb"), &buffer_kb.to_string())?;
        let mut missing = Vec::new();
        // No thread's page faults until the loops are named.
        self.page_faults_of(&[])?;
        for event in EVENTS {
            let enable = self.dir.join("events").join(event).join("enable");
            if !enable.exists() {
                missing.push(event);
                continue;
            }
            write(&enable, "1")?;
        }
        write(&self.dir.join("tracing_on"), "1")?;
        Ok(missing)
    }

    /// Records page faults of these threads only (none: of no thread). The faults of every
    /// task on a loop CPU are too many to keep (a memory load takes some 100 000 a second, and
    /// the ring buffer overflows between reads); the loop's own are the ones that delay it.
    pub fn page_faults_of(&self, pids: &[u32]) -> io::Result<()> {
        let filter = match pids {
            [] => "common_pid == 0".to_owned(),
            _ => pids.iter().map(|p| format!("common_pid == {p}")).collect::<Vec<_>>().join(" || "),
        };
        let path = self.dir.join("events").join(PAGE_FAULTS).join("filter");
        if path.exists() { write(&path, &filter) } else { Ok(()) }
    }

    /// Takes every event recorded since the last read: `trace_pipe` read without blocking until
    /// it is empty, or until it gave as much text as the ring buffers hold (events that come
    /// faster than they are read would keep it going without end: the rest waits for the next
    /// read, or is overwritten and counted lost). Recording goes on meanwhile (nothing is
    /// frozen), and a read that does not wait arms no wake-up on the loops' CPUs. Returns the
    /// text and how many events the ring buffer overwrote before they were read (tracefs'
    /// `[LOST n EVENTS]` lines).
    /// A read also ends once it has the events up to `until_ns`: under a load that slows the
    /// reader down, the pipe is never empty, and the later events wait for the next read.
    pub fn read(&self, until_ns: u64) -> io::Result<(String, u64)> {
        use std::io::Read;
        use std::os::unix::fs::OpenOptionsExt;
        let path = self.dir.join("trace_pipe");
        let mut pipe = std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(&path)
            .map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", path.display())))?;
        let mut bytes = Vec::new();
        let mut chunk = vec![0u8; READ_CHUNK];
        let mut checked = 0;
        while bytes.len() < self.read_limit {
            match pipe.read(&mut chunk) {
                Ok(0) => break,
                Ok(n) => {
                    bytes.extend_from_slice(&chunk[..n]);
                    if bytes.len() - checked >= CHECK_EVERY {
                        checked = bytes.len();
                        if last_timestamp_ns(&bytes).is_some_and(|ts| ts > until_ns) {
                            break;
                        }
                    }
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(io::Error::new(e.kind(), format!("{}: {e}", path.display()))),
            }
        }
        let text = String::from_utf8_lossy(&bytes).into_owned();
        let lost = lost(&text);
        Ok((text, lost))
    }
}

/// How much one `read` of `trace_pipe` asks for. The kernel formats events into the caller's
/// buffer until it is full, in code that does not preempt on a kernel without full preemption:
/// 64 KB a call held the CPU it ran on for 100 to 200 us here (a loop there woke that late); a
/// small buffer ends each call after a few lines, and the loop preempts the reader between calls.
pub const READ_CHUNK: usize = 512;

/// How often a read looks at the time its text has reached (bytes).
const CHECK_EVERY: usize = 8192;

/// The time stamp of the last whole line of `bytes`.
fn last_timestamp_ns(bytes: &[u8]) -> Option<u64> {
    let end = bytes.iter().rposition(|b| *b == b'\n')?;
    let start = bytes[..end].iter().rposition(|b| *b == b'\n').map_or(0, |p| p + 1);
    crate::event::timestamp_ns(std::str::from_utf8(&bytes[start..end]).ok()?)
}

/// Text per byte of ring buffer, at most: an event's record takes some 30 to 60 bytes, its line
/// some 100 to 130.
const TEXT_PER_BUFFER_BYTE: usize = 4;

/// The events tracefs says it lost (`CPU:1 [LOST 120 EVENTS]`).
pub fn lost(text: &str) -> u64 {
    text.lines()
        .filter_map(|l| l.split_once("[LOST ")?.1.split_whitespace().next()?.parse::<u64>().ok())
        .sum()
}

/// A recorder and its reader's memory: each read classifies the late wake-ups it is given from
/// the events in their windows ([`crate::window`]), the stretch kept from earlier reads
/// included (a wake-up learnt of after the read that drained its events).
#[derive(Debug)]
pub struct Flight {
    recorder: Recorder,
    tail: String,
    keep_ns: u64,
    /// Reads so far.
    pub reads: usize,
    /// Events the ring buffer overwrote before they were read (a late wake-up among them is
    /// not recorded).
    pub lost_events: u64,
}

impl Flight {
    /// Starts a [`Recorder`]; each read keeps its last `keep_ns` for the next.
    pub fn start(name: &str, cpus: &[usize], buffer_kb: u32, keep_ns: u64) -> io::Result<Self> {
        let recorder = Recorder::start(name, cpus, buffer_kb)?;
        Ok(Flight { recorder, tail: String::new(), keep_ns, reads: 0, lost_events: 0 })
    }

    /// Events this kernel lacks, recorded without.
    pub fn missing(&self) -> &[&'static str] {
        &self.recorder.missing
    }

    /// Records the page faults of these threads only ([`Recorder::page_faults_of`]).
    pub fn page_faults_of(&self, pids: &[u32]) -> io::Result<()> {
        self.recorder.page_faults_of(pids)
    }

    /// Drains the recorder (at `now_ns`) and classifies each of `late`, passing its index, the
    /// lines of its window and its attribution to `each`.
    pub fn classify(
        &mut self,
        late: &[crate::Late],
        now_ns: u64,
        mut each: impl FnMut(usize, &[&str], crate::Attribution),
    ) -> io::Result<()> {
        let (text, lost) = self.recorder.read(now_ns)?;
        self.reads += 1;
        self.lost_events += lost;
        if lost > 0 {
            // What came before the loss is not whole: classify from this read on.
            self.tail.clear();
        }
        self.tail.push_str(&text);
        let windows = crate::window::windows(late, self.tail.lines());
        for (k, (l, lines)) in late.iter().zip(&windows).enumerate() {
            let events: Vec<crate::Event> =
                lines.iter().filter_map(|x| crate::event::parse_line(x)).collect();
            each(k, lines, crate::classify(l, &events));
        }
        self.tail = crate::window::since(&self.tail, now_ns.saturating_sub(self.keep_ns));
        Ok(())
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        let _ = std::fs::write(self.dir.join("tracing_on"), "0");
        let _ = std::fs::remove_dir(&self.dir);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lost_events_are_counted() {
        assert_eq!(
            lost(
                "CPU:1 [LOST 120 EVENTS]\n  x-1 [001] d.... 1.000001: page_fault_user: a=1\nCPU:1 [LOST 3 EVENTS]\n"
            ),
            123
        );
    }

    #[test]
    fn a_read_knows_the_time_its_text_has_reached() {
        let text = b"  a-1 [001] d.... 1.000001: page_fault_user: a=1\n  a-1 [001] d.... 2.500000: page_fault_user: a=1\n  a-1 [001] d.";
        assert_eq!(last_timestamp_ns(text), Some(2_500_000_000));
        assert_eq!(last_timestamp_ns(b"  a-1 [001] d."), None);
    }

    #[test]
    fn cpu_masks_in_words_of_32() {
        assert_eq!(cpumask(&[1]), "00000002");
        assert_eq!(cpumask(&[0, 1]), "00000003");
        assert_eq!(cpumask(&[33, 2]), "00000002,00000004");
    }
}
