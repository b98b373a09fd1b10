//! What a run leaves in its output folder: `summary.json`, `trace.csv`, and the figures.

use crate::run::RunResult;
use anyhow::Context;
use std::path::Path;

/// Writes `summary.json` and `trace.csv` into `dir` (created if needed).
pub fn write_run(dir: &Path, result: &RunResult, task_space: bool) -> anyhow::Result<()> {
    safefile::out_dir(dir).context("the output folder")?;
    let path = dir.join(record::files::SUMMARY);
    let text = serde_json::to_string_pretty(&result.summary)?;
    safefile::write(&path, text + "\n").context("writing the summary")?;
    let path = dir.join(record::files::TRACE);
    record::csv::write_trace(&path, &result.trace, task_space)
        .with_context(|| format!("writing {}", path.display()))
}
