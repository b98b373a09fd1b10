//! `puma-plant run`: the emulator on the wall clock, or in lockstep with the controller.
//!
//! Real time: a fixed-rate loop on absolute deadlines, with an output latch inside the period,
//! as a drive with a configured output shift. At `kT` the plant publishes the state sampled
//! then; at the latch `kT + L` (an absolute-deadline sleep) it takes the freshest command,
//! which answers that state when the controller was in time, and integrates the period
//! `[kT, (k+1)T)`: until `L` with the command in force, from `L` with the new one
//! ([`plant::Plant::tick`]). The state at `(k+1)T` is thus ready before its deadline. The dead
//! time from sensor to actuator is `L` (one sub-step by default) instead of a whole period;
//! `L = T` gives the old behaviour. A command that arrives after its latch is applied at the
//! next one and counted (`late_commands`, flag `LATE_COMMAND`). After each state it notifies
//! `<ns>/state_ready`, so that a controller may wake on the sample instead of a timer.
//!
//! What the drives do at each latch (acceptance, the grace window, the brake, the e-stop) is
//! [`plant::drive`]'s pure logic; this node is the I/O around it. Its own late wake-ups (its
//! vCPU taken by the hypervisor) integrate the skipped periods with the command in force and
//! are not loss: no controller could have answered a state that was never published.
//!
//! The e-stop: requests on `<ns>/estop` (received by [`crate::estop`]'s thread) are taken at
//! every latch, before the commands, and each is answered on `<ns>/estop_ack`; an engagement
//! brakes from that latch on, so the state of the next tick is the first to show it
//! ([`faults::ESTOP`]). The latch is kept in the checkpoint.
//!
//! Lockstep: the plant publishes state `k`, notifies, and advances only when the command that
//! answers state `k` has arrived; the trio then reproduces the offline simulator exactly.

use crate::checkpoint::{Checkpoint, CheckpointFile};
use crate::estop::EstopPort;
use kinematics::Vector3;
use plant::drive::{self, DriveCommand, DriveLink, DriveSettings, EstopRequest};
use plant::motor::EffortKind;
use plant::{Plant, PlantConfig, PlantSample};
use realtime::{Schedule, monotonic_ns, signals};
use wire::channels::Ipc;
use wire::payload::{CommandMode, CommandV1, EffortKindWire, EstopAckV1, EstopAction, StateV1, faults};
use wire::{Channels, WireError};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::{Notifier, NotifierNotifyError};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::{LoanError, SendError};

/// What can stop the emulator's loop.
#[derive(Debug, thiserror::Error)]
pub enum EmulatorError {
    /// The plant's configuration was refused.
    #[error(transparent)]
    Config(#[from] plant::PlantError),
    /// Opening the ports failed.
    #[error(transparent)]
    Wire(#[from] WireError),
    /// No sample could be loaned to publish the state.
    #[error("loaning a state sample: {0:?}")]
    Loan(LoanError),
    /// Publishing the state failed.
    #[error("sending a state sample: {0:?}")]
    Send(SendError),
    /// The e-stop port's thread could not be started.
    #[error("starting the e-stop thread: {0}")]
    EstopThread(std::io::Error),
    /// Notifying the controller in lockstep failed.
    #[error("notifying state_ready: {0:?}")]
    Notify(NotifierNotifyError),
    /// A latch the real-time loop cannot keep.
    #[error(transparent)]
    Latch(#[from] LatchAtSample),
    /// Lockstep: no command answered the state in time.
    #[error("lockstep: no command answered state {state_seq} within {timeout_ms} ms")]
    LockstepTimeout {
        /// The state waiting for its answer.
        state_seq: u64,
        /// How long it waited.
        timeout_ms: u64,
    },
}

pub use plant::drive::ABSURD_FACTOR;

/// How the emulator runs.
#[derive(Debug, Clone)]
pub struct EmulatorSettings {
    /// Tick period (ns).
    pub period_ns: u64,
    /// Brake after the plant ran this long (ns) of periods in a row without a fresh command:
    /// the grace window, counted in periods it ran, not in wall time.
    pub command_timeout_ns: u64,
    /// Lockstep instead of real time.
    pub lockstep: bool,
    /// Stop after this many ticks (None: until SIGINT/SIGTERM).
    pub max_ticks: Option<u64>,
    /// Lockstep: give up waiting for a command after this long (ns).
    pub lockstep_timeout_ns: u64,
}

/// A latch at the very start of the tick is an offline idealisation.
#[derive(Debug, thiserror::Error)]
#[error(
    "plant.latch_substeps = 0 (no dead time) is for offline runs and lockstep only: a real-time plant cannot apply, at the instant it samples a state, the command answering it (use 1 to substeps)"
)]
pub struct LatchAtSample;

/// Counters of a finished run, as `plant.json` carries them.
pub use record::report::PlantCounters as EmulatorReport;

/// The loop's state: the plant, its ports, and the command in force.
pub struct Emulator {
    plant: Plant,
    publisher: Publisher<Ipc, StateV1, ()>,
    subscriber: Subscriber<Ipc, CommandV1, ()>,
    estop: EstopPort,
    state_ready: Notifier<Ipc>,
    settings: EmulatorSettings,
    epoch_ns: u64,
    seq: u64,
    effort: Vector3,
    /// What the drives do: acceptance, the grace window, the brake, the e-stop.
    link: DriveLink,
    /// The command in force as it came (for the state's echo of it).
    command: Option<CommandV1>,
    command_applied_ns: u64,
    report: EmulatorReport,
    /// The plant's own event bits (a diverged step).
    faults: u32,
    last_published: StateV1,
    /// The latch's offset into the tick (ns).
    latch_ns: u64,
    /// The state at the next deadline, integrated at this tick's latch.
    next: Option<PlantSample>,
    /// Where the arm's state is kept for a restarted emulator, written every tick.
    checkpoint: Option<CheckpointFile>,
}

impl Emulator {
    /// Opens the ports on `channels`; fails if another plant owns the state channel.
    pub fn new(
        channels: &Channels,
        config: PlantConfig,
        settings: EmulatorSettings,
    ) -> Result<Self, EmulatorError> {
        if !settings.lockstep && config.latch_substeps == 0 {
            return Err(LatchAtSample.into());
        }
        let latch_ns = settings.period_ns * u64::from(config.latch_substeps) / u64::from(config.substeps);
        let plant = Plant::new(config)?;
        let publisher = channels.state_publisher()?;
        let subscriber = channels.command_subscriber(16)?;
        let estop = EstopPort::spawn(channels.namespace())?;
        let state_ready = channels.state_ready_notifier()?;
        let link = DriveLink::new(DriveSettings {
            kind: plant.effort_kinds()[0],
            limits: plant.actuators().map(|a| a.limit()),
            joint_limits: plant.config().enforced_limits(),
            grace_periods: settings.command_timeout_ns.div_ceil(settings.period_ns.max(1)).max(1),
        });
        Ok(Self {
            plant,
            publisher,
            subscriber,
            estop,
            state_ready,
            settings,
            epoch_ns: 0,
            seq: 0,
            effort: Vector3::zeros(),
            link,
            command: None,
            command_applied_ns: 0,
            report: EmulatorReport::default(),
            // Event bits only; BRAKED, SATURATED and END_STOP come from the sample itself.
            faults: 0,
            last_published: StateV1::empty(),
            latch_ns,
            next: None,
            checkpoint: None,
        })
    }

    /// Keeps the arm's state in `file` from now on, every tick (see [`crate::checkpoint`]).
    pub fn keep_checkpoint(&mut self, mut file: CheckpointFile) {
        // The state it starts from, at once: a process that dies before its first tick leaves
        // it for the next one.
        file.write(&checkpoint_of(&self.plant, &self.link, &self.plant.sample()));
        self.checkpoint = Some(file);
    }

    /// Starts with the e-stop engaged or not, as a previous plant left it (the checkpoint
    /// keeps it across restarts; engaged, the arm stays braked until an explicit release).
    pub fn restore_estop(&mut self, engaged: bool) {
        self.link.restore_estop(engaged);
    }

    /// Whether an e-stop request has been received and waits for the next tick's latch.
    pub fn estop_waiting(&self) -> bool {
        self.estop.waiting()
    }

    /// Whether the e-stop is engaged.
    pub fn estop_engaged(&self) -> bool {
        self.link.estop_engaged()
    }

    /// Starts with the limits a previous plant had tripped (the checkpoint keeps them).
    pub fn restore_limit_trips(&mut self, trips: plant::LimitTrips) {
        self.link.restore_limit_trips(trips);
    }

    /// The limits tripped and not yet released.
    pub fn limit_trips(&self) -> plant::LimitTrips {
        self.link.limit_trips()
    }

    /// Starts where a previous emulator left the arm: at its joint angles and plant time,
    /// standing, braked until the first command (as at any start).
    pub fn resume(&mut self, c: &Checkpoint) -> Result<(), EmulatorError> {
        self.plant.resume(Vector3::from(c.q), c.time_s, c.ticks)?;
        self.next = None;
        Ok(())
    }

    /// The counters so far.
    pub fn report(&self) -> EmulatorReport {
        let d = self.link.counters();
        EmulatorReport {
            stale_command_ticks: d.stale_command_ticks,
            rejected_commands: d.rejected_commands,
            command_lost_ticks: d.command_lost_ticks,
            command_lost_events: d.command_lost_events,
            late_commands: d.late_commands,
            longest_command_gap: d.longest_command_gap,
            estop_engagements: d.estop_engagements,
            estop_releases: d.estop_releases,
            estop_ticks: d.estop_ticks,
            limit_trips: d.limit_trips,
            limit_ticks: d.limit_ticks,
            ..self.report
        }
    }

    /// Sets the tick epoch (CLOCK_MONOTONIC ns of tick 0).
    pub fn set_epoch(&mut self, epoch_ns: u64) {
        self.epoch_ns = epoch_ns;
    }

    /// Takes the e-stop requests waiting and answers each; they act from this latch on.
    fn take_estops(&mut self, now_ns: u64) {
        while let Some(r) = self.estop.take() {
            let action = EstopAction::from_wire(r.action);
            let outcome = action.map(|a| {
                let request = match a {
                    EstopAction::Engage => EstopRequest::Engage,
                    EstopAction::Release => EstopRequest::Release,
                };
                self.link.offer_estop(request, self.seq)
            });
            let ack = EstopAckV1 {
                request_seq: r.seq,
                request_publish_ns: r.publish_ns,
                received_ns: now_ns,
                // The state whose latch this is: the last one published.
                tick: self.seq.saturating_sub(1),
                plant_time_s: self.last_published.plant_time_s,
                action: r.action,
                source: r.source,
                pid: r.pid,
                accepted: u32::from(outcome.is_some()),
                engaged: u32::from(self.link.estop_engaged()),
                reserved: 0,
            };
            self.estop.answer(ack);
        }
    }

    /// Drains the command subscriber into the drive link; the newest acceptable command
    /// becomes the one in force. A command answering a state older than `due` (the state
    /// whose latch this is) missed its own latch: it is counted late.
    fn take_commands(&mut self, now_ns: u64, due: Option<u64>) {
        let mut fresh = false;
        while let Ok(Some(sample)) = self.subscriber.receive() {
            let c = *sample;
            if self.link.offer_command(&drive_command(&c), due) {
                self.command = Some(c);
                fresh = true;
            }
        }
        if fresh {
            self.command_applied_ns = now_ns;
        }
    }

    /// The latch: the drive link says what the drives do over the coming period.
    fn arm_command(&mut self) {
        let d = self.link.latch(self.seq);
        self.effort = Vector3::from(d.effort);
        // Only a change is set: a change drops the integrator's step made ahead.
        if self.plant.brake() != [d.brake; 3] {
            self.plant.set_brake([d.brake; 3]);
        }
    }

    /// Integrates one period with the effort in force. A diverged step is rejected (the state is
    /// held) and flagged.
    fn integrate(&mut self) -> PlantSample {
        let sample = match self.plant.tick(&self.effort) {
            Ok(s) => s,
            Err(_) => {
                self.faults |= faults::DIVERGED;
                self.plant.sample()
            }
        };
        if let Some(file) = &mut self.checkpoint {
            file.write(&checkpoint_of(&self.plant, &self.link, &sample));
        }
        sample
    }

    /// Publishes the current state as tick `seq`.
    fn publish(
        &mut self,
        sample: &PlantSample,
        deadline_ns: u64,
        sampled_ns: u64,
        extra_faults: u32,
    ) -> Result<(), EmulatorError> {
        // The drive watches what its encoders measure: a tripped limit shows in this state
        // and brakes from the next latch.
        self.link.observe(sample.q_measured.into(), sample.qd.into());
        let mut f = self.faults | self.link.take_flags() | extra_faults;
        if sample.saturated.iter().any(|&s| s) {
            f |= faults::SATURATED;
        }
        if sample.at_end_stop.iter().any(|&s| s) {
            f |= faults::END_STOP;
        }
        if sample.braked.iter().any(|&s| s) {
            f |= faults::BRAKED;
        }
        let c = self.command;
        let state = StateV1 {
            seq: self.seq,
            plant_time_s: sample.time_s,
            tick_epoch_ns: self.epoch_ns,
            period_ns: self.settings.period_ns,
            deadline_ns,
            sampled_ns,
            publish_ns: 0,
            q: sample.q_measured.into(),
            qd: sample.qd.into(),
            x: sample.x_measured.into(),
            xd: sample.xd.into(),
            q_true: sample.q.into(),
            motor_current_a: sample.motor_current_a.into(),
            motor_voltage_v: sample.motor_voltage_v.into(),
            joint_torque_nm: sample.joint_torque_nm.into(),
            applied_effort: sample.applied_effort.into(),
            command_seq: c.map_or(u64::MAX, |c| c.seq),
            command_applied_ns: self.command_applied_ns,
            command_state_sampled_ns: c.map_or(0, |c| c.state_sampled_ns),
            stale_command_ticks: self.link.counters().stale_command_ticks,
            rejected_commands: self.link.counters().rejected_commands,
            faults: f,
            saturated_joints: plant::joint_mask(sample.saturated),
        };
        self.send(state)?;
        // A controller may be waiting for it (`--wake state`); with none listening this costs
        // no system call.
        self.state_ready.notify().map_err(EmulatorError::Notify)?;
        self.seq += 1;
        self.report.ticks = self.seq;
        // DIVERGED is reported once per event (the link's events likewise).
        self.faults &= !faults::DIVERGED;
        Ok(())
    }

    /// Loans, fills and sends one state sample, stamping its publish time.
    fn send(&mut self, state: StateV1) -> Result<(), EmulatorError> {
        let loan = self.publisher.loan_uninit().map_err(EmulatorError::Loan)?;
        let mut sample = loan.write_payload(state);
        sample.payload_mut().publish_ns = monotonic_ns();
        self.last_published = *sample.payload();
        sample.send().map_err(EmulatorError::Send)?;
        Ok(())
    }

    /// One real-time tick at `deadline_ns`, woken at `wake_ns`: publish the state of this
    /// deadline (integrated at the last latch), sleep until the latch, take the freshest
    /// command, and integrate the period up to the next deadline.
    pub fn tick(&mut self, deadline_ns: u64, wake_ns: u64) -> Result<(), EmulatorError> {
        let sample = self.next.take().unwrap_or_else(|| self.plant.sample());
        self.publish(&sample, deadline_ns, wake_ns, 0)?;
        let due = self.seq - 1;
        realtime::clock::sleep_until(deadline_ns + self.latch_ns);
        let now = monotonic_ns();
        self.take_estops(now);
        self.take_commands(now, Some(due));
        self.arm_command();
        self.next = Some(self.integrate());
        Ok(())
    }

    /// Publishes a final state flagged `SHUTDOWN` (an orderly end, not a fault).
    pub fn publish_shutdown(&mut self) -> Result<(), EmulatorError> {
        let now = monotonic_ns();
        let sample = self.plant.sample();
        self.publish(&sample, now, now, faults::SHUTDOWN)
    }

    /// Lockstep: publish state `k` (and notify), wait for the command answering it, integrate,
    /// repeat.
    pub fn run_lockstep(&mut self, listener: &Listener<Ipc>) -> Result<(), EmulatorError> {
        let mut sample = self.plant.sample();
        loop {
            let now = monotonic_ns();
            self.publish(&sample, now, now, 0)?;
            if self.settings.max_ticks.is_some_and(|m| self.seq >= m) || signals::termination_requested() {
                return Ok(());
            }
            let answered = self.seq - 1;
            let waited_since = monotonic_ns();
            let mut resent_at = waited_since;
            loop {
                let now = monotonic_ns();
                self.take_estops(now);
                self.take_commands(now, None);
                if self.link.answers(answered) {
                    break;
                }
                if signals::termination_requested() {
                    return Ok(());
                }
                if now - waited_since > self.settings.lockstep_timeout_ns {
                    return Err(EmulatorError::LockstepTimeout {
                        state_seq: answered,
                        timeout_ms: self.settings.lockstep_timeout_ns / 1_000_000,
                    });
                }
                // A controller that subscribed after the state went out never saw it (the
                // channel keeps no history): send the same state again every 50 ms.
                if now - resent_at > 50_000_000 {
                    resent_at = now;
                    self.send(self.last_published)?;
                    self.state_ready.notify().map_err(EmulatorError::Notify)?;
                }
                let _ = listener.timed_wait_one(std::time::Duration::from_millis(10));
            }
            self.arm_command();
            sample = self.integrate();
        }
    }

    /// Real time: ticks on absolute deadlines until the tick budget or a signal.
    pub fn run_realtime(&mut self) -> Result<(), EmulatorError> {
        let epoch = monotonic_ns() + 2 * self.settings.period_ns;
        self.set_epoch(epoch);
        let mut schedule = Schedule::new(epoch, self.settings.period_ns);
        while let Some(wake) = schedule.wait() {
            if self.settings.max_ticks.is_some_and(|m| self.seq >= m) {
                break;
            }
            // Physics does not wait: periods the schedule skipped are integrated, unpublished.
            for _ in 0..wake.skipped {
                self.next = Some(self.integrate());
            }
            self.tick(wake.deadline_ns, wake.wake_ns)?;
        }
        self.report.skipped_periods = schedule.skipped_total();
        self.report.late_wakeups = schedule.late_wakeups();
        Ok(())
    }
}

/// A wire command in the drive link's terms.
pub fn drive_command(c: &CommandV1) -> DriveCommand {
    DriveCommand {
        seq: c.seq,
        state_seq: c.state_seq,
        state_sampled_ns: c.state_sampled_ns,
        effort: c.effort,
        kind: match c.kind {
            k if k == EffortKindWire::Voltage as u32 => Some(EffortKind::Voltage),
            k if k == EffortKindWire::Torque as u32 => Some(EffortKind::Torque),
            _ => None,
        },
        mode: match c.mode {
            m if m == CommandMode::Run as u32 => Some(drive::CommandMode::Run),
            m if m == CommandMode::Hold as u32 => Some(drive::CommandMode::Hold),
            _ => None,
        },
    }
}

/// What the checkpoint keeps of `sample`: the arm's state and the drive link's latches.
fn checkpoint_of(plant: &Plant, link: &DriveLink, sample: &PlantSample) -> Checkpoint {
    Checkpoint::of(plant.ticks(), sample, link.estop_engaged(), link.limit_trips())
}

#[cfg(test)]
mod tests {
    use plant::drive::DriveFlags;
    use wire::faults;

    #[test]
    fn the_drive_flags_are_the_wire_flags() {
        assert_eq!(DriveFlags::COMMAND_LOST, faults::COMMAND_LOST);
        assert_eq!(DriveFlags::COMMAND_REJECTED, faults::COMMAND_REJECTED);
        assert_eq!(DriveFlags::LATE_COMMAND, faults::LATE_COMMAND);
        assert_eq!(DriveFlags::ESTOP, faults::ESTOP);
        assert_eq!(DriveFlags::LIMIT, faults::LIMIT);
        assert_eq!(DriveFlags::POSITION_LIMIT_JOINTS, faults::POSITION_LIMIT_JOINTS);
        assert_eq!(DriveFlags::SPEED_LIMIT_JOINTS, faults::SPEED_LIMIT_JOINTS);
    }
}
