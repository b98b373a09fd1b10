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
//! | limit tripped | a joint beyond a soft limit moving out, or too fast; until a release | off, brakes on, [`DriveFlags::LIMIT`] |
//! | re-arming | after a release, until a command answering a state published after it | brakes on |
//! | waiting | no command yet | brakes on |
//! | lost | a command once, none fresh for the grace window | brakes on, [`DriveFlags::COMMAND_LOST`] |
//! | holding | the command in force says hold | brakes on |
//! | running | the command in force says run | its effort, brakes off |
//!
//! **Lockstep.** A lockstep host publishes a state, offers commands until the one in force
//! answers it ([`DriveLink::answers`]), then latches and advances: the trio equals the offline
//! simulator to the bit.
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
//! **Limits.** The host shows the link every state it measures ([`DriveLink::observe`]). A
//! joint beyond its soft limit and moving further out, or faster than its speed limit, trips
//! the limit: the drives go off and the brakes on at the next latch, and the trip latches as
//! the e-stop does, naming the joint and the limit, until a release (the operator's reset,
//! the same request that releases the e-stop). A joint beyond a soft limit may always move
//! back in: after a release, a command that drives it inward runs, one that drives it further
//! out trips again at once. A measurement that is not finite trips too: the drive cannot tell
//! where the arm is.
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
    /// A limit tripped (latched until a release); which joints, in
    /// [`DriveFlags::POSITION_LIMIT_JOINTS`] and [`DriveFlags::SPEED_LIMIT_JOINTS`].
    pub const LIMIT: u32 = 1 << 13;
    /// Bits 16 to 18: joint `j + 1` tripped its soft position limit.
    pub const POSITION_LIMIT_JOINTS: u32 = 0b111 << 16;
    /// Bits 20 to 22: joint `j + 1` tripped its speed limit.
    pub const SPEED_LIMIT_JOINTS: u32 = 0b111 << 20;
}

/// The limits the drive enforces, per joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Soft position limits `[lowest, highest]` (rad).
    pub q_rad: [[f64; 2]; 3],
    /// Speed limits (rad/s, either sense).
    pub qd_rad_s: [f64; 3],
}

/// Which limits tripped: bit `j` of each mask for joint `j + 1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LimitTrips {
    /// Joints beyond a soft limit, moving out.
    pub position: u32,
    /// Joints faster than their speed limit.
    pub speed: u32,
}

impl LimitTrips {
    /// Whether any limit tripped.
    pub fn any(self) -> bool {
        self.position | self.speed != 0
    }

    /// As the state's flag bits ([`DriveFlags::LIMIT`] and the joint masks); 0 if none.
    pub fn flags(self) -> u32 {
        if !self.any() {
            return 0;
        }
        DriveFlags::LIMIT | (self.position & 0b111) << 16 | (self.speed & 0b111) << 20
    }

    /// The trips that flag bits carry (the inverse of [`LimitTrips::flags`]).
    pub fn from_flags(flags: u32) -> Self {
        Self { position: flags >> 16 & 0b111, speed: flags >> 20 & 0b111 }
    }

    fn union(self, other: Self) -> Self {
        Self { position: self.position | other.position, speed: self.speed | other.speed }
    }
}

/// `joint 2 position, joint 3 speed`: each trip, by joint.
impl core::fmt::Display for LimitTrips {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let mut first = true;
        for (mask, what) in [(self.position, "position"), (self.speed, "speed")] {
            for j in (0..3).filter(|j| mask & 1 << j != 0) {
                write!(f, "{}joint {} {what}", if first { "" } else { ", " }, j + 1)?;
                first = false;
            }
        }
        if first {
            write!(f, "none")?;
        }
        Ok(())
    }
}

impl JointLimits {
    /// Which limits a measured state trips: a joint beyond its soft limit and moving further
    /// out, or faster than its speed limit. A value that is not finite trips its limit.
    pub fn check(&self, q: [f64; 3], qd: [f64; 3]) -> LimitTrips {
        let mut trips = LimitTrips::default();
        for j in 0..3 {
            let [lo, hi] = self.q_rad[j];
            let (q, qd) = (q[j], qd[j]);
            let outward = (q > hi && qd > 0.0) || (q < lo && qd < 0.0);
            if outward || !q.is_finite() {
                trips.position |= 1 << j;
            }
            if qd.is_nan() || qd.abs() > self.qd_rad_s[j] {
                trips.speed |= 1 << j;
            }
        }
        trips
    }
}

/// Settings of the drive link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveSettings {
    /// The unit the drives take.
    pub kind: EffortKind,
    /// Each drive's limit (V or N m, joint side): a command beyond [`ABSURD_FACTOR`] times it
    /// is rejected.
    pub limits: [f64; 3],
    /// The joint limits enforced (`None`: none; the plant's end stops still hold).
    pub joint_limits: Option<JointLimits>,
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
    /// Limit trips (a measurement that tripped a limit while none was tripped).
    pub limit_trips: u64,
    /// Periods run with a limit tripped.
    pub limit_ticks: u64,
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
    /// The limits tripped since the last release.
    tripped: LimitTrips,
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
            tripped: LimitTrips::default(),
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

    /// Shows the link a state the host measured (joint angles and speeds, as its encoders
    /// report them); call it for every state, before the latch that follows it. A tripped
    /// limit acts from that latch on. Returns the limits this state trips.
    pub fn observe(&mut self, q: [f64; 3], qd: [f64; 3]) -> LimitTrips {
        let Some(limits) = self.settings.joint_limits else {
            return LimitTrips::default();
        };
        let trips = limits.check(q, qd);
        if trips.any() && !self.tripped.any() {
            self.counters.limit_trips += 1;
        }
        self.tripped = self.tripped.union(trips);
        trips
    }

    /// The limits tripped since the last release.
    pub fn limit_trips(&self) -> LimitTrips {
        self.tripped
    }

    /// Offers an e-stop request. `next_seq` is the sequence number of the next state the host
    /// will publish: after a release, a command must answer it or a later one to re-arm. A
    /// release also resets tripped limits (it is the operator's reset).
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
                let changed = self.estop || self.tripped.any();
                if self.estop {
                    self.counters.estop_releases += 1;
                }
                if changed {
                    self.rearm_from_seq = Some(next_seq);
                }
                self.estop = false;
                self.tripped = LimitTrips::default();
                changed
            }
        };
        EstopOutcome { changed, engaged: self.estop }
    }

    /// Starts engaged or not, as a previous plant left it (its checkpoint).
    pub fn restore_estop(&mut self, engaged: bool) {
        self.estop = engaged;
    }

    /// Starts with the limits a previous plant had tripped (its checkpoint).
    pub fn restore_limit_trips(&mut self, trips: LimitTrips) {
        self.tripped = trips;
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
        let tripped = self.tripped.any();
        if tripped {
            self.counters.limit_ticks += 1;
        }
        // A release re-arms only on a command that answers a state published after it.
        if let (Some(from), Some(c)) = (self.rearm_from_seq, self.command)
            && c.state_seq != u64::MAX
            && c.state_seq >= from
        {
            self.rearm_from_seq = None;
        }
        let run = match self.command {
            Some(c) if !lost && !self.estop && !tripped && self.rearm_from_seq.is_none() => {
                (c.mode == Some(CommandMode::Run)).then_some(c.effort)
            }
            _ => None,
        };
        match run {
            Some(effort) => Drive { effort, brake: false },
            None => Drive { effort: [0.0; 3], brake: true },
        }
    }

    /// The status bits of the state to publish: the standing ones (e-stop, limits, command lost) and
    /// the events since the last call (rejected or late commands), which are then cleared.
    pub fn take_flags(&mut self) -> u32 {
        let mut f = core::mem::take(&mut self.events);
        if self.estop {
            f |= DriveFlags::ESTOP;
        }
        if self.lost {
            f |= DriveFlags::COMMAND_LOST;
        }
        f | self.tripped.flags()
    }

    /// Lockstep: whether the command in force answers state `seq`, the last one published; a
    /// lockstep plant latches and advances only then (the controller took that state and
    /// answered it, whatever else arrived meanwhile).
    pub fn answers(&self, seq: u64) -> bool {
        self.command.is_some_and(|c| c.state_seq == seq)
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
