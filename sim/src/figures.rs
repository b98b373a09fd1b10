//! The figures of a run, as PNG: the paper's Figs. 6-7 (joint space) and 10-19 (task space)
//! rebuilt from our traces.

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use record::TraceRow;
use std::path::{Path, PathBuf};

const SIZE: (u32, u32) = (1000, 600);
const COLORS: [RGBColor; 9] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(23, 190, 207),
];

/// A named series of points.
pub struct Series {
    /// Legend label.
    pub label: String,
    /// `(x, y)` points.
    pub points: Vec<(f64, f64)>,
}

fn decimate(trace: &[TraceRow]) -> impl Iterator<Item = &TraceRow> + Clone {
    let step = (trace.len() / 2000).max(1);
    trace.iter().step_by(step)
}

fn series(trace: &[TraceRow], label: impl Into<String>, f: impl Fn(&TraceRow) -> f64) -> Series {
    Series { label: label.into(), points: decimate(trace).map(|r| (r.t, f(r))).collect() }
}

fn bounds(series: &[Series]) -> ((f64, f64), (f64, f64)) {
    let pts = series.iter().flat_map(|s| s.points.iter()).filter(|(x, y)| x.is_finite() && y.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in pts {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    if x0 > x1 {
        return ((0.0, 1.0), (-1.0, 1.0));
    }
    let pad = ((y1 - y0) * 0.05).max(1e-9);
    ((x0, x1.max(x0 + 1e-9)), (y0 - pad, y1 + pad))
}

/// A tick label with as many decimals as the ticks' step needs, and no "-0.0": plotters'
/// default prints the float noise of a tick at zero as "-0.0". Plotters puts up to ten labels
/// on an axis, so the step is a tenth of the span or more (0.5 s over 5 s: one decimal, or
/// two ticks read "4" and "4").
fn tick_label(v: f64, span: f64) -> String {
    let span = if span.is_finite() && span > 0.0 { span } else { 1.0 };
    let decimals = (-(span / 10.0).log10().floor()).clamp(0.0, 6.0) as usize;
    let text = format!("{v:.decimals$}");
    if text.starts_with('-') && text[1..].chars().all(|c| c == '0' || c == '.') {
        text[1..].to_owned()
    } else {
        text
    }
}

fn draw_lines(
    area: &DrawingArea<BitMapBackend, Shift>,
    title: &str,
    xl: &str,
    yl: &str,
    series: &[Series],
) -> Result<()> {
    let ((x0, x1), (y0, y1)) = bounds(series);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(75)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| anyhow!("{e}"))?;
    let (xs, ys) = (x1 - x0, y1 - y0);
    chart
        .configure_mesh()
        .x_desc(xl)
        .y_desc(yl)
        .x_label_formatter(&|v| tick_label(*v, xs))
        .y_label_formatter(&|v| tick_label(*v, ys))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    for (k, s) in series.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        chart
            .draw_series(LineSeries::new(
                s.points.iter().copied().filter(|(_, y)| y.is_finite()),
                color.stroke_width(2),
            ))
            .map_err(|e| anyhow!("{e}"))?
            .label(s.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
    }
    if series.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
    }
    Ok(())
}

/// One line chart in its own PNG.
pub fn line_chart(path: &Path, title: &str, x_label: &str, y_label: &str, series: &[Series]) -> Result<()> {
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    draw_lines(&root, title, x_label, y_label, series)?;
    root.present().with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// One PNG with a row of three panels, one per joint.
fn per_joint_chart(path: &Path, title: &str, y_label: &str, panels: [Vec<Series>; 3]) -> Result<()> {
    let root = BitMapBackend::new(path, (1500, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let areas = root.split_evenly((1, 3));
    for (j, (area, series)) in areas.iter().zip(panels).enumerate() {
        draw_lines(area, &format!("{title}, joint {}", j + 1), "t (s)", y_label, &series)?;
    }
    root.present().with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

fn path_3d(path: &Path, trace: &[TraceRow]) -> Result<()> {
    let root = BitMapBackend::new(path, (900, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let pts: Vec<&TraceRow> = decimate(trace).collect();
    // Each axis spans the desired and the actual path, padded, and at least 0.2 m.
    let span = |a: usize| {
        let vals = pts.iter().flat_map(|r| [r.reference[a], r.x_true[a]]).filter(|v| v.is_finite());
        let (lo, hi) = vals.fold((f64::MAX, f64::MIN), |(l, h), v| (l.min(v), h.max(v)));
        let (lo, hi) = if lo > hi { (-0.1, 0.1) } else { (lo, hi) };
        let mid = 0.5 * (lo + hi);
        let half = (0.55 * (hi - lo)).max(0.1);
        (mid - half)..(mid + half)
    };
    let (sx, sy, sz) = (span(0), span(1), span(2));
    let mut chart = ChartBuilder::on(&root)
        .caption("End-point path (shoulder frame, m)", ("sans-serif", 22))
        .margin(20)
        .build_cartesian_3d(sx.clone(), sz.clone(), sy.clone())
        .map_err(|e| anyhow!("{e}"))?;
    chart.with_projection(|mut p| {
        p.pitch = 0.5;
        p.yaw = 0.6;
        p.scale = 0.85;
        p.into_matrix()
    });
    let width = |r: &std::ops::Range<f64>| r.end - r.start;
    let (wx, wy, wz) = (width(&sx), width(&sy), width(&sz));
    chart
        .configure_axes()
        .x_labels(5)
        .y_labels(5)
        .z_labels(5)
        .x_formatter(&|v| tick_label(*v, wx))
        .y_formatter(&|v| tick_label(*v, wz))
        .z_formatter(&|v| tick_label(*v, wy))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    // The axes' names, at their far ends (plotters' 3D axes have no description of their own).
    let font = ("sans-serif", 18).into_font().color(&BLACK);
    for (text, at) in [
        ("x (m)", (sx.end, sz.start, sy.start)),
        ("z (m)", (sx.start, sz.end, sy.start)),
        ("y (m)", (sx.start, sz.start, sy.end)),
    ] {
        chart.draw_series(std::iter::once(Text::new(text, at, font.clone()))).map_err(|e| anyhow!("{e}"))?;
    }
    let finite = |v: &kinematics::Vector3| v.iter().all(|x| x.is_finite());
    // The actual path first, wide; the desired one on top of it, dashed, so that both show
    // where they coincide.
    let actual = COLORS[1];
    chart
        .draw_series(LineSeries::new(
            pts.iter().map(|r| r.x_true).filter(finite).map(|v| (v.x, v.z, v.y)),
            actual.stroke_width(4),
        ))
        .map_err(|e| anyhow!("{e}"))?
        .label("actual")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], actual.stroke_width(4)));
    let desired = COLORS[0];
    chart
        .draw_series(DashedLineSeries::new(
            pts.iter().map(|r| r.reference).filter(finite).map(|v| (v.x, v.z, v.y)),
            6,
            5,
            desired.stroke_width(2),
        ))
        .map_err(|e| anyhow!("{e}"))?
        .label("desired (dashed)")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], desired.stroke_width(2)));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    root.present().with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// The task-space run's figures: the path in 3-D and from above, the error, and its last 2 s.
fn task_space_figures(
    out: &mut impl FnMut(&str) -> PathBuf,
    trace: &[TraceRow],
    model_reading: bool,
) -> Result<()> {
    let axes = ["x", "y", "z"];
    path_3d(&out("path_3d.png"), trace)?;
    let xy = vec![
        Series {
            label: "desired".into(),
            points: decimate(trace).map(|r| (r.reference.x, r.reference.y)).collect(),
        },
        Series {
            label: "actual".into(),
            points: decimate(trace).map(|r| (r.x_true.x, r.x_true.y)).collect(),
        },
    ];
    line_chart(&out("path_xy.png"), "End-point path, top view", "x (m)", "y (m)", &xy)?;
    let mut err: Vec<Series> = (0..3)
        .map(|a| series(trace, format!("{} true", axes[a]), move |r| 1e3 * r.task_error()[a]))
        .collect();
    if model_reading {
        err.push(series(trace, "|E| in the model's coordinates", |r| 1e3 * r.task_error_model().norm()));
    }
    line_chart(&out("task_error.png"), "Task-space tracking error", "t (s)", "error (mm)", &err)?;
    let tail_from = trace.last().map_or(0.0, |r| r.t) - 2.0;
    let tail: Vec<TraceRow> = trace.iter().filter(|r| r.t >= tail_from).copied().collect();
    let err_tail: Vec<Series> = (0..3)
        .map(|a| series(&tail, format!("{} true", axes[a]), move |r| 1e3 * r.task_error()[a]))
        .collect();
    line_chart(
        &out("task_error_steady.png"),
        "Task-space error, last 2 s",
        "t (s)",
        "error (mm)",
        &err_tail,
    )?;
    Ok(())
}

/// Draws every figure of a run into `dir`; returns the files written.
pub fn draw_all(
    dir: &Path,
    trace: &[TraceRow],
    task_space: bool,
    model_reading: bool,
    effort_unit: &str,
) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let mut out = |name: &str| {
        let p = dir.join(name);
        files.push(p.clone());
        p
    };
    let applied: [Series; 3] =
        std::array::from_fn(|j| series(trace, format!("joint {}", j + 1), |r| r.applied[j]));
    let (effort_title, effort_label) = if effort_unit == "V" {
        ("Actuator input voltage", "voltage (V)")
    } else {
        ("Actuator torque command", "torque (N m)")
    };
    line_chart(&out("effort.png"), effort_title, "t (s)", effort_label, &applied)?;
    let joint_error: [Series; 3] =
        std::array::from_fn(|j| series(trace, format!("joint {}", j + 1), |r| r.joint_error()[j]));
    line_chart(&out("joint_error.png"), "Joint tracking error", "t (s)", "error (rad)", &joint_error)?;
    let theta_panels: [Vec<Series>; 3] = std::array::from_fn(|j| {
        (0..9).map(|k| series(trace, format!("theta{}", k + 1), move |r| r.theta[j][k])).collect()
    });
    per_joint_chart(&out("theta.png"), "Rule centres", "theta (V or N m)", theta_panels)?;
    // With a kinematic estimator: the model's factors while they are learned (the truth is 1).
    if trace.first().zip(trace.last()).is_some_and(|(a, b)| a.factors != b.factors) {
        let start: Vec<TraceRow> = trace.iter().take_while(|r| r.t <= 1.0).copied().collect();
        let names = ["a2", "a3", "d3", "d4"];
        let factors: Vec<Series> =
            (0..4).map(|k| series(&start, format!("{} factor", names[k]), move |r| r.factors[k])).collect();
        line_chart(
            &out("factors.png"),
            "The model's length factors as the estimator learns them (truth: 1)",
            "t (s)",
            "factor",
            &factors,
        )?;
    }
    if task_space {
        task_space_figures(&mut out, trace, model_reading)?;
    } else {
        let zero: [Series; 3] = std::array::from_fn(|j| {
            series(trace, format!("joint {}", j + 1), |r| r.theta[j][afc::fuzzy::ZERO_RULE])
        });
        line_chart(
            &out("theta_zero.png"),
            "Centre of the \"zero\" output set",
            "t (s)",
            "theta_Z (V)",
            &zero,
        )?;
    }
    Ok(files)
}

/// Through a payload's pick-up at `at_s`, as `pick_up.png`, from 1 s before to 4 s after: above,
/// log10 of the task error's norm (mm, floored at 1e-9) against the 0.1 mm line; below, how far
/// each joint's "zero" rule centre (the one the effort at rest comes from) has moved since the
/// pick-up, as the law takes up the new load.
pub fn pick_up_figure(dir: &Path, trace: &[TraceRow], at_s: f64) -> Result<PathBuf> {
    let window: Vec<TraceRow> =
        trace.iter().filter(|r| r.t >= at_s - 1.0 && r.t <= at_s + 4.0).copied().collect();
    let error = series(&window, "|E| (true)", |r| (1e3 * r.task_error().norm()).max(1e-9).log10());
    let (t0, t1) = (window.first().map_or(at_s, |r| r.t), window.last().map_or(at_s, |r| r.t));
    let line = Series { label: "0.1 mm".into(), points: vec![(t0, -1.0), (t1, -1.0)] };
    // The centres at the pick-up: the last row before it.
    let zero = afc::fuzzy::ZERO_RULE;
    let at =
        window.iter().rfind(|r| r.t < at_s).or(window.first()).map_or([0.0; 3], |r| r.theta.map(|t| t[zero]));
    let moved: Vec<Series> = (0..3)
        .map(|j| series(&window, format!("joint {}", j + 1), move |r| r.theta[j][zero] - at[j]))
        .collect();
    let path = dir.join("pick_up.png");
    {
        let root = BitMapBackend::new(&path, (SIZE.0, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let (top, bottom) = root.split_vertically(500);
        draw_lines(
            &top,
            &format!("Task error through the pick-up at {at_s} s"),
            "t (s)",
            "log10 of the error (mm)",
            &[error, line],
        )?;
        draw_lines(
            &bottom,
            "The law re-adapting: the zero rule's centre since the pick-up",
            "t (s)",
            "theta_Z - theta_Z(pick-up) (V or N m)",
            &moved,
        )?;
        root.present().with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(path)
}

/// The CDF of the steady error and the success rate against each DH factor and against the
/// steering margin, as `<prefix>sweep_cdf.png`, `<prefix>sweep_factors.png` and
/// `<prefix>sweep_margin.png`.
pub fn sweep_figures(
    out: &Path,
    trials: &[crate::sweep::Trial],
    range: [f64; 2],
    prefix: &str,
) -> Result<()> {
    let mut sorted: Vec<f64> = trials.iter().map(|t| t.outcome.steady_max_m * 1e3).collect();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len() as f64;
    let cdf = Series {
        label: "trials".into(),
        points: sorted.iter().enumerate().map(|(k, e)| (e.max(1e-6).log10(), (k + 1) as f64 / n)).collect(),
    };
    line_chart(
        &out.join(format!("{prefix}sweep_cdf.png")),
        "Steady-state true task error over random DH errors",
        "log10 of the last-2-s max error (mm)",
        "fraction of trials",
        &[cdf],
    )?;
    // Which length hurts most: the success rate in ten bins of each factor, over the range drawn.
    let names = ["a2", "a3", "d3", "d4"];
    let by_factor: Vec<Series> = (0..4)
        .map(|f| Series {
            label: names[f].into(),
            points: success_in_bins(trials, range, 10, |t| t.dh_factors[f]),
        })
        .collect();
    line_chart(
        &out.join(format!("{prefix}sweep_factors.png")),
        "Success (stable, < 0.1 mm) against each DH length factor",
        "factor of the controller's length (true = 1)",
        "fraction of trials that succeed",
        &by_factor,
    )?;
    // Why: success against the steering margin of the model (see sweep::Steering), in bins of
    // 0.125 over [-1, 1.5]; a margin below -1 (a near-singular Jhat reaches -150) counts in the
    // first bin, above 1.5 in the last.
    line_chart(
        &out.join(format!("{prefix}sweep_margin.png")),
        "Success against the model's steering margin, min eig of sym(J Jhat^-1) on the circle",
        "steering margin (1 = exact model, < 0 = some direction steered wrong)",
        "fraction of trials that succeed",
        &[Series {
            label: "trials".into(),
            points: success_in_bins(trials, [-1.0, 1.5], 20, |t| t.steering.gain_margin),
        }],
    )?;
    Ok(())
}

/// Success over the plant the trials drew, as `<prefix>sweep_plant.png`: a cell per payload and
/// friction bin (6 x 6 over the ranges drawn), coloured from red (none succeed) to green (all),
/// with the cell's success rate and count; `what` (the scenario and its overrides) heads it.
pub fn sweep_plant_figure(
    out: &Path,
    trials: &[crate::sweep::Trial],
    prefix: &str,
    what: &str,
) -> Result<PathBuf> {
    const BINS: usize = 6;
    let drawn: Vec<(f64, f64, bool)> = trials
        .iter()
        .filter_map(|t| t.plant.map(|p| (p.payload_kg, p.friction_scale, t.outcome.success)))
        .collect();
    let span = |f: &dyn Fn(&(f64, f64, bool)) -> f64| {
        let (lo, hi) =
            drawn.iter().map(f).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        if lo < hi { (lo, hi) } else { (lo - 0.5, lo + 0.5) }
    };
    let ((x0, x1), (y0, y1)) = (span(&|d| d.0), span(&|d| d.1));
    let bin = |v: f64, lo: f64, hi: f64| (((v - lo) / (hi - lo) * BINS as f64) as usize).min(BINS - 1);
    let mut cells = [[(0usize, 0usize); BINS]; BINS];
    for &(m, f, ok) in &drawn {
        let c = &mut cells[bin(m, x0, x1)][bin(f, y0, y1)];
        c.0 += usize::from(ok);
        c.1 += 1;
    }
    let path = out.join(format!("{prefix}sweep_plant.png"));
    let root = BitMapBackend::new(&path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{what}: success (stable, < 0.1 mm over the last 2 s, no drive saturated after {} s)",
                crate::sweep::TRANSIENT_S
            ),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(75)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("payload picked up (kg)")
        .y_desc("friction scale")
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    let (w, h) = ((x1 - x0) / BINS as f64, (y1 - y0) / BINS as f64);
    for (i, row) in cells.iter().enumerate() {
        for (j, &(ok, n)) in row.iter().enumerate() {
            if n == 0 {
                continue;
            }
            let rate = ok as f64 / n as f64;
            let colour = RGBColor((255.0 * (1.0 - rate)) as u8, (200.0 * rate) as u8, 60);
            let (cx, cy) = (x0 + w * i as f64, y0 + h * j as f64);
            chart
                .draw_series([Rectangle::new([(cx, cy), (cx + w, cy + h)], colour.mix(0.8).filled())])
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .draw_series([Text::new(
                    format!("{:.0} % of {n}", rate * 100.0),
                    (cx + 0.2 * w, cy + 0.55 * h),
                    ("sans-serif", 15),
                )])
                .map_err(|e| anyhow!("{e}"))?;
        }
    }
    root.present().with_context(|| format!("writing {}", path.display()))?;
    drop(chart);
    drop(root);
    Ok(path)
}

/// The success rate of the trials in `bins` equal bins of `value` over `[lo, hi]` (the last bin
/// closed; values outside clamped into the end bins, NaN left out), as (bin centre, rate) for
/// every bin that holds a trial.
fn success_in_bins(
    trials: &[crate::sweep::Trial],
    [lo, hi]: [f64; 2],
    bins: usize,
    value: impl Fn(&crate::sweep::Trial) -> f64,
) -> Vec<(f64, f64)> {
    let width = (hi - lo) / bins as f64;
    (0..bins)
        .filter_map(|bin| {
            let from = lo + width * bin as f64;
            let in_bin: Vec<&crate::sweep::Trial> = trials
                .iter()
                .filter(|t| {
                    let v = value(t).clamp(lo, hi);
                    v >= from && (v < from + width || bin == bins - 1)
                })
                .collect();
            (!in_bin.is_empty()).then(|| {
                let ok = in_bin.iter().filter(|t| t.outcome.success).count() as f64;
                (from + 0.5 * width, ok / in_bin.len() as f64)
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::tick_label;

    #[test]
    fn ticks_a_tenth_of_the_span_apart_read_differently() {
        for span in [0.3, 1.0, 2.0, 5.0, 7.0, 10.0, 37.0, 5000.0] {
            let step = span / 10.0;
            let labels: Vec<String> = (0..=10).map(|k| tick_label(4.0 + k as f64 * step, span)).collect();
            for pair in labels.windows(2) {
                assert_ne!(pair[0], pair[1], "span {span}: {labels:?}");
            }
        }
        assert_eq!(tick_label(-1e-17, 1.0), "0.0");
        assert_eq!(tick_label(4.5, 5.0), "4.5");
    }
}
