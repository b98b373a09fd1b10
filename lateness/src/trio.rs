//! The trio's late events, as its wire shows them, and the causes its telemetry tells without
//! the kernel's events: a controller that overran its own cycle ([`own_compute`]), and a cycle
//! without a fresh state because the plant was late ([`peer_of`]). The rest are classified from
//! the loop CPU's events ([`crate::classify`]). Pure.

use crate::classify::{Attribution, Cause};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Which loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum Loop {
    /// The controller.
    Controller,
    /// The plant (the emulator, or the C bridge).
    Plant,
}

impl Loop {
    /// As the counts and files name it.
    pub fn name(self) -> &'static str {
        match self {
            Loop::Controller => "controller",
            Loop::Plant => "plant",
        }
    }
}

/// What was late.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum What {
    /// The loop woke a whole period or more after its deadline.
    WokeLate,
    /// The controller published its command a whole period or more after its deadline.
    DeadlineMiss,
    /// The controller's cycle had no fresh state (the state came late, or not at all).
    StaleState,
    /// The plant's latch found no command answering its state: the command came after it
    /// (the drive's `LATE_COMMAND`).
    LateCommand,
}

impl What {
    /// As the counts name it.
    pub fn name(self) -> &'static str {
        match self {
            What::WokeLate => "woke_late",
            What::DeadlineMiss => "deadline_miss",
            What::StaleState => "stale_state",
            What::LateCommand => "late_command",
        }
    }
}

/// A late event and its cause.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct LateEvent {
    /// Which loop.
    pub who: Loop,
    /// What was late.
    pub what: What,
    /// The controller's cycle, or the plant's tick (its state's sequence number).
    pub cycle: u64,
    /// When it was due (CLOCK_MONOTONIC ns).
    pub due_ns: u64,
    /// When it happened (woke, published; CLOCK_MONOTONIC ns).
    pub at_ns: u64,
    /// The classification.
    #[serde(flatten)]
    pub attribution: Attribution,
}

/// A controller cycle's times, from its telemetry (CLOCK_MONOTONIC ns).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CycleTimes {
    /// When its wake-up was due: its deadline, or, woken by its state before the deadline, the
    /// moment that state was published.
    pub due_ns: u64,
    /// When it woke.
    pub wake_ns: u64,
    /// When it published its command.
    pub published_ns: u64,
}

/// The loop's own overrun as the cause of a late event, if it is one:
/// - a deadline miss whose cycle ran (wake-up to publication) a whole period or more;
/// - a late wake-up while the previous cycle `prev` was still running when this one was due
///   (its publication covers a third or more of the lateness).
pub fn own_compute(
    what: What,
    prev: Option<&CycleTimes>,
    this: &CycleTimes,
    period_ns: u64,
) -> Option<Cause> {
    let ran = |c: &CycleTimes| c.published_ns.saturating_sub(c.wake_ns);
    match what {
        What::DeadlineMiss if ran(this) >= period_ns => {
            Some(Cause::OwnCompute { compute_us: ran(this) / 1000 })
        }
        What::WokeLate => {
            let prev = prev?;
            let late = this.wake_ns.saturating_sub(this.due_ns);
            let busy = prev.published_ns.min(this.wake_ns).saturating_sub(this.due_ns);
            (late > 0 && busy * 3 >= late).then(|| Cause::OwnCompute { compute_us: ran(prev) / 1000 })
        }
        _ => None,
    }
}

/// A late plant tick: when it was due, when it sampled, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantLate {
    /// Due (ns).
    pub due_ns: u64,
    /// Sampled (ns).
    pub sampled_ns: u64,
    /// Its cause.
    pub cause: Cause,
}

/// A controller cycle without a fresh state, woken at `wake_ns`: the peer's cause, where a late
/// plant tick explains it (the tick was due within a period before the cycle woke and sampled
/// after, so no state of that period had come).
pub fn peer_of(wake_ns: u64, period_ns: u64, plant_late: &[PlantLate]) -> Option<Cause> {
    plant_late
        .iter()
        .find(|p| p.due_ns <= wake_ns + period_ns && p.sampled_ns + period_ns / 2 >= wake_ns)
        .map(|p| Cause::Peer { peer: Loop::Plant, why: Box::new(p.cause.clone()) })
}

/// A late controller cycle (it woke late, or missed its deadline): when it was due, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerLate {
    /// Due (ns): its state's publication (woken by the state) or its deadline (by its timer).
    pub due_ns: u64,
    /// Its cause.
    pub cause: Cause,
}

/// A late command, flagged in the plant's state sampled at `sampled_ns`: the controller's, with
/// the controller's own cause, where a late cycle explains it. The latch that found it came a
/// period before that state; the command it missed answered the state before, so the cycle
/// that sent it was due from some two periods before the flagged state (a state-woken cycle,
/// at that state's sampling) to one before (a timer's, its deadline inside that period).
pub fn commander_of(sampled_ns: u64, period_ns: u64, controller_late: &[ControllerLate]) -> Option<Cause> {
    controller_late
        .iter()
        .find(|c| c.due_ns + 2 * period_ns + period_ns / 2 >= sampled_ns && c.due_ns + period_ns < sampled_ns)
        .map(|c| Cause::Peer { peer: Loop::Controller, why: Box::new(c.cause.clone()) })
}

/// The trio's late events, summed: what `summary.json` and `bench.json` keep.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct Lateness {
    /// Whether the flight recorder ran (without it only the telemetry's causes are told).
    pub recorded: bool,
    /// When the recording began (CLOCK_MONOTONIC ns): the time line's zero.
    #[serde(default)]
    pub started_ns: u64,
    /// Late events seen.
    pub events: u64,
    /// Of them, those with a named cause ([`Cause::is_named`]).
    #[serde(default)]
    pub named: u64,
    /// Per loop and what was late (`controller.woke_late`), per cause kind: how many.
    pub by_cause: BTreeMap<String, BTreeMap<String, u64>>,
    /// The worst late events, latest first within the same lateness (at most [`WORST`]).
    pub worst: Vec<LateEvent>,
    /// Reads of the recorder.
    pub reads: usize,
    /// Events the ring buffer overwrote before they were read.
    pub lost_events: u64,
    /// Events this kernel does not have, recorded without.
    pub missing_events: Vec<String>,
    /// Why the recorder did not run, where it did not.
    pub not_recorded_because: Option<String>,
}

/// How many of the worst events the summary keeps.
pub const WORST: usize = 10;

impl Lateness {
    /// Counts `e`, and keeps it if it is among the worst.
    pub fn add(&mut self, e: LateEvent) {
        self.events += 1;
        self.named += u64::from(e.attribution.cause.is_named());
        let key = format!("{}.{}", e.who.name(), e.what.name());
        *self.by_cause.entry(key).or_default().entry(e.attribution.cause.kind().to_owned()).or_insert(0) += 1;
        self.worst.push(e);
        self.worst.sort_by(|a, b| b.attribution.late_us.total_cmp(&a.attribution.late_us));
        self.worst.truncate(WORST);
    }

    /// The events whose cause is of `kind`, of those of `who` and `what`.
    pub fn count(&self, who: Loop, what: What, kind: &str) -> u64 {
        let key = format!("{}.{}", who.name(), what.name());
        self.by_cause.get(&key).and_then(|m| m.get(kind)).copied().unwrap_or(0)
    }

    /// All events of `who` and `what`.
    pub fn total(&self, who: Loop, what: What) -> u64 {
        let key = format!("{}.{}", who.name(), what.name());
        self.by_cause.get(&key).map_or(0, |m| m.values().sum())
    }

    /// Sums `other` into this (the worst of both kept).
    pub fn merge(&mut self, other: &Lateness) {
        self.recorded |= other.recorded;
        self.events += other.events;
        self.named += other.named;
        for (k, m) in &other.by_cause {
            for (c, n) in m {
                *self.by_cause.entry(k.clone()).or_default().entry(c.clone()).or_insert(0) += n;
            }
        }
        self.worst.extend(other.worst.iter().cloned());
        self.worst.sort_by(|a, b| b.attribution.late_us.total_cmp(&a.attribution.late_us));
        self.worst.truncate(WORST);
        self.reads += other.reads;
        self.lost_events += other.lost_events;
    }

    /// The counts in one line per loop and kind: `controller.deadline_miss 12: own_compute 12`.
    pub fn lines(&self) -> Vec<String> {
        self.by_cause
            .iter()
            .map(|(k, m)| {
                let n: u64 = m.values().sum();
                let mut causes: Vec<(&String, &u64)> = m.iter().collect();
                causes.sort_by(|a, b| b.1.cmp(a.1));
                let causes: Vec<String> = causes.iter().map(|(c, n)| format!("{c} {n}")).collect();
                format!("{k} {n}: {}", causes.join(", "))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn a_cycle_that_ran_longer_than_its_period_missed_by_its_own_compute() {
        let c = CycleTimes { due_ns: 10 * MS, wake_ns: 10 * MS + 20_000, published_ns: 11 * MS + 250_000 };
        assert_eq!(
            own_compute(What::DeadlineMiss, None, &c, MS),
            Some(Cause::OwnCompute { compute_us: 1230 })
        );
        // Woke 1.1 ms late and ran 0.2 ms: the wake-up, not the compute.
        let c = CycleTimes { due_ns: 10 * MS, wake_ns: 11 * MS + 100_000, published_ns: 11 * MS + 300_000 };
        assert_eq!(own_compute(What::DeadlineMiss, None, &c, MS), None);
    }

    #[test]
    fn a_late_wake_up_behind_a_previous_cycle_still_running_is_its_own_compute() {
        let prev = CycleTimes { due_ns: 9 * MS, wake_ns: 9 * MS, published_ns: 11 * MS + 200_000 };
        let this = CycleTimes { due_ns: 10 * MS, wake_ns: 11 * MS + 210_000, published_ns: 12 * MS };
        assert_eq!(
            own_compute(What::WokeLate, Some(&prev), &this, MS),
            Some(Cause::OwnCompute { compute_us: 2200 })
        );
        let idle = CycleTimes { published_ns: 9 * MS + 100_000, ..prev };
        assert_eq!(own_compute(What::WokeLate, Some(&idle), &this, MS), None);
    }

    #[test]
    fn a_stale_cycle_inside_a_late_plant_tick_is_the_peers_with_its_cause() {
        let stopped = Cause::Stopped { by: None };
        let late = [PlantLate { due_ns: 10 * MS, sampled_ns: 15 * MS + 30_000, cause: stopped.clone() }];
        let peer = Some(Cause::Peer { peer: Loop::Plant, why: Box::new(stopped) });
        // The cycles waiting through the stop, the first just before the tick was due.
        for wake in [9 * MS + 200_000, 12 * MS + 200_000, 15 * MS + 200_000] {
            assert_eq!(peer_of(wake, MS, &late), peer, "{wake}");
        }
        assert_eq!(peer_of(17 * MS + 200_000, MS, &late), None);
        assert_eq!(peer_of(8 * MS, MS, &late), None);
    }

    #[test]
    fn a_late_command_is_the_late_controller_cycle_that_sent_it() {
        let preempted =
            Cause::Preempted { comm: "kworker".into(), pid: 7, prio: Some(120), below_the_loop: true };
        // The cycle woken by state 10 (sampled at 10 ms) published after latch 10; latch 11
        // found it late, and state 12 (at 12 ms) carries the flag.
        let late = [ControllerLate { due_ns: 10 * MS, cause: preempted.clone() }];
        let peer = Some(Cause::Peer { peer: Loop::Controller, why: Box::new(preempted) });
        assert_eq!(commander_of(12 * MS, MS, &late), peer);
        // A timer-woken cycle, due at its deadline 200 us into the period.
        let timer = [ControllerLate { due_ns: 10 * MS + 200_000, ..late[0].clone() }];
        assert_eq!(commander_of(12 * MS, MS, &timer), peer);
        // A late cycle of another period explains nothing.
        assert_eq!(commander_of(14 * MS, MS, &late), None);
        assert_eq!(commander_of(11 * MS, MS, &late), None);
    }

    #[test]
    fn the_summary_counts_per_loop_and_cause_and_keeps_the_worst() {
        let mut s = Lateness::default();
        for k in 0..15u64 {
            let cause =
                if k % 3 == 0 { Cause::VcpuNotRunning } else { Cause::OwnCompute { compute_us: 1200 } };
            s.add(LateEvent {
                who: Loop::Controller,
                what: What::DeadlineMiss,
                cycle: k,
                due_ns: k * MS,
                at_ns: k * MS + 1,
                attribution: Attribution {
                    cause,
                    late_us: k as f64,
                    evidence: vec![],
                    events: 0,
                    page_faults: 0,
                },
            });
        }
        assert_eq!((s.events, s.total(Loop::Controller, What::DeadlineMiss)), (15, 15));
        assert_eq!(s.named, 15);
        assert_eq!(s.count(Loop::Controller, What::DeadlineMiss, "own_compute"), 10);
        assert_eq!(s.worst.len(), WORST);
        assert_eq!(s.worst[0].cycle, 14);
        assert_eq!(s.lines(), ["controller.deadline_miss 15: own_compute 10, vcpu_not_running 5"]);
    }
}
