//! Read-only telemetry over Zenoh, for other machines (feature `zenoh`).
//!
//! The monitor publishes; the loop processes never touch the network. Key expressions, all JSON:
//!
//! - `puma/<ns>/telemetry`: [`TelemetryPoint`], downsampled (100 Hz by default);
//! - `puma/<ns>/status`: [`Status`], once a second;
//! - `puma/<ns>/summary`: the run's `summary.json`, once, at the end.
//!
//! Nothing is subscribed to on the publishing side, so no command can enter the machine this
//! way. Sessions are peers with multicast and gossip scouting off: the endpoints are named
//! (`--zenoh-listen tls/ROBOT:7447` on the robot's side, `--zenoh-connect tls/ROBOT:7447` on
//! the operator's), which is also what a firewall rule needs. A listener is only where the
//! user names it. `--zenoh-config FILE` passes Zenoh's own configuration file (TLS, mutual
//! TLS, access control; `docs/zenoh-tls.md`); the settings above are applied over it, so no
//! file can turn scouting on. Messages are bounded at [`MAX_MESSAGE_BYTES`] (Zenoh's default
//! is 1 GiB), the viewer's queue at [`VIEW_QUEUE`] samples, and a key is printed only after
//! its control characters are replaced.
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

/// The largest message a session takes (4 MiB; a summary is some tens of kB).
pub const MAX_MESSAGE_BYTES: usize = 4 << 20;
/// The viewer's queue (samples); at 100 Hz, 10 s. A full queue drops the newest.
pub const VIEW_QUEUE: usize = 1024;

pub use crate::Endpoints;

/// The session's configuration: the file's, if any, then the monitor's own settings over it.
pub fn config(e: &Endpoints) -> Result<zenoh::Config> {
    let mut c = match &e.config {
        Some(path) => {
            let text = safefile::read_to_string(path, 1 << 20).context("--zenoh-config")?;
            zenoh::Config::from_json5(&text)
                .map_err(|err| anyhow!("--zenoh-config {}: {err}", path.display()))?
        }
        None => zenoh::Config::default(),
    };
    let set = |c: &mut zenoh::Config, key: &str, value: String| {
        c.insert_json5(key, &value).map_err(|e| anyhow!("Zenoh configuration {key} = {value}: {e}"))
    };
    set(&mut c, "mode", "\"peer\"".into())?;
    set(&mut c, "scouting/multicast/enabled", "false".into())?;
    set(&mut c, "scouting/gossip/enabled", "false".into())?;
    set(&mut c, "transport/link/rx/max_message_size", MAX_MESSAGE_BYTES.to_string())?;
    // A listener only where named: none by default (Zenoh's default peer listens on every
    // interface).
    if !e.listen.is_empty() || e.config.is_none() {
        set(&mut c, "listen/endpoints", serde_json::to_string(&e.listen)?)?;
    }
    if !e.connect.is_empty() || e.config.is_none() {
        set(&mut c, "connect/endpoints", serde_json::to_string(&e.connect)?)?;
    }
    Ok(c)
}

fn open(e: &Endpoints) -> Result<zenoh::Session> {
    zenoh::open(config(e)?).wait().map_err(|err| {
        anyhow!(
            "opening a Zenoh session (listen {:?}, connect {:?}, config {:?}): {err}",
            e.listen,
            e.connect,
            e.config
        )
    })
}

/// `key` with its control characters (and any non-printing one) shown as `?`: a key comes
/// from the network, and a terminal would obey escape sequences in it.
pub fn printable(key: &str) -> String {
    key.chars().map(|c| if c.is_control() { '?' } else { c }).collect()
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
    pub fn open(ns: &str, endpoints: &Endpoints) -> Result<Self> {
        let prefix = prefix(ns)?;
        let session = open(endpoints)?;
        let declare = |what: &str| {
            session
                .declare_publisher(format!("{prefix}/{what}"))
                .wait()
                .map_err(|e| anyhow!("declaring the Zenoh publisher {prefix}/{what}: {e}"))
        };
        let telemetry = declare("telemetry")?;
        // Who watches is worth a line in the log, quiet or not: a viewer is another party on the
        // network. The same line tells a script that a viewer is ready for the loops to start.
        let key = format!("{prefix}/telemetry");
        telemetry
            .matching_listener()
            .callback(move |m| match m.matching() {
                true => eprintln!("puma-monitor: a Zenoh viewer subscribes to {key}"),
                false => eprintln!("puma-monitor: no Zenoh viewer subscribes to {key} now"),
            })
            .background()
            .wait()
            .map_err(|e| anyhow!("listening for viewers of {prefix}/telemetry: {e}"))?;
        Ok(Self { telemetry, status: declare("status")?, summary: declare("summary")?, _session: session })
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

/// One sample into the view, and (`print`, without a dashboard) onto stdout as a JSON line;
/// whether it ends the view (the run's summary, without a dashboard). A sample that is not
/// JSON, or not of its key's shape, is ignored with a message.
fn take(
    sample: &zenoh::sample::Sample,
    view: &mut LiveView,
    print: bool,
    stdout: &mut impl Write,
) -> Result<bool> {
    let key = printable(sample.key_expr().as_str().rsplit('/').next().unwrap_or(""));
    let bytes = sample.payload().to_bytes();
    let value: serde_json::Value = match serde_json::from_slice(&bytes) {
        Ok(v) => v,
        Err(e) => {
            let key = printable(sample.key_expr().as_str());
            eprintln!("puma-monitor: ignoring a sample on {key}: not JSON ({e})");
            return Ok(false);
        }
    };
    if print {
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
            // Without a dashboard the view ends with the run.
            return Ok(print);
        }
        _ => {}
    }
    Ok(false)
}

/// The viewing side: `puma-monitor --zenoh-connect ENDPOINT --ns NAME` without `--out`. With a
/// dashboard it shows the same view as the local one; without, it prints every sample as a
/// JSON line `{"key": ..., "value": ...}` on stdout. It ends when the run's summary arrives
/// (without a dashboard), on `q`, or on SIGINT.
pub fn view(ns: &str, endpoints: &Endpoints, mut dashboard: Option<Dashboard>, quiet: bool) -> Result<()> {
    if !endpoints.any() {
        bail!(
            "without --out the monitor views a remote one: give --zenoh-connect ENDPOINT (or --zenoh-listen, or --zenoh-config FILE)"
        );
    }
    let (listen, connect) = (&endpoints.listen, &endpoints.connect);
    let prefix = prefix(ns)?;
    let session = open(endpoints)?;
    let subscriber = session
        .declare_subscriber(format!("{prefix}/**"))
        .with(zenoh::handlers::FifoChannel::new(VIEW_QUEUE))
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
        if let Ok(Some(sample)) = subscriber.recv_timeout(Duration::from_millis(20))
            && take(&sample, &mut view, dashboard.is_none(), &mut stdout)?
        {
            break;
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
                    // Read-only: the e-stop is the local dashboard's, not a remote view's.
                    Key::Estop | Key::Release => {}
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
