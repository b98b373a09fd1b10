//! Real-time plumbing shared by the plant and controller loops.
//!
//! - [`clock`], CLOCK_MONOTONIC in nanoseconds (one clock for every process on the machine);
//! - [`schedule`], the absolute-deadline loop (`clock_nanosleep` with `TIMER_ABSTIME`) that
//!   counts every missed period and skips to the next deadline without drifting;
//! - [`signals`], SIGINT/SIGTERM as a flag the loops poll;
//! - [`options`], SCHED_FIFO, CPU pinning, mlockall and timer slack, each reported as in force
//!   or refused (and why), never silently ignored.

#![warn(missing_docs)]

pub mod alloc_counter;
pub mod clock;
pub mod memory;
pub mod options;
pub mod schedule;
pub mod signals;

pub use clock::monotonic_ns;
pub use options::{RtArgs, RtOptions, RtReport};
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
