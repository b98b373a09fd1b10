//! Real-time plumbing shared by the plant and controller loops.
//!
//! - [`clock`], CLOCK_MONOTONIC in nanoseconds (one clock for every process on the machine);
//! - [`schedule`], the absolute-deadline loop (`clock_nanosleep` with `TIMER_ABSTIME`) that
//!   counts every missed period and skips to the next deadline without drifting;
//! - [`signals`], SIGINT/SIGTERM as a flag the loops poll;
//! - [`steal`], the hypervisor's steal time from `/proc/stat`, to tell its stalls from the loop's;
//! - [`worker`], a thread beside a loop that opens its ports, works, and is stopped and joined;
//! - [`options`], SCHED_FIFO, CPU pinning, mlockall, timer slack and a PM QoS request
//!   ([`pm_qos`]), each reported as in force or refused (and why), never silently ignored.

#![warn(missing_docs)]

pub mod alloc_counter;
pub mod clock;
pub mod memory;
pub mod options;
#[cfg(feature = "cli")]
pub mod parse;
pub mod pm_qos;
pub mod schedule;
pub mod signals;
pub mod steal;
pub mod worker;

pub use clock::monotonic_ns;
#[cfg(feature = "cli")]
pub use options::RtArgs;
pub use options::{Granted, RtHold, RtOptions, RtReport};
pub use pm_qos::PmQos;
pub use schedule::{Schedule, Wake};

/// Tells a supervisor (`run.sh`, a test, systemd's `ExecStartPost` or a launch file) that the
/// process's ports are open: one line, `<process>: ready`, on stdout, flushed. Waiting for it
/// replaces guessed start-up sleeps.
pub fn ready(process: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{process}: ready");
    let _ = out.flush();
}
