//! The latency benchmark's parts: [`pingpong`] (the transport's own latency), [`cyclictest`]
//! (the kernel's wake-up latency, from Debian's rt-tests), [`files`] (the JSON files they
//! write), [`doctor`] (the machine's real-time readiness), [`why`] (why a loop's wake-ups were
//! late), [`report`] (bench.json, the percentile plot and the table of docs/benchmark.md, the
//! trio set beside both), [`plots`] (histograms per CPU, causes, the time line) and [`compare`] (benchmark folders side by side).

#![warn(missing_docs)]

pub mod bench_file;
pub mod compare;
pub mod cyclictest;
pub mod doctor;
pub mod files;
pub mod pingpong;
pub mod plots;
pub mod report;
pub mod why;
