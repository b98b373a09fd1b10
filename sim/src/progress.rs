//! Progress of a long job on stderr.

use std::sync::atomic::{AtomicU64, Ordering};

/// A sweep's progress: a bar with the rate and the time left on a terminal, a plain line every
/// 5 % otherwise (a log, CI).
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    started: std::time::Instant,
    next_line: AtomicU64,
}

impl Progress {
    /// For `total` trials.
    pub fn new(total: u64) -> Self {
        use std::io::IsTerminal;
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(total);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "  {bar:40} {pos}/{len} trials, {per_sec}, {elapsed} elapsed, ETA {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar
        });
        Self { bar, total, started: std::time::Instant::now(), next_line: AtomicU64::new(0) }
    }

    /// `done` trials so far (from any thread).
    pub fn set(&self, done: u64) {
        if let Some(bar) = &self.bar {
            bar.set_position(done);
            return;
        }
        let step = (self.total / 20).max(1);
        let due = self.next_line.load(Ordering::Relaxed);
        if done >= due
            && self.next_line.compare_exchange(due, done + step, Ordering::Relaxed, Ordering::Relaxed).is_ok()
        {
            let elapsed = self.started.elapsed().as_secs_f64();
            let rate = done as f64 / elapsed.max(1e-9);
            let eta = (self.total - done) as f64 / rate.max(1e-9);
            eprintln!("  {done} / {} trials, {rate:.1} trials/s, ETA {eta:.0} s", self.total);
        }
    }

    /// The last of it.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
    }
}
