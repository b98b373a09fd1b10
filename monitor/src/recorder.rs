//! The samples on the wire, joined into trace rows as they arrive, in fixed memory.
//!
//! A controller cycle's telemetry names the state it answered (`state_seq`); its row joins that
//! state (true position, joint angles) with the next one, which carries the effort the plant
//! applied over the period. The recorder keeps the last [`STATE_RING`] states in a ring indexed
//! by sequence number, and the telemetry waiting for its next state in a queue of the same
//! bound, so its memory does not grow with the run. Rows come out in telemetry order.

use crate::live::Fault;
use hdrhistogram::Histogram;
use kinematics::{ArmGeometry, IkBranch, Vector3};
use record::summary::{EstopRecord, FaultKind};
use record::{TraceRow, hgrm};
use serde::Serialize;
use std::collections::{BTreeMap, VecDeque};
use wire::payload::{CommandV1, EstopAckV1, EstopAction, EstopSource, EstopV1, StateV1, TelemetryV2, faults};

/// States kept for the join: 4 s at 1 kHz, as many as a subscriber's buffer holds.
pub const STATE_RING: usize = wire::channels::MAX_BUFFER;

/// The part of a state the rows need.
#[derive(Debug, Clone, Copy)]
struct StateLite {
    epoch: u64,
    seq: u64,
    time_s: f64,
    x: [f64; 3],
    q_true: [f64; 3],
    applied: [f64; 3],
    torque: [f64; 3],
    saturated: u32,
    estop: bool,
}

/// Sequence-gap counter of one channel.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct GapCounter {
    /// Samples received.
    pub received: u64,
    /// Samples missing between received ones.
    pub lost: u64,
    #[serde(skip)]
    last: Option<u64>,
}

impl GapCounter {
    /// What the summary reports of it.
    pub fn count(&self) -> record::summary::ChannelCount {
        record::summary::ChannelCount { received: self.received, lost: self.lost }
    }

    fn see(&mut self, seq: u64) {
        self.received += 1;
        match self.last {
            Some(l) if seq > l + 1 => self.lost += seq - l - 1,
            // A restart counts from 0 again: a new stream, not a loss.
            _ => {}
        }
        self.last = Some(seq);
    }
}

/// A trace row and the telemetry sample it came from.
#[derive(Debug, Clone, Copy)]
pub struct Joined {
    /// The row.
    pub row: TraceRow,
    /// The controller's sample of that cycle.
    pub telemetry: TelemetryV2,
}

const FAULT_BITS: [(u32, FaultKind); 10] = [
    (faults::COMMAND_LOST, FaultKind::CommandLost),
    (faults::COMMAND_REJECTED, FaultKind::CommandRejected),
    (faults::DIVERGED, FaultKind::Diverged),
    (faults::PLANT_LOST, FaultKind::PlantLost),
    (faults::STATE_REJECTED, FaultKind::StateRejected),
    (faults::OUTPUT_HELD, FaultKind::OutputHeld),
    (faults::LATE, FaultKind::LateCycle),
    (faults::LATE_COMMAND, FaultKind::LateCommand),
    (faults::ESTOP, FaultKind::Estop),
    (faults::LIMIT, FaultKind::Limit),
];

/// Most e-stop requests recorded in one run (a stuck key would otherwise grow it without end;
/// 1 000 records keep summary.json well inside the 4 MiB a Zenoh message may carry).
pub const MAX_ESTOP_RECORDS: usize = 1_000;

/// Histograms, counters and the join.
pub struct Recorder {
    branch: IkBranch,
    task_space: bool,
    /// Controller wake latency (ns): timer wake-ups, at or after the deadline.
    pub wake: Histogram<u64>,
    /// State sampled to the controller's wake-up, for cycles the state woke before their
    /// deadline (`--wake state`) (ns).
    pub state_wake: Histogram<u64>,
    /// Cycles the state woke before their deadline.
    pub woken_by_state: u64,
    /// Plant ticks that started a whole period or more late (seen on the wire): woke that late,
    /// or periods were skipped before them.
    pub plant_late_ticks: u64,
    /// Controller cycles that started a whole period or more late (seen on the wire).
    pub controller_late_cycles: u64,
    plant_last_late: bool,
    controller_last_late: bool,
    last_plant_time_s: Option<f64>,
    /// Controller drain of the state subscriber, wake to drained (ns).
    pub drain: Histogram<u64>,
    /// Controller compute time, drained to command ready (ns).
    pub compute: Histogram<u64>,
    /// Controller publish of command and telemetry, ready to sent (ns).
    pub publish: Histogram<u64>,
    /// Age of the state at the controller's drain (ns).
    pub state_age: Histogram<u64>,
    /// Plant tick wake latency (ns).
    pub tick: Histogram<u64>,
    /// State sampled to the command answering it applied at the plant (ns).
    pub sensor_to_actuator: Histogram<u64>,
    period_ns: u64,
    states: Box<[Option<StateLite>]>,
    newest_state: Option<(u64, u64)>,
    pending: VecDeque<TelemetryV2>,
    epoch: u64,
    /// Per channel.
    pub state_gaps: GapCounter,
    /// Per channel.
    pub command_gaps: GapCounter,
    /// Per channel.
    pub telemetry_gaps: GapCounter,
    faults: BTreeMap<&'static str, Fault>,
    last_command_applied: u64,
    last_telemetry: Option<TelemetryV2>,
    last_error_m: Option<f64>,
    epochs_seen: u64,
    rows: u64,
    estop: Vec<EstopRecord>,
    estop_engaged: bool,
    /// E-stop requests beyond [`MAX_ESTOP_RECORDS`], counted only.
    pub estop_unrecorded: u64,
}

impl Recorder {
    /// A recorder for a run whose joint references are computed on `branch`.
    pub fn new(branch: IkBranch, task_space: bool, period_ns: u64) -> Self {
        Self {
            branch,
            task_space,
            wake: hgrm::new_histogram(),
            state_wake: hgrm::new_histogram(),
            woken_by_state: 0,
            plant_late_ticks: 0,
            controller_late_cycles: 0,
            plant_last_late: false,
            controller_last_late: false,
            last_plant_time_s: None,
            drain: hgrm::new_histogram(),
            compute: hgrm::new_histogram(),
            publish: hgrm::new_histogram(),
            state_age: hgrm::new_histogram(),
            tick: hgrm::new_histogram(),
            sensor_to_actuator: hgrm::new_histogram(),
            period_ns,
            states: vec![None; STATE_RING].into_boxed_slice(),
            newest_state: None,
            pending: VecDeque::with_capacity(STATE_RING),
            epoch: 0,
            state_gaps: GapCounter::default(),
            command_gaps: GapCounter::default(),
            telemetry_gaps: GapCounter::default(),
            faults: BTreeMap::new(),
            last_command_applied: 0,
            last_telemetry: None,
            last_error_m: None,
            epochs_seen: 0,
            rows: 0,
            estop: Vec::new(),
            estop_engaged: false,
            estop_unrecorded: 0,
        }
    }

    fn fault(&mut self, word: u32, time_s: f64) {
        for (bit, kind) in FAULT_BITS {
            if word & bit != 0 {
                // Keyed by name: the summary lists them in alphabetical order.
                let f = self.faults.entry(kind.name()).or_insert(Fault {
                    kind,
                    count: 0,
                    first_s: time_s,
                    last_s: time_s,
                    ..Fault::default()
                });
                f.count += 1;
                f.last_s = time_s;
            }
        }
    }

    /// Names the joints and the limits of a state's `limit` fault.
    fn limit_joints(&mut self, word: u32) {
        let Some(f) = self.faults.get_mut("limit") else { return };
        for (mask, what) in
            [(faults::POSITION_LIMIT_JOINTS, "position"), (faults::SPEED_LIMIT_JOINTS, "speed")]
        {
            let bits = (word & mask) >> mask.trailing_zeros();
            for j in (0..3u8).filter(|j| bits & 1 << j != 0) {
                if !f.joints.contains(&(j + 1)) {
                    f.joints.push(j + 1);
                    f.joints.sort_unstable();
                }
                if !f.limits.iter().any(|l| l == what) {
                    f.limits.push(what.to_owned());
                }
            }
        }
    }

    /// Records a state sample.
    pub fn state(&mut self, s: &StateV1) {
        if s.faults & faults::SHUTDOWN != 0 {
            // The plant's goodbye: a sample on the wire (counted, and in run.mcap), not a tick.
            self.state_gaps.see(s.seq);
            return;
        }
        if s.tick_epoch_ns != self.epoch {
            self.epoch = s.tick_epoch_ns;
            self.epochs_seen += 1;
            self.state_gaps.last = None;
            self.last_plant_time_s = None;
        }
        self.state_gaps.see(s.seq);
        if s.deadline_ns > 0 && s.sampled_ns >= s.deadline_ns {
            let _ = self.tick.record_correct(s.sampled_ns - s.deadline_ns, self.period_ns);
        }
        // Late: woke a period after the deadline, or periods skipped before it (its clock jumped
        // by more than a period), not counting the skip that follows a late wake-up.
        let late = s.deadline_ns > 0 && s.sampled_ns >= s.deadline_ns + self.period_ns;
        let skipped =
            self.last_plant_time_s.is_some_and(|t| s.plant_time_s - t > 1.5e-9 * self.period_ns as f64);
        if late || (skipped && !self.plant_last_late) {
            self.plant_late_ticks += 1;
        }
        self.plant_last_late = late;
        self.last_plant_time_s = Some(s.plant_time_s);
        if s.command_seq != u64::MAX
            && s.command_applied_ns != self.last_command_applied
            && s.command_state_sampled_ns > 0
            && s.command_applied_ns >= s.command_state_sampled_ns
        {
            self.last_command_applied = s.command_applied_ns;
            let _ = self.sensor_to_actuator.record(s.command_applied_ns - s.command_state_sampled_ns);
        }
        self.fault(s.faults, s.plant_time_s);
        if s.faults & faults::LIMIT != 0 {
            self.limit_joints(s.faults);
        }
        self.states[(s.seq % STATE_RING as u64) as usize] = Some(StateLite {
            epoch: s.tick_epoch_ns,
            seq: s.seq,
            time_s: s.plant_time_s,
            // The true wrist centre, from the true joint angles (the published `x` is the
            // sensor's, with its noise): the same computation as the emulator's, to the bit.
            x: ArmGeometry::PUMA560.at_unchecked(&Vector3::from(s.q_true)).position().into(),
            q_true: s.q_true,
            applied: s.applied_effort,
            torque: s.joint_torque_nm,
            saturated: s.saturated_joints,
            estop: s.faults & faults::ESTOP != 0,
        });
        self.estop_engaged = s.faults & faults::ESTOP != 0;
        // An engagement is braked once a state says so: the first such after its acting tick.
        if s.faults & faults::ESTOP != 0 && s.faults & faults::BRAKED != 0 {
            for r in self.estop.iter_mut().rev().take(8) {
                if r.action == "engage" && r.braked_seq.is_none() && r.tick.is_some_and(|k| s.seq > k) {
                    r.braked_seq = Some(s.seq);
                    r.ticks_to_braked = r.tick.map(|k| s.seq - k);
                }
            }
        }
        self.newest_state = Some((s.tick_epoch_ns, s.seq));
    }

    /// Records a command sample (seen on the wire, as the plant sees it).
    pub fn command(&mut self, c: &CommandV1) {
        self.command_gaps.see(c.seq);
    }

    /// Records a telemetry sample; its row comes out of [`Recorder::drain_rows`] once the state
    /// after the one it answered has arrived.
    pub fn telemetry(&mut self, t: &TelemetryV2) {
        self.telemetry_gaps.see(t.cycle);
        if t.wake_ns >= t.deadline_ns {
            let _ = self.wake.record_correct(t.wake_ns - t.deadline_ns, self.period_ns);
        } else {
            self.woken_by_state += 1;
            if t.state_seq != u64::MAX && t.wake_ns >= t.state_sampled_ns {
                let _ = self.state_wake.record(t.wake_ns - t.state_sampled_ns);
            }
        }
        let late = t.flags & faults::LATE != 0;
        let skipped = self.last_telemetry.is_some_and(|l| t.skipped_periods > l.skipped_periods);
        if late || (skipped && !self.controller_last_late) {
            self.controller_late_cycles += 1;
        }
        self.controller_last_late = late;
        if t.drained_ns >= t.wake_ns {
            let _ = self.drain.record(t.drained_ns - t.wake_ns);
        }
        if t.computed_ns >= t.drained_ns {
            let _ = self.compute.record(t.computed_ns - t.drained_ns);
        }
        if t.published_ns >= t.computed_ns {
            let _ = self.publish.record(t.published_ns - t.computed_ns);
        }
        if t.state_seq != u64::MAX && t.drained_ns >= t.state_sampled_ns {
            let _ = self.state_age.record(t.drained_ns - t.state_sampled_ns);
        }
        self.fault(t.flags, t.time_s);
        self.last_telemetry = Some(*t);
        if t.state_seq != u64::MAX {
            self.pending.push_back(*t);
        }
    }

    fn lookup(&self, seq: u64) -> Option<&StateLite> {
        self.states[(seq % STATE_RING as u64) as usize].as_ref().filter(|s| s.seq == seq)
    }

    /// Passes the rows that can be joined now to `sink`, in telemetry order. With `flush`
    /// (the end of the run), also those whose next state never came, with NaN for what it
    /// would have carried.
    pub fn drain_rows<E>(
        &mut self,
        flush: bool,
        mut sink: impl FnMut(&Joined) -> Result<(), E>,
    ) -> Result<(), E> {
        while let Some(t) = self.pending.front().copied() {
            let full = self.pending.len() >= STATE_RING;
            let Some(s) = self.lookup(t.state_seq).copied() else {
                // The answered state never arrived (or fell out of the ring): no row, as there
                // is no truth to join. Wait only while it may still come.
                let passed = self.newest_state.is_some_and(|(_, n)| n >= t.state_seq);
                if flush || full || passed {
                    self.pending.pop_front();
                    continue;
                }
                return Ok(());
            };
            let next = self.lookup(t.state_seq + 1).filter(|n| n.epoch == s.epoch).copied();
            let gone = self.newest_state.is_some_and(|(e, n)| e != s.epoch || n > t.state_seq + 1);
            if next.is_none() && !(flush || full || gone) {
                return Ok(());
            }
            self.pending.pop_front();
            let joined = Joined { row: self.row(&t, &s, next.as_ref()), telemetry: t };
            self.rows += 1;
            self.last_error_m = Some(joined.row.error_norm(self.task_space));
            sink(&joined)?;
        }
        Ok(())
    }

    fn row(&self, t: &TelemetryV2, s: &StateLite, next: Option<&StateLite>) -> TraceRow {
        let nan = [f64::NAN; 3];
        let reference = Vector3::from(t.reference);
        let q_ref = if self.task_space {
            ArmGeometry::PUMA560.inverse(&reference, self.branch).unwrap_or(Vector3::repeat(f64::NAN))
        } else {
            reference
        };
        let sat = next.map_or(0, |n| n.saturated);
        TraceRow {
            t: s.time_s,
            reference,
            x_true: Vector3::from(s.x),
            x_used: Vector3::from(t.x_used),
            q: Vector3::from(s.q_true),
            q_ref,
            applied: Vector3::from(next.map_or(nan, |n| n.applied)),
            command: Vector3::from(t.effort),
            torque: Vector3::from(next.map_or(nan, |n| n.torque)),
            saturated: [sat & 1 != 0, sat & 2 != 0, sat & 4 != 0],
            theta: t.theta,
            factors: t.factors,
            estop: next.is_some_and(|n| n.estop),
        }
    }

    /// Samples received on all channels.
    pub fn samples(&self) -> u64 {
        self.state_gaps.received + self.command_gaps.received + self.telemetry_gaps.received
    }

    /// Lost samples on all channels.
    pub fn lost(&self) -> u64 {
        self.state_gaps.lost + self.command_gaps.lost + self.telemetry_gaps.lost
    }

    /// Rows joined so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// The true error of the latest joined row: task (m) or joint (rad) norm.
    pub fn latest_error(&self) -> Option<f64> {
        self.last_error_m
    }

    /// Records an e-stop request.
    pub fn estop_request(&mut self, r: &EstopV1) {
        if self.estop.len() >= MAX_ESTOP_RECORDS {
            self.estop_unrecorded += 1;
            return;
        }
        self.estop.push(EstopRecord {
            action: EstopAction::from_wire(r.action).map_or("unknown", |a| a.name()).to_owned(),
            source: EstopSource::from_wire(r.source).name().to_owned(),
            pid: r.pid,
            request_ns: r.publish_ns,
            accepted: None,
            tick: None,
            plant_time_s: None,
            request_to_latch_us: None,
            braked_seq: None,
            ticks_to_braked: None,
        });
    }

    /// Records the plant's answer to an e-stop request (the request itself may have been
    /// missed: then the answer makes the record).
    pub fn estop_ack(&mut self, a: &EstopAckV1) {
        let found = self.estop.iter().rposition(|r| r.pid == a.pid && r.request_ns == a.request_publish_ns);
        let i = match found {
            Some(i) => i,
            None => {
                self.estop_request(&EstopV1 {
                    seq: a.request_seq,
                    publish_ns: a.request_publish_ns,
                    action: a.action,
                    source: a.source,
                    pid: a.pid,
                    reserved: 0,
                });
                match self.estop.len().checked_sub(1) {
                    Some(i) if self.estop[i].request_ns == a.request_publish_ns => i,
                    _ => return,
                }
            }
        };
        let r = &mut self.estop[i];
        r.accepted = Some(a.accepted != 0);
        r.tick = Some(a.tick);
        r.plant_time_s = Some(a.plant_time_s);
        r.request_to_latch_us = Some(a.received_ns.saturating_sub(a.request_publish_ns) as f64 * 1e-3);
        // The state that shows it may have come before the answer.
        if r.action == "engage" && r.braked_seq.is_none() {
            let seen = (a.tick + 1..=self.newest_state.map_or(0, |(_, n)| n))
                .take(STATE_RING)
                .find(|&k| self.lookup(k).is_some_and(|s| s.estop && s.seq == k));
            let r = &mut self.estop[i];
            r.braked_seq = seen;
            r.ticks_to_braked = seen.map(|k| k - a.tick);
        }
    }

    /// Whether the newest state showed the e-stop engaged.
    pub fn estop_engaged(&self) -> bool {
        self.estop_engaged
    }

    /// The e-stop requests seen, in order.
    pub fn estop_records(&self) -> &[EstopRecord] {
        &self.estop
    }

    /// The faults seen.
    pub fn faults(&self) -> Vec<Fault> {
        self.faults.values().cloned().collect()
    }

    /// The last telemetry sample.
    pub fn last_telemetry(&self) -> Option<&TelemetryV2> {
        self.last_telemetry.as_ref()
    }

    /// Plant restarts seen (new tick epochs after the first).
    pub fn plant_restarts(&self) -> u64 {
        self.epochs_seen.saturating_sub(1)
    }
}
