//! The controller's link to its plant, as pure logic: no I/O, no clock, no allocation. A host
//! (the trio's iceoryx2 node, the C ABI, a test) passes in every sample it received and the
//! cycle's times; it gets back the command to send and what happened.
//!
//! The states, per cycle:
//!
//! | state | when | command |
//! | --- | --- | --- |
//! | waiting | no sample used yet | hold (zero effort) |
//! | tracking | a fresh sample this cycle | run: the controller's step |
//! | stale | no fresh sample for less than `lost_after_ns` | run: the last effort again, no adaptation |
//! | lost | no fresh sample for `lost_after_ns` or more | hold, [`LinkFlags::PLANT_LOST`] |
//! | shut down | the plant said it stops | hold |
//!
//! Loss is measured in time, on the host's clock (the cycles' wake-ups; where a host gives no
//! times, the cycles' periods), not in a count of cycles. A plant whose CPU stalls for a few
//! milliseconds is not lost: a drive rides out such a gap on the command in force, and so does
//! the link, repeating its last effort. Braking the arm on every stall of a hypervisor guest
//! would cost far more tracking than the stall itself. Only a real loss, a plant silent for
//! the whole timeout, sends hold.
//!
//! A sample from another tick epoch is a restarted plant: the link re-acquires it (an
//! [`Event::Acquired`]) and the controller keeps its rule centres. A sample that is not
//! physically plausible is rejected and counted. While the plant says it is braked or without
//! commands, the controller's adaptation is held (it would wind up against the brake).
//!
//! **Re-entry** ([`Link::cycle`], the scenario's reference). The reference runs on its own
//! clock: plant time, except that it stops while the arm does not follow (braked, or without
//! commands) once the arm has followed, and then comes back to full speed over
//! [`REENTRY_RAMP_S`]. A braked arm thus finds its reference where it stopped, standing, and
//! the reference's speed rises from zero as the arm's can (`tr' = w`, `w` a smoothstep from 0
//! to 1; the point is `p(tr)`, its velocity `v(tr) w`, its acceleration `a(tr) w^2 + v(tr) w'`),
//! instead of running on at 0.64 m/s while the arm stands and leaving the controller to chase a
//! point 100 mm away. After the ramp the reference is `reference(t - offset)`, the offset being
//! the pause plus half the ramp. A controller that starts on an arm already under way (restarted
//! from a snapshot: [`Link::rephase_at_entry`]) has no reference clock to continue: it
//! re-phases the reference from where the arm stands, to the latest time of the last
//! [`REPHASE_WINDOW_S`] at which the reference passes nearest the arm. Before the arm first
//! follows (the start of every run) nothing of this applies, so an undisturbed run is the same
//! to the bit. A host's own reference ([`Link::cycle_with`]) is the host's to re-time.
//!
//! **Start.** The reference starts from where the arm stands at the controller's first sample:
//! at the latest time of the last [`REPHASE_WINDOW_S`] (not before 0) at which it passes
//! nearest the arm, and runs on at full speed from there. A real-time plant ticks, its arm
//! standing at the reference's start, until the controller's first command reaches it (some
//! 100 ms as the trio starts, varying from run to run): its reference starts at 0 then, not
//! 100 ms along. A controller started on an arm another one drove (braked where that one was
//! lost) takes up the reference where the arm stands. A plant that starts with the controller
//! (the simulator, lockstep) has its first sample at 0, and the reference is plant time to the
//! bit.

use crate::config::Reading;
use crate::controller::{Controller, Output, SampleClock};
use crate::reference::{RefPoint, Reference};
use kinematics::Vector3;

/// How long the reference takes to come back to full speed after a pause (s).
pub const REENTRY_RAMP_S: f64 = 0.5;
/// How far back [`Link::rephase_at_entry`] looks for the reference's nearest point (s): two
/// turns of the paper's circle.
pub const REPHASE_WINDOW_S: f64 = 4.0;

/// Largest joint angle accepted (rad). Joint 1 may turn without end (the paper's circle goes
/// round the waist axis once every 2 s), so this only catches garbage: a million radians is a
/// day of turning at half a turn per second.
pub const MAX_ANGLE_RAD: f64 = 1e6;
/// Largest joint speed accepted (rad/s): twenty times the circle's.
pub const MAX_SPEED_RAD_S: f64 = 100.0;
/// Largest wrist-centre coordinate (m) or speed (m/s) accepted: the arm reaches under 1 m.
pub const MAX_TASK: f64 = 10.0;

/// One state sample as the plant sent it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantSample {
    /// Sequence number within the plant's run.
    pub seq: u64,
    /// The plant's tick epoch (ns): a new one is a restarted plant.
    pub tick_epoch_ns: u64,
    /// The plant's tick period (ns).
    pub period_ns: u64,
    /// When the state was sampled (ns, the host's monotonic clock).
    pub sampled_ns: u64,
    /// When it was published (ns).
    pub publish_ns: u64,
    /// Plant time of the sample (s): the reference is evaluated there.
    pub time_s: f64,
    /// Joint angles (rad).
    pub q: [f64; 3],
    /// Joint speeds (rad/s).
    pub qd: [f64; 3],
    /// Wrist-centre position (m).
    pub x: [f64; 3],
    /// Wrist-centre velocity (m/s).
    pub xd: [f64; 3],
    /// The plant is braked or without commands: not following them.
    pub not_following: bool,
    /// The plant is shutting down: its last sample.
    pub shutting_down: bool,
}

impl PlantSample {
    /// Whether the sample is physically plausible (finite and within generous bounds).
    pub fn plausible(&self) -> bool {
        let finite = |v: &[f64; 3]| v.iter().all(|x| x.is_finite());
        self.time_s.is_finite()
            && [self.q, self.qd, self.x, self.xd].iter().all(finite)
            && self.q.iter().all(|v| v.abs() < MAX_ANGLE_RAD)
            && self.qd.iter().all(|v| v.abs() < MAX_SPEED_RAD_S)
            && self.x.iter().chain(&self.xd).all(|v| v.abs() < MAX_TASK)
    }
}

/// What [`Link::offer`] did with a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Offer {
    /// Kept as the newest; the next cycle uses it unless a newer one comes.
    Accepted,
    /// Not finite or out of bounds: rejected and counted.
    Implausible,
    /// Another tick period than the controller's: rejected and counted.
    WrongPeriod,
    /// Not newer than the sample last used: ignored.
    Old,
}

/// Settings of the link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkSettings {
    /// The control period (ns); samples of another period are rejected.
    pub period_ns: u64,
    /// The plant is lost after this long without a fresh sample (ns, at least one period).
    pub lost_after_ns: u64,
}

/// The cycle's times (ns, the host's monotonic clock).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Timing {
    /// The cycle's deadline.
    pub deadline_ns: u64,
    /// When the host woke for it.
    pub wake_ns: u64,
    /// Periods the host skipped before this one (overruns).
    pub skipped: u64,
}

/// Whether the command drives the arm or asks the plant to hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Apply the effort.
    Run,
    /// Hold (brake); the effort is zero.
    Hold,
}

/// The sample a command answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Answered {
    /// Its sequence number.
    pub seq: u64,
    /// When it was sampled (ns).
    pub sampled_ns: u64,
    /// When it was published (ns).
    pub publish_ns: u64,
}

/// What changed in the link this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// A plant was acquired: the first, or a restarted one (a new tick epoch).
    Acquired {
        /// Its tick epoch (ns).
        tick_epoch_ns: u64,
        /// Its tick period (ns).
        period_ns: u64,
        /// Whether a plant had been acquired before (the rule centres were kept).
        reacquired: bool,
    },
    /// No fresh sample for `lost_after_ns`.
    Lost,
    /// The plant said it stops.
    ShutDown,
}

/// The link's fault bits; the same bit positions as the wire contract's.
pub struct LinkFlags;

impl LinkFlags {
    /// No fresh sample for `lost_after_ns`: holding.
    pub const PLANT_LOST: u32 = 1 << 8;
    /// A sample was rejected since the last cycle.
    pub const STATE_REJECTED: u32 = 1 << 9;
    /// The controller held its effort (see [`crate::Flags`]).
    pub const OUTPUT_HELD: u32 = 1 << 10;
    /// The host woke a whole period or more after the deadline.
    pub const LATE: u32 = 1 << 11;
}

/// What to send this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cycle {
    /// Run or hold.
    pub mode: Mode,
    /// The effort (V or N m, joint sense); zero when holding.
    pub effort: [f64; 3],
    /// The sample the command answers, if the controller stepped on a fresh one.
    pub answered: Option<Answered>,
    /// Plant time of the sample answered, or of the last one when none was fresh (s).
    pub time_s: f64,
    /// The reference at `time_s`, when the controller stepped.
    pub reference: RefPoint,
    /// The controller's output, when it stepped.
    pub output: Option<Output>,
    /// [`LinkFlags`] bits.
    pub flags: u32,
    /// What changed, if anything.
    pub event: Option<Event>,
}

/// Counters of the link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct LinkCounters {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles whose command was published after the next period had begun.
    pub deadline_misses: u64,
    /// Periods skipped by overruns.
    pub skipped_periods: u64,
    /// Cycles without a fresh sample.
    pub stale_state_cycles: u64,
    /// Samples rejected (implausible, or of another period).
    pub rejected_states: u64,
    /// Times the plant was lost.
    pub plant_lost_events: u64,
    /// Times a plant was (re-)acquired.
    pub acquisitions: u64,
    /// Cycles that started a whole period or more late: the host woke that late
    /// ([`LinkFlags::LATE`]) or skipped periods before it. The machine held the thread (on a
    /// hypervisor guest, the vCPU was taken away), or the loop overran.
    #[cfg_attr(feature = "serde", serde(default))]
    pub late_wakeups: u64,
    /// The longest time without a fresh sample while the plant was followed (ns): the stall
    /// that `lost_after_ns` must ride out.
    #[cfg_attr(feature = "serde", serde(default))]
    pub longest_silence_ns: u64,
}

/// Where the link stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkState {
    /// No sample used yet.
    Waiting,
    /// The last cycle had a fresh sample.
    Tracking,
    /// The last cycle had none, but the plant is not lost yet.
    Stale,
    /// Lost: no fresh sample for the timeout.
    Lost,
    /// The plant said it stops.
    ShutDown,
}

/// The link's state machine.
#[derive(Debug, Clone)]
pub struct Link {
    settings: LinkSettings,
    pending: Option<PlantSample>,
    rejected_since_cycle: bool,
    epoch_ns: Option<u64>,
    last_seq: Option<u64>,
    clock: SampleClock,
    last_effort: [f64; 3],
    stale_run: u64,
    /// When the last cycle with a fresh sample ran (the host's clock, ns).
    last_fresh_ns: u64,
    lost: bool,
    shut_down: bool,
    last_was_late: bool,
    counters: LinkCounters,
    clock_of_reference: ReferenceClock,
}

/// The reference's own clock (see "Re-entry" in the module doc).
#[derive(Debug, Clone, Copy, Default)]
struct ReferenceClock {
    /// The reference has started (see "Start" in the module doc).
    started: bool,
    /// The arm has followed: pauses count from then.
    engaged: bool,
    /// Outside pauses and ramps, reference time = plant time - `offset_s`.
    offset_s: f64,
    /// While the arm does not follow: the reference time it stopped at.
    paused_at: Option<f64>,
    /// Coming back to speed: (plant time, reference time) where the ramp began.
    ramp: Option<(f64, f64)>,
    /// Re-phase from where the arm stands at the next sample.
    rephase: bool,
}

impl ReferenceClock {
    /// The reference time at plant time `t`, outside a pause: on the ramp, or offset.
    fn time_at(&self, t: f64) -> f64 {
        match self.ramp {
            Some((t0, r0)) => {
                let u = ((t - t0) / REENTRY_RAMP_S).clamp(0.0, 1.0);
                r0 + REENTRY_RAMP_S * (u * u * u - 0.5 * u * u * u * u) + (t - t0 - REENTRY_RAMP_S).max(0.0)
            }
            None => t - self.offset_s,
        }
    }

    /// The reference for a sample at plant time `t`; `here` gives where the arm stands in the
    /// reference's space (joints or the wrist centre).
    fn point(
        &mut self,
        reference: &Reference,
        t: f64,
        following: bool,
        here: impl FnOnce() -> Vector3,
    ) -> RefPoint {
        let rephase = core::mem::take(&mut self.rephase);
        if rephase || !self.started {
            // The reference's time where the arm stands: 0 at a run's start.
            let tr = nearest_time(reference, here(), t);
            self.started = true;
            self.offset_s = t - tr;
            if rephase {
                self.engaged = true;
                self.ramp = None;
                if !following {
                    self.paused_at = Some(tr);
                }
            }
        }
        if !self.engaged {
            if following {
                self.engaged = true;
            }
            return reference.at(t - self.offset_s);
        }
        if !following {
            let tr = match self.paused_at {
                Some(tr) => tr,
                None => {
                    let tr = self.time_at(t);
                    self.ramp = None;
                    self.paused_at = Some(tr);
                    tr
                }
            };
            let p = reference.at(tr);
            return RefPoint { pos: p.pos, vel: Vector3::zeros(), acc: Vector3::zeros() };
        }
        if let Some(tr) = self.paused_at.take() {
            self.ramp = Some((t, tr));
        }
        let Some((t0, r0)) = self.ramp else { return reference.at(t - self.offset_s) };
        let u = (t - t0) / REENTRY_RAMP_S;
        if u >= 1.0 {
            // Up to speed: from now on a constant offset.
            self.offset_s = t0 - r0 + 0.5 * REENTRY_RAMP_S;
            self.ramp = None;
            return reference.at(t - self.offset_s);
        }
        let u = u.max(0.0);
        let w = u * u * (3.0 - 2.0 * u);
        let dw = 6.0 * u * (1.0 - u) / REENTRY_RAMP_S;
        let p = reference.at(self.time_at(t));
        RefPoint { pos: p.pos, vel: p.vel * w, acc: p.acc * (w * w) + p.vel * dw }
    }
}

/// The latest time in `[t - REPHASE_WINDOW_S, t]` (not before 0) at which `reference` passes
/// nearest `here`: a grid of 10 ms, then two refinements (0.5 ms, 20 us). Bounded: 490
/// evaluations of the reference, some 25 us, once at the start and once per re-entry.
fn nearest_time(reference: &Reference, here: Vector3, t: f64) -> f64 {
    let distance = |tr: f64| (reference.at(tr).pos - here).norm();
    let from = (t - REPHASE_WINDOW_S).max(0.0);
    let mut best = (from, f64::INFINITY);
    let search = |lo: f64, hi: f64, n: usize, best: &mut (f64, f64)| {
        for k in 0..=n {
            let tr = lo + (hi - lo) * k as f64 / n as f64;
            let d = distance(tr);
            // The latest of (nearly) equal points: the reference at full speed repeats itself.
            if d <= best.1 + 1e-9 {
                *best = (tr, d.min(best.1));
            }
        }
    };
    search(from, t, 400, &mut best);
    let step = (t - from) / 400.0;
    let centre = best.0;
    search((centre - step).max(from), (centre + step).min(t), 40, &mut best);
    let fine = 2.0 * step / 40.0;
    let centre = best.0;
    search((centre - fine).max(from), (centre + fine).min(t), 50, &mut best);
    best.0
}

impl Link {
    /// A link waiting for its first sample. A `lost_after_ns` shorter than a period counts as
    /// one period.
    pub fn new(settings: LinkSettings) -> Self {
        Self {
            settings: LinkSettings {
                lost_after_ns: settings.lost_after_ns.max(settings.period_ns),
                ..settings
            },
            pending: None,
            rejected_since_cycle: false,
            epoch_ns: None,
            last_seq: None,
            clock: SampleClock::new(),
            last_effort: [0.0; 3],
            stale_run: 0,
            last_fresh_ns: 0,
            lost: false,
            shut_down: false,
            last_was_late: false,
            counters: LinkCounters::default(),
            clock_of_reference: ReferenceClock::default(),
        }
    }

    /// The controller starts on an arm that may be under way (it was restarted, its learned
    /// state restored): at the next sample, re-phase the scenario's reference from where the
    /// arm stands (see "Re-entry" in the module doc).
    pub fn rephase_at_entry(&mut self) {
        self.clock_of_reference.rephase = true;
    }

    /// Offers a received sample; call it for every sample drained since the last cycle.
    pub fn offer(&mut self, s: &PlantSample) -> Offer {
        if !s.plausible() {
            self.counters.rejected_states += 1;
            self.rejected_since_cycle = true;
            return Offer::Implausible;
        }
        if s.period_ns != self.settings.period_ns {
            self.counters.rejected_states += 1;
            self.rejected_since_cycle = true;
            return Offer::WrongPeriod;
        }
        // A restarted plant counts from 0 again: a new epoch is a new stream.
        let new_stream = self.epoch_ns != Some(s.tick_epoch_ns);
        if new_stream || self.last_seq.is_none_or(|l| s.seq > l) {
            self.pending = Some(*s);
            Offer::Accepted
        } else {
            Offer::Old
        }
    }

    /// The tick epoch and period of the sample waiting for the next cycle, if it is from a
    /// plant that runs: what a real-time host locks its schedule onto.
    pub fn pending_plant(&self) -> Option<(u64, u64)> {
        self.pending.filter(|s| !s.shutting_down).map(|s| (s.tick_epoch_ns, s.period_ns))
    }

    /// The plant time of the sample the next cycle steps on, if there is one (a host makes its
    /// changes due at that time before the cycle).
    pub fn pending_time_s(&self) -> Option<f64> {
        self.pending.filter(|s| !s.shutting_down).map(|s| s.time_s)
    }

    /// One cycle: steps the controller on the newest sample offered, or holds; the reference is
    /// `reference` on the link's own clock (plant time since the first sample, outside pauses:
    /// see the module doc).
    pub fn cycle(&mut self, controller: &mut Controller, reference: &Reference, timing: Timing) -> Cycle {
        // The sample the cycle will step on, if any: the reference on the link's own clock.
        let point = self.pending.filter(|s| !s.shutting_down).map(|s| {
            // Where the arm stands, in the reference's space: needed only to re-phase, so not
            // computed (a forward kinematics under the model reading) on every cycle.
            let here = || match reference {
                Reference::JointCosine { .. } => Vector3::from(s.q),
                Reference::Circle { .. } => match controller.config().reading {
                    Reading::Sensor => Vector3::from(s.x),
                    Reading::Model => {
                        controller.model().forward(&Vector3::from(s.q)).unwrap_or(Vector3::from(s.x))
                    }
                },
            };
            self.clock_of_reference.point(reference, s.time_s, !s.not_following, here)
        });
        self.cycle_with(controller, |t| point.unwrap_or_else(|| reference.at(t)), timing)
    }

    /// As [`Link::cycle`], with the reference from the host: `reference(t)` at the plant time
    /// `t` of the sample the controller steps on (called once, and only when it steps). A host
    /// with its own trajectory (a ros2_control controller's command interface) gives it here.
    pub fn cycle_with(
        &mut self,
        controller: &mut Controller,
        reference: impl FnOnce(f64) -> RefPoint,
        timing: Timing,
    ) -> Cycle {
        let mut cycle = Cycle {
            mode: Mode::Hold,
            effort: [0.0; 3],
            answered: None,
            time_s: self.clock.last_s().unwrap_or(0.0),
            reference: RefPoint::default(),
            output: None,
            flags: 0,
            event: None,
        };
        // The cycle's time: its wake-up, or at least its deadline (a host may give only that).
        let now_ns = timing.wake_ns.max(timing.deadline_ns);
        if core::mem::take(&mut self.rejected_since_cycle) {
            cycle.flags |= LinkFlags::STATE_REJECTED;
        }
        match self.pending.take() {
            Some(s) if !s.shutting_down => self.step_on(s, controller, reference, now_ns, &mut cycle),
            other => self.go_without(other.is_some(), now_ns, &mut cycle),
        }
        // Late: woke a whole period after the deadline, or periods were skipped before this
        // cycle (the skip after a late wake-up is the same stall, counted once).
        let late = timing.wake_ns.saturating_sub(timing.deadline_ns) >= self.settings.period_ns;
        if late {
            cycle.flags |= LinkFlags::LATE;
        }
        if late || (timing.skipped > 0 && !self.last_was_late) {
            self.counters.late_wakeups += 1;
        }
        self.last_was_late = late;
        self.counters.cycles += 1;
        self.counters.skipped_periods += timing.skipped;
        cycle
    }

    /// A fresh sample: the controller steps on it (a new tick epoch is a new acquisition).
    fn step_on(
        &mut self,
        s: PlantSample,
        controller: &mut Controller,
        reference: impl FnOnce(f64) -> RefPoint,
        now_ns: u64,
        cycle: &mut Cycle,
    ) {
        if self.epoch_ns != Some(s.tick_epoch_ns) {
            cycle.event = Some(Event::Acquired {
                tick_epoch_ns: s.tick_epoch_ns,
                period_ns: s.period_ns,
                reacquired: self.counters.acquisitions > 0,
            });
            self.epoch_ns = Some(s.tick_epoch_ns);
            self.counters.acquisitions += 1;
            // A new stream: its first sample has no predecessor to measure dt from.
            self.clock.restart();
        }
        let dt_s = self.clock.dt(s.time_s, controller.config().period_s);
        self.lost = false;
        self.shut_down = false;
        self.stale_run = 0;
        self.last_fresh_ns = now_ns;
        self.last_seq = Some(s.seq);
        cycle.reference = reference(s.time_s);
        let out = controller.step(&crate::Input {
            dt_s,
            reference: cycle.reference,
            q: Vector3::from(s.q),
            qd: Vector3::from(s.qd),
            x: Vector3::from(s.x),
            xd: Vector3::from(s.xd),
            hold_adaptation: [s.not_following; 3],
        });
        if out.flags.held() {
            cycle.flags |= LinkFlags::OUTPUT_HELD;
        }
        cycle.mode = Mode::Run;
        cycle.effort = out.effort.into();
        cycle.answered = Some(Answered { seq: s.seq, sampled_ns: s.sampled_ns, publish_ns: s.publish_ns });
        cycle.time_s = s.time_s;
        cycle.output = Some(out);
        self.last_effort = cycle.effort;
    }

    /// No fresh sample (none, or the plant's last, `shutting_down`): the last effort again up
    /// to the timeout, then the plant is lost and the cycle holds.
    fn go_without(&mut self, shutting_down: bool, now_ns: u64, cycle: &mut Cycle) {
        if shutting_down && !self.shut_down {
            self.shut_down = true;
            cycle.event = Some(Event::ShutDown);
        }
        self.counters.stale_state_cycles += 1;
        self.stale_run += 1;
        // Time without a fresh sample: on the host's clock, or in periods where the
        // host's times do not advance.
        let silent_ns = now_ns
            .saturating_sub(self.last_fresh_ns)
            .max(self.stale_run.saturating_mul(self.settings.period_ns));
        if self.last_seq.is_some() && !self.shut_down {
            self.counters.longest_silence_ns = self.counters.longest_silence_ns.max(silent_ns);
        }
        // Lost means it was there: not before the first sample was used.
        if silent_ns >= self.settings.lost_after_ns && !self.shut_down && self.last_seq.is_some() {
            if !self.lost {
                self.counters.plant_lost_events += 1;
                cycle.event = Some(Event::Lost);
            }
            self.lost = true;
        }
        if self.lost {
            cycle.flags |= LinkFlags::PLANT_LOST;
        } else if !self.shut_down && self.last_seq.is_some() {
            // A late or missing sample: the last effort again, up to the timeout.
            cycle.mode = Mode::Run;
            cycle.effort = self.last_effort;
        }
    }

    /// Records when the cycle's command went out: after the next period began, a deadline miss.
    pub fn published(&mut self, deadline_ns: u64, published_ns: u64) {
        if published_ns > deadline_ns.saturating_add(self.settings.period_ns) {
            self.counters.deadline_misses += 1;
        }
    }

    /// The counters so far.
    pub fn counters(&self) -> LinkCounters {
        self.counters
    }

    /// Where the link stands after the last cycle.
    pub fn state(&self) -> LinkState {
        if self.shut_down {
            LinkState::ShutDown
        } else if self.lost {
            LinkState::Lost
        } else if self.last_seq.is_none() {
            LinkState::Waiting
        } else if self.stale_run > 0 {
            LinkState::Stale
        } else {
            LinkState::Tracking
        }
    }

    /// The tick epoch of the plant followed, once one was acquired.
    pub fn epoch_ns(&self) -> Option<u64> {
        self.epoch_ns
    }

    /// The settings.
    pub fn settings(&self) -> LinkSettings {
        self.settings
    }
}
