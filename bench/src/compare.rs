//! `puma-bench compare A B [...]`: benchmark folders side by side, the first the baseline: the
//! figures with their ratios to it, the configurations' differences (machine, settings, the
//! doctor's verdicts), the causes' differences (`puma-bench why`'s and the trio's), and an
//! overlaid percentile figure (`compare.png`).
//!
//! Each folder's `bench.json` is read as JSON, not as this version's type: a folder from another
//! machine or an older version still compares, key by key, and a figure one of them lacks is
//! "-".

use anyhow::{Context, Result, bail};
use plotters::prelude::*;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One folder: its name in the tables and its bench.json.
#[derive(Debug, Clone)]
pub struct Folder {
    /// The folder.
    pub dir: PathBuf,
    /// bench.json.
    pub bench: Value,
}

impl Folder {
    /// Reads `dir/bench.json`.
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(record::files::BENCH);
        let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
        let bench = serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
        Ok(Folder { dir: dir.to_path_buf(), bench })
    }
}

/// Every number under `v`, by its path (`side_by_side.trio_default.wake_us.p99`).
pub fn numbers(v: &Value, path: &str, out: &mut BTreeMap<String, f64>) {
    let join = |k: &str| if path.is_empty() { k.to_owned() } else { format!("{path}.{k}") };
    match v {
        Value::Number(n) => {
            if let Some(x) = n.as_f64() {
                out.insert(path.to_owned(), x);
            }
        }
        Value::Object(m) => m.iter().for_each(|(k, v)| numbers(v, &join(k), out)),
        _ => {}
    }
}

/// The figures compared: the side-by-side figures and each goal's measurement.
pub fn figures(bench: &Value) -> BTreeMap<String, f64> {
    let mut out = BTreeMap::new();
    numbers(&bench["side_by_side"], "", &mut out);
    for g in bench["goals"].as_array().into_iter().flatten() {
        if let (Some(goal), Some(x)) = (g["goal"].as_str(), g["measured"].as_f64()) {
            out.insert(format!("goal: {goal}"), x);
        }
    }
    out
}

/// What describes a folder's configuration: the machine, the settings, and each doctor check's
/// verdict and finding.
pub fn configuration(bench: &Value) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let text = |v: &Value| match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    for section in ["machine", "settings"] {
        for (k, v) in bench[section].as_object().into_iter().flatten() {
            out.insert(format!("{section}.{k}"), text(v));
        }
    }
    for c in bench["doctor"]["checks"].as_array().into_iter().flatten() {
        let name = c["id"].as_str().unwrap_or("?");
        out.insert(format!("doctor.{name}"), format!("{}: {}", text(&c["verdict"]), text(&c["found"])));
    }
    out
}

/// The late events per cause: `puma-bench why`'s (`why.preempted`) and the trio's
/// (`trio.controller.woke_late.preempted`).
pub fn causes(bench: &Value) -> BTreeMap<String, f64> {
    let mut out = BTreeMap::new();
    numbers(&bench["why"]["by_cause"], "why", &mut out);
    numbers(&bench["trio_why"]["by_cause"], "trio", &mut out);
    out
}

/// A value in a table: no decimals from 100 on, two below, "-" where absent.
fn cell(v: Option<f64>) -> String {
    match v {
        Some(x) if x.abs() >= 100.0 => format!("{x:.0}"),
        Some(x) => format!("{x:.2}"),
        None => "-".into(),
    }
}

/// The folders' names in the tables: their last path component, numbered where two agree.
fn names(folders: &[Folder]) -> Vec<String> {
    let base: Vec<String> = folders
        .iter()
        .map(|f| {
            f.dir.file_name().map_or_else(|| f.dir.display().to_string(), |n| n.to_string_lossy().into())
        })
        .collect();
    base.iter()
        .enumerate()
        .map(
            |(k, n)| {
                if base.iter().filter(|m| *m == n).count() > 1 {
                    format!("{n} ({})", k + 1)
                } else {
                    n.clone()
                }
            },
        )
        .collect()
}

/// A table of numbers per key, with each folder's ratio to the first.
fn number_table(
    title: &str,
    names: &[String],
    rows: &[BTreeMap<String, f64>],
    only_differing: bool,
) -> String {
    let keys: std::collections::BTreeSet<&String> = rows.iter().flat_map(|r| r.keys()).collect();
    let mut out = format!("\n## {title}\n\n| | {} |", names.join(" | "));
    for n in &names[1..] {
        out += &format!(" {n} / {} |", names[0]);
    }
    out += &format!("\n|{}\n", " --- |".repeat(1 + names.len() + names.len() - 1));
    let mut any = false;
    for k in keys {
        let vals: Vec<Option<f64>> = rows.iter().map(|r| r.get(k).copied()).collect();
        if only_differing && vals.iter().all(|v| *v == vals[0]) {
            continue;
        }
        any = true;
        out += &format!("| {k} | {} |", vals.iter().map(|v| cell(*v)).collect::<Vec<_>>().join(" | "));
        for v in &vals[1..] {
            let ratio = match (v, vals[0]) {
                (Some(b), Some(a)) if a != 0.0 => Some(b / a),
                _ => None,
            };
            out += &format!(" {} |", ratio.map_or("-".into(), |r| format!("{r:.2}")));
        }
        out += "\n";
    }
    if !any {
        out += "| (the same in every folder) |\n";
    }
    out
}

/// The comparison's text (Markdown).
pub fn text(folders: &[Folder]) -> String {
    let names = names(folders);
    let mut out = format!(
        "# Benchmarks compared\n\nThe first folder is the baseline; each ratio is a folder's figure over the baseline's.\n\n{}\n",
        folders
            .iter()
            .zip(&names)
            .map(|(f, n)| format!("- {n}: {}", f.dir.display()))
            .collect::<Vec<_>>()
            .join("\n")
    );
    let figures: Vec<_> = folders.iter().map(|f| figures(&f.bench)).collect();
    out += &number_table("Figures (us, unless the key says otherwise)", &names, &figures, false);
    let configs: Vec<_> = folders.iter().map(|f| configuration(&f.bench)).collect();
    let keys: std::collections::BTreeSet<&String> = configs.iter().flat_map(|c| c.keys()).collect();
    out += &format!(
        "\n## Configurations where they differ\n\n| | {} |\n|{}\n",
        names.join(" | "),
        " --- |".repeat(1 + names.len())
    );
    let mut any = false;
    for k in keys {
        let vals: Vec<&str> = configs.iter().map(|c| c.get(k).map_or("-", String::as_str)).collect();
        if vals.iter().all(|v| *v == vals[0]) {
            continue;
        }
        any = true;
        out += &format!("| {k} | {} |\n", vals.join(" | ").replace('\n', " "));
    }
    if !any {
        out += "| (the same in every folder) |\n";
    }
    let causes: Vec<_> = folders.iter().map(|f| causes(&f.bench)).collect();
    out += &number_table("Late events by cause", &names, &causes, false);
    out
}

/// The curves overlaid: per folder, its first repetition's cyclictest in the trio's pattern and
/// the controller's wake-up (timer, PM QoS held), by percentile.
pub fn plot(folders: &[Folder], path: &Path) -> Result<()> {
    let colors = [RED, BLUE, GREEN, MAGENTA, CYAN, BLACK, RGBColor(255, 127, 14), RGBColor(140, 86, 75)];
    let mut curves = Vec::new();
    for (k, (f, name)) in folders.iter().zip(names(folders)).enumerate() {
        let rep = f.dir.join("rep-1");
        let color = colors[k % colors.len()];
        curves.push((
            format!("{name}: controller wake-up"),
            rep.join("trio").join("controller_wake_latency.hgrm"),
            color,
            3,
        ));
        curves.push((
            format!("{name}: cyclictest, trio's pattern"),
            rep.join("cyclictest-pattern.hgrm"),
            color,
            1,
        ));
    }
    crate::report::percentile_plot(
        path,
        "Wake-up latency by percentile, folders overlaid (first repetition)",
        &curves,
    )
}

/// Compares the folders; writes `compare.md` and `compare.png` into `out`; returns the text.
pub fn compare(dirs: &[PathBuf], out: &Path) -> Result<String> {
    if dirs.len() < 2 {
        bail!("compare needs two benchmark folders or more, got {}", dirs.len());
    }
    let folders = dirs.iter().map(|d| Folder::read(d)).collect::<Result<Vec<_>>>()?;
    safefile::out_dir(out).with_context(|| format!("the output folder {}", out.display()))?;
    let text = text(&folders);
    safefile::write(&out.join("compare.md"), &text)?;
    plot(&folders, &out.join("compare.png")).context("drawing compare.png")?;
    Ok(text)
}
