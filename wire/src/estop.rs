//! Sending an e-stop request and waiting for the plant's answer: what `puma-estop` does, and
//! what any other program of the trio's user may do.
//!
//! The request goes to `<ns>/estop`, which the plant side reads at every latch, whatever the
//! controller does. The plant answers each request on `<ns>/estop_ack` with the tick from
//! whose latch it acts. No answer within the timeout means no plant runs on the namespace
//! (or it is stalled): for an engagement, the caller must then stop the arm another way.

use crate::channels::{Channels, Role, WireError};
use crate::payload::{EstopAckV1, EstopAction, EstopSource, EstopV1};
use iceoryx2::port::{LoanError, SendError};
use std::time::{Duration, Instant};

/// Why a request was not done.
#[derive(Debug, thiserror::Error)]
pub enum EstopError {
    /// The channels could not be opened.
    #[error(transparent)]
    Wire(#[from] WireError),
    /// No sample could be loaned for the request.
    #[error("loaning an e-stop request on `{ns}/estop`: {error:?}")]
    Loan {
        /// The namespace.
        ns: String,
        /// iceoryx2's error.
        error: LoanError,
    },
    /// The request could not be sent.
    #[error("sending the e-stop request on `{ns}/estop`: {error:?}")]
    Send {
        /// The namespace.
        ns: String,
        /// iceoryx2's error.
        error: SendError,
    },
    /// The plant's e-stop thread could not be woken.
    #[error("notifying `{ns}/estop_ready`: {error:?}")]
    Notify {
        /// The namespace.
        ns: String,
        /// iceoryx2's error.
        error: iceoryx2::port::notifier::NotifierNotifyError,
    },
    /// No plant answered.
    #[error(
        "no plant answered the {action} request on namespace `{ns}` within {waited_ms} ms: no plant runs there, or it is stalled{advice}"
    )]
    NoPlant {
        /// The namespace.
        ns: String,
        /// What was asked.
        action: &'static str,
        /// How long it waited.
        waited_ms: u64,
        /// What to do about it.
        advice: &'static str,
    },
    /// The plant refused the request.
    #[error("the plant on namespace `{ns}` refused the {action} request")]
    Refused {
        /// The namespace.
        ns: String,
        /// What was asked.
        action: &'static str,
    },
}

/// A long-lived e-stop sender (a dashboard's): requests go out without waiting; the answers
/// come on `<ns>/estop_ack` to whoever reads it.
pub struct Sender {
    ns: String,
    channels: Channels,
    publisher: iceoryx2::port::publisher::Publisher<crate::channels::Ipc, EstopV1, ()>,
    ready: iceoryx2::port::notifier::Notifier<crate::channels::Ipc>,
    source: EstopSource,
    seq: u64,
}

impl Sender {
    /// Opens `<ns>/estop` to send as `source`.
    pub fn open(ns: &str, source: EstopSource) -> Result<Self, EstopError> {
        let channels = Channels::open(ns, Role::Probe)?;
        let publisher = channels.estop_publisher()?;
        let ready = channels.estop_ready_notifier()?;
        // Sequence numbers from the clock: unique for this process's senders, one after another.
        let seq = realtime::monotonic_ns();
        Ok(Self { ns: ns.to_owned(), channels, publisher, ready, source, seq })
    }

    /// Sends `action`; returns the request as sent.
    pub fn send(&mut self, action: EstopAction) -> Result<EstopV1, EstopError> {
        self.seq += 1;
        let request = EstopV1 {
            seq: self.seq,
            publish_ns: realtime::monotonic_ns(),
            action: action as u32,
            source: self.source as u32,
            pid: std::process::id(),
            reserved: 0,
        };
        let loan =
            self.publisher.loan_uninit().map_err(|error| EstopError::Loan { ns: self.ns.clone(), error })?;
        loan.write_payload(request)
            .send()
            .map_err(|error| EstopError::Send { ns: self.ns.clone(), error })?;
        // Wakes the plant's e-stop thread, which sleeps until a request comes.
        self.ready.notify().map_err(|error| EstopError::Notify { ns: self.ns.clone(), error })?;
        Ok(request)
    }
}

/// Sends `action` to the plant of namespace `ns` as `source` and waits up to `timeout` for its
/// acknowledgement, which it returns.
pub fn request(
    ns: &str,
    action: EstopAction,
    source: EstopSource,
    timeout: Duration,
) -> Result<EstopAckV1, EstopError> {
    let mut sender = Sender::open(ns, source)?;
    // Subscribed before the request goes out, so that the answer cannot pass unseen.
    let acks = sender.channels.estop_ack_subscriber(16)?;
    let pid = std::process::id();
    let seq = sender.send(action)?.seq;
    let start = Instant::now();
    loop {
        while let Ok(Some(sample)) = acks.receive() {
            let ack = *sample;
            if ack.pid == pid && ack.request_seq == seq {
                if ack.accepted == 0 {
                    return Err(EstopError::Refused { ns: ns.to_owned(), action: action.name() });
                }
                return Ok(ack);
            }
        }
        if start.elapsed() >= timeout {
            return Err(EstopError::NoPlant {
                ns: ns.to_owned(),
                action: action.name(),
                waited_ms: timeout.as_millis() as u64,
                advice: match action {
                    EstopAction::Engage => "; the arm is NOT known to be stopped: cut its power",
                    EstopAction::Release => "",
                },
            });
        }
        std::thread::sleep(Duration::from_micros(200));
    }
}
