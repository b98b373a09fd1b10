//! The latency plots as the real-time community draws them, from a benchmark folder:
//!
//! - `histograms.png`: the wake-up latency per CPU, samples per 1 us bin on a log count axis (as
//!   OSADL's latency plots show them): on each loop CPU, cyclictest in the trio's pattern and the
//!   trio's own loop there (the plant's tick on CPU 0, the controller's wake-up on CPU 1; timer
//!   wake-ups, PM QoS held), every repetition summed;
//! - `causes.png`: the late events per cause, a bar each (the trio's, `--why`, and the why loop's);
//! - `timeline.png`: the trio's late events over its run, lateness against time, by cause.

use anyhow::{Result, anyhow};
use lateness::trio::LateEvent;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The repetitions' folders (`rep-1`, `rep-2`, ...), in order.
fn reps(dir: &Path) -> Vec<PathBuf> {
    (1..).map(|k| dir.join(format!("rep-{k}"))).take_while(|d| d.is_dir()).collect()
}

/// Summed samples per 1 us bin.
type Bins = BTreeMap<u64, u64>;

fn add(bins: &mut Bins, pairs: impl IntoIterator<Item = (u64, u64)>) {
    for (us, n) in pairs {
        *bins.entry(us).or_insert(0) += n;
    }
}

/// cyclictest's `--histfile`: `bin count_thread0 count_thread1 ...`, comments `#`.
pub fn cyclictest_bins(text: &str, thread: usize) -> Vec<(u64, u64)> {
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            Some((w.first()?.parse().ok()?, w.get(thread + 1)?.parse().ok()?))
        })
        .filter(|(_, n)| *n > 0)
        .collect()
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("{e}")
}

/// A chart's legend, on a white box with a black border, at `position`.
pub(crate) fn legend<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<()>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)
}

/// Draws all three into `dir`; a plot with nothing to draw is skipped. Returns the files drawn.
pub fn draw(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut drawn = Vec::new();
    if histograms(dir)? {
        drawn.push(dir.join("histograms.png"));
    }
    if causes(dir)? {
        drawn.push(dir.join("causes.png"));
    }
    if timeline(dir)? {
        drawn.push(dir.join("timeline.png"));
    }
    Ok(drawn)
}

fn histograms(dir: &Path) -> Result<bool> {
    let reps = reps(dir);
    // Per CPU: (cyclictest's thread, the trio's loop there and its file).
    let cpus =
        [(0usize, "plant tick", "plant_tick_latency"), (1, "controller wake-up", "controller_wake_latency")];
    let mut panels: Vec<(String, Bins, String, Bins)> = Vec::new();
    for (cpu, what, file) in cpus {
        let (mut cyc, mut trio) = (Bins::new(), Bins::new());
        for r in &reps {
            add(&mut cyc, cyclictest_bins(&read(&r.join("cyclictest-pattern.hist")), cpu));
            add(
                &mut trio,
                record::hgrm::read_counts(&read(&r.join("trio").join(record::files::counts(file)))),
            );
        }
        panels.push((format!("cyclictest, thread {cpu}"), cyc, what.to_owned(), trio));
    }
    if panels.iter().all(|p| p.1.is_empty() && p.3.is_empty()) {
        return Ok(false);
    }
    let path = dir.join("histograms.png");
    let root = BitMapBackend::new(&path, (1400, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled("Wake-up latency per CPU, every repetition", ("sans-serif", 22)).map_err(err)?;
    let halves = root.split_evenly((1, 2));
    for ((cpu, (cyc_label, cyc, trio_label, trio)), area) in panels.iter().enumerate().zip(halves.iter()) {
        let top_us = cyc.keys().chain(trio.keys()).max().copied().unwrap_or(100).max(10) + 5;
        let top_n = cyc.values().chain(trio.values()).max().copied().unwrap_or(10).max(10) as f64 * 2.0;
        let mut chart = ChartBuilder::on(area)
            .caption(format!("CPU {cpu}"), ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0u64..top_us, (0.8f64..top_n).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("latency (us)")
            .y_desc("samples per 1 us bin (log)")
            .y_label_formatter(&|y| format!("{y:.0}"))
            .draw()
            .map_err(err)?;
        for (label, bins, color) in [(cyc_label, cyc, RED), (&format!("trio: {trio_label}"), trio, BLUE)] {
            if bins.is_empty() {
                continue;
            }
            // A step per bin, as a histogram: up at the bin's start, across, down at its end.
            let pts: Vec<(u64, f64)> = bins
                .iter()
                .flat_map(|(us, n)| [(*us, 0.8), (*us, *n as f64), (us + 1, *n as f64), (us + 1, 0.8)])
                .collect();
            chart
                .draw_series(LineSeries::new(pts, color.stroke_width(1)))
                .map_err(err)?
                .label(label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    root.present().map_err(err)?;
    Ok(true)
}

/// bench.json's late events per cause: (label, count), the trio's first.
fn cause_counts(dir: &Path) -> Vec<(String, u64)> {
    let Ok(bench) = std::fs::read_to_string(dir.join(record::files::BENCH)) else { return Vec::new() };
    let Ok(bench) = serde_json::from_str::<serde_json::Value>(&bench) else { return Vec::new() };
    let mut out = Vec::new();
    for (event, by) in bench["trio_why"]["by_cause"].as_object().into_iter().flatten() {
        for (cause, n) in by.as_object().into_iter().flatten() {
            out.push((format!("trio {event}: {cause}"), n.as_u64().unwrap_or(0)));
        }
    }
    for (cause, n) in bench["why"]["by_cause"].as_object().into_iter().flatten() {
        out.push((format!("why loop: {cause}"), n.as_u64().unwrap_or(0)));
    }
    out
}

fn causes(dir: &Path) -> Result<bool> {
    let counts = cause_counts(dir);
    if counts.is_empty() {
        return Ok(false);
    }
    let path = dir.join("causes.png");
    let height = 120 + 34 * counts.len() as u32;
    let root = BitMapBackend::new(&path, (1100, height)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let top = counts.iter().map(|c| c.1).max().unwrap_or(1).max(1) as f64 * 1.15;
    let rows = counts.len() as u32;
    let mut chart = ChartBuilder::on(&root)
        .caption("Late events by cause, every repetition", ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(380)
        // A segmented range 0..n has n + 1 segments: one a bar.
        .build_cartesian_2d(0f64..top, (0u32..rows - 1).into_segmented())
        .map_err(err)?;
    let labels: Vec<String> = counts.iter().map(|c| c.0.clone()).collect();
    chart
        .configure_mesh()
        .disable_y_mesh()
        .x_desc("late events")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_labels(counts.len())
        .y_label_formatter(&|v| match v {
            SegmentValue::CenterOf(k) => labels.get(*k as usize).cloned().unwrap_or_default(),
            _ => String::new(),
        })
        .draw()
        .map_err(err)?;
    chart
        .draw_series(counts.iter().enumerate().map(|(k, (label, n))| {
            let k = k as u32;
            let color = if label.starts_with("trio") { BLUE.mix(0.7) } else { RED.mix(0.7) };
            Rectangle::new(
                [(0.0, SegmentValue::Exact(k)), (*n as f64, SegmentValue::Exact(k + 1))],
                color.filled(),
            )
        }))
        .map_err(err)?;
    chart
        .draw_series(counts.iter().enumerate().map(|(k, (_, n))| {
            Text::new(format!("{n}"), (*n as f64, SegmentValue::CenterOf(k as u32)), ("sans-serif", 15))
        }))
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(true)
}

/// Each repetition's default trio's late events, and when its recording began.
fn events(dir: &Path) -> Vec<(usize, u64, Vec<LateEvent>)> {
    reps(dir)
        .iter()
        .enumerate()
        .filter_map(|(k, r)| {
            let run = r.join("trio-default");
            let summary: serde_json::Value =
                serde_json::from_str(&read(&run.join(record::files::SUMMARY))).ok()?;
            let started = summary["lateness"]["started_ns"].as_u64()?;
            let events: Vec<LateEvent> = read(&run.join(record::files::LATE_EVENTS))
                .lines()
                .filter_map(|l| serde_json::from_str(l).ok())
                .collect();
            Some((k + 1, started, events))
        })
        .collect()
}

fn timeline(dir: &Path) -> Result<bool> {
    let runs = events(dir);
    if runs.is_empty() {
        return Ok(false);
    }
    let points: Vec<(f64, f64, String)> = runs
        .iter()
        .flat_map(|(_, started, evs)| {
            evs.iter().map(move |e| {
                let t = e.at_ns.saturating_sub(*started) as f64 / 1e9;
                let what = format!("{} {}: {}", e.who.name(), e.what.name(), e.attribution.cause.kind());
                (t, e.attribution.late_us.max(1.0), what)
            })
        })
        .collect();
    let kinds: Vec<String> = {
        let mut k: Vec<String> = points.iter().map(|p| p.2.clone()).collect();
        k.sort();
        k.dedup();
        k
    };
    let t_max = points.iter().map(|p| p.0).fold(1.0f64, f64::max) * 1.02;
    let path = dir.join("timeline.png");
    let root = BitMapBackend::new(&path, (1100, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("The trio's late events over its run ({} repetitions overlaid)", runs.len()),
            ("sans-serif", 22),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0f64..t_max, (1f64..1e6).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time since the recording began (s)")
        .y_desc("how late (us, log; late commands, late by no time of their own, at 1)")
        .y_label_formatter(&|y| format!("{y:.0}"))
        .draw()
        .map_err(err)?;
    for (k, kind) in kinds.iter().enumerate() {
        // A colour each: plotters' palette of 99 distinct ones.
        let color = Palette99::pick(k).to_rgba();
        chart
            .draw_series(
                points.iter().filter(|p| p.2 == *kind).map(|p| Circle::new((p.0, p.1), 4, color.filled())),
            )
            .map_err(err)?
            .label(kind.clone())
            .legend(move |(x, y)| Circle::new((x + 8, y), 4, color.filled()));
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    root.present().map_err(err)?;
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cyclictest_histfiles_read_per_thread_without_empty_bins() {
        let text = "# Histogram\n000000 000000\t000000\n000012 000051\t000002\n000013 000000\t000004\n# Histogram Overflows: 00000 00000\n";
        assert_eq!(cyclictest_bins(text, 0), [(12, 51)]);
        assert_eq!(cyclictest_bins(text, 1), [(12, 2), (13, 4)]);
        assert!(cyclictest_bins(text, 2).is_empty());
    }
}
