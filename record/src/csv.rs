//! `trace.csv`: one row per controller period, numbers in Rust's shortest round-trip form, so
//! two traces compare exactly. [`CsvStream`] writes it as the run goes.

use crate::row::TraceRow;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;
use std::time::{Duration, Instant};

/// The header of `trace.csv`.
pub fn header(task_space: bool) -> String {
    let mut cols: Vec<String> = vec!["t_s".into()];
    let axes = ["x", "y", "z"];
    if task_space {
        cols.extend(axes.iter().map(|a| format!("ref_{a}_m")));
    } else {
        cols.extend((1..=3).map(|j| format!("ref_q{j}_rad")));
    }
    cols.extend(axes.iter().map(|a| format!("{a}_true_m")));
    cols.extend(axes.iter().map(|a| format!("{a}_used_m")));
    cols.extend((1..=3).map(|j| format!("q{j}_rad")));
    cols.extend((1..=3).map(|j| format!("q{j}_ref_rad")));
    cols.extend((1..=3).map(|j| format!("command{j}")));
    cols.extend((1..=3).map(|j| format!("applied{j}")));
    cols.extend((1..=3).map(|j| format!("torque{j}_nm")));
    cols.extend((1..=3).map(|j| format!("saturated{j}")));
    for j in 1..=3 {
        cols.extend((1..=9).map(|k| format!("theta{j}_{k}")));
    }
    cols.extend(["a2", "a3", "d3", "d4"].map(|l| format!("factor_{l}")));
    cols.push("estop".into());
    cols.join(",")
}

/// A row's numbers in the order of [`header`]'s columns (a flag as 0 or 1).
pub fn values(r: &TraceRow) -> impl Iterator<Item = f64> + '_ {
    let vectors = [&r.reference, &r.x_true, &r.x_used, &r.q, &r.q_ref, &r.command, &r.applied, &r.torque];
    std::iter::once(r.t)
        .chain(vectors.into_iter().flat_map(|v| v.iter().copied()))
        .chain(r.saturated.map(f64::from))
        .chain(r.theta.iter().flatten().chain(&r.factors).copied())
        .chain(std::iter::once(f64::from(u8::from(r.estop))))
}

/// Writes one row (with its newline): each number in Rust's shortest round-trip form, a flag
/// as 0 or 1.
pub fn write_row(w: &mut impl Write, r: &TraceRow) -> io::Result<()> {
    for (i, v) in values(r).enumerate() {
        if i > 0 {
            w.write_all(b",")?;
        }
        write!(w, "{v}")?;
    }
    writeln!(w)
}

/// Writes a whole trace.
pub fn write_trace(path: &Path, trace: &[TraceRow], task_space: bool) -> io::Result<()> {
    let mut stream = CsvStream::create(path, task_space)?;
    for r in trace {
        stream.push(r)?;
    }
    stream.finish()
}

/// `trace.csv` written row by row through a buffer that is flushed about once a second, so the
/// file is readable while the run goes and the writer's memory does not grow.
pub struct CsvStream {
    out: BufWriter<File>,
    next_flush: Instant,
    rows: u64,
}

const FLUSH_EVERY: Duration = Duration::from_secs(1);

impl CsvStream {
    /// Creates (truncates) `path` and writes the header.
    pub fn create(path: &Path, task_space: bool) -> io::Result<Self> {
        let file = safefile::create(path).map_err(io::Error::other)?;
        let mut out = BufWriter::with_capacity(1 << 16, file);
        writeln!(out, "{}", header(task_space))?;
        Ok(Self { out, next_flush: Instant::now() + FLUSH_EVERY, rows: 0 })
    }

    /// Appends a row; flushes when a second has passed since the last flush.
    pub fn push(&mut self, row: &TraceRow) -> io::Result<()> {
        write_row(&mut self.out, row)?;
        self.rows += 1;
        if Instant::now() >= self.next_flush {
            self.out.flush()?;
            self.next_flush = Instant::now() + FLUSH_EVERY;
        }
        Ok(())
    }

    /// Rows written.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flushes and syncs the file.
    pub fn finish(mut self) -> io::Result<()> {
        self.out.flush()?;
        self.out.get_ref().sync_data()
    }
}
