//! The plant's e-stop port: a thread of the plant process that receives `<ns>/estop` and
//! answers on `<ns>/estop_ack`, and hands each request to the loop through a lock-free queue.
//!
//! Why a thread: an e-stop sender (`puma-estop`, a dashboard) comes and goes, and iceoryx2
//! connects a new peer inside the port's next `receive` or `send` (shared memory opened and
//! mapped, memory allocated). In the loop, that took more than a period here: the tick after
//! every request was skipped. Here it costs the loop nothing: at each latch it takes what the
//! queue holds (no system call, no allocation) and queues its answer back.
//!
//! The thread is created by the loop's thread after its real-time options are set, so it
//! inherits them (SCHED_FIFO, the loop's CPU): a controller that hangs on its own CPU at a
//! higher priority cannot starve it. It runs one priority below the loop. It sleeps on
//! `<ns>/estop_ready`, which a sender notifies after each request, and wakes at least every
//! [`IDLE_WAKE_MS`] all the same (a lost notification costs no more than that); while requests
//! wait for the loop's answers it polls every [`POLL_US`].

use crate::node::EmulatorError;
use heapless::spsc::{Consumer, Producer, Queue};
use realtime::worker::{Worker, WorkerError};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use wire::payload::{EstopAckV1, EstopV1};
use wire::{Channels, Role};

/// How often the thread looks for the loop's answers while requests are pending (us).
pub const POLL_US: u64 = 200;
/// The longest the thread sleeps on the notification when nothing is pending (ms).
pub const IDLE_WAKE_MS: u64 = 100;
/// Requests or answers in flight at once (a queue holds one less than its size).
const QUEUE: usize = 17;

/// The loop's side of the port.
pub struct EstopPort {
    requests: Consumer<'static, EstopV1>,
    acks: Producer<'static, EstopAckV1>,
    dropped: Arc<AtomicU64>,
    /// Stopped after one more round when the port drops: the answers queued so far still go out.
    _thread: Worker,
}

impl EstopPort {
    /// Opens the e-stop channels of `ns` on a thread of their own. Returns once they are open,
    /// or with the error that kept them closed.
    pub fn spawn(ns: &str) -> Result<Self, EmulatorError> {
        // One pair of queues per process, for its whole life: leaked, so that both threads hold
        // them for 'static without a lock.
        let requests: &'static mut Queue<EstopV1, QUEUE> = Box::leak(Box::new(Queue::new()));
        let acks: &'static mut Queue<EstopAckV1, QUEUE> = Box::leak(Box::new(Queue::new()));
        let (mut request_in, requests) = requests.split();
        let (acks, mut ack_out) = acks.split();
        let dropped = Arc::new(AtomicU64::new(0));
        let (d, ns) = (dropped.clone(), ns.to_owned());
        let open = move || -> Result<_, wire::WireError> {
            below_the_loop();
            let channels = Channels::open(&ns, Role::PlantEstop)?;
            let subscriber = channels.estop_subscriber(16)?;
            let publisher = channels.estop_ack_publisher()?;
            let listener = channels.estop_ready_listener()?;
            Ok((channels, subscriber, publisher, listener))
        };
        let spawned =
            Worker::spawn("estop", open, move |(_channels, subscriber, publisher, listener), stop| {
                // Requests handed to the loop and not answered yet.
                let mut pending = 0usize;
                loop {
                    let last = stop.load(Ordering::Acquire);
                    while let Ok(Some(r)) = subscriber.receive() {
                        if request_in.enqueue(*r).is_err() {
                            d.fetch_add(1, Ordering::Relaxed);
                        } else {
                            pending += 1;
                        }
                    }
                    while let Some(a) = ack_out.dequeue() {
                        pending = pending.saturating_sub(1);
                        if let Ok(loan) = publisher.loan_uninit() {
                            // An answer nobody reads is not a fault of the drive's.
                            let _ = loan.write_payload(a).send();
                        }
                    }
                    if last {
                        return;
                    }
                    if pending > 0 {
                        std::thread::sleep(std::time::Duration::from_micros(POLL_US));
                    } else {
                        // The notification only wakes the thread; what came is read above.
                        let idle = std::time::Duration::from_millis(IDLE_WAKE_MS);
                        let _ = listener.timed_wait_all(|_| {}, idle);
                    }
                }
            });
        match spawned {
            Ok(thread) => Ok(Self { requests, acks, dropped, _thread: thread }),
            Err(WorkerError::Open(e)) => Err(e.into()),
            Err(WorkerError::Thread(e)) => Err(EmulatorError::EstopThread(e)),
            Err(WorkerError::Ended) => Err(EmulatorError::EstopThread(std::io::Error::other(
                "the e-stop thread ended before opening its channels",
            ))),
        }
    }

    /// The next request waiting, if any: allocation-free, no system call.
    pub fn take(&mut self) -> Option<EstopV1> {
        self.requests.dequeue()
    }

    /// Whether a request waits for the next latch (its thread has received it).
    pub fn waiting(&self) -> bool {
        self.requests.ready()
    }

    /// Queues the answer to a request for the thread to publish.
    pub fn answer(&mut self, ack: EstopAckV1) {
        if self.acks.enqueue(ack).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Requests or answers dropped because their queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// Under SCHED_FIFO (inherited from the loop), one priority below the loop's.
fn below_the_loop() {
    // SAFETY: reading and setting this thread's own scheduling parameters.
    unsafe {
        if libc::sched_getscheduler(0) == libc::SCHED_FIFO {
            let mut p = libc::sched_param { sched_priority: 0 };
            if libc::sched_getparam(0, &mut p) == 0 && p.sched_priority > 1 {
                p.sched_priority -= 1;
                libc::sched_setscheduler(0, libc::SCHED_FIFO, &p);
            }
        }
    }
}
