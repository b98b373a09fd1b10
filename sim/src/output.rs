//! What a run leaves in its output folder: `summary.json`, `trace.csv`, and the figures.

use crate::run::{RunResult, TraceRow};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// The header of `trace.csv`: one row per controller period.
pub fn trace_header(task_space: bool) -> String {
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
    cols.join(",")
}

fn write_row(w: &mut impl Write, r: &TraceRow) -> std::io::Result<()> {
    write!(w, "{}", r.t)?;
    for v in [&r.reference, &r.x_true, &r.x_used, &r.q, &r.q_ref, &r.command, &r.applied, &r.torque] {
        for x in v.iter() {
            write!(w, ",{x}")?;
        }
    }
    for s in r.saturated {
        write!(w, ",{}", u8::from(s))?;
    }
    for x in r.theta.iter().flatten() {
        write!(w, ",{x}")?;
    }
    writeln!(w)
}

/// Writes `summary.json` and `trace.csv` into `dir` (created if needed).
pub fn write_run(dir: &Path, result: &RunResult, task_space: bool) -> anyhow::Result<()> {
    use anyhow::Context;
    std::fs::create_dir_all(dir).with_context(|| format!("creating output folder {}", dir.display()))?;
    let path = dir.join("summary.json");
    let text = serde_json::to_string_pretty(&result.summary)?;
    std::fs::write(&path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
    write_trace(&dir.join("trace.csv"), &result.trace, task_space)
}

/// Writes a trace as CSV, one row per period; numbers in Rust's shortest round-trip form, so
/// two traces compare exactly.
pub fn write_trace(path: &Path, trace: &[TraceRow], task_space: bool) -> anyhow::Result<()> {
    use anyhow::Context;
    let mut w = BufWriter::new(File::create(path).with_context(|| format!("writing {}", path.display()))?);
    writeln!(w, "{}", trace_header(task_space))?;
    for r in trace {
        write_row(&mut w, r)?;
    }
    w.flush()?;
    Ok(())
}
