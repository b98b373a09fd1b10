//! The dashboard drawn on ratatui's TestBackend from a recorded run: the real controller and
//! plant (the simulator's run of scenario D), turned into the telemetry points the monitor
//! publishes, with a status as the monitor sends it.

use monitor::live::{Fault, LiveView, Stalls, Status, TelemetryPoint};
use monitor::tui::{Header, PANES, draw};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use record::hgrm::Percentiles;

/// Points at 100 Hz from 3 s of scenario D.
fn recorded() -> Vec<TelemetryPoint> {
    recorded_for(3.0)
}

/// Points at 100 Hz from `seconds` of scenario D.
fn recorded_for(seconds: f64) -> Vec<TelemetryPoint> {
    let scenario = sim::Scenario::load("D", &[]).unwrap();
    let run = sim::run(&scenario, Some(seconds), |_| {}).unwrap();
    run.trace
        .iter()
        .enumerate()
        .step_by(10)
        .map(|(k, r)| TelemetryPoint {
            cycle: k as u64,
            t_s: r.t,
            x: r.x_true.into(),
            x_d: r.reference.into(),
            error: r.task_error().norm(),
            effort: r.command.into(),
            applied: r.applied.into(),
            saturated: r.saturated,
            flags: 0,
            wake_us: 40.0 + (k % 7) as f64,
            compute_us: 0.8,
            state_age_us: 5.0,
            late_cycles: 2,
            theta: r.theta,
            factors: r.factors,
        })
        .collect()
}

fn status() -> Status {
    Status {
        scenario: "D".into(),
        namespace: "test".into(),
        elapsed_s: 3.0,
        task_space: true,
        effort_unit: "V".into(),
        effort_limit: Some([40.0; 3]),
        samples: 9000,
        lost: 7,
        rows: 3000,
        wake_us: Percentiles { p50: 41.0, p99: 63.0, p999: 88.0, max: 412.0, count: 3000 },
        state_wake_us: Percentiles::default(),
        deadline_misses: 2,
        error: Some(3.4e-5),
        faults: vec![Fault {
            kind: record::summary::FaultKind::PlantLost,
            count: 3,
            first_s: 1.25,
            last_s: 2.5,
            ..Fault::default()
        }],
        stalls: Stalls { steal_ms: Some(30.0), plant_late_wakeups: 2, controller_late_wakeups: 1 },
    }
}

fn render(view: &LiveView) -> Vec<String> {
    let mut terminal = Terminal::new(TestBackend::new(120, 40)).unwrap();
    terminal
        .draw(|f| {
            draw(f, view, &Header { source: "namespace test".into(), elapsed_s: 3.0, estop: Some(false) })
        })
        .unwrap();
    let buffer = terminal.backend().buffer().clone();
    (0..buffer.area.height)
        .map(|y| (0..buffer.area.width).map(|x| buffer[(x, y)].symbol().to_owned()).collect::<String>())
        .collect()
}

/// The view after `points` and [`status`].
fn view_of(points: &[TelemetryPoint]) -> LiveView {
    let mut view = LiveView::default();
    for p in points {
        view.point(*p);
    }
    view.status(status());
    view
}

#[test]
fn the_dashboard_shows_every_pane_with_the_recorded_numbers() {
    let points = recorded();
    let screen = render(&view_of(&points));
    let text = screen.join("\n");
    for pane in PANES {
        assert!(text.contains(pane), "pane {pane} missing:\n{text}");
    }
    let last = points.last().unwrap();
    // The 27 rule centres of the last point, each at its place in its joint's line.
    for j in 0..3 {
        let line =
            screen.iter().find(|l| l.starts_with(&format!("│J{} ", j + 1))).expect("a theta line per joint");
        let shown: Vec<f64> = line.split(['│', ' ']).filter_map(|w| w.parse().ok()).collect();
        let expected: Vec<f64> = last.theta[j].iter().map(|v| format!("{v:.2}").parse().unwrap()).collect();
        assert_eq!(shown, expected, "theta of joint {}: {line}", j + 1);
    }
    // The model's factors in the theta pane's title (D's fixed 1.5x model).
    assert!(text.contains("model factors a2 1.5000 a3 1.5000 d3 1.5000 d4 1.5000"), "{text}");
    // The applied effort of each joint against the 40 V limit.
    for j in 0..3 {
        let label = format!("J{} applied {:+7.2} / 40.0", j + 1, last.applied[j]);
        assert!(text.contains(&label), "{label} missing:\n{text}");
    }
    // The latest error (mm), the latency percentiles, misses, losses and the fault with its times.
    assert!(text.contains(&format!("now {:.4}", last.error * 1e3)), "{text}");
    assert!(text.contains("p50 41  p99 63  p99.9 88  max 412"), "{text}");
    assert!(text.contains("deadline misses 2   lost samples 7"), "{text}");
    assert!(text.contains("stalls: steal 30 ms, late wake-ups p/c 2/1"), "{text}");
    assert!(text.contains("plant_lost x3  first 1.250 s  last 2.500 s"), "{text}");
    assert!(text.contains("LIVE"));
}

#[test]
fn a_frozen_view_keeps_its_picture_while_points_arrive() {
    let points = recorded();
    let (first, rest) = points.split_at(points.len() / 2);
    let mut view = LiveView::default();
    for p in first {
        view.point(*p);
    }
    view.status(status());
    view.toggle_freeze();
    let frozen = render(&view);
    for p in rest {
        view.point(*p);
    }
    let mut later = status();
    later.deadline_misses = 99;
    view.status(later);
    let still = render(&view);
    assert_eq!(frozen, still, "a frozen view must not move");
    assert!(still.join("\n").contains("FROZEN"));
    assert_eq!(view.received, points.len() as u64, "points are still counted");
    view.toggle_freeze();
    view.point(*rest.last().unwrap());
    assert_ne!(render(&view), still, "unfrozen, it moves again");
}

#[test]
fn an_empty_view_says_so_instead_of_failing() {
    let text = render(&LiveView::default()).join("\n");
    for pane in PANES {
        assert!(text.contains(pane), "pane {pane} missing:\n{text}");
    }
    assert!(text.contains("no status yet"));
}

#[test]
fn the_steady_error_reads_beside_the_start_up_transient_on_a_log_axis() {
    // 10 s of D: a 44 mm transient, then a steady error of some 0.01 mm.
    let points = recorded_for(10.0);
    let screen = render(&view_of(&points));
    let text = screen.join("\n");
    let title = screen.iter().position(|l| l.contains("task error (mm, log)")).expect("the log-axis title");
    // The chart's rows: `│label│plot││effort…`, down to the x axis.
    let rows: Vec<(String, Vec<char>)> = screen[title + 1..]
        .iter()
        .take_while(|l| !l.contains('└'))
        .map(|l| {
            let mut cells = l.split('│');
            let label = cells.nth(1).unwrap_or("").trim().to_owned();
            (label, cells.next().unwrap_or("").chars().collect())
        })
        .collect();
    let row_of =
        |label: &str| rows.iter().position(|r| r.0 == label).unwrap_or_else(|| panic!("no {label}:\n{text}"));
    let decades: Vec<usize> = ["100", "10", "1", "0.1", "0.01"].iter().map(|l| row_of(l)).collect();
    assert!(
        decades.windows(2).all(|w| w[0] < w[1]),
        "a label per decade, largest on top: {decades:?}\n{text}"
    );
    // Where the line is drawn in a column: its lowest and highest rows.
    let drawn = |column: usize| -> Vec<usize> {
        rows.iter()
            .enumerate()
            .filter(|(_, r)| r.1.get(column).is_some_and(|c| *c != ' '))
            .map(|(k, _)| k)
            .collect()
    };
    let last_column = rows.iter().map(|r| r.1.iter().rposition(|c| *c != ' ').unwrap_or(0)).max().unwrap();
    let now = *drawn(last_column).last().unwrap();
    let last = points.last().unwrap().error * 1e3;
    assert!(last < 0.1, "D's steady error: {last} mm");
    assert!(now > row_of("0.1"), "the steady error ({last:.4} mm) sits below the 0.1 mm line:\n{text}");
    let peak = (1..last_column).flat_map(drawn).min().unwrap();
    assert!(peak < row_of("10"), "the transient's peak reads above 10 mm:\n{text}");
}
