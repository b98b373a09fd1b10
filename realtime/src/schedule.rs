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
    /// Woken before the deadline by an event the sleeper waited for (see [`Schedule::wait_with`]).
    pub early: bool,
}

impl Wake {
    /// How late the wake-up was (ns); 0 for an early one.
    pub fn latency_ns(&self) -> u64 {
        self.wake_ns.saturating_sub(self.deadline_ns)
    }

    /// Whether the wake-up came a whole period or more after its deadline: the machine, not
    /// the loop's work, held the thread (on a hypervisor guest, usually a vCPU taken away).
    pub fn late_by_a_period(&self, period_ns: u64) -> bool {
        self.latency_ns() >= period_ns
    }
}

/// The schedule.
#[derive(Debug, Clone)]
pub struct Schedule {
    epoch_ns: u64,
    period_ns: u64,
    next_index: u64,
    skipped_total: u64,
    late_wakeups: u64,
    last_was_late: bool,
}

impl Schedule {
    /// Deadlines at `epoch_ns + k * period_ns`, starting with the first one not yet past.
    pub fn new(epoch_ns: u64, period_ns: u64) -> Self {
        let period_ns = period_ns.max(1);
        let now = monotonic_ns();
        let next_index = if now <= epoch_ns { 0 } else { (now - epoch_ns).div_ceil(period_ns) };
        Self { epoch_ns, period_ns, next_index, skipped_total: 0, late_wakeups: 0, last_was_late: false }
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

    /// Cycles that started a whole period or more after their time: the wake-up came that late,
    /// or periods were skipped before it (a stall while the loop was working). The skip that
    /// follows a late wake-up is the same stall and is not counted again.
    pub fn late_wakeups(&self) -> u64 {
        self.late_wakeups
    }

    /// Sleeps until the next deadline and returns the wake-up; `None` once SIGINT or SIGTERM
    /// has arrived. If the next deadline has already passed by one or more whole periods, the
    /// missed ones are skipped and counted.
    pub fn wait(&mut self) -> Option<Wake> {
        self.wait_with(|deadline_ns| {
            sleep_until(deadline_ns);
            false
        })
    }

    /// As [`Self::wait`], but `sleep(deadline_ns)` does the sleeping: it returns at the
    /// deadline (or on a signal) with `false`, or earlier with `true` when the event it also
    /// waits for has come. The wake-up is then early, and the cycle runs at once.
    pub fn wait_with(&mut self, mut sleep: impl FnMut(u64) -> bool) -> Option<Wake> {
        let now = monotonic_ns();
        let mut skipped = 0;
        let late_index = if now > self.epoch_ns { (now - self.epoch_ns) / self.period_ns } else { 0 };
        if late_index > self.next_index {
            skipped = late_index - self.next_index;
            self.next_index = late_index;
        }
        let deadline_ns = self.epoch_ns + self.next_index * self.period_ns;
        let mut early = false;
        while monotonic_ns() < deadline_ns {
            if termination_requested() {
                return None;
            }
            if sleep(deadline_ns) {
                early = true;
                break;
            }
        }
        if termination_requested() {
            return None;
        }
        let wake = Wake { index: self.next_index, deadline_ns, wake_ns: monotonic_ns(), skipped, early };
        let late = wake.late_by_a_period(self.period_ns);
        if late || (skipped > 0 && !self.last_was_late) {
            self.late_wakeups += 1;
        }
        self.last_was_late = late;
        self.skipped_total += skipped;
        self.next_index += 1;
        Some(wake)
    }
}
