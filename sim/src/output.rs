//! What a run leaves in its output folder: `summary.json`, `trace.csv`, and the figures.

use crate::run::RunResult;
use anyhow::Context;
use std::path::Path;

/// Writes `summary.json` and `trace.csv` into `dir` (created if needed).
pub fn write_run(dir: &Path, result: &RunResult, task_space: bool) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating output folder {}", dir.display()))?;
    let path = dir.join("summary.json");
    let text = serde_json::to_string_pretty(&result.summary)?;
    std::fs::write(&path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
    let path = dir.join("trace.csv");
    record::csv::write_trace(&path, &result.trace, task_space)
        .with_context(|| format!("writing {}", path.display()))
}
