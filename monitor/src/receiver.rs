//! The monitor's receiving thread: it only drains the subscribers (the three channels of the
//! loop, and the e-stop's requests and answers), copying each sample
//! into batches handed to the recording thread, so a slow moment of the recorder (a zstd chunk,
//! a flush, a page fault) does not overflow the subscribers' buffers.
//!
//! A lockstep trio runs at 50 000 to 80 000 cycles a second here, faster than the recorder
//! encodes (about 10 us a cycle): the batches then queue up, and the run's tail is recorded
//! after the loops have finished. The queue is bounded ([`Receiver::spawn`]'s `max_queued`):
//! at the bound the thread stops draining, the publishers overwrite the oldest samples (safe
//! overflow), and the gaps are counted as lost, as for a stalled monitor. At 1 kHz the queue
//! holds a few samples.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Duration;
use wire::payload::{CommandV1, EstopAckV1, EstopV1, StateV1, TelemetryV2};
use wire::{Channels, Role};

/// One sample, in the order received.
#[derive(Debug, Clone, Copy)]
pub enum Sample {
    /// From the plant.
    State(StateV1),
    /// From the controller.
    Command(CommandV1),
    /// From the controller.
    Telemetry(TelemetryV2),
    /// An e-stop request, from anyone.
    Estop(EstopV1),
    /// The plant's answer to one.
    EstopAck(EstopAckV1),
}

/// What [`Receiver::next`] found.
#[derive(Debug)]
pub enum Next {
    /// Samples, in the order received.
    Batch(Vec<Sample>),
    /// Nothing within the timeout.
    Nothing,
    /// The thread has stopped and every batch has been taken.
    Ended,
}

/// The receiving thread and its queue.
pub struct Receiver {
    batches: mpsc::Receiver<Vec<Sample>>,
    queued: Arc<AtomicUsize>,
    thread: realtime::worker::Worker,
    /// Most samples queued at once.
    pub peak_queued: usize,
}

impl Receiver {
    /// Opens the subscribers of namespace `ns` on a thread of its own and starts draining them.
    /// Returns once they are open, or with the error that kept them closed.
    pub fn spawn(ns: &str, max_queued: usize) -> anyhow::Result<Self> {
        let (tx, batches) = mpsc::channel::<Vec<Sample>>();
        let queued = Arc::new(AtomicUsize::new(0));
        let (q, ns) = (queued.clone(), ns.to_owned());
        let open = move || -> Result<_, wire::WireError> {
            let channels = Channels::open(&ns, Role::Monitor)?;
            let buffer = wire::channels::MAX_BUFFER;
            let states = channels.state_subscriber(buffer)?;
            let commands = channels.command_subscriber(buffer)?;
            let telemetry = channels.telemetry_subscriber(buffer)?;
            let estops = channels.estop_subscriber(64)?;
            let acks = channels.estop_ack_subscriber(64)?;
            Ok((channels, states, commands, telemetry, estops, acks))
        };
        let thread = realtime::worker::Worker::spawn(
            "receive",
            open,
            move |(_channels, states, commands, telemetry, estops, acks), stop| loop {
                // Read the flag first: what was published before the stop is still drained.
                let last = stop.load(Ordering::SeqCst);
                if q.load(Ordering::SeqCst) < max_queued {
                    let mut batch = Vec::new();
                    while let Ok(Some(x)) = states.receive() {
                        batch.push(Sample::State(*x));
                    }
                    while let Ok(Some(x)) = commands.receive() {
                        batch.push(Sample::Command(*x));
                    }
                    while let Ok(Some(x)) = telemetry.receive() {
                        batch.push(Sample::Telemetry(*x));
                    }
                    while let Ok(Some(x)) = estops.receive() {
                        batch.push(Sample::Estop(*x));
                    }
                    while let Ok(Some(x)) = acks.receive() {
                        batch.push(Sample::EstopAck(*x));
                    }
                    if !batch.is_empty() {
                        q.fetch_add(batch.len(), Ordering::SeqCst);
                        if tx.send(batch).is_err() {
                            return;
                        }
                    }
                }
                if last {
                    return;
                }
                std::thread::sleep(Duration::from_millis(1));
            },
        )
        .map_err(|e| anyhow::anyhow!("the receiving thread: {e}"))?;
        Ok(Self { batches, queued, thread, peak_queued: 0 })
    }

    /// The next batch, waiting up to `timeout`.
    pub fn next(&mut self, timeout: Duration) -> Next {
        let queued = self.queued.load(Ordering::SeqCst);
        self.peak_queued = self.peak_queued.max(queued);
        match self.batches.recv_timeout(timeout) {
            Ok(b) => {
                self.queued.fetch_sub(b.len(), Ordering::SeqCst);
                Next::Batch(b)
            }
            Err(mpsc::RecvTimeoutError::Timeout) => Next::Nothing,
            Err(mpsc::RecvTimeoutError::Disconnected) => Next::Ended,
        }
    }

    /// Asks the thread to drain once more and stop; the batches already queued stay to be taken.
    pub fn stop(&mut self) {
        self.thread.stop();
    }

    /// Samples waiting.
    pub fn queued(&self) -> usize {
        self.queued.load(Ordering::SeqCst)
    }
}
