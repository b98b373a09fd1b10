//! `puma-controller run`: the controller in a fixed-rate 1 kHz loop over iceoryx2.
//!
//! Real time: absolute deadlines (`clock_nanosleep`, `TIMER_ABSTIME`) phase-locked to the
//! plant's tick epoch plus an offset. Each cycle drains the state subscriber and keeps the
//! newest sample, computes, and publishes a command and a telemetry sample. Overruns: every
//! missed period is counted and skipped, never drifting. Without a fresh state for
//! `state_timeout_periods`, the controller sends hold commands and flags `PLANT_LOST`; when
//! state returns (a restarted plant: a new epoch) it locks onto it again and resumes, keeping
//! its adapted parameters.
//!
//! Lockstep: it waits for each state, answers it, and notifies the plant.

use crate::controller::{Controller, ControllerInput};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use kinematics::Vector3;
use realtime::{Schedule, monotonic_ns, signals};
use wire::channels::Ipc;
use wire::payload::{CommandMode, CommandV1, EffortKindWire, StateV1, TelemetryV1, faults};
use wire::{Channels, WireError};

/// How the loop runs.
#[derive(Debug, Clone)]
pub struct RunnerSettings {
    /// Wake this long after each plant tick (ns).
    pub offset_ns: u64,
    /// Declare the plant lost after this many periods without a fresh state.
    pub state_timeout_periods: u64,
    /// Lockstep instead of real time.
    pub lockstep: bool,
    /// Stop after this many cycles (None: until SIGINT/SIGTERM).
    pub max_cycles: Option<u64>,
    /// Give up if no plant publishes within this long at start (ns).
    pub startup_timeout_ns: u64,
    /// Unit of the commands.
    pub kind: EffortKindWire,
    /// Artificial compute load per cycle (ns of busy work), for overload tests.
    pub extra_load_ns: u64,
}

/// Counters of a run.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct RunnerReport {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles whose command was published after the next period had begun.
    pub deadline_misses: u64,
    /// Periods skipped by overruns.
    pub skipped_periods: u64,
    /// Cycles without a fresh state.
    pub stale_state_cycles: u64,
    /// States rejected (non-finite or out of range).
    pub rejected_states: u64,
    /// Times the plant was lost.
    pub plant_lost_events: u64,
    /// Times a plant was (re-)acquired.
    pub acquisitions: u64,
    /// Errors from the state subscriber.
    pub receive_errors: u64,
}

/// The loop's state.
pub struct Runner {
    controller: Controller,
    commands: Publisher<Ipc, CommandV1, ()>,
    telemetry: Publisher<Ipc, TelemetryV1, ()>,
    states: Subscriber<Ipc, StateV1, ()>,
    settings: RunnerSettings,
    period_ns: u64,
    epoch_ns: u64,
    last_seq: Option<u64>,
    stale_run: u64,
    plant_lost: bool,
    plant_shut_down: bool,
    last_effort: [f64; 3],
    last_time_s: f64,
    report: RunnerReport,
}

/// Largest joint angle accepted (rad). Joint 1 may turn without end (the paper's circle goes
/// round the waist axis once every 2 s), so this only catches garbage: a million radians is a
/// day of turning at half a turn per second.
pub const MAX_ANGLE_RAD: f64 = 1e6;
/// Largest joint speed accepted (rad/s): twenty times the circle's.
pub const MAX_SPEED_RAD_S: f64 = 100.0;
/// Largest wrist-centre coordinate (m) or speed (m/s) accepted: the arm reaches under 1 m.
pub const MAX_TASK: f64 = 10.0;

/// Whether a state is physically plausible (finite and within generous bounds).
pub fn plausible(s: &StateV1) -> bool {
    s.is_finite()
        && s.q.iter().all(|v| v.abs() < MAX_ANGLE_RAD)
        && s.qd.iter().all(|v| v.abs() < MAX_SPEED_RAD_S)
        && s.x.iter().chain(&s.xd).all(|v| v.abs() < MAX_TASK)
        && s.plant_time_s.is_finite()
}

impl Runner {
    /// Opens the ports; fails if another controller owns the command channel.
    pub fn new(
        channels: &Channels,
        controller: Controller,
        settings: RunnerSettings,
    ) -> Result<Self, WireError> {
        let commands = channels.command_publisher()?;
        let telemetry = channels.telemetry_publisher()?;
        let states = channels.state_subscriber(8)?;
        let period_ns = (controller.config().period_s * 1e9).round() as u64;
        Ok(Self {
            controller,
            commands,
            telemetry,
            states,
            settings,
            period_ns,
            epoch_ns: 0,
            last_seq: None,
            stale_run: 0,
            plant_lost: false,
            plant_shut_down: false,
            last_effort: [0.0; 3],
            last_time_s: 0.0,
            report: RunnerReport::default(),
        })
    }

    /// The counters so far.
    pub fn report(&self) -> RunnerReport {
        self.report
    }

    /// The controller (its adapted parameters).
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// Drains the state subscriber; the newest plausible sample newer than the last one used.
    fn newest_state(&mut self) -> Option<StateV1> {
        let mut newest: Option<StateV1> = None;
        loop {
            let sample = match self.states.receive() {
                Ok(Some(sample)) => sample,
                Ok(None) => break,
                Err(e) => {
                    self.report.receive_errors += 1;
                    if self.report.receive_errors < 5 {
                        eprintln!("puma-controller: receiving state: {e:?}");
                    }
                    break;
                }
            };
            let s = *sample;
            if !plausible(&s) {
                self.report.rejected_states += 1;
                continue;
            }
            // A restarted plant counts from 0 again: a new epoch is a new stream.
            let new_stream = s.tick_epoch_ns != self.epoch_ns;
            if new_stream || self.last_seq.is_none_or(|l| s.seq > l) {
                newest = Some(s);
            }
        }
        newest
    }

    /// One cycle: drain, compute (or hold), publish command and telemetry.
    pub fn cycle(&mut self, deadline_ns: u64, wake_ns: u64, skipped: u64) -> Result<(), String> {
        let rejected_before = self.report.rejected_states;
        let state = self.newest_state();
        let drained_ns = monotonic_ns();
        let mut flags = 0;
        if self.report.rejected_states > rejected_before {
            flags |= faults::STATE_REJECTED;
        }
        let mut tel = TelemetryV1::empty();
        let mut command = CommandV1::hold(self.report.cycles, self.settings.kind, 0);
        match state {
            Some(s) if s.faults & faults::SHUTDOWN == 0 => {
                if self.plant_lost {
                    self.plant_lost = false;
                }
                if s.tick_epoch_ns != self.epoch_ns {
                    self.epoch_ns = s.tick_epoch_ns;
                    self.report.acquisitions += 1;
                }
                self.stale_run = 0;
                self.last_seq = Some(s.seq);
                let input = ControllerInput {
                    time_s: s.plant_time_s,
                    q: Vector3::from(s.q),
                    qd: Vector3::from(s.qd),
                    x: Vector3::from(s.x),
                    xd: Vector3::from(s.xd),
                    hold_adaptation: s.faults & (faults::BRAKED | faults::COMMAND_LOST) != 0,
                };
                let out = self.controller.step(&input);
                if out.flags.held() {
                    flags |= faults::OUTPUT_HELD;
                }
                busy_wait(self.settings.extra_load_ns);
                command.mode = CommandMode::Run as u32;
                command.effort = out.effort.into();
                command.state_seq = s.seq;
                command.state_sampled_ns = s.sampled_ns;
                command.state_publish_ns = s.publish_ns;
                self.last_effort = command.effort;
                self.last_time_s = out.time_s;
                tel.state_seq = s.seq;
                tel.state_sampled_ns = s.sampled_ns;
                tel.time_s = out.time_s;
                tel.reference = out.reference.pos.into();
                tel.x_used = out.x_used.into();
                tel.task_error = out.task_error.into();
                tel.e = out.e.into();
                tel.edot = out.edot.into();
            }
            other => {
                // A held cycle reports the time of the last state it had.
                tel.time_s = self.last_time_s;
                if other.is_some() {
                    self.plant_shut_down = true;
                }
                self.report.stale_state_cycles += 1;
                self.stale_run += 1;
                // Lost means it was there: not before the first state was used.
                if self.stale_run >= self.settings.state_timeout_periods
                    && !self.plant_shut_down
                    && self.last_seq.is_some()
                {
                    if !self.plant_lost {
                        self.report.plant_lost_events += 1;
                    }
                    self.plant_lost = true;
                }
                if self.plant_lost || self.plant_shut_down || self.last_seq.is_none() {
                    flags |= faults::PLANT_LOST * u32::from(self.plant_lost);
                } else {
                    // A late or missing sample: hold the last command for up to the timeout.
                    command.mode = CommandMode::Run as u32;
                    command.effort = self.last_effort;
                }
            }
        }
        if wake_ns.saturating_sub(deadline_ns) >= self.period_ns {
            flags |= faults::LATE;
        }
        let computed_ns = monotonic_ns();
        command.flags = flags;
        command.publish_ns = computed_ns;
        self.commands.send_copy(command).map_err(|e| format!("sending a command: {e:?}"))?;
        let published_ns = monotonic_ns();
        if published_ns > deadline_ns + self.period_ns {
            self.report.deadline_misses += 1;
        }
        self.report.cycles += 1;
        self.report.skipped_periods += skipped;
        tel.cycle = command.seq;
        tel.deadline_ns = deadline_ns;
        tel.wake_ns = wake_ns;
        tel.drained_ns = drained_ns;
        tel.computed_ns = computed_ns;
        tel.published_ns = published_ns;
        tel.effort = command.effort;
        tel.theta = *self.controller.theta();
        tel.late_cycles = self.report.deadline_misses;
        tel.skipped_periods = self.report.skipped_periods;
        tel.stale_state_cycles = self.report.stale_state_cycles;
        tel.rejected_states = self.report.rejected_states;
        tel.flags = flags;
        self.telemetry.send_copy(tel).map_err(|e| format!("sending telemetry: {e:?}"))?;
        Ok(())
    }

    /// Waits until a plant publishes; returns its epoch and period.
    fn acquire(&mut self) -> Result<(u64, u64), String> {
        let started = monotonic_ns();
        loop {
            if signals::termination_requested() {
                return Err("interrupted while waiting for a plant".into());
            }
            while let Ok(Some(sample)) = self.states.receive() {
                let s = *sample;
                if plausible(&s) && s.faults & faults::SHUTDOWN == 0 && s.period_ns > 0 {
                    return Ok((s.tick_epoch_ns, s.period_ns));
                }
            }
            if monotonic_ns() - started > self.settings.startup_timeout_ns {
                return Err(format!(
                    "no plant published state within {} s (is puma-plant running on this namespace?)",
                    self.settings.startup_timeout_ns / 1_000_000_000
                ));
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }

    /// Real time: phase-locked cycles until the cycle budget or a signal.
    pub fn run_realtime(&mut self) -> Result<(), String> {
        let (epoch, period) = self.acquire()?;
        if period != self.period_ns {
            return Err(format!(
                "the plant ticks every {period} ns, the controller's period is {} ns",
                self.period_ns
            ));
        }
        let mut schedule = Schedule::new(epoch + self.settings.offset_ns, period);
        let mut locked_epoch = epoch;
        while let Some(wake) = schedule.wait() {
            if self.settings.max_cycles.is_some_and(|m| self.report.cycles >= m) {
                break;
            }
            self.cycle(wake.deadline_ns, wake.wake_ns, wake.skipped)?;
            // A restarted plant has a new epoch: lock onto it.
            if self.epoch_ns != 0 && self.epoch_ns != locked_epoch {
                locked_epoch = self.epoch_ns;
                schedule = Schedule::new(locked_epoch + self.settings.offset_ns, period);
                eprintln!("puma-controller: re-acquired a plant (new tick epoch); adaptive parameters kept");
            }
        }
        Ok(())
    }

    /// Lockstep: answer each state as it arrives.
    pub fn run_lockstep(&mut self, listener: &Listener<Ipc>, notifier: &Notifier<Ipc>) -> Result<(), String> {
        let started = monotonic_ns();
        loop {
            if signals::termination_requested()
                || self.settings.max_cycles.is_some_and(|m| self.report.cycles >= m)
            {
                return Ok(());
            }
            if self.states.has_samples().unwrap_or(false) {
                let now = monotonic_ns();
                self.cycle(now, now, 0)?;
                notifier.notify().map_err(|e| format!("notifying command_ready: {e:?}"))?;
                if self.plant_shut_down {
                    return Ok(());
                }
                continue;
            }
            if self.last_seq.is_none() && monotonic_ns() - started > self.settings.startup_timeout_ns {
                return Err("lockstep: no plant published state (is puma-plant --lockstep running?)".into());
            }
            let _ = listener.timed_wait_one(std::time::Duration::from_millis(10));
        }
    }
}

/// Spins for `ns` nanoseconds (the overload test's artificial compute load).
fn busy_wait(ns: u64) {
    if ns == 0 {
        return;
    }
    let until = monotonic_ns() + ns;
    while monotonic_ns() < until {
        std::hint::spin_loop();
    }
}
