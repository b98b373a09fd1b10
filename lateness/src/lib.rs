//! Why a cycle was late. The kernel's own events on the loop's CPU (scheduler switches and
//! wake-ups, hard and soft interrupts, the architecture's vectors, IPIs, page faults), as tracefs
//! prints them ([`event`]), and each late wake-up classified by what held the CPU while the loop
//! was due ([`classify`]): another task (named), an interrupt or softirq (named), the vCPU not
//! running, or unexplained, with the shares as evidence. (A loop's own overrun, or a peer's late
//! sample, shows in the loop's telemetry, not on its CPU: the trio's recorder will tell those.)
//!
//! Pure: text and times in, a verdict out. The flight recorder that feeds it (a tracefs instance
//! read around each late cycle, [`recorder`], feature `recorder`) is the one part with I/O.

#![warn(missing_docs)]

pub mod classify;
pub mod event;
#[cfg(feature = "recorder")]
pub mod recorder;
pub mod trio;
pub mod window;

pub use classify::{Attribution, Cause, Late, Share, classify};
pub use event::{Event, Kind, Task};

/// A kept trace's text: the line naming the late wake-up, then tracefs' lines; [`fixture`]
/// reads it back.
pub fn fixture_text(late: &Late, lines: &[&str]) -> String {
    let mut out =
        format!("# late cpu={} pid={} due_ns={} woke_ns={}\n", late.cpu, late.pid, late.due_ns, late.woke_ns);
    for line in lines {
        out += line;
        out += "\n";
    }
    out
}

/// A kept trace (`puma-bench why --keep-traces`): its first line names the late wake-up
/// (`# late cpu=1 pid=123 due_ns=... woke_ns=...`), the rest are tracefs' lines.
pub fn fixture(text: &str) -> Result<(Late, Vec<Event>), String> {
    let head = text.lines().next().and_then(|l| l.strip_prefix("# late ")).ok_or("no '# late' first line")?;
    let value = |key: &str| -> Result<u64, String> {
        head.split_whitespace()
            .find_map(|kv| kv.strip_prefix(key)?.strip_prefix('='))
            .ok_or(format!("no {key} in the first line"))?
            .parse()
            .map_err(|e| format!("{key}: {e}"))
    };
    let late = Late {
        cpu: value("cpu")? as u32,
        pid: value("pid")? as u32,
        due_ns: value("due_ns")?,
        woke_ns: value("woke_ns")?,
    };
    Ok((late, event::parse(text)))
}
