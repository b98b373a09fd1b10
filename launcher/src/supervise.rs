//! The supervision policy, as a pure state machine: what to do when a process of the trio
//! exits. No clock, no process: the caller gives the times (milliseconds since the run's
//! start) and carries out the decision, so every transition is a unit test.
//!
//! The policy is ros2 launch's `respawn` with systemd's `StartLimitBurst`/`IntervalSec`:
//! a supervised process that dies is restarted after a back-off of 100 ms, doubling with each
//! restart still inside the window, up to 2 s; once it has been restarted `max_restarts` times
//! within `restart_window_ms`, the next death ends the run, naming it. An unsupervised plant
//! or controller ends the run at once; an unsupervised monitor is left dead (the loops do not
//! need it) and its exit is reported at the end.

use std::collections::VecDeque;
use std::fmt;

/// A process of the trio.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Process {
    /// Started first: it must see every sample.
    Monitor,
    /// The emulator, or the C bridge.
    Plant,
    /// The 1 kHz controller.
    Controller,
}

impl Process {
    /// In the order they start.
    pub const ALL: [Process; 3] = [Process::Monitor, Process::Plant, Process::Controller];

    /// Its name, as in the logs and the options.
    pub fn name(self) -> &'static str {
        match self {
            Process::Monitor => "monitor",
            Process::Plant => "plant",
            Process::Controller => "controller",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for Process {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The limits of supervision.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Policy {
    /// Restarts allowed within the window; the death after them ends the run.
    pub max_restarts: u32,
    /// The window the restarts are counted in (ms).
    pub restart_window_ms: u64,
    /// The first back-off (ms), doubled per restart in the window.
    pub first_backoff_ms: u64,
    /// The longest back-off (ms).
    pub max_backoff_ms: u64,
}

impl Policy {
    /// The launcher's: back-off from 100 ms doubling to 2 s.
    pub fn new(max_restarts: u32, restart_window_s: u64) -> Self {
        Policy {
            max_restarts,
            restart_window_ms: restart_window_s * 1000,
            first_backoff_ms: 100,
            max_backoff_ms: 2000,
        }
    }
}

/// What to do about an exit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// Start it again at `at_ms` (its death plus the back-off); call
    /// [`Supervisor::restarted`] once it is ready.
    Restart {
        /// When to start it (ms since the run's start).
        at_ms: u64,
        /// The back-off (ms).
        backoff_ms: u64,
    },
    /// A supervised process out of restarts: end the run, naming it.
    GiveUp {
        /// Its restarts within the window.
        restarts: u32,
    },
    /// An unsupervised loop process: end the run.
    EndRun,
    /// An unsupervised monitor: go on without it; its exit status is reported at the end.
    Continue,
}

/// The supervision state: which processes are supervised and when each was restarted.
#[derive(Debug, Clone)]
pub struct Supervisor {
    policy: Policy,
    supervised: [bool; 3],
    /// Per process, the deaths that led to a restart, oldest first (ms).
    restarts: [VecDeque<u64>; 3],
}

impl Supervisor {
    /// Supervises `supervised` under `policy`.
    pub fn new(policy: Policy, supervised: &[Process]) -> Self {
        let mut flags = [false; 3];
        for p in supervised {
            flags[p.index()] = true;
        }
        Supervisor { policy, supervised: flags, restarts: Default::default() }
    }

    /// Whether `process` is restarted when it dies.
    pub fn supervises(&self, process: Process) -> bool {
        self.supervised[process.index()]
    }

    /// `process` exited at `at_ms`: what to do.
    pub fn exited(&mut self, process: Process, at_ms: u64) -> Decision {
        if !self.supervises(process) {
            return if process == Process::Monitor { Decision::Continue } else { Decision::EndRun };
        }
        let window = self.policy.restart_window_ms;
        let recent = &mut self.restarts[process.index()];
        while recent.front().is_some_and(|&t| at_ms.saturating_sub(t) > window) {
            recent.pop_front();
        }
        let restarts = recent.len() as u32;
        if restarts >= self.policy.max_restarts {
            return Decision::GiveUp { restarts };
        }
        let backoff_ms = self
            .policy
            .first_backoff_ms
            .checked_shl(restarts)
            .unwrap_or(u64::MAX)
            .min(self.policy.max_backoff_ms);
        Decision::Restart { at_ms: at_ms + backoff_ms, backoff_ms }
    }

    /// `process`, which died at `died_ms`, was started again: the restart counts in the window.
    pub fn restarted(&mut self, process: Process, died_ms: u64) {
        self.restarts[process.index()].push_back(died_ms);
    }
}

/// One outage of a supervised process, as the summary reports it.
pub use record::summary::{Outage, Supervision};

#[cfg(test)]
mod tests {
    use super::*;

    fn all() -> Supervisor {
        Supervisor::new(Policy::new(5, 60), &Process::ALL)
    }

    #[test]
    fn an_unsupervised_loop_process_ends_the_run_and_a_monitor_is_left() {
        let mut s = Supervisor::new(Policy::new(5, 60), &[Process::Plant]);
        assert_eq!(s.exited(Process::Controller, 1000), Decision::EndRun);
        assert_eq!(s.exited(Process::Monitor, 1000), Decision::Continue);
        assert!(s.supervises(Process::Plant) && !s.supervises(Process::Monitor));
    }

    #[test]
    fn the_back_off_starts_at_100_ms_and_doubles_per_restart() {
        let mut s = all();
        let mut t = 1000;
        for expected in [100, 200, 400, 800, 1600] {
            let d = s.exited(Process::Plant, t);
            assert_eq!(d, Decision::Restart { at_ms: t + expected, backoff_ms: expected });
            s.restarted(Process::Plant, t);
            t += 3000;
        }
    }

    #[test]
    fn the_back_off_is_capped_at_2_s() {
        let mut s = Supervisor::new(Policy::new(10, 600), &Process::ALL);
        let mut last = 0;
        for k in 0..10 {
            match s.exited(Process::Controller, k * 100) {
                Decision::Restart { backoff_ms, .. } => last = backoff_ms,
                other => panic!("{other:?}"),
            }
            s.restarted(Process::Controller, k * 100);
        }
        assert_eq!(last, 2000);
        // A shift past 64 bits does not wrap.
        let mut s = Supervisor::new(Policy::new(100, 6000), &Process::ALL);
        for k in 0..70 {
            s.restarted(Process::Plant, k);
        }
        assert_eq!(s.exited(Process::Plant, 71), Decision::Restart { at_ms: 2071, backoff_ms: 2000 });
    }

    #[test]
    fn the_death_after_max_restarts_in_the_window_gives_up() {
        let mut s = Supervisor::new(Policy::new(2, 60), &Process::ALL);
        for t in [1000, 2000] {
            assert!(matches!(s.exited(Process::Plant, t), Decision::Restart { .. }));
            s.restarted(Process::Plant, t);
        }
        assert_eq!(s.exited(Process::Plant, 3000), Decision::GiveUp { restarts: 2 });
        // The others have their own count.
        assert!(matches!(s.exited(Process::Controller, 3000), Decision::Restart { backoff_ms: 100, .. }));
    }

    #[test]
    fn restarts_older_than_the_window_no_longer_count() {
        let mut s = Supervisor::new(Policy::new(2, 10), &Process::ALL);
        s.restarted(Process::Monitor, 1000);
        s.restarted(Process::Monitor, 2000);
        assert_eq!(s.exited(Process::Monitor, 11_500), Decision::Restart { at_ms: 11_700, backoff_ms: 200 });
        // Exactly at the window's edge it still counts, as run.sh counted it.
        let mut s = Supervisor::new(Policy::new(1, 10), &Process::ALL);
        s.restarted(Process::Plant, 1000);
        assert_eq!(s.exited(Process::Plant, 11_000), Decision::GiveUp { restarts: 1 });
        assert!(matches!(s.exited(Process::Plant, 11_001), Decision::Restart { backoff_ms: 100, .. }));
    }

    #[test]
    fn zero_restarts_allowed_gives_up_at_the_first_death() {
        let mut s = Supervisor::new(Policy::new(0, 60), &[Process::Plant]);
        assert_eq!(s.exited(Process::Plant, 5), Decision::GiveUp { restarts: 0 });
    }

    #[test]
    fn the_supervision_section_serialises_as_the_summary_had_it() {
        let outage = Outage {
            process: Process::Plant.name().into(),
            exit_status: 137,
            signal: Some(9),
            at_s: 3.001,
            down_ms: Some(412),
            restarted: true,
            log: Some("plant.restart1.log".into()),
        };
        let json = serde_json::to_value(&outage).unwrap();
        assert_eq!(
            json,
            serde_json::json!({"process": "plant", "exit_status": 137, "signal": 9, "at_s": 3.001,
                "down_ms": 412, "restarted": true, "log": "plant.restart1.log"})
        );
        let gave_up = Outage { down_ms: None, restarted: false, log: None, signal: None, ..outage };
        let json = serde_json::to_value(&gave_up).unwrap();
        assert_eq!(json["restarted"], false);
        assert!(json.get("down_ms").is_none() && json["signal"].is_null());
    }
}
