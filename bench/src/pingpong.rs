//! A ping-pong between two processes over iceoryx2, paced at the control period, with the
//! payload of our state sample: the transport's own latency, for comparison with the trio.
//!
//! Ping publishes a `StateV1` stamped with its send time (CLOCK_MONOTONIC); pong answers with
//! a `CommandV1` carrying the time it received the ping; ping records the one-way latency
//! (pong's receive minus ping's send: one clock on one machine) and the round trip.
//!
//! Channels: `raw`, plain iceoryx2 services with default settings; `ours`, the trio's own state
//! and command channels (`wire::Channels`, with their limits and safe overflow). Wake-up:
//! `busy`, both sides spin on their subscriber; `event`, both sleep on an iceoryx2 listener and
//! are woken by the sender's notifier (what a process pays to be woken).

use anyhow::{Context, Result, anyhow, bail};
use hdrhistogram::Histogram;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use realtime::{Schedule, monotonic_ns, signals};
use std::time::Duration;
use wire::channels::Ipc;
use wire::payload::{CommandV1, EffortKindWire, StateV1, faults};
use wire::{Channels, Role};

/// How the receiver waits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Wake {
    /// Spin on the subscriber.
    Busy,
    /// Sleep on an iceoryx2 listener, woken by the sender's notifier.
    Event,
}

/// Which services carry the samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Channel {
    /// Plain iceoryx2 services, default settings.
    Raw,
    /// The trio's own state and command channels.
    Ours,
}

/// One side's ports.
/// What keeps the ports' services alive: the trio's channels, or this bench's own node.
#[expect(dead_code, reason = "held for its lifetime, never read")]
enum Keep {
    Channels(Channels),
    Node(Node<Ipc>),
}

struct Ports {
    _keep: Keep,
    ping_pub: Option<Publisher<Ipc, StateV1, ()>>,
    ping_sub: Option<Subscriber<Ipc, StateV1, ()>>,
    pong_pub: Option<Publisher<Ipc, CommandV1, ()>>,
    pong_sub: Option<Subscriber<Ipc, CommandV1, ()>>,
    notifier: Notifier<Ipc>,
    listener: Listener<Ipc>,
}

fn open(ns: &str, channel: Channel, ping_side: bool) -> Result<Ports> {
    set_log_level(LogLevel::Error);
    match channel {
        Channel::Ours => open_ours(ns, ping_side),
        Channel::Raw => open_raw(ns, ping_side),
    }
}

/// The trio's own channels: state pings, command pongs, their events.
fn open_ours(ns: &str, ping_side: bool) -> Result<Ports> {
    let channels = Channels::open(ns, if ping_side { Role::Plant } else { Role::Controller })?;
    let (ping_pub, ping_sub, pong_pub, pong_sub) = if ping_side {
        (Some(channels.state_publisher()?), None, None, Some(channels.command_subscriber(16)?))
    } else {
        (None, Some(channels.state_subscriber(16)?), Some(channels.command_publisher()?), None)
    };
    let (notifier, listener) = if ping_side {
        (channels.state_ready_notifier()?, channels.command_ready_listener()?)
    } else {
        (channels.command_ready_notifier()?, channels.state_ready_listener()?)
    };
    Ok(Ports { _keep: Keep::Channels(channels), ping_pub, ping_sub, pong_pub, pong_sub, notifier, listener })
}

/// Raw iceoryx2 services of the same payloads, in the trio's private root.
fn open_raw(ns: &str, ping_side: bool) -> Result<Ports> {
    // The trio's own private root, as the trio's channels.
    let config = wire::channels::config()?;
    let node = NodeBuilder::new()
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|x| anyhow!("node: {x:?}"))?;
    let name = |s: &str| -> Result<ServiceName> {
        format!("{ns}/raw_{s}").as_str().try_into().map_err(|x| anyhow!("service name: {x:?}"))
    };
    let ping = node
        .service_builder(&name("ping")?)
        .publish_subscribe::<StateV1>()
        .open_or_create()
        .map_err(|x| anyhow!("ping service: {x:?}"))?;
    let pong = node
        .service_builder(&name("pong")?)
        .publish_subscribe::<CommandV1>()
        .open_or_create()
        .map_err(|x| anyhow!("pong service: {x:?}"))?;
    let ping_ev = node
        .service_builder(&name("ping_ev")?)
        .event()
        .open_or_create()
        .map_err(|x| anyhow!("ping event: {x:?}"))?;
    let pong_ev = node
        .service_builder(&name("pong_ev")?)
        .event()
        .open_or_create()
        .map_err(|x| anyhow!("pong event: {x:?}"))?;
    let (ping_pub, ping_sub, pong_pub, pong_sub) = if ping_side {
        (
            Some(ping.publisher_builder().create().map_err(|x| anyhow!("ping publisher: {x:?}"))?),
            None,
            None,
            Some(pong.subscriber_builder().create().map_err(|x| anyhow!("pong subscriber: {x:?}"))?),
        )
    } else {
        (
            None,
            Some(ping.subscriber_builder().create().map_err(|x| anyhow!("ping subscriber: {x:?}"))?),
            Some(pong.publisher_builder().create().map_err(|x| anyhow!("pong publisher: {x:?}"))?),
            None,
        )
    };
    let (tx, rx) = if ping_side { (&ping_ev, &pong_ev) } else { (&pong_ev, &ping_ev) };
    let notifier = tx.notifier_builder().create().map_err(|x| anyhow!("notifier: {x:?}"))?;
    let listener = rx.listener_builder().create().map_err(|x| anyhow!("listener: {x:?}"))?;
    Ok(Ports { _keep: Keep::Node(node), ping_pub, ping_sub, pong_pub, pong_sub, notifier, listener })
}

/// Waits for one sample on `sub`, spinning or sleeping on `listener`; `None` after `timeout`.
fn wait_for<T: std::fmt::Debug + ZeroCopySend + Copy>(
    sub: &Subscriber<Ipc, T, ()>,
    listener: &Listener<Ipc>,
    wake: Wake,
    timeout: Duration,
) -> Option<(T, u64)> {
    let until = monotonic_ns() + timeout.as_nanos() as u64;
    loop {
        if let Ok(Some(s)) = sub.receive() {
            return Some((*s, monotonic_ns()));
        }
        if monotonic_ns() > until || signals::termination_requested() {
            return None;
        }
        match wake {
            Wake::Busy => std::hint::spin_loop(),
            Wake::Event => {
                let _ = listener.timed_wait_one(Duration::from_millis(5));
            }
        }
    }
}

/// The pong side: answers every ping until the last one.
pub fn pong(ns: &str, channel: Channel, wake: Wake) -> Result<()> {
    signals::install();
    let ports = open(ns, channel, false)?;
    let (sub, publisher) =
        (ports.ping_sub.as_ref().expect("pong side"), ports.pong_pub.as_ref().expect("pong side"));
    loop {
        let Some((ping, received_ns)) = wait_for(sub, &ports.listener, wake, Duration::from_secs(30)) else {
            bail!("no ping within 30 s");
        };
        let mut answer = CommandV1::hold(ping.seq, EffortKindWire::Voltage, 0);
        answer.state_seq = ping.seq;
        answer.state_sampled_ns = received_ns;
        answer.publish_ns = monotonic_ns();
        publisher.send_copy(answer).map_err(|e| anyhow!("sending pong: {e:?}"))?;
        if wake == Wake::Event {
            ports.notifier.notify().map_err(|e| anyhow!("notify: {e:?}"))?;
        }
        if ping.faults & faults::SHUTDOWN != 0 {
            return Ok(());
        }
    }
}

/// What the ping side measured.
pub struct PingResult {
    /// Ping sent to pong received (ns).
    pub one_way: Histogram<u64>,
    /// Ping sent to answer received (ns).
    pub round_trip: Histogram<u64>,
    /// Pings without an answer within a period.
    pub missing: u64,
}

/// The ping side: one ping per `period_ns` for `count` periods, after `pong` has started.
pub fn ping(ns: &str, channel: Channel, wake: Wake, period_ns: u64, count: u64) -> Result<PingResult> {
    let ports = open(ns, channel, true)?;
    let (publisher, sub) =
        (ports.ping_pub.as_ref().expect("ping side"), ports.pong_sub.as_ref().expect("ping side"));
    let mut result = PingResult {
        one_way: record::hgrm::new_histogram(),
        round_trip: record::hgrm::new_histogram(),
        missing: 0,
    };
    // Let the pong connect: ping until the first answer.
    let mut warm = 0;
    loop {
        let mut s = StateV1::empty();
        s.seq = u64::MAX - 1;
        s.publish_ns = monotonic_ns();
        publisher.send_copy(s).map_err(|e| anyhow!("sending ping: {e:?}"))?;
        ports.notifier.notify().map_err(|e| anyhow!("notify: {e:?}"))?;
        if wait_for(sub, &ports.listener, wake, Duration::from_millis(100)).is_some() {
            break;
        }
        warm += 1;
        if warm > 300 {
            bail!("the pong process did not answer within 30 s");
        }
    }
    // Answers to the warm-up pings may still be on their way: drop them.
    std::thread::sleep(Duration::from_millis(20));
    while let Ok(Some(_)) = sub.receive() {}
    let mut schedule = Schedule::new(monotonic_ns() + period_ns, period_ns);
    for k in 0..=count {
        if schedule.wait().is_none() {
            break;
        }
        let mut s = StateV1::empty();
        s.seq = k;
        if k == count {
            s.faults = faults::SHUTDOWN;
        }
        let sent = monotonic_ns();
        s.publish_ns = sent;
        publisher.send_copy(s).map_err(|e| anyhow!("sending ping: {e:?}"))?;
        // A busy-polling reader needs no wake-up call: none is made, so none is measured.
        if wake == Wake::Event {
            ports.notifier.notify().map_err(|e| anyhow!("notify: {e:?}"))?;
        }
        match wait_for(
            sub,
            &ports.listener,
            wake,
            Duration::from_nanos(period_ns.saturating_sub(100_000).max(1)),
        ) {
            Some((answer, back_ns)) if answer.state_seq == k => {
                let _ = result.one_way.record(answer.state_sampled_ns.saturating_sub(sent));
                let _ = result.round_trip.record(back_ns - sent);
            }
            _ => result.missing += 1,
        }
    }
    Ok(result)
}

/// Runs a whole ping-pong: starts the pong process (this executable), applies the ping's
/// real-time options (after the start: a child inherits its parent's CPU affinity, and could
/// not then move to another CPU), pings, reaps it.
pub fn run(
    ns: &str,
    channel: Channel,
    wake: Wake,
    period_ns: u64,
    count: u64,
    pong_cpu: Option<usize>,
    rt: &realtime::RtArgs,
) -> Result<(PingResult, realtime::RtReport)> {
    let exe = std::env::current_exe().context("finding this executable")?;
    let mut cmd = std::process::Command::new(exe);
    cmd.args(["pong", "--ns", ns, "--channel", channel_name(channel), "--wake", wake_name(wake)]);
    // The pong side gets the ping side's real-time options (priority, memory locking), on
    // its own CPU: both ends of the pair are measured under the same scheduling.
    if let Some(cpu) = pong_cpu {
        cmd.args(["--cpu", &cpu.to_string()]);
    }
    if let Some(fifo) = rt.fifo {
        cmd.args(["--fifo", &fifo.to_string()]);
    }
    if rt.mlock {
        cmd.arg("--mlock");
    }
    if let Some(form) = rt.pm_qos {
        cmd.args([
            "--pm-qos",
            clap::ValueEnum::to_possible_value(&form).expect("no skipped variant").get_name(),
        ]);
    }
    let mut child = cmd.spawn().context("starting the pong process")?;
    let (report, _hold) = match rt.apply("puma-bench", None) {
        Ok(r) => r,
        Err(e) => {
            let _ = child.kill();
            let _ = child.wait();
            bail!("{e}");
        }
    };
    let result = ping(ns, channel, wake, period_ns, count);
    let status = child.wait().context("waiting for the pong process")?;
    let result = result?;
    if !status.success() {
        bail!("the pong process failed ({status})");
    }
    Ok((result, report))
}

/// The command-line name of a channel.
pub fn channel_name(c: Channel) -> &'static str {
    match c {
        Channel::Raw => "raw",
        Channel::Ours => "ours",
    }
}

/// The command-line name of a wake-up.
pub fn wake_name(w: Wake) -> &'static str {
    match w {
        Wake::Busy => "busy",
        Wake::Event => "event",
    }
}
