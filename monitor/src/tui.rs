//! The live dashboard (ratatui): task error (on a log axis), effort against the limits, the 27 rule centres,
//! the controller's wake-up latency and the faults, redrawn about 15 times a second from a
//! [`LiveView`]. Keys: `q` stops, `p` freezes the view.
//!
//! [`draw`] only reads the view, so tests draw recorded data on ratatui's `TestBackend`. The
//! [`Dashboard`] owns the terminal: it draws on `/dev/tty` (so the process's stdout and stderr
//! stay its log), in raw mode on the alternate screen, and puts the terminal back when dropped.

use crate::live::{CHART_WINDOW_S, LiveView};
use ratatui::Frame;
use ratatui::backend::CrosstermBackend;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use ratatui::crossterm::terminal::{
    EnterAlternateScreen, LeaveAlternateScreen, disable_raw_mode, enable_raw_mode,
};
use ratatui::crossterm::{cursor, execute};
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Block, Chart, Dataset, Gauge, GraphType, Paragraph, Sparkline};
use std::fs::File;
use std::io::{self, IsTerminal};
use std::time::Duration;

/// The panes' titles, as the tests look for them.
pub const PANES: [&str; 5] = ["task error", "effort", "theta", "wake-up", "faults"];

/// What a key asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    /// `q`, Esc or Ctrl-C: stop.
    Quit,
    /// `p`: freeze or unfreeze.
    Freeze,
    /// `e`: engage the plant's e-stop.
    Estop,
    /// `R` (shifted, so that it is not hit by chance): release the e-stop.
    Release,
}

/// The header line's facts.
#[derive(Debug, Clone, Default)]
pub struct Header {
    /// Where the data comes from: the namespace, or the Zenoh endpoint.
    pub source: String,
    /// Seconds since the monitor started.
    pub elapsed_s: f64,
    /// The plant's e-stop as the last state showed it; `None` where this dashboard cannot
    /// send one (a remote view).
    pub estop: Option<bool>,
}

/// The unit the error is shown in: mm in task space, mrad in joint space.
fn unit(view: &LiveView) -> &'static str {
    if view.status.as_ref().is_none_or(|s| s.task_space) { "mm" } else { "mrad" }
}

/// Draws the whole dashboard.
pub fn draw(frame: &mut Frame, view: &LiveView, header: &Header) {
    let [top, upper, middle, lower] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Min(8),
        Constraint::Length(5),
        Constraint::Length(8),
    ])
    .areas(frame.area());
    draw_header(frame, top, view, header);
    let [chart, effort] =
        Layout::horizontal([Constraint::Percentage(62), Constraint::Percentage(38)]).areas(upper);
    draw_error(frame, chart, view);
    draw_effort(frame, effort, view);
    draw_theta(frame, middle, view);
    let [wake, faults] =
        Layout::horizontal([Constraint::Percentage(55), Constraint::Percentage(45)]).areas(lower);
    draw_wake(frame, wake, view);
    draw_faults(frame, faults, view);
}

fn draw_header(frame: &mut Frame, area: Rect, view: &LiveView, header: &Header) {
    let scenario = view.status.as_ref().map_or("?", |s| s.scenario.as_str());
    let t = view.latest().map_or(f64::NAN, |p| p.t_s);
    let state = match (view.ended, view.frozen) {
        (true, _) => Span::styled(" ENDED ", Style::new().fg(Color::Black).bg(Color::Yellow)),
        (false, true) => Span::styled(" FROZEN ", Style::new().fg(Color::Black).bg(Color::Cyan)),
        (false, false) => Span::styled(" LIVE ", Style::new().fg(Color::Black).bg(Color::Green)),
    };
    let mut spans = vec![state];
    if header.estop == Some(true) {
        spans.push(Span::styled(" E-STOP ", Style::new().fg(Color::White).bg(Color::Red)));
    }
    let keys = match header.estop {
        Some(_) => "q: stop  p: freeze  e: e-stop  R: release",
        None => "q: stop  p: freeze",
    };
    spans.push(Span::raw(format!(
        " puma-monitor  scenario {scenario}  {}  plant t {t:.1} s  up {:.0} s   {keys}",
        header.source, header.elapsed_s
    )));
    let line = Line::from(spans);
    frame.render_widget(Paragraph::new(line), area);
}

/// The lowest decade the error axis goes down to (display units: 1 nm, or 1 nrad).
const ERROR_FLOOR_DECADE: i32 = -6;

/// The error on a log axis, so that the steady error (0.03 mm in D) reads beside an 85 mm
/// start-up transient: a label per decade, from the last second's smallest error to the
/// largest shown.
fn draw_error(frame: &mut Frame, area: Rect, view: &LiveView) {
    let small = unit(view);
    let series = view.error_series();
    let latest = series.last().map_or(f64::NAN, |p| p.1);
    let (t1, ymax) = series.iter().fold((0.0f64, 0.0f64), |(t, y), p| (t.max(p.0), y.max(p.1)));
    let t0 = (t1 - CHART_WINDOW_S).max(series.first().map_or(0.0, |p| p.0));
    // The axis goes down to the last second's smallest error: what a user watches for. Older,
    // smaller errors (the start, at rest on the path) sit on the axis's floor.
    let recent_min =
        series.iter().filter(|p| p.0 >= t1 - 1.0 && p.1 > 0.0).map(|p| p.1).fold(f64::INFINITY, f64::min);
    let (lo, hi) = decades(recent_min, ymax);
    let floor = 10f64.powi(lo);
    let logged: Vec<(f64, f64)> = series.iter().map(|&(t, e)| (t, e.max(floor).log10())).collect();
    let title = format!("task error ({small}, log): now {}, max shown {}", figure(latest), figure(ymax));
    let chart = Chart::new(vec![
        Dataset::default()
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(Style::new().fg(Color::Yellow))
            .data(&logged),
    ])
    .block(Block::bordered().title(title))
    .x_axis(
        Axis::default().bounds([t0, t1.max(t0 + 1e-3)]).labels([format!("{t0:.1} s"), format!("{t1:.1} s")]),
    )
    .y_axis(Axis::default().bounds([f64::from(lo), f64::from(hi)]).labels((lo..=hi).map(decade_label)));
    frame.render_widget(chart, area);
}

/// The decades the axis spans: from below `min` (not under [`ERROR_FLOOR_DECADE`]) to above
/// `max`, at least one.
fn decades(min: f64, max: f64) -> (i32, i32) {
    if !(max > 0.0 && min.is_finite()) {
        return (-2, 0);
    }
    let lo = (min.log10().floor() as i32).max(ERROR_FLOOR_DECADE);
    let hi = (max.log10().ceil() as i32).max(lo + 1);
    (lo, hi)
}

/// `10^d` as a label: `1e-4`, `0.001`, `1`, `100`.
fn decade_label(d: i32) -> String {
    match d {
        ..-3 => format!("1e{d}"),
        -3..0 => format!("{:.*}", (-d) as usize, 10f64.powi(d)),
        _ => format!("{:.0}", 10f64.powi(d)),
    }
}

/// An error for the title: four decimals, or three significant digits below 0.001.
fn figure(v: f64) -> String {
    if v.abs() < 1e-3 && v != 0.0 { format!("{v:.2e}") } else { format!("{v:.4}") }
}

fn draw_effort(frame: &mut Frame, area: Rect, view: &LiveView) {
    let status = view.status.as_ref();
    let unit = status.map_or("", |s| s.effort_unit.as_str());
    let limit = status.and_then(|s| s.effort_limit);
    let title = match limit {
        Some(l) => format!("effort ({unit}, limit {:.0})", l[0]),
        None => format!("effort ({unit}, against the largest seen)"),
    };
    let block = Block::bordered().title(title);
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let rows = Layout::vertical([Constraint::Length(1); 6]).split(inner);
    let latest = view.latest();
    let largest: [f64; 3] = std::array::from_fn(|j| {
        view.points.iter().map(|p| p.applied[j].abs()).filter(|v| v.is_finite()).fold(1e-9, f64::max)
    });
    for j in 0..3 {
        let command = latest.map_or(f64::NAN, |p| p.effort[j]);
        let applied = latest.map_or(f64::NAN, |p| p.applied[j]);
        let saturated = latest.is_some_and(|p| p.saturated[j]);
        let full = limit.map_or(largest[j], |l| l[j]);
        let ratio = if applied.is_finite() { (applied.abs() / full).clamp(0.0, 1.0) } else { 0.0 };
        let color = if saturated { Color::Red } else { Color::Green };
        let label = format!(
            "J{} applied {applied:+7.2} / {full:.1}  command {command:+8.2}{}",
            j + 1,
            if saturated { "  SAT" } else { "" }
        );
        if let Some(&row) = rows.get(2 * j) {
            frame.render_widget(
                Gauge::default().gauge_style(Style::new().fg(color)).ratio(ratio).label(label),
                row,
            );
        }
    }
}

/// Diverging colour of a rule centre: blue for negative, red for positive.
fn heat(v: f64, scale: f64) -> Color {
    if !v.is_finite() {
        return Color::Magenta;
    }
    let a = (v.abs() / scale).clamp(0.0, 1.0);
    let fade = (255.0 * (1.0 - a)) as u8;
    if v >= 0.0 { Color::Rgb(255, fade, fade) } else { Color::Rgb(fade, fade, 255) }
}

fn draw_theta(frame: &mut Frame, area: Rect, view: &LiveView) {
    let theta = view.latest().map(|p| p.theta);
    let scale = theta
        .map_or(1.0, |t| t.iter().flatten().filter(|v| v.is_finite()).fold(1e-9f64, |m, v| m.max(v.abs())));
    let mut lines = Vec::new();
    for j in 0..3 {
        let mut spans = vec![Span::raw(format!("J{} ", j + 1))];
        for k in 0..9 {
            let v = theta.map_or(f64::NAN, |t| t[j][k]);
            spans.push(Span::styled(
                format!("{v:7.2}"),
                Style::new().fg(Color::Black).bg(heat(v, scale)).add_modifier(Modifier::BOLD),
            ));
            spans.push(Span::raw(" "));
        }
        lines.push(Line::from(spans));
    }
    let factors = view.latest().map_or([f64::NAN; 4], |p| p.factors);
    let title = format!(
        "theta (27 rule centres, colour scale +-{scale:.1})  model factors a2 {:.4} a3 {:.4} d3 {:.4} d4 {:.4}",
        factors[0], factors[1], factors[2], factors[3]
    );
    frame.render_widget(Paragraph::new(lines).block(Block::bordered().title(title)), area);
}

fn draw_wake(frame: &mut Frame, area: Rect, view: &LiveView) {
    let pacing = view.status.as_ref().map(|s| s.pacing_wake());
    let title = match pacing {
        Some(("state to wake", _)) => "wake-up (controller, us after the state)",
        _ => "wake-up (controller, us)",
    };
    let block = Block::bordered().title(title);
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let [text, spark] = Layout::vertical([Constraint::Length(2), Constraint::Min(1)]).areas(inner);
    let line = match pacing {
        Some((_, w)) => {
            format!(
                "p50 {:.0}  p99 {:.0}  p99.9 {:.0}  max {:.0}  (n {})",
                w.p50, w.p99, w.p999, w.max, w.count
            )
        }
        None => "no status yet".to_owned(),
    };
    let now = view
        .latest()
        .map_or(String::new(), |p| format!("latest {:.0}  compute {:.1}", p.wake_us, p.compute_us));
    frame.render_widget(Paragraph::new(vec![Line::from(line), Line::from(now)]), text);
    let data = view.wake_series(spark.width as usize);
    frame.render_widget(Sparkline::default().data(&data).style(Style::new().fg(Color::Cyan)), spark);
}

fn draw_faults(frame: &mut Frame, area: Rect, view: &LiveView) {
    let mut lines = Vec::new();
    match view.status.as_ref() {
        Some(s) => {
            lines
                .push(Line::from(format!("deadline misses {}   lost samples {}", s.deadline_misses, s.lost)));
            lines.push(Line::from(s.stalls.compact()));
            if s.faults.is_empty() {
                lines.push(Line::from("none"));
            }
            for f in &s.faults {
                lines.push(Line::from(Span::styled(
                    format!("{} x{}  first {:.3} s  last {:.3} s", f.kind, f.count, f.first_s, f.last_s),
                    Style::new().fg(Color::Red),
                )));
            }
        }
        None => lines.push(Line::from("no status yet")),
    }
    frame.render_widget(Paragraph::new(lines).block(Block::bordered().title("faults")), area);
}

/// The terminal, taken over for the dashboard.
pub struct Dashboard {
    terminal: ratatui::Terminal<CrosstermBackend<File>>,
    restored: bool,
}

impl Dashboard {
    /// Takes over the controlling terminal, or says why it cannot (no terminal: CI, a pipe, a
    /// service).
    pub fn open() -> io::Result<Self> {
        let tty = File::options().read(true).write(true).open("/dev/tty")?;
        if !tty.is_terminal() {
            return Err(io::Error::other("/dev/tty is not a terminal"));
        }
        enable_raw_mode()?;
        let mut out = tty.try_clone()?;
        if let Err(e) = execute!(out, EnterAlternateScreen, cursor::Hide) {
            let _ = disable_raw_mode();
            return Err(e);
        }
        let terminal = ratatui::Terminal::new(CrosstermBackend::new(tty))?;
        Ok(Self { terminal, restored: false })
    }

    /// Draws one frame.
    pub fn draw(&mut self, view: &LiveView, header: &Header) -> io::Result<()> {
        self.terminal.draw(|f| draw(f, view, header)).map(|_| ())
    }

    /// The keys pressed since the last call.
    pub fn keys(&mut self) -> io::Result<Vec<Key>> {
        let mut keys = Vec::new();
        while event::poll(Duration::ZERO)? {
            if let Event::Key(k) = event::read()?
                && k.kind == KeyEventKind::Press
            {
                match k.code {
                    KeyCode::Char('q') | KeyCode::Esc => keys.push(Key::Quit),
                    KeyCode::Char('c') if k.modifiers.contains(KeyModifiers::CONTROL) => keys.push(Key::Quit),
                    KeyCode::Char('p') => keys.push(Key::Freeze),
                    KeyCode::Char('e') => keys.push(Key::Estop),
                    KeyCode::Char('R') => keys.push(Key::Release),
                    _ => {}
                }
            }
        }
        Ok(keys)
    }

    /// Gives the terminal back and prints `lines` on it, where they stay after the run.
    pub fn close(mut self, lines: &[String]) {
        self.restore();
        use std::io::Write;
        let out = self.terminal.backend_mut();
        for l in lines {
            let _ = writeln!(out, "{l}\r");
        }
        let _ = out.flush();
    }

    fn restore(&mut self) {
        // Leaving the alternate screen twice would move the cursor back over what `close`
        // printed.
        if std::mem::replace(&mut self.restored, true) {
            return;
        }
        let _ = disable_raw_mode();
        let _ = execute!(self.terminal.backend_mut(), LeaveAlternateScreen, cursor::Show);
    }
}

impl Drop for Dashboard {
    fn drop(&mut self) {
        self.restore();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_axis_spans_whole_decades_around_the_errors() {
        assert_eq!(decades(0.02, 85.0), (-2, 2));
        assert_eq!(decades(0.1, 0.1), (-1, 0), "at least one decade");
        assert_eq!(decades(1e-9, 1e-6), (ERROR_FLOOR_DECADE, ERROR_FLOOR_DECADE + 1), "floored");
        assert_eq!(decades(f64::INFINITY, 0.0), (-2, 0), "no error yet");
        let labels: Vec<String> = (-5..=2).map(decade_label).collect();
        assert_eq!(labels, ["1e-5", "1e-4", "0.001", "0.01", "0.1", "1", "10", "100"]);
        assert_eq!([figure(0.0341), figure(3.2e-5), figure(0.0)], ["0.0341", "3.20e-5", "0.0000"]);
    }
}
