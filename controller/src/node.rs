//! `puma-controller run`: the controller in a fixed-rate 1 kHz loop over iceoryx2.
//!
//! Real time: absolute deadlines phase-locked to the plant's tick epoch plus an offset. Each
//! cycle drains the state subscriber into the link, runs the link's cycle (the controller's
//! step, or a hold), and publishes a command and a telemetry sample. Overruns: every missed
//! period is counted and skipped, never drifting. A restarted plant (a new tick epoch) is
//! locked onto again, the rule centres kept.
//!
//! How a cycle starts ([`WakeOn`]): at the deadline (`clock_nanosleep`, `TIMER_ABSTIME`), or
//! as soon as the plant's state for the tick arrives (its `<ns>/state_ready` notification,
//! `ppoll` on the listener), the deadline then being the bound. The second is what
//! ros2_control's blocking hardware read does: the sensor paces the loop, the timer only
//! catches a plant that is late or gone.
//!
//! Lockstep: it waits for each state, answers it, and notifies the plant.

use afc::link::{Event, Link, LinkSettings, LinkState, Mode, Offer, PlantSample, Timing};
use afc::{Controller, Reference};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::{Notifier, NotifierNotifyError};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::{ReceiveError, SendError};
use iceoryx2::prelude::FileDescriptorBased;
use realtime::{Schedule, monotonic_ns, signals};
use wire::channels::Ipc;
use wire::payload::{CommandMode, CommandV1, EffortKindWire, StateV1, TelemetryV2, faults};
use wire::{Channels, WireError};

pub use record::report::WakeOn;

/// How the loop runs.
#[derive(Debug, Clone)]
pub struct NodeSettings {
    /// What starts a cycle.
    pub wake: WakeOn,
    /// The deadline, this long after each plant tick (ns): the wake-up of a timer cycle, the
    /// latest start of a state-woken one.
    pub offset_ns: u64,
    /// Declare the plant lost after this long without a fresh state (ns).
    pub state_timeout_ns: u64,
    /// Stop after this many cycles (None: until SIGINT/SIGTERM).
    pub max_cycles: Option<u64>,
    /// Give up if no plant publishes within this long at start (ns).
    pub startup_timeout_ns: u64,
    /// Unit of the commands.
    pub kind: EffortKindWire,
    /// Artificial compute load per cycle (ns of busy work), for overload tests.
    pub extra_load_ns: u64,
    /// The scenario's scheduled live changes (`[[events]]`), in time order: each made before
    /// the first step on a sample at or after its time, as `puma-sim` makes it.
    pub events: Vec<scenario::ScheduledChange>,
}

/// What can stop the node.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// Opening the ports failed.
    #[error(transparent)]
    Wire(#[from] WireError),
    /// Publishing a command or telemetry failed.
    #[error("sending {what}: {error:?}")]
    Send {
        /// `a command` or `telemetry`.
        what: &'static str,
        /// iceoryx2's error.
        error: SendError,
    },
    /// Notifying the plant in lockstep failed.
    #[error("notifying command_ready: {0:?}")]
    Notify(NotifierNotifyError),
    /// No plant published within the start-up timeout.
    #[error("no plant published state within {timeout_s} s (is puma-plant{} running on this namespace?)", if *.lockstep { " --lockstep" } else { "" })]
    NoPlant {
        /// The timeout (s).
        timeout_s: u64,
        /// Whether the node was in lockstep.
        lockstep: bool,
    },
    /// The plant ticks at another period than the controller's.
    #[error("the plant ticks every {plant_ns} ns, the controller's period is {controller_ns} ns")]
    PeriodMismatch {
        /// The plant's period.
        plant_ns: u64,
        /// The controller's.
        controller_ns: u64,
    },
    /// SIGINT or SIGTERM before a plant was found.
    #[error("interrupted while waiting for a plant")]
    Interrupted,
}

/// Counters of a run: the link's, and the node's own, as `controller.json` carries them.
pub use record::report::ControllerCounters as NodeReport;

/// The node: the core, the link logic, and the ports.
pub struct Node {
    controller: Controller,
    reference: Reference,
    link: Link,
    commands: Publisher<Ipc, CommandV1, ()>,
    telemetry: Publisher<Ipc, TelemetryV2, ()>,
    states: Subscriber<Ipc, StateV1, ()>,
    /// The plant's "state published" notifications, when the state wakes the cycle.
    state_ready: Option<Listener<Ipc>>,
    /// The tick (the plant's deadline, ns) of the newest state accepted.
    newest_tick_ns: u64,
    settings: NodeSettings,
    receive_errors: u64,
    /// `settings.events` not yet made.
    change_schedule: scenario::ChangeSchedule,
}

/// The core's view of a state sample.
pub fn plant_sample(s: &StateV1) -> PlantSample {
    PlantSample {
        seq: s.seq,
        tick_epoch_ns: s.tick_epoch_ns,
        period_ns: s.period_ns,
        sampled_ns: s.sampled_ns,
        publish_ns: s.publish_ns,
        time_s: s.plant_time_s,
        q: s.q,
        qd: s.qd,
        x: s.x,
        xd: s.xd,
        not_following: s.faults & (faults::BRAKED | faults::COMMAND_LOST) != 0,
        shutting_down: s.faults & faults::SHUTDOWN != 0,
    }
}

impl Node {
    /// Opens the ports; fails if another controller owns the command channel.
    pub fn new(
        channels: &Channels,
        controller: Controller,
        reference: Reference,
        mut settings: NodeSettings,
    ) -> Result<Self, NodeError> {
        let change_schedule = scenario::ChangeSchedule::new(std::mem::take(&mut settings.events));
        let commands = channels.command_publisher()?;
        let telemetry = channels.telemetry_publisher()?;
        let states = channels.state_subscriber(8)?;
        let state_ready = match settings.wake {
            WakeOn::State => Some(channels.state_ready_listener()?),
            WakeOn::Timer => None,
        };
        let period_ns = (controller.config().period_s * 1e9).round() as u64;
        let link = Link::new(LinkSettings { period_ns, lost_after_ns: settings.state_timeout_ns });
        Ok(Self {
            controller,
            reference,
            link,
            commands,
            telemetry,
            states,
            state_ready,
            newest_tick_ns: 0,
            settings,
            receive_errors: 0,
            change_schedule,
        })
    }

    /// The counters so far.
    pub fn report(&self) -> NodeReport {
        NodeReport { link: self.link.counters(), receive_errors: self.receive_errors }
    }

    /// The controller was restarted on an arm that may be under way: re-phase the reference
    /// from where the arm stands at the first sample (`afc::link`, "Re-entry").
    pub fn rephase_at_entry(&mut self) {
        self.link.rephase_at_entry();
    }

    /// The controller (its adapted parameters).
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// Drains the state subscriber into the link.
    fn drain(&mut self) {
        loop {
            match self.states.receive() {
                Ok(Some(sample)) => {
                    if self.link.offer(&plant_sample(&sample)) == Offer::Accepted {
                        self.newest_tick_ns = sample.deadline_ns;
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    self.receive_error(e);
                    break;
                }
            }
        }
    }

    /// Makes the scheduled changes due at the sample the cycle will step on, before the step.
    /// They were checked at load on the configuration the ones before them make, so the
    /// controller takes them; one it refused would be skipped, the running values kept.
    /// Allocation-free.
    fn make_due_changes(&mut self) {
        let Some(t) = self.link.pending_time_s() else { return };
        while let Some(event) = self.change_schedule.next_due(t) {
            let _ = self.controller.change(&event.change);
        }
    }

    fn receive_error(&mut self, e: ReceiveError) {
        self.receive_errors += 1;
        if self.receive_errors < 5 {
            eprintln!("puma-controller: receiving state: {e:?}");
        }
    }

    /// One cycle: drain, the link's cycle, publish command and telemetry.
    pub fn cycle(&mut self, deadline_ns: u64, wake_ns: u64, skipped: u64) -> Result<(), NodeError> {
        self.drain();
        self.make_due_changes();
        let drained_ns = monotonic_ns();
        let timing = Timing { deadline_ns, wake_ns, skipped };
        let cycle = self.link.cycle(&mut self.controller, &self.reference, timing);
        if let Some(Event::Acquired { reacquired: true, .. }) = cycle.event {
            eprintln!("puma-controller: re-acquired a plant (new tick epoch); adaptive parameters kept");
        }
        if cycle.mode == Mode::Run && cycle.answered.is_some() {
            busy_wait(self.settings.extra_load_ns);
        }
        let counters = self.link.counters();
        let mut command = CommandV1::hold(counters.cycles - 1, self.settings.kind, 0);
        let mut tel = TelemetryV2::empty();
        if cycle.mode == Mode::Run {
            command.mode = CommandMode::Run as u32;
            command.effort = cycle.effort;
        }
        if let Some(a) = cycle.answered {
            command.state_seq = a.seq;
            command.state_sampled_ns = a.sampled_ns;
            command.state_publish_ns = a.publish_ns;
            tel.state_seq = a.seq;
            tel.state_sampled_ns = a.sampled_ns;
        }
        if let Some(out) = cycle.output {
            tel.reference = cycle.reference.pos.into();
            tel.x_used = out.x_used.into();
            tel.task_error = out.task_error.into();
            tel.e = out.e.into();
            tel.edot = out.edot.into();
        }
        tel.time_s = cycle.time_s;
        // The link's fault bits are the wire's (a test checks they are equal).
        let flags = cycle.flags;
        let computed_ns = monotonic_ns();
        command.flags = flags;
        command.publish_ns = computed_ns;
        self.commands.send_copy(command).map_err(|error| NodeError::Send { what: "a command", error })?;
        let published_ns = monotonic_ns();
        self.link.published(deadline_ns, published_ns);
        let counters = self.link.counters();
        tel.cycle = command.seq;
        tel.deadline_ns = deadline_ns;
        tel.wake_ns = wake_ns;
        tel.drained_ns = drained_ns;
        tel.computed_ns = computed_ns;
        tel.published_ns = published_ns;
        tel.effort = command.effort;
        tel.theta = *self.controller.theta();
        tel.factors = self.controller.factors();
        tel.late_cycles = counters.deadline_misses;
        tel.skipped_periods = counters.skipped_periods;
        tel.stale_state_cycles = counters.stale_state_cycles;
        tel.rejected_states = counters.rejected_states;
        tel.flags = flags;
        self.telemetry.send_copy(tel).map_err(|error| NodeError::Send { what: "telemetry", error })?;
        Ok(())
    }

    /// Publishes a hold command flagged `SHUTDOWN`: the controller's last word when it stops on
    /// a signal, an error or a panic, so that the drives brake at once instead of coasting on
    /// the last effort for their grace window.
    pub fn publish_hold(&mut self) -> Result<(), NodeError> {
        let seq = self.link.counters().cycles;
        let mut hold = CommandV1::hold(seq, self.settings.kind, monotonic_ns());
        hold.flags = faults::SHUTDOWN;
        self.commands.send_copy(hold).map_err(|error| NodeError::Send { what: "the hold command", error })?;
        Ok(())
    }

    /// Waits until a plant publishes; returns its epoch and period.
    fn acquire(&mut self) -> Result<(u64, u64), NodeError> {
        let started = monotonic_ns();
        loop {
            if signals::termination_requested() {
                return Err(NodeError::Interrupted);
            }
            while let Ok(Some(sample)) = self.states.receive() {
                let s = plant_sample(&sample);
                let controller_ns = self.link.settings().period_ns;
                if s.plausible() && !s.shutting_down && s.period_ns != controller_ns {
                    return Err(NodeError::PeriodMismatch { plant_ns: s.period_ns, controller_ns });
                }
                self.link.offer(&s);
            }
            if let Some(plant) = self.link.pending_plant() {
                return Ok(plant);
            }
            if monotonic_ns() - started > self.settings.startup_timeout_ns {
                return Err(NodeError::NoPlant {
                    timeout_s: self.settings.startup_timeout_ns / 1_000_000_000,
                    lockstep: false,
                });
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }

    /// Sleeps until the state of the tick `deadline_ns - offset` (or a newer one) has arrived,
    /// or until `deadline_ns`; returns whether it arrived. The notifications only wake the
    /// thread: whether the state is there is read from the subscriber itself, so a lost or
    /// spurious notification costs nothing but a look. Without the listener (`WakeOn::Timer`)
    /// it sleeps to the deadline.
    pub fn wait_for_state(&mut self, deadline_ns: u64) -> bool {
        let tick_ns = deadline_ns.saturating_sub(self.settings.offset_ns);
        loop {
            if let Some(listener) = &self.state_ready {
                // Consume the notifications; the samples say what came.
                let _ = listener.try_wait_all(|_| {});
            }
            self.drain();
            if self.newest_tick_ns >= tick_ns {
                return true;
            }
            let fd = match &self.state_ready {
                // SAFETY: the descriptor is only polled, never closed or read here; it lives as
                // long as the listener, which outlives this call.
                Some(listener) => unsafe { listener.file_descriptor().native_handle() },
                None => {
                    realtime::clock::sleep_until(deadline_ns);
                    return false;
                }
            };
            if monotonic_ns() >= deadline_ns
                || !realtime::clock::sleep_until_readable(fd, deadline_ns)
                || signals::termination_requested()
            {
                return false;
            }
        }
    }

    /// Real time: phase-locked cycles until the cycle budget or a signal.
    pub fn run_realtime(&mut self) -> Result<(), NodeError> {
        let (epoch, period) = self.acquire()?;
        let mut schedule = Schedule::new(epoch + self.settings.offset_ns, period);
        let mut locked_epoch = epoch;
        loop {
            let wake = match self.settings.wake {
                WakeOn::Timer => schedule.wait(),
                WakeOn::State => schedule.wait_with(|deadline_ns| self.wait_for_state(deadline_ns)),
            };
            let Some(wake) = wake else { break };
            if self.settings.max_cycles.is_some_and(|m| self.link.counters().cycles >= m) {
                break;
            }
            self.cycle(wake.deadline_ns, wake.wake_ns, wake.skipped)?;
            // A restarted plant has a new epoch: lock onto it.
            if let Some(e) = self.link.epoch_ns()
                && e != locked_epoch
            {
                locked_epoch = e;
                schedule = Schedule::new(locked_epoch + self.settings.offset_ns, period);
            }
        }
        Ok(())
    }

    /// Lockstep: answer each state as it arrives.
    pub fn run_lockstep(
        &mut self,
        listener: &Listener<Ipc>,
        notifier: &Notifier<Ipc>,
    ) -> Result<(), NodeError> {
        let started = monotonic_ns();
        loop {
            if signals::termination_requested()
                || self.settings.max_cycles.is_some_and(|m| self.link.counters().cycles >= m)
            {
                return Ok(());
            }
            if self.states.has_samples().unwrap_or(false) {
                let now = monotonic_ns();
                self.cycle(now, now, 0)?;
                notifier.notify().map_err(NodeError::Notify)?;
                if self.link.state() == LinkState::ShutDown {
                    return Ok(());
                }
                continue;
            }
            if self.link.epoch_ns().is_none() && monotonic_ns() - started > self.settings.startup_timeout_ns {
                return Err(NodeError::NoPlant {
                    timeout_s: self.settings.startup_timeout_ns / 1_000_000_000,
                    lockstep: true,
                });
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

#[cfg(test)]
mod tests {
    use afc::link::LinkFlags;
    use wire::payload::faults;

    #[test]
    fn the_link_flags_are_the_wire_flags() {
        assert_eq!(LinkFlags::PLANT_LOST, faults::PLANT_LOST);
        assert_eq!(LinkFlags::STATE_REJECTED, faults::STATE_REJECTED);
        assert_eq!(LinkFlags::OUTPUT_HELD, faults::OUTPUT_HELD);
        assert_eq!(LinkFlags::LATE, faults::LATE);
    }
}
