//! An absolute-deadline periodic schedule, as ros2_control's loop: deadlines are
//! `epoch + k * period`, never `last wake + period`, so there is no drift; a cycle that
//! overruns its successor's deadline skips the missed periods, and every one is counted.

use crate::clock::{monotonic_ns, sleep_until};
use crate::signals::termination_requested;

/// One wake-up of the schedule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wake {
    /// Index `k` of this deadline since the epoch.
    pub index: u64,
    /// The deadline (CLOCK_MONOTONIC ns).
    pub deadline_ns: u64,
    /// When the loop actually woke.
    pub wake_ns: u64,
    /// Periods skipped just before this one because the previous cycle overran.
    pub skipped: u64,
}

impl Wake {
    /// How late the wake-up was (ns).
    pub fn latency_ns(&self) -> u64 {
        self.wake_ns.saturating_sub(self.deadline_ns)
    }
}

/// The schedule.
#[derive(Debug, Clone)]
pub struct Schedule {
    epoch_ns: u64,
    period_ns: u64,
    next_index: u64,
    skipped_total: u64,
}

impl Schedule {
    /// Deadlines at `epoch_ns + k * period_ns`, starting with the first one not yet past.
    pub fn new(epoch_ns: u64, period_ns: u64) -> Self {
        let period_ns = period_ns.max(1);
        let now = monotonic_ns();
        let next_index = if now <= epoch_ns { 0 } else { (now - epoch_ns).div_ceil(period_ns) };
        Self { epoch_ns, period_ns, next_index, skipped_total: 0 }
    }

    /// The period (ns).
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The epoch (ns).
    pub fn epoch_ns(&self) -> u64 {
        self.epoch_ns
    }

    /// Periods skipped since the start.
    pub fn skipped_total(&self) -> u64 {
        self.skipped_total
    }

    /// Sleeps until the next deadline and returns the wake-up; `None` once SIGINT or SIGTERM
    /// has arrived. If the next deadline has already passed by one or more whole periods, the
    /// missed ones are skipped and counted.
    pub fn wait(&mut self) -> Option<Wake> {
        let now = monotonic_ns();
        let mut skipped = 0;
        let late_index = if now > self.epoch_ns { (now - self.epoch_ns) / self.period_ns } else { 0 };
        if late_index > self.next_index {
            skipped = late_index - self.next_index;
            self.next_index = late_index;
        }
        let deadline_ns = self.epoch_ns + self.next_index * self.period_ns;
        while monotonic_ns() < deadline_ns {
            if termination_requested() {
                return None;
            }
            sleep_until(deadline_ns);
        }
        if termination_requested() {
            return None;
        }
        let wake = Wake { index: self.next_index, deadline_ns, wake_ns: monotonic_ns(), skipped };
        self.skipped_total += skipped;
        self.next_index += 1;
        Some(wake)
    }
}
