//! Read-only telemetry over Zenoh, for other machines (feature `zenoh`).
//!
//! The monitor publishes; the loop processes never touch the network. Key expressions, all JSON:
//!
//! - `puma/<ns>/telemetry`: [`TelemetryPoint`], downsampled (100 Hz by default);
//! - `puma/<ns>/status`: [`Status`], once a second;
//! - `puma/<ns>/summary`: the run's `summary.json`, once, at the end.
//!
//! Nothing is subscribed to on the publishing side, so no command can enter the machine this
//! way. Sessions are peers with multicast scouting off: the endpoints are named
//! (`--zenoh-listen tcp/0.0.0.0:7447` on the robot's side, `--zenoh-connect tcp/HOST:7447` on
//! the operator's), which is also what a firewall rule needs.
//!
//! Why not iceoryx2's own Zenoh tunnel: in 0.9.3 it opens a publisher on every service it
//! bridges, and the trio's services allow one publisher each (a second plant or controller is
//! refused by design), so the tunnel cannot join them; and a tunnel carries samples in both
//! directions, commands included, where this path must be read-only.

use crate::live::{LiveView, Status, TelemetryPoint};
use crate::tui::{Dashboard, Header, Key};
use anyhow::{Context, Result, anyhow, bail};
use std::io::Write;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// The key prefix of a namespace.
pub fn prefix(ns: &str) -> Result<String> {
    if ns.is_empty() || ns.chars().any(|c| matches!(c, '*' | '$' | '#' | '?' | '/')) {
        bail!("--ns `{ns}`: a Zenoh key chunk cannot be empty or hold * $ # ? /");
    }
    Ok(format!("puma/{ns}"))
}

fn config(listen: &[String], connect: &[String]) -> Result<zenoh::Config> {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, key: &str, value: String| {
        c.insert_json5(key, &value).map_err(|e| anyhow!("Zenoh configuration {key} = {value}: {e}"))
    };
    set(&mut c, "mode", "\"peer\"".into())?;
    set(&mut c, "scouting/multicast/enabled", "false".into())?;
    set(&mut c, "listen/endpoints", serde_json::to_string(listen)?)?;
    set(&mut c, "connect/endpoints", serde_json::to_string(connect)?)?;
    Ok(c)
}

fn open(listen: &[String], connect: &[String]) -> Result<zenoh::Session> {
    zenoh::open(config(listen, connect)?)
        .wait()
        .map_err(|e| anyhow!("opening a Zenoh session (listen {listen:?}, connect {connect:?}): {e}"))
}

/// The publishing side, in the monitor that records.
pub struct Publisher {
    _session: zenoh::Session,
    telemetry: zenoh::pubsub::Publisher<'static>,
    status: zenoh::pubsub::Publisher<'static>,
    summary: zenoh::pubsub::Publisher<'static>,
}

impl Publisher {
    /// Opens the session and declares the three publishers.
    pub fn open(ns: &str, listen: &[String], connect: &[String]) -> Result<Self> {
        let prefix = prefix(ns)?;
        let session = open(listen, connect)?;
        let declare = |what: &str| {
            session
                .declare_publisher(format!("{prefix}/{what}"))
                .wait()
                .map_err(|e| anyhow!("declaring the Zenoh publisher {prefix}/{what}: {e}"))
        };
        Ok(Self {
            telemetry: declare("telemetry")?,
            status: declare("status")?,
            summary: declare("summary")?,
            _session: session,
        })
    }

    fn put(publisher: &zenoh::pubsub::Publisher<'static>, value: &impl serde::Serialize) {
        // A failed put is the network's business, never the recorder's: it is dropped.
        if let Ok(bytes) = serde_json::to_vec(value) {
            let _ = publisher.put(bytes).wait();
        }
    }

    /// Publishes a downsampled point.
    pub fn telemetry(&self, p: &TelemetryPoint) {
        Self::put(&self.telemetry, p);
    }

    /// Publishes the status.
    pub fn status(&self, s: &Status) {
        Self::put(&self.status, s);
    }

    /// Publishes the final summary.
    pub fn summary(&self, s: &serde_json::Value) {
        Self::put(&self.summary, s);
        // Give the transport a moment to send it before the session closes.
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// The viewing side: `puma-monitor --zenoh-connect ENDPOINT --ns NAME` without `--out`. With a
/// dashboard it shows the same view as the local one; without, it prints every sample as a
/// JSON line `{"key": ..., "value": ...}` on stdout. It ends when the run's summary arrives
/// (without a dashboard), on `q`, or on SIGINT.
pub fn view(
    ns: &str,
    listen: &[String],
    connect: &[String],
    mut dashboard: Option<Dashboard>,
    quiet: bool,
) -> Result<()> {
    if listen.is_empty() && connect.is_empty() {
        bail!(
            "without --out the monitor views a remote one: give --zenoh-connect ENDPOINT (or --zenoh-listen)"
        );
    }
    let prefix = prefix(ns)?;
    let session = open(listen, connect)?;
    let subscriber = session
        .declare_subscriber(format!("{prefix}/**"))
        .with(zenoh::handlers::FifoChannel::new(16_384))
        .wait()
        .map_err(|e| anyhow!("subscribing to {prefix}/**: {e}"))?;
    realtime::ready("puma-monitor");
    if !quiet {
        eprintln!("puma-monitor: viewing {prefix}/** over Zenoh (connect {connect:?}, listen {listen:?})");
    }
    let started = Instant::now();
    let mut view = LiveView::default();
    let source = format!("zenoh {} ns {ns}", connect.first().or(listen.first()).map_or("", String::as_str));
    let mut next_frame = started;
    let mut stdout = std::io::stdout().lock();
    loop {
        if realtime::signals::termination_requested() {
            break;
        }
        if let Ok(Some(sample)) = subscriber.recv_timeout(Duration::from_millis(20)) {
            let key = sample.key_expr().as_str().rsplit('/').next().unwrap_or("").to_owned();
            let bytes = sample.payload().to_bytes();
            let value: serde_json::Value = match serde_json::from_slice(&bytes) {
                Ok(v) => v,
                Err(e) => {
                    eprintln!("puma-monitor: ignoring a sample on {}: not JSON ({e})", sample.key_expr());
                    continue;
                }
            };
            if dashboard.is_none() {
                writeln!(stdout, "{}", serde_json::json!({ "key": key, "value": value }))
                    .context("writing to stdout")?;
            }
            match key.as_str() {
                "telemetry" => match serde_json::from_value::<TelemetryPoint>(value) {
                    Ok(p) => view.point(p),
                    Err(e) => eprintln!("puma-monitor: ignoring a telemetry sample: {e}"),
                },
                "status" => match serde_json::from_value::<Status>(value) {
                    Ok(s) => view.status(s),
                    Err(e) => eprintln!("puma-monitor: ignoring a status sample: {e}"),
                },
                "summary" => {
                    view.ended = true;
                    if dashboard.is_none() {
                        break;
                    }
                }
                _ => {}
            }
        }
        if let Some(d) = dashboard.as_mut()
            && Instant::now() >= next_frame
        {
            next_frame = Instant::now() + Duration::from_millis(66);
            for key in d.keys().unwrap_or_default() {
                match key {
                    // The viewer has no command path: q ends the viewer, not the run.
                    Key::Quit => realtime::signals::request_termination(),
                    Key::Freeze => view.toggle_freeze(),
                }
            }
            // Read-only: a remote view sends no e-stop.
            let header =
                Header { source: source.clone(), elapsed_s: started.elapsed().as_secs_f64(), estop: None };
            if let Err(e) = d.draw(&view, &header) {
                eprintln!("puma-monitor: the dashboard failed ({e})");
                dashboard = None;
            }
        }
    }
    stdout.flush().ok();
    if let Some(d) = dashboard {
        d.close(&[format!("puma-monitor: viewed {} telemetry samples of {prefix}", view.received)]);
    }
    Ok(())
}
