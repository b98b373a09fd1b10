//! The monitor: reads the state, command and telemetry channels and never writes into the loop.
//!
//! Everything it reports is computed from the samples on the wire: tracking (the reference of
//! each controller cycle against the true position of the state it answered), timing
//! histograms (controller wake latency, compute time and state age; plant tick latency;
//! sensor to actuator), lost samples (gaps in the sequence numbers, per channel), and faults
//! (the flag words). If it stalls, the publishers overwrite its oldest samples; it counts the
//! gaps when it resumes, and the loop is unaffected.

#![warn(missing_docs)]

pub mod hgrm;
pub mod snapshot;

use hdrhistogram::Histogram;
use kinematics::{ArmGeometry, IkBranch, Vector3};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use wire::payload::{CommandV1, StateV1, TelemetryV1, faults};

/// The part of a state the monitor keeps.
#[derive(Debug, Clone, Copy)]
struct StateLite {
    time_s: f64,
    x: [f64; 3],
    q_true: [f64; 3],
    applied: [f64; 3],
    torque: [f64; 3],
    saturated: u32,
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

/// One fault kind seen on the wire.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Fault {
    /// What (`command_lost`, `plant_lost`, ...).
    pub kind: &'static str,
    /// Samples that carried it.
    pub count: u64,
    /// Plant or controller time when first seen (s).
    pub first_s: f64,
}

/// Everything recorded.
pub struct Recorder {
    branch: IkBranch,
    /// Controller wake latency (ns).
    pub wake: Histogram<u64>,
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
    states: HashMap<(u64, u64), StateLite>,
    telemetry: Vec<TelemetryV1>,
    epoch: u64,
    /// Per channel.
    pub state_gaps: GapCounter,
    /// Per channel.
    pub command_gaps: GapCounter,
    /// Per channel.
    pub telemetry_gaps: GapCounter,
    faults: BTreeMap<&'static str, Fault>,
    last_command_applied: u64,
    last_state: Option<StateV1>,
    last_telemetry: Option<TelemetryV1>,
    epochs_seen: u64,
}

const FAULT_BITS: [(u32, &str); 7] = [
    (faults::COMMAND_LOST, "command_lost"),
    (faults::COMMAND_REJECTED, "command_rejected"),
    (faults::DIVERGED, "diverged"),
    (faults::PLANT_LOST, "plant_lost"),
    (faults::STATE_REJECTED, "state_rejected"),
    (faults::OUTPUT_HELD, "output_held"),
    (faults::LATE, "late_cycle"),
];

impl Recorder {
    /// A recorder for a run whose joint references are computed on `branch`.
    pub fn new(branch: IkBranch, period_ns: u64) -> Self {
        Self {
            branch,
            wake: hgrm::new_histogram(),
            drain: hgrm::new_histogram(),
            compute: hgrm::new_histogram(),
            publish: hgrm::new_histogram(),
            state_age: hgrm::new_histogram(),
            tick: hgrm::new_histogram(),
            sensor_to_actuator: hgrm::new_histogram(),
            period_ns,
            states: HashMap::with_capacity(1 << 16),
            telemetry: Vec::with_capacity(1 << 16),
            epoch: 0,
            state_gaps: GapCounter::default(),
            command_gaps: GapCounter::default(),
            telemetry_gaps: GapCounter::default(),
            faults: BTreeMap::new(),
            last_command_applied: 0,
            last_state: None,
            last_telemetry: None,
            epochs_seen: 0,
        }
    }

    fn fault(&mut self, word: u32, time_s: f64) {
        for (bit, kind) in FAULT_BITS {
            if word & bit != 0 {
                self.faults.entry(kind).or_insert(Fault { kind, count: 0, first_s: time_s }).count += 1;
            }
        }
    }

    /// Records a state sample.
    pub fn state(&mut self, s: &StateV1) {
        if s.faults & faults::SHUTDOWN != 0 {
            return;
        }
        if s.tick_epoch_ns != self.epoch {
            self.epoch = s.tick_epoch_ns;
            self.epochs_seen += 1;
            self.state_gaps.last = None;
        }
        self.state_gaps.see(s.seq);
        if s.deadline_ns > 0 && s.sampled_ns >= s.deadline_ns {
            let _ = self.tick.record_correct(s.sampled_ns - s.deadline_ns, self.period_ns);
        }
        if s.command_seq != u64::MAX
            && s.command_applied_ns != self.last_command_applied
            && s.command_state_sampled_ns > 0
            && s.command_applied_ns >= s.command_state_sampled_ns
        {
            self.last_command_applied = s.command_applied_ns;
            let _ = self.sensor_to_actuator.record(s.command_applied_ns - s.command_state_sampled_ns);
        }
        self.fault(s.faults, s.plant_time_s);
        self.states.insert(
            (s.tick_epoch_ns, s.seq),
            StateLite {
                time_s: s.plant_time_s,
                x: s.x,
                q_true: s.q_true,
                applied: s.applied_effort,
                torque: s.joint_torque_nm,
                saturated: s.saturated_joints,
            },
        );
        self.last_state = Some(*s);
    }

    /// Records a command sample (seen on the wire, as the plant sees it).
    pub fn command(&mut self, c: &CommandV1) {
        self.command_gaps.see(c.seq);
    }

    /// Records a telemetry sample.
    pub fn telemetry(&mut self, t: &TelemetryV1) {
        self.telemetry_gaps.see(t.cycle);
        if t.wake_ns >= t.deadline_ns {
            let _ = self.wake.record_correct(t.wake_ns - t.deadline_ns, self.period_ns);
        }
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
        self.telemetry.push(*t);
        self.last_telemetry = Some(*t);
    }

    /// Samples received on all channels.
    pub fn samples(&self) -> u64 {
        self.state_gaps.received + self.command_gaps.received + self.telemetry_gaps.received
    }

    /// Lost samples on all channels.
    pub fn lost(&self) -> u64 {
        self.state_gaps.lost + self.command_gaps.lost + self.telemetry_gaps.lost
    }

    /// The latest true task error (m), if the last cycle's state is known.
    pub fn latest_task_error_m(&self) -> Option<f64> {
        let t = self.last_telemetry?;
        let s = self.states.get(&(self.epoch, t.state_seq))?;
        Some((Vector3::from(t.reference) - Vector3::from(s.x)).norm())
    }

    /// The faults seen.
    pub fn faults(&self) -> Vec<Fault> {
        self.faults.values().cloned().collect()
    }

    /// The last telemetry sample.
    pub fn last_telemetry(&self) -> Option<&TelemetryV1> {
        self.last_telemetry.as_ref()
    }

    /// Plant restarts seen (new tick epochs after the first).
    pub fn plant_restarts(&self) -> u64 {
        self.epochs_seen.saturating_sub(1)
    }

    /// One row per controller cycle that answered a known state, joined with that state and
    /// with the next (which carries the effort applied over the period, in lockstep).
    pub fn rows(&self, task_space: bool) -> Vec<sim::TraceRow> {
        let truth = ArmGeometry::PUMA560;
        let mut rows = Vec::with_capacity(self.telemetry.len());
        let epochs: Vec<u64> = {
            let mut e: Vec<u64> = self.states.keys().map(|k| k.0).collect();
            e.sort_unstable();
            e.dedup();
            e
        };
        for t in &self.telemetry {
            if t.state_seq == u64::MAX {
                continue;
            }
            let Some((epoch, s)) =
                epochs.iter().rev().find_map(|&e| self.states.get(&(e, t.state_seq)).map(|s| (e, s)))
            else {
                continue;
            };
            let next = self.states.get(&(epoch, t.state_seq + 1));
            let nan = [f64::NAN; 3];
            let reference = Vector3::from(t.reference);
            let q_ref = if task_space {
                truth.inverse(&reference, self.branch).unwrap_or(Vector3::repeat(f64::NAN))
            } else {
                reference
            };
            let sat = next.map_or(0, |n| n.saturated);
            let theta = t.theta;
            rows.push(sim::TraceRow {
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
                theta,
            });
        }
        rows
    }
}
