//! The drive's link to its controller, as pure logic: no I/O, no clock, no allocation; the
//! twin of `afc::link` on the other side of the wire. A host (the trio's `puma-plant`, a test)
//! offers every command and e-stop request it received, then asks at each latch what the
//! drives do over the coming period.
//!
//! What the drive does at a latch, in order of precedence:
//!
//! | state | when | drives |
//! | --- | --- | --- |
//! | e-stopped | an engage request, until a release | off, brakes on, [`DriveFlags::ESTOP`] |
//! | re-arming | after a release, until a command answering a state published after it | brakes on |
//! | waiting | no command yet | brakes on |
//! | lost | a command once, none fresh for the grace window | brakes on, [`DriveFlags::COMMAND_LOST`] |
//! | holding | the command in force says hold | brakes on |
//! | running | the command in force says run | its effort, brakes off |
//!
//! **Command loss** is counted as a drive counts it: in periods the plant ran, latched and
//! found no fresh command. The command in force is held for the grace window (`grace_periods`),
//! then the brakes go on. A plant's own late wake-ups are not loss: no controller could have
//! answered a state that was never published.
//!
//! **The e-stop latches.** Engaged, it stays engaged until an explicit release, whatever the
//! commands say; the host keeps it in the checkpoint so that a restarted plant starts engaged.
//! A release does not let the arm move on a command computed while it was stopped: only a
//! command answering a state published after the release re-arms the drives, and the
//! controller, which saw the brake, re-enters bumplessly as after any hold.
//!
//! **Acceptance.** A command in another unit, with an unknown mode, non-finite, or beyond
//! [`ABSURD_FACTOR`] times the drive's limit can only come from a broken sender: it is
//! rejected and counted, and the command in force stays. One within that bound but beyond the
//! limit is a controller pushing hard, and the drive saturates it.

use crate::motor::EffortKind;

/// A command beyond this many times the drive's limit is rejected as absurd rather than
/// saturated (40 kV for the 40 V drives).
pub const ABSURD_FACTOR: f64 = 1000.0;

/// What a command asks of the drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandMode {
    /// Apply the effort.
    Run,
    /// Hold the joints (brakes on); the effort is ignored.
    Hold,
}

/// One command as the controller sent it, in the drive's terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveCommand {
    /// The controller's sequence number.
    pub seq: u64,
    /// The state it answers (`u64::MAX`: none).
    pub state_seq: u64,
    /// When that state was sampled (ns).
    pub state_sampled_ns: u64,
    /// Effort per joint (joint sense, V or N m).
    pub effort: [f64; 3],
    /// Its unit; `None`: a unit this drive does not know.
    pub kind: Option<EffortKind>,
    /// Its mode; `None`: a mode this drive does not know.
    pub mode: Option<CommandMode>,
}

/// What an e-stop request asks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstopRequest {
    /// Drives off, brakes on, latched.
    Engage,
    /// Unlatch: the drives re-arm with the next fresh command.
    Release,
}

/// The drive's fault and status bits; the same bit positions as the wire contract's.
pub struct DriveFlags;

impl DriveFlags {
    /// No fresh command for the grace window: the brakes are on.
    pub const COMMAND_LOST: u32 = 1 << 0;
    /// A command was rejected since the last state (reported once).
    pub const COMMAND_REJECTED: u32 = 1 << 1;
    /// A command arrived after the latch of the state it answers (reported once).
    pub const LATE_COMMAND: u32 = 1 << 7;
    /// The e-stop is engaged.
    pub const ESTOP: u32 = 1 << 12;
}

/// Settings of the drive link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveSettings {
    /// The unit the drives take.
    pub kind: EffortKind,
    /// Each drive's limit (V or N m, joint side): a command beyond [`ABSURD_FACTOR`] times it
    /// is rejected.
    pub limits: [f64; 3],
    /// The grace window in periods (at least one): the brakes go on once the plant has run
    /// this many periods in a row without a fresh command.
    pub grace_periods: u64,
}

/// What the drives do over the coming period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    /// The effort to apply (zero when braked).
    pub effort: [f64; 3],
    /// Brakes on, every joint.
    pub brake: bool,
}

/// What an e-stop request did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EstopOutcome {
    /// Whether it changed the latch (a second engage changes nothing, and is still done).
    pub changed: bool,
    /// Whether the e-stop is engaged after it.
    pub engaged: bool,
}

/// Counters of the drive link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DriveCounters {
    /// Latches without a fresh command (not counting the first, which no command can answer).
    pub stale_command_ticks: u64,
    /// Commands rejected.
    pub rejected_commands: u64,
    /// Periods braked for lack of commands.
    pub command_lost_ticks: u64,
    /// Times the brakes went on for lack of commands (the grace window ran out).
    pub command_lost_events: u64,
    /// Commands that arrived after the latch of the state they answer.
    pub late_commands: u64,
    /// The longest run of periods without a fresh command while a command was in force.
    pub longest_command_gap: u64,
    /// E-stop engagements (a request that found it released).
    pub estop_engagements: u64,
    /// E-stop releases (a request that found it engaged).
    pub estop_releases: u64,
    /// Periods run with the e-stop engaged.
    pub estop_ticks: u64,
}

/// The drive link's state machine.
#[derive(Debug, Clone)]
pub struct DriveLink {
    settings: DriveSettings,
    command: Option<DriveCommand>,
    fresh: bool,
    stale_run: u64,
    lost: bool,
    estop: bool,
    /// After a release: commands must answer this state or a later one to re-arm.
    rearm_from_seq: Option<u64>,
    /// Event bits, reported once by [`DriveLink::take_events`].
    events: u32,
    counters: DriveCounters,
}

impl DriveLink {
    /// A link with no command yet: braked until the first.
    pub fn new(settings: DriveSettings) -> Self {
        Self {
            settings: DriveSettings { grace_periods: settings.grace_periods.max(1), ..settings },
            command: None,
            fresh: false,
            stale_run: 0,
            lost: false,
            estop: false,
            rearm_from_seq: None,
            events: 0,
            counters: DriveCounters::default(),
        }
    }

    /// Whether a command may be applied: in this drive's unit, of a known mode, finite, and
    /// not absurd.
    pub fn acceptable(&self, c: &DriveCommand) -> bool {
        c.kind == Some(self.settings.kind)
            && c.mode.is_some()
            && c.effort
                .iter()
                .zip(self.settings.limits)
                .all(|(e, l)| e.is_finite() && e.abs() <= ABSURD_FACTOR * l)
    }

    /// Offers a received command; call it for every command drained since the last latch.
    /// `due` is the state whose latch this is: a command answering an older one missed its
    /// own latch and is counted late. Returns whether it was accepted.
    pub fn offer_command(&mut self, c: &DriveCommand, due: Option<u64>) -> bool {
        if due.is_some_and(|d| c.state_seq < d) {
            self.counters.late_commands += 1;
            self.events |= DriveFlags::LATE_COMMAND;
        }
        if !self.acceptable(c) {
            self.counters.rejected_commands += 1;
            self.events |= DriveFlags::COMMAND_REJECTED;
            return false;
        }
        self.command = Some(*c);
        self.fresh = true;
        true
    }

    /// Offers an e-stop request. `next_seq` is the sequence number of the next state the host
    /// will publish: after a release, a command must answer it or a later one to re-arm.
    pub fn offer_estop(&mut self, request: EstopRequest, next_seq: u64) -> EstopOutcome {
        let changed = match request {
            EstopRequest::Engage => {
                let changed = !self.estop;
                if changed {
                    self.counters.estop_engagements += 1;
                }
                self.estop = true;
                self.rearm_from_seq = None;
                changed
            }
            EstopRequest::Release => {
                let changed = self.estop;
                if changed {
                    self.counters.estop_releases += 1;
                    self.rearm_from_seq = Some(next_seq);
                }
                self.estop = false;
                changed
            }
        };
        EstopOutcome { changed, engaged: self.estop }
    }

    /// Starts engaged or not, as a previous plant left it (its checkpoint).
    pub fn restore_estop(&mut self, engaged: bool) {
        self.estop = engaged;
    }

    /// Whether the e-stop is engaged.
    pub fn estop_engaged(&self) -> bool {
        self.estop
    }

    /// The latch: what the drives do over the coming period, from the commands offered since
    /// the last one. `published` is how many states the host has published so far (the first
    /// latch, after state 0, cannot have a command and is not counted stale).
    pub fn latch(&mut self, published: u64) -> Drive {
        let fresh = core::mem::take(&mut self.fresh);
        self.stale_run = if fresh { 0 } else { self.stale_run + 1 };
        if !fresh && published > 1 {
            self.counters.stale_command_ticks += 1;
        }
        if self.command.is_some() {
            self.counters.longest_command_gap = self.counters.longest_command_gap.max(self.stale_run);
        }
        let lost = self.command.is_some() && self.stale_run >= self.settings.grace_periods;
        if lost && !self.lost {
            self.counters.command_lost_events += 1;
        }
        self.lost = lost;
        if lost {
            self.counters.command_lost_ticks += 1;
        }
        if self.estop {
            self.counters.estop_ticks += 1;
        }
        // A release re-arms only on a command that answers a state published after it.
        if let (Some(from), Some(c)) = (self.rearm_from_seq, self.command)
            && c.state_seq != u64::MAX
            && c.state_seq >= from
        {
            self.rearm_from_seq = None;
        }
        let run = match self.command {
            Some(c) if !lost && !self.estop && self.rearm_from_seq.is_none() => {
                (c.mode == Some(CommandMode::Run)).then_some(c.effort)
            }
            _ => None,
        };
        match run {
            Some(effort) => Drive { effort, brake: false },
            None => Drive { effort: [0.0; 3], brake: true },
        }
    }

    /// The status bits of the state to publish: the standing ones (e-stop, command lost) and
    /// the events since the last call (rejected or late commands), which are then cleared.
    pub fn take_flags(&mut self) -> u32 {
        let mut f = core::mem::take(&mut self.events);
        if self.estop {
            f |= DriveFlags::ESTOP;
        }
        if self.lost {
            f |= DriveFlags::COMMAND_LOST;
        }
        f
    }

    /// The command in force, if any.
    pub fn command(&self) -> Option<DriveCommand> {
        self.command
    }

    /// The counters so far.
    pub fn counters(&self) -> DriveCounters {
        self.counters
    }

    /// The settings.
    pub fn settings(&self) -> DriveSettings {
        self.settings
    }
}
