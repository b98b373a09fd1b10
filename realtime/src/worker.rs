//! A worker thread beside a loop: it opens what it needs on its own thread (iceoryx2 ports stay
//! on the thread that made them), says whether that worked, then works until it is asked to
//! stop. Dropping the [`Worker`] asks it and joins it. The plant's e-stop port and the monitor's
//! receiving thread are such workers.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

/// Why a worker did not start.
#[derive(Debug, thiserror::Error)]
pub enum WorkerError<E> {
    /// The thread could not be created.
    #[error("could not start the thread: {0}")]
    Thread(std::io::Error),
    /// Opening failed (the thread has ended).
    #[error(transparent)]
    Open(E),
    /// The thread ended before saying whether it opened (it panicked).
    #[error("the thread ended before it was ready")]
    Ended,
}

/// A running worker thread; asked to stop and joined when dropped.
#[derive(Debug)]
pub struct Worker {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Worker {
    /// Starts the thread `name`: on it, `open`, then `work` with what `open` made and the stop
    /// flag, which turns true when the worker is asked to stop (a last round after it sees the
    /// flag is the worker's to do). Returns once `open` has succeeded, or with its error.
    pub fn spawn<P, E: Send + 'static>(
        name: &str,
        open: impl FnOnce() -> Result<P, E> + Send + 'static,
        work: impl FnOnce(P, &AtomicBool) + Send + 'static,
    ) -> Result<Worker, WorkerError<E>> {
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready) = std::sync::mpsc::sync_channel::<Result<(), E>>(1);
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || match open() {
                Ok(ports) => {
                    let _ = ready_tx.send(Ok(()));
                    work(ports, &flag);
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                }
            })
            .map_err(WorkerError::Thread)?;
        let mut worker = Worker { stop, thread: Some(thread) };
        match ready.recv() {
            Ok(Ok(())) => Ok(worker),
            Ok(Err(e)) => {
                worker.join();
                Err(WorkerError::Open(e))
            }
            Err(_) => {
                worker.join();
                Err(WorkerError::Ended)
            }
        }
    }

    /// Asks the worker to stop (it does its last round and ends); [`Drop`] waits for it.
    pub fn stop(&self) {
        self.stop.store(true, Ordering::SeqCst);
    }

    fn join(&mut self) {
        self.stop();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.join();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicU32;

    #[test]
    fn a_worker_works_until_dropped_and_does_its_last_round() {
        let rounds = Arc::new(AtomicU32::new(0));
        let r = rounds.clone();
        let w = Worker::spawn(
            "test-worker",
            || Ok::<_, String>(7),
            move |seven, stop| loop {
                let last = stop.load(Ordering::SeqCst);
                r.fetch_add(seven, Ordering::SeqCst);
                if last {
                    return;
                }
                std::thread::yield_now();
            },
        )
        .unwrap();
        drop(w);
        let n = rounds.load(Ordering::SeqCst);
        assert!(n >= 7 && n.is_multiple_of(7), "{n}");
        // Joined: no round after the drop.
        std::thread::yield_now();
        assert_eq!(rounds.load(Ordering::SeqCst), n);
    }

    #[test]
    fn a_worker_that_cannot_open_says_why() {
        let e = Worker::spawn("test-worker", || Err::<(), _>("no channel"), |_, _| {}).unwrap_err();
        assert!(matches!(e, WorkerError::Open("no channel")), "{e:?}");
    }
}
