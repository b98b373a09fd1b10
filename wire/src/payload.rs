//! The samples on the wire. Every field is a fixed-size number or array; booleans are bits of a
//! `u32` flag word. Units are in the names.

use iceoryx2::prelude::ZeroCopySend;

/// Fault and status bits, in [`StateV1::faults`] and [`TelemetryV2::flags`].
pub mod faults {
    /// Plant: no fresh command within the command timeout; the brake is on.
    pub const COMMAND_LOST: u32 = 1 << 0;
    /// Plant: the command in force was rejected (non-finite or out of range); the last good one is held.
    pub const COMMAND_REJECTED: u32 = 1 << 1;
    /// Plant: a drive is at its limit.
    pub const SATURATED: u32 = 1 << 2;
    /// Plant: a joint is on an end stop.
    pub const END_STOP: u32 = 1 << 3;
    /// Plant: the brake is engaged.
    pub const BRAKED: u32 = 1 << 4;
    /// Plant: the integration diverged; the last good state is held.
    pub const DIVERGED: u32 = 1 << 5;
    /// Either: this is the sender's last sample (an orderly shutdown, not a fault).
    pub const SHUTDOWN: u32 = 1 << 6;
    /// Plant: a command arrived after the latch of the state it answers; it was applied at the
    /// next latch.
    pub const LATE_COMMAND: u32 = 1 << 7;
    /// Controller: no fresh state within the state timeout; hold commands are sent.
    pub const PLANT_LOST: u32 = 1 << 8;
    /// Controller: the state was rejected (non-finite or out of range).
    pub const STATE_REJECTED: u32 = 1 << 9;
    /// Controller: the output was held (singular Jacobian or a bad input).
    pub const OUTPUT_HELD: u32 = 1 << 10;
    /// Controller: this cycle woke after its deadline had passed by a whole period.
    pub const LATE: u32 = 1 << 11;
    /// Plant: the e-stop is engaged (latched until an explicit release); the drives are off
    /// and the brakes on. Controller: the plant it follows says so.
    pub const ESTOP: u32 = 1 << 12;
    /// Plant: a joint limit tripped (a joint beyond its soft limit moving out, or faster than
    /// its speed limit); the drives are off and the brakes on, latched until a release. Which
    /// joints: [`POSITION_LIMIT_JOINTS`] and [`SPEED_LIMIT_JOINTS`].
    pub const LIMIT: u32 = 1 << 13;
    /// Plant, bits 16 to 18: joint `j + 1` tripped its soft position limit.
    pub const POSITION_LIMIT_JOINTS: u32 = 0b111 << 16;
    /// Plant, bits 20 to 22: joint `j + 1` tripped its speed limit.
    pub const SPEED_LIMIT_JOINTS: u32 = 0b111 << 20;
}

/// What an e-stop request asks ([`EstopV1::action`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum EstopAction {
    /// Drives off, brakes on, latched.
    Engage = 1,
    /// Unlatch: the arm moves again with the next fresh command.
    Release = 2,
}

impl EstopAction {
    /// The action of a wire value, if it is one.
    pub fn from_wire(v: u32) -> Option<Self> {
        match v {
            1 => Some(Self::Engage),
            2 => Some(Self::Release),
            _ => None,
        }
    }

    /// `"engage"` or `"release"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Engage => "engage",
            Self::Release => "release",
        }
    }
}

/// Who sent an e-stop request ([`EstopV1::source`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum EstopSource {
    /// `puma-estop`.
    Tool = 1,
    /// The monitor's dashboard (key `e`).
    Dashboard = 2,
    /// A program through the C library.
    C = 3,
    /// A test or another program.
    Other = 4,
}

impl EstopSource {
    /// The source of a wire value (unknown values are [`EstopSource::Other`]).
    pub fn from_wire(v: u32) -> Self {
        match v {
            1 => Self::Tool,
            2 => Self::Dashboard,
            3 => Self::C,
            _ => Self::Other,
        }
    }

    /// `"puma-estop"`, `"dashboard"`, `"c"` or `"other"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Tool => "puma-estop",
            Self::Dashboard => "dashboard",
            Self::C => "c",
            Self::Other => "other",
        }
    }
}

/// An e-stop request, on `<ns>/estop`: read by the plant side directly, so that a hung
/// controller cannot block it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("puma::EstopV1")]
pub struct EstopV1 {
    /// Sequence number of the sender's requests.
    pub seq: u64,
    /// When it was published (CLOCK_MONOTONIC ns).
    pub publish_ns: u64,
    /// [`EstopAction`] as u32.
    pub action: u32,
    /// [`EstopSource`] as u32.
    pub source: u32,
    /// The sender's process id.
    pub pid: u32,
    /// Padding, always 0.
    pub reserved: u32,
}

/// The plant's answer to an e-stop request, on `<ns>/estop_ack`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("puma::EstopAckV1")]
pub struct EstopAckV1 {
    /// The request's sequence number.
    pub request_seq: u64,
    /// When the request was published.
    pub request_publish_ns: u64,
    /// When the plant took it (CLOCK_MONOTONIC ns): at the latch of state `tick`.
    pub received_ns: u64,
    /// The sequence number of the state whose latch took it (the last one published): from
    /// that latch on the drives are off and the brakes on (engage), so state `tick + 1` is
    /// the first to show it.
    pub tick: u64,
    /// Plant time of that state (s).
    pub plant_time_s: f64,
    /// The request's [`EstopAction`] as u32.
    pub action: u32,
    /// The request's [`EstopSource`] as u32.
    pub source: u32,
    /// The request's sender.
    pub pid: u32,
    /// 1: done (the e-stop is now as asked); 0: refused (an unknown action).
    pub accepted: u32,
    /// 1: the e-stop is engaged after the request.
    pub engaged: u32,
    /// Padding, always 0.
    pub reserved: u32,
}

/// What a command's effort means.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum EffortKindWire {
    /// Volts, joint sense.
    Voltage = 0,
    /// Newton metres at the joint.
    Torque = 1,
}

/// What the plant should do with a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum CommandMode {
    /// Apply the effort.
    Run = 0,
    /// Hold the joints (brake); the effort is ignored.
    Hold = 1,
}

/// One plant tick: the sensors, the drives, and the command in force.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("puma::StateV1")]
pub struct StateV1 {
    /// Sequence number, one per tick, from 0.
    pub seq: u64,
    /// Plant time of this state (s since the plant's start): `seq * period`, the same f64 the
    /// offline simulator uses, so lockstep runs match it bit for bit.
    pub plant_time_s: f64,
    /// Start of tick 0 (CLOCK_MONOTONIC ns): the epoch the controller phase-locks to.
    pub tick_epoch_ns: u64,
    /// Tick period (ns).
    pub period_ns: u64,
    /// When this tick was due (CLOCK_MONOTONIC ns).
    pub deadline_ns: u64,
    /// When the plant woke for it; the state is sampled then.
    pub sampled_ns: u64,
    /// When it was published.
    pub publish_ns: u64,
    /// Measured joint angles (rad), as the encoders report them.
    pub q: [f64; 3],
    /// Joint speeds (rad/s).
    pub qd: [f64; 3],
    /// Wrist-centre position (m, shoulder frame), as an external sensor measures it.
    pub x: [f64; 3],
    /// Wrist-centre velocity (m/s).
    pub xd: [f64; 3],
    /// Emulator only: the true joint angles (rad), for the monitor's true tracking error.
    pub q_true: [f64; 3],
    /// Armature current, motor side (A).
    pub motor_current_a: [f64; 3],
    /// Applied armature voltage, motor side (V).
    pub motor_voltage_v: [f64; 3],
    /// Torque the drives apply at the joints (N m).
    pub joint_torque_nm: [f64; 3],
    /// Effort applied over the tick that ends at this state (joint sense, V or N m).
    pub applied_effort: [f64; 3],
    /// Sequence number of the command in force over that tick (`u64::MAX`: none yet).
    pub command_seq: u64,
    /// When the plant took that command (CLOCK_MONOTONIC ns).
    pub command_applied_ns: u64,
    /// When the state that command answered was sampled (for the sensor-to-actuator latency).
    pub command_state_sampled_ns: u64,
    /// Cumulative ticks without a fresh command.
    pub stale_command_ticks: u64,
    /// Cumulative commands rejected.
    pub rejected_commands: u64,
    /// Fault and status bits ([`faults`]).
    pub faults: u32,
    /// Bit `j` set: joint `j + 1`'s drive was at its limit over the tick.
    pub saturated_joints: u32,
}

/// One controller command.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("puma::CommandV1")]
pub struct CommandV1 {
    /// Sequence number, one per controller cycle.
    pub seq: u64,
    /// Sequence number of the state it answers (`u64::MAX`: none).
    pub state_seq: u64,
    /// When that state was sampled (CLOCK_MONOTONIC ns).
    pub state_sampled_ns: u64,
    /// When that state was published.
    pub state_publish_ns: u64,
    /// When this command was published.
    pub publish_ns: u64,
    /// Effort per joint (joint sense).
    pub effort: [f64; 3],
    /// Unit of the effort ([`EffortKindWire`] as u32).
    pub kind: u32,
    /// [`CommandMode`] as u32.
    pub mode: u32,
    /// Status bits ([`faults`]).
    pub flags: u32,
    /// Padding, always 0.
    pub reserved: u32,
}

/// What the controller did in one cycle, for the monitor. Version 2 added the model's factors.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("puma::TelemetryV2")]
pub struct TelemetryV2 {
    /// Cycle sequence number (equals the command's).
    pub cycle: u64,
    /// The cycle's absolute deadline (CLOCK_MONOTONIC ns).
    pub deadline_ns: u64,
    /// When the controller woke.
    pub wake_ns: u64,
    /// When the state subscriber was drained.
    pub drained_ns: u64,
    /// When the controller step finished.
    pub computed_ns: u64,
    /// When the command was published.
    pub published_ns: u64,
    /// Sequence number of the state used (`u64::MAX`: none).
    pub state_seq: u64,
    /// When that state was sampled.
    pub state_sampled_ns: u64,
    /// Controller time of the reference (s).
    pub time_s: f64,
    /// Reference position (m or rad).
    pub reference: [f64; 3],
    /// The position the controller used (m).
    pub x_used: [f64; 3],
    /// Task error in the controller's coordinates (m).
    pub task_error: [f64; 3],
    /// Joint error fed to the fuzzy systems (rad).
    pub e: [f64; 3],
    /// Joint error rate (rad/s).
    pub edot: [f64; 3],
    /// Command (V or N m).
    pub effort: [f64; 3],
    /// Rule centres of the three joints.
    pub theta: [[f64; 9]; 3],
    /// The controller's model factors (a2, a3, d3, d4) after the cycle: the kinematic
    /// estimator's estimate, or the configured ones.
    pub factors: [f64; 4],
    /// Cumulative cycles that woke a whole period late or later.
    pub late_cycles: u64,
    /// Cumulative periods skipped by overruns.
    pub skipped_periods: u64,
    /// Cumulative cycles without a fresh state.
    pub stale_state_cycles: u64,
    /// Cumulative states rejected.
    pub rejected_states: u64,
    /// Status bits ([`faults`]).
    pub flags: u32,
    /// Padding, always 0.
    pub reserved: u32,
}

impl StateV1 {
    /// A zeroed state (sequence numbers of commands at "none").
    pub const fn empty() -> Self {
        Self {
            seq: 0,
            plant_time_s: 0.0,
            tick_epoch_ns: 0,
            period_ns: 0,
            deadline_ns: 0,
            sampled_ns: 0,
            publish_ns: 0,
            q: [0.0; 3],
            qd: [0.0; 3],
            x: [0.0; 3],
            xd: [0.0; 3],
            q_true: [0.0; 3],
            motor_current_a: [0.0; 3],
            motor_voltage_v: [0.0; 3],
            joint_torque_nm: [0.0; 3],
            applied_effort: [0.0; 3],
            command_seq: u64::MAX,
            command_applied_ns: 0,
            command_state_sampled_ns: 0,
            stale_command_ticks: 0,
            rejected_commands: 0,
            faults: 0,
            saturated_joints: 0,
        }
    }

    /// Whether every sensor value is finite.
    pub fn is_finite(&self) -> bool {
        [self.q, self.qd, self.x, self.xd].iter().flatten().all(|v| v.is_finite())
    }
}

impl CommandV1 {
    /// A hold command answering no state.
    pub const fn hold(seq: u64, kind: EffortKindWire, publish_ns: u64) -> Self {
        Self {
            seq,
            state_seq: u64::MAX,
            state_sampled_ns: 0,
            state_publish_ns: 0,
            publish_ns,
            effort: [0.0; 3],
            kind: kind as u32,
            mode: CommandMode::Hold as u32,
            flags: 0,
            reserved: 0,
        }
    }
}

impl TelemetryV2 {
    /// A zeroed telemetry sample.
    pub const fn empty() -> Self {
        Self {
            cycle: 0,
            deadline_ns: 0,
            wake_ns: 0,
            drained_ns: 0,
            computed_ns: 0,
            published_ns: 0,
            state_seq: u64::MAX,
            state_sampled_ns: 0,
            time_s: 0.0,
            reference: [0.0; 3],
            x_used: [0.0; 3],
            task_error: [0.0; 3],
            e: [0.0; 3],
            edot: [0.0; 3],
            effort: [0.0; 3],
            theta: [[0.0; 9]; 3],
            factors: [f64::NAN; 4],
            late_cycles: 0,
            skipped_periods: 0,
            stale_state_cycles: 0,
            rejected_states: 0,
            flags: 0,
            reserved: 0,
        }
    }
}
