//! The trio's wire contract in C: the payloads (`puma_state_v1`, `puma_command_v1`), their
//! flags and layout, and the functions that open a namespace as the plant or the controller and
//! exchange samples and lockstep events, with the Rust side's rules: one publisher per
//! channel, dead-node cleanup at open, typed status codes, no allocation after open.
//!
//! It lives in this crate, not a sibling, so that a C program links one Rust library (two Rust
//! static libraries in one program each carry the Rust runtime, and collide): the feature
//! `wire` builds it in. The core `afc` stays free of iceoryx2; only a `wire` build of this C
//! library carries it.
//!
//! The structs mirror `wire::StateV1` and `wire::CommandV1` field for field; the layout numbers
//! below are checked against both at compile time (here, with `offset_of!`, and in C, with
//! `_Static_assert` in the header), so a sample is passed to iceoryx2 as it is.

use crate::{PUMA_EFFORT_TORQUE, PUMA_EFFORT_VOLTAGE, fail_static, fail_with, free_handle};
use std::ffi::CStr;
use std::ffi::c_char;
use std::mem::{align_of, offset_of, size_of};
use std::panic::{AssertUnwindSafe, catch_unwind};
use wire::channels::Ipc;
use wire::payload::{CommandV1, EstopAckV1, EstopV1, StateV1};
use wire::{Channels, Role, WireError};

/// Version of the payload schema: the `V1` of `puma::StateV1` and `puma::CommandV1`, the type
/// names iceoryx2 compares when a peer opens a service.
pub const PUMA_SCHEMA_VERSION: u32 = 1;

/// Plant: no fresh command within the command timeout; the brake is on.
pub const PUMA_FAULT_COMMAND_LOST: u32 = 1 << 0;
/// Plant: a command was rejected (non-finite, wrong unit, or absurd); the last good one is held.
pub const PUMA_FAULT_COMMAND_REJECTED: u32 = 1 << 1;
/// Plant: a drive is at its limit.
pub const PUMA_FAULT_SATURATED: u32 = 1 << 2;
/// Plant: a joint is on an end stop.
pub const PUMA_FAULT_END_STOP: u32 = 1 << 3;
/// Plant: the brake is engaged.
pub const PUMA_FAULT_BRAKED: u32 = 1 << 4;
/// Plant: the integration diverged; the last good state is held.
pub const PUMA_FAULT_DIVERGED: u32 = 1 << 5;
/// Either side: the sender's last sample (an orderly shutdown, not a fault).
pub const PUMA_FAULT_SHUTDOWN: u32 = 1 << 6;
/// Plant: a command arrived after the latch of the state it answers (applied at the next).
pub const PUMA_FAULT_LATE_COMMAND: u32 = 1 << 7;
/// Controller: no fresh state within the state timeout; hold commands are sent.
pub const PUMA_FAULT_PLANT_LOST: u32 = 1 << 8;
/// Controller: a state was rejected (non-finite or implausible).
pub const PUMA_FAULT_STATE_REJECTED: u32 = 1 << 9;
/// Controller: the output was held (singular Jacobian or a bad input).
pub const PUMA_FAULT_OUTPUT_HELD: u32 = 1 << 10;
/// Controller: the cycle woke a whole period or more after its deadline.
pub const PUMA_FAULT_LATE: u32 = 1 << 11;
/// Plant: the e-stop is engaged (latched until an explicit release); drives off, brakes on.
pub const PUMA_FAULT_ESTOP: u32 = 1 << 12;
/// Plant: a joint limit tripped (latched until a release); drives off, brakes on. Which
/// joints: `PUMA_FAULT_POSITION_LIMIT_JOINTS` and `PUMA_FAULT_SPEED_LIMIT_JOINTS`.
pub const PUMA_FAULT_LIMIT: u32 = 1 << 13;
/// Plant, bits 16 to 18: joint `j + 1` tripped its soft position limit.
pub const PUMA_FAULT_POSITION_LIMIT_JOINTS: u32 = 0b111 << 16;
/// Plant, bits 20 to 22: joint `j + 1` tripped its speed limit.
pub const PUMA_FAULT_SPEED_LIMIT_JOINTS: u32 = 0b111 << 20;

/// `puma_command_v1.mode`: apply the effort.
pub const PUMA_MODE_RUN: u32 = 0;
/// `puma_command_v1.mode`: hold the joints (brake); the effort is ignored.
pub const PUMA_MODE_HOLD: u32 = 1;
/// `command_seq`, `state_seq`: none.
pub const PUMA_SEQ_NONE: u64 = u64::MAX;

/// One plant tick (`wire::StateV1`): the sensors, the drives, and the command in force.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct puma_state_v1 {
    /// Sequence number, one per tick, from 0.
    pub seq: u64,
    /// Plant time (s since the plant's start): `seq * period`.
    pub plant_time_s: f64,
    /// Start of tick 0 (CLOCK_MONOTONIC ns): the epoch the controller phase-locks to.
    pub tick_epoch_ns: u64,
    /// Tick period (ns).
    pub period_ns: u64,
    /// When this tick was due (CLOCK_MONOTONIC ns).
    pub deadline_ns: u64,
    /// When the plant woke for it; the state is sampled then.
    pub sampled_ns: u64,
    /// When it was published (set by `puma_publish_state`).
    pub publish_ns: u64,
    /// Measured joint angles (rad), as the encoders report them.
    pub q: [f64; 3],
    /// Joint speeds (rad/s).
    pub qd: [f64; 3],
    /// Wrist-centre position (m, shoulder frame).
    pub x: [f64; 3],
    /// Wrist-centre velocity (m/s).
    pub xd: [f64; 3],
    /// Emulators only: the true joint angles (rad).
    pub q_true: [f64; 3],
    /// Armature current, motor side (A).
    pub motor_current_a: [f64; 3],
    /// Applied armature voltage, motor side (V).
    pub motor_voltage_v: [f64; 3],
    /// Torque the drives apply at the joints (N m).
    pub joint_torque_nm: [f64; 3],
    /// Effort applied over the tick that ends at this state (joint sense, V or N m).
    pub applied_effort: [f64; 3],
    /// Sequence number of the command in force over that tick (`PUMA_SEQ_NONE`: none yet).
    pub command_seq: u64,
    /// When the plant took that command (CLOCK_MONOTONIC ns).
    pub command_applied_ns: u64,
    /// When the state that command answered was sampled.
    pub command_state_sampled_ns: u64,
    /// Cumulative ticks without a fresh command.
    pub stale_command_ticks: u64,
    /// Cumulative commands rejected.
    pub rejected_commands: u64,
    /// `PUMA_FAULT_*` bits.
    pub faults: u32,
    /// Bit `j`: joint `j + 1`'s drive was at its limit over the tick.
    pub saturated_joints: u32,
}

/// One controller command (`wire::CommandV1`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct puma_command_v1 {
    /// Sequence number, one per controller cycle.
    pub seq: u64,
    /// Sequence number of the state it answers (`PUMA_SEQ_NONE`: none).
    pub state_seq: u64,
    /// When that state was sampled (CLOCK_MONOTONIC ns).
    pub state_sampled_ns: u64,
    /// When that state was published.
    pub state_publish_ns: u64,
    /// When this command was published.
    pub publish_ns: u64,
    /// Effort per joint (joint sense).
    pub effort: [f64; 3],
    /// `PUMA_EFFORT_VOLTAGE` or `PUMA_EFFORT_TORQUE`.
    pub kind: u32,
    /// `PUMA_MODE_RUN` or `PUMA_MODE_HOLD`.
    pub mode: u32,
    /// `PUMA_FAULT_*` bits (the controller's).
    pub flags: u32,
    /// Padding, always 0.
    pub reserved: u32,
}

/// An e-stop request (`wire::EstopV1`), as a drive receives it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct puma_estop_v1 {
    /// Sequence number of the sender's requests.
    pub seq: u64,
    /// When it was published (CLOCK_MONOTONIC ns).
    pub publish_ns: u64,
    /// `PUMA_ESTOP_ENGAGE` or `PUMA_ESTOP_RELEASE` (another value: refuse it).
    pub action: u32,
    /// Who sent it: `PUMA_ESTOP_SOURCE_*`.
    pub source: u32,
    /// The sender's process id.
    pub pid: u32,
    /// Padding, always 0.
    pub reserved: u32,
}

/// The drive's answer to an e-stop request (`wire::EstopAckV1`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct puma_estop_ack_v1 {
    /// The request's sequence number.
    pub request_seq: u64,
    /// When the request was published.
    pub request_publish_ns: u64,
    /// When the drive took it (CLOCK_MONOTONIC ns).
    pub received_ns: u64,
    /// The sequence number of the state whose latch took it (the last one published).
    pub tick: u64,
    /// Plant time of that state (s).
    pub plant_time_s: f64,
    /// The request's action.
    pub action: u32,
    /// The request's source.
    pub source: u32,
    /// The request's sender.
    pub pid: u32,
    /// 1: done; 0: refused (an unknown action).
    pub accepted: u32,
    /// 1: the e-stop is engaged after the request.
    pub engaged: u32,
    /// Padding, always 0.
    pub reserved: u32,
}

/// `puma_estop_v1.action`: drives off, brakes on, latched.
pub const PUMA_ESTOP_ENGAGE: u32 = 1;
/// `puma_estop_v1.action`: unlatch; the drives re-arm with the next fresh command.
pub const PUMA_ESTOP_RELEASE: u32 = 2;
/// `puma_estop_v1.source`: `puma-estop`.
pub const PUMA_ESTOP_SOURCE_TOOL: u32 = 1;
/// `puma_estop_v1.source`: the monitor's dashboard.
pub const PUMA_ESTOP_SOURCE_DASHBOARD: u32 = 2;
/// `puma_estop_v1.source`: a program through the C library.
pub const PUMA_ESTOP_SOURCE_C: u32 = 3;
/// `puma_estop_v1.source`: another program.
pub const PUMA_ESTOP_SOURCE_OTHER: u32 = 4;

/// `sizeof(puma_estop_v1)`.
pub const PUMA_ESTOP_V1_SIZE: usize = 32;
/// `sizeof(puma_estop_ack_v1)`.
pub const PUMA_ESTOP_ACK_V1_SIZE: usize = 64;

// The layout, as numbers both languages check: Rust below, C in the header's trailer.

/// `sizeof(puma_state_v1)`.
pub const PUMA_STATE_V1_SIZE: usize = 320;
/// `_Alignof(puma_state_v1)`.
pub const PUMA_STATE_V1_ALIGN: usize = 8;
/// Offset of `plant_time_s`.
pub const PUMA_STATE_V1_OFFSET_PLANT_TIME_S: usize = 8;
/// Offset of `tick_epoch_ns`.
pub const PUMA_STATE_V1_OFFSET_TICK_EPOCH_NS: usize = 16;
/// Offset of `period_ns`.
pub const PUMA_STATE_V1_OFFSET_PERIOD_NS: usize = 24;
/// Offset of `deadline_ns`.
pub const PUMA_STATE_V1_OFFSET_DEADLINE_NS: usize = 32;
/// Offset of `sampled_ns`.
pub const PUMA_STATE_V1_OFFSET_SAMPLED_NS: usize = 40;
/// Offset of `publish_ns`.
pub const PUMA_STATE_V1_OFFSET_PUBLISH_NS: usize = 48;
/// Offset of `q`.
pub const PUMA_STATE_V1_OFFSET_Q: usize = 56;
/// Offset of `qd`.
pub const PUMA_STATE_V1_OFFSET_QD: usize = 80;
/// Offset of `x`.
pub const PUMA_STATE_V1_OFFSET_X: usize = 104;
/// Offset of `xd`.
pub const PUMA_STATE_V1_OFFSET_XD: usize = 128;
/// Offset of `q_true`.
pub const PUMA_STATE_V1_OFFSET_Q_TRUE: usize = 152;
/// Offset of `motor_current_a`.
pub const PUMA_STATE_V1_OFFSET_MOTOR_CURRENT_A: usize = 176;
/// Offset of `motor_voltage_v`.
pub const PUMA_STATE_V1_OFFSET_MOTOR_VOLTAGE_V: usize = 200;
/// Offset of `joint_torque_nm`.
pub const PUMA_STATE_V1_OFFSET_JOINT_TORQUE_NM: usize = 224;
/// Offset of `applied_effort`.
pub const PUMA_STATE_V1_OFFSET_APPLIED_EFFORT: usize = 248;
/// Offset of `command_seq`.
pub const PUMA_STATE_V1_OFFSET_COMMAND_SEQ: usize = 272;
/// Offset of `command_applied_ns`.
pub const PUMA_STATE_V1_OFFSET_COMMAND_APPLIED_NS: usize = 280;
/// Offset of `command_state_sampled_ns`.
pub const PUMA_STATE_V1_OFFSET_COMMAND_STATE_SAMPLED_NS: usize = 288;
/// Offset of `stale_command_ticks`.
pub const PUMA_STATE_V1_OFFSET_STALE_COMMAND_TICKS: usize = 296;
/// Offset of `rejected_commands`.
pub const PUMA_STATE_V1_OFFSET_REJECTED_COMMANDS: usize = 304;
/// Offset of `faults`.
pub const PUMA_STATE_V1_OFFSET_FAULTS: usize = 312;
/// Offset of `saturated_joints`.
pub const PUMA_STATE_V1_OFFSET_SATURATED_JOINTS: usize = 316;

/// `sizeof(puma_command_v1)`.
pub const PUMA_COMMAND_V1_SIZE: usize = 80;
/// `_Alignof(puma_command_v1)`.
pub const PUMA_COMMAND_V1_ALIGN: usize = 8;
/// Offset of `state_seq`.
pub const PUMA_COMMAND_V1_OFFSET_STATE_SEQ: usize = 8;
/// Offset of `state_sampled_ns`.
pub const PUMA_COMMAND_V1_OFFSET_STATE_SAMPLED_NS: usize = 16;
/// Offset of `state_publish_ns`.
pub const PUMA_COMMAND_V1_OFFSET_STATE_PUBLISH_NS: usize = 24;
/// Offset of `publish_ns`.
pub const PUMA_COMMAND_V1_OFFSET_PUBLISH_NS: usize = 32;
/// Offset of `effort`.
pub const PUMA_COMMAND_V1_OFFSET_EFFORT: usize = 40;
/// Offset of `kind`.
pub const PUMA_COMMAND_V1_OFFSET_KIND: usize = 64;
/// Offset of `mode`.
pub const PUMA_COMMAND_V1_OFFSET_MODE: usize = 68;
/// Offset of `flags`.
pub const PUMA_COMMAND_V1_OFFSET_FLAGS: usize = 72;
/// Offset of `reserved`.
pub const PUMA_COMMAND_V1_OFFSET_RESERVED: usize = 76;

/// Checks, at compile time, that a field sits at the stated offset in the C mirror and in the
/// wire type.
macro_rules! same_offset {
    ($mirror:ty, $wire:ty, $($field:ident = $offset:expr),+ $(,)?) => {
        $(
            assert!(offset_of!($mirror, $field) == $offset);
            assert!(offset_of!($wire, $field) == $offset);
        )+
    };
}

const _: () = {
    assert!(size_of::<puma_estop_v1>() == PUMA_ESTOP_V1_SIZE && size_of::<EstopV1>() == PUMA_ESTOP_V1_SIZE);
    assert!(align_of::<puma_estop_v1>() == align_of::<EstopV1>());
    same_offset!(
        puma_estop_v1,
        EstopV1,
        seq = 0,
        publish_ns = 8,
        action = 16,
        source = 20,
        pid = 24,
        reserved = 28
    );
    assert!(
        size_of::<puma_estop_ack_v1>() == PUMA_ESTOP_ACK_V1_SIZE
            && size_of::<EstopAckV1>() == PUMA_ESTOP_ACK_V1_SIZE
    );
    assert!(align_of::<puma_estop_ack_v1>() == align_of::<EstopAckV1>());
    same_offset!(
        puma_estop_ack_v1,
        EstopAckV1,
        request_seq = 0,
        request_publish_ns = 8,
        received_ns = 16,
        tick = 24,
        plant_time_s = 32,
        action = 40,
        source = 44,
        pid = 48,
        accepted = 52,
        engaged = 56,
        reserved = 60,
    );
    assert!(PUMA_ESTOP_ENGAGE == wire::EstopAction::Engage as u32);
    assert!(PUMA_ESTOP_RELEASE == wire::EstopAction::Release as u32);
    assert!(PUMA_ESTOP_SOURCE_TOOL == wire::EstopSource::Tool as u32);
    assert!(PUMA_ESTOP_SOURCE_DASHBOARD == wire::EstopSource::Dashboard as u32);
    assert!(PUMA_ESTOP_SOURCE_C == wire::EstopSource::C as u32);
    assert!(PUMA_ESTOP_SOURCE_OTHER == wire::EstopSource::Other as u32);
};

const _: () = {
    assert!(size_of::<puma_state_v1>() == PUMA_STATE_V1_SIZE && size_of::<StateV1>() == PUMA_STATE_V1_SIZE);
    assert!(
        align_of::<puma_state_v1>() == PUMA_STATE_V1_ALIGN && align_of::<StateV1>() == PUMA_STATE_V1_ALIGN
    );
    same_offset!(
        puma_state_v1,
        StateV1,
        seq = 0,
        plant_time_s = PUMA_STATE_V1_OFFSET_PLANT_TIME_S,
        tick_epoch_ns = PUMA_STATE_V1_OFFSET_TICK_EPOCH_NS,
        period_ns = PUMA_STATE_V1_OFFSET_PERIOD_NS,
        deadline_ns = PUMA_STATE_V1_OFFSET_DEADLINE_NS,
        sampled_ns = PUMA_STATE_V1_OFFSET_SAMPLED_NS,
        publish_ns = PUMA_STATE_V1_OFFSET_PUBLISH_NS,
        q = PUMA_STATE_V1_OFFSET_Q,
        qd = PUMA_STATE_V1_OFFSET_QD,
        x = PUMA_STATE_V1_OFFSET_X,
        xd = PUMA_STATE_V1_OFFSET_XD,
        q_true = PUMA_STATE_V1_OFFSET_Q_TRUE,
        motor_current_a = PUMA_STATE_V1_OFFSET_MOTOR_CURRENT_A,
        motor_voltage_v = PUMA_STATE_V1_OFFSET_MOTOR_VOLTAGE_V,
        joint_torque_nm = PUMA_STATE_V1_OFFSET_JOINT_TORQUE_NM,
        applied_effort = PUMA_STATE_V1_OFFSET_APPLIED_EFFORT,
        command_seq = PUMA_STATE_V1_OFFSET_COMMAND_SEQ,
        command_applied_ns = PUMA_STATE_V1_OFFSET_COMMAND_APPLIED_NS,
        command_state_sampled_ns = PUMA_STATE_V1_OFFSET_COMMAND_STATE_SAMPLED_NS,
        stale_command_ticks = PUMA_STATE_V1_OFFSET_STALE_COMMAND_TICKS,
        rejected_commands = PUMA_STATE_V1_OFFSET_REJECTED_COMMANDS,
        faults = PUMA_STATE_V1_OFFSET_FAULTS,
        saturated_joints = PUMA_STATE_V1_OFFSET_SATURATED_JOINTS,
    );
    assert!(
        size_of::<puma_command_v1>() == PUMA_COMMAND_V1_SIZE
            && size_of::<CommandV1>() == PUMA_COMMAND_V1_SIZE
    );
    assert!(
        align_of::<puma_command_v1>() == PUMA_COMMAND_V1_ALIGN
            && align_of::<CommandV1>() == PUMA_COMMAND_V1_ALIGN
    );
    same_offset!(
        puma_command_v1,
        CommandV1,
        seq = 0,
        state_seq = PUMA_COMMAND_V1_OFFSET_STATE_SEQ,
        state_sampled_ns = PUMA_COMMAND_V1_OFFSET_STATE_SAMPLED_NS,
        state_publish_ns = PUMA_COMMAND_V1_OFFSET_STATE_PUBLISH_NS,
        publish_ns = PUMA_COMMAND_V1_OFFSET_PUBLISH_NS,
        effort = PUMA_COMMAND_V1_OFFSET_EFFORT,
        kind = PUMA_COMMAND_V1_OFFSET_KIND,
        mode = PUMA_COMMAND_V1_OFFSET_MODE,
        flags = PUMA_COMMAND_V1_OFFSET_FLAGS,
        reserved = PUMA_COMMAND_V1_OFFSET_RESERVED,
    );
    // The fault bits are the wire's.
    use wire::payload::faults as f;
    assert!(PUMA_FAULT_COMMAND_LOST == f::COMMAND_LOST && PUMA_FAULT_COMMAND_REJECTED == f::COMMAND_REJECTED);
    assert!(PUMA_FAULT_SATURATED == f::SATURATED && PUMA_FAULT_END_STOP == f::END_STOP);
    assert!(
        PUMA_FAULT_BRAKED == f::BRAKED
            && PUMA_FAULT_DIVERGED == f::DIVERGED
            && PUMA_FAULT_SHUTDOWN == f::SHUTDOWN
            && PUMA_FAULT_LATE_COMMAND == f::LATE_COMMAND
    );
    assert!(PUMA_FAULT_PLANT_LOST == f::PLANT_LOST && PUMA_FAULT_STATE_REJECTED == f::STATE_REJECTED);
    assert!(PUMA_FAULT_OUTPUT_HELD == f::OUTPUT_HELD && PUMA_FAULT_LATE == f::LATE);
    assert!(PUMA_FAULT_ESTOP == f::ESTOP && PUMA_FAULT_LIMIT == f::LIMIT);
    assert!(
        PUMA_FAULT_POSITION_LIMIT_JOINTS == f::POSITION_LIMIT_JOINTS
            && PUMA_FAULT_SPEED_LIMIT_JOINTS == f::SPEED_LIMIT_JOINTS
    );
    assert!(PUMA_EFFORT_VOLTAGE == wire::EffortKindWire::Voltage as u32);
    assert!(PUMA_EFFORT_TORQUE == wire::EffortKindWire::Torque as u32);
    assert!(
        PUMA_MODE_RUN == wire::CommandMode::Run as u32 && PUMA_MODE_HOLD == wire::CommandMode::Hold as u32
    );
};

/// What a wire call did.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum puma_status {
    /// Done (a sample sent, or taken).
    PUMA_STATUS_OK = 0,
    /// Nothing to take: no new sample, or no event before the timeout.
    PUMA_STATUS_EMPTY = 1,
    /// A pointer argument was null.
    PUMA_STATUS_NULL_POINTER = 2,
    /// The namespace is not a valid name (letters, digits, '_', '-').
    PUMA_STATUS_BAD_NAMESPACE = 3,
    /// The channel already has its publisher: another plant (or controller) runs on this namespace.
    PUMA_STATUS_PUBLISHER_TAKEN = 4,
    /// A service exists with another payload schema: a peer built from another contract version.
    PUMA_STATUS_INCOMPATIBLE = 5,
    /// The node, a service or a port could not be opened (`puma_last_error` says which and why).
    PUMA_STATUS_OPEN = 6,
    /// Sending failed.
    PUMA_STATUS_SEND = 7,
    /// Receiving failed.
    PUMA_STATUS_RECEIVE = 8,
    /// Notifying or waiting on an event failed.
    PUMA_STATUS_EVENT = 9,
    /// The call is not for this role (a plant cannot publish commands).
    PUMA_STATUS_WRONG_ROLE = 10,
    /// An enumeration argument had no such value.
    PUMA_STATUS_BAD_ENUM = 11,
    /// A bug: a Rust panic, caught at the boundary.
    PUMA_STATUS_PANIC = 12,
}
use puma_status::*;

/// The side a program takes on a namespace.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum puma_role {
    /// Publishes `<ns>/state`, takes `<ns>/command`; notifies `state_ready`, waits on `command_ready`.
    PUMA_ROLE_PLANT = 0,
    /// Publishes `<ns>/command`, takes `<ns>/state`; notifies `command_ready`, waits on `state_ready`.
    PUMA_ROLE_CONTROLLER = 1,
}

type Pub<T> = iceoryx2::port::publisher::Publisher<Ipc, T, ()>;
type Sub<T> = iceoryx2::port::subscriber::Subscriber<Ipc, T, ()>;

enum Ports {
    Plant { states: Pub<StateV1>, commands: Sub<CommandV1>, estops: Sub<EstopV1>, acks: Pub<EstopAckV1> },
    Controller { commands: Pub<CommandV1>, states: Sub<StateV1> },
}

/// A namespace opened in a role (opaque).
pub struct puma_wire {
    ports: Ports,
    notifier: iceoryx2::port::notifier::Notifier<Ipc>,
    listener: iceoryx2::port::listener::Listener<Ipc>,
    // Dropped last: the node holds the services.
    _channels: Channels,
}

/// Sends one sample; allocation-free, its failure too (`failed`, a static message).
fn send<T: std::fmt::Debug + Copy + iceoryx2::prelude::ZeroCopySend>(
    publisher: &Pub<T>,
    value: T,
    failed: &'static CStr,
) -> puma_status {
    match publisher.send_copy(value) {
        Ok(_) => PUMA_STATUS_OK,
        Err(_) => fail_static(PUMA_STATUS_SEND, failed),
    }
}

/// Takes the oldest sample not yet taken into `out`, converted to its C mirror.
fn take<T: std::fmt::Debug + Copy + iceoryx2::prelude::ZeroCopySend, C>(
    subscriber: &Sub<T>,
    out: &mut C,
    mirror: impl Fn(T) -> C,
    failed: &'static CStr,
) -> puma_status {
    match subscriber.receive() {
        Ok(Some(sample)) => {
            *out = mirror(*sample);
            PUMA_STATUS_OK
        }
        Ok(None) => PUMA_STATUS_EMPTY,
        Err(_) => fail_static(PUMA_STATUS_RECEIVE, failed),
    }
}

fn wire_status(e: &WireError) -> puma_status {
    match e {
        WireError::BadNamespace(_) => PUMA_STATUS_BAD_NAMESPACE,
        WireError::PublisherTaken { .. } => PUMA_STATUS_PUBLISHER_TAKEN,
        WireError::Incompatible { .. } => PUMA_STATUS_INCOMPATIBLE,
        _ => PUMA_STATUS_OPEN,
    }
}

fn open(ns: &str, role: puma_role) -> Result<puma_wire, WireError> {
    let (channels, ports) = match role {
        puma_role::PUMA_ROLE_PLANT => {
            let c = Channels::open(ns, Role::Plant)?;
            let ports = Ports::Plant {
                states: c.state_publisher()?,
                commands: c.command_subscriber(16)?,
                estops: c.estop_subscriber(wire::channels::ESTOP_BUFFER)?,
                acks: c.estop_ack_publisher()?,
            };
            (c, ports)
        }
        puma_role::PUMA_ROLE_CONTROLLER => {
            let c = Channels::open(ns, Role::Controller)?;
            let ports =
                Ports::Controller { commands: c.command_publisher()?, states: c.state_subscriber(8)? };
            (c, ports)
        }
    };
    let (notifier, listener) = match role {
        puma_role::PUMA_ROLE_PLANT => (channels.state_ready_notifier()?, channels.command_ready_listener()?),
        puma_role::PUMA_ROLE_CONTROLLER => {
            (channels.command_ready_notifier()?, channels.state_ready_listener()?)
        }
    };
    Ok(puma_wire { ports, notifier, listener, _channels: channels })
}

/// The message of the last error on this thread (the same store as `afc_last_error`).
///
/// In the `wire` build only (`AFC_FEATURE_WIRE`).
#[unsafe(no_mangle)]
pub extern "C" fn puma_last_error() -> *const c_char {
    crate::afc_last_error()
}

/// The name of a status, e.g. "PUMA_STATUS_PUBLISHER_TAKEN" (a static string).
///
/// In the `wire` build only (`AFC_FEATURE_WIRE`).
#[unsafe(no_mangle)]
pub extern "C" fn puma_status_name(status: u32) -> *const c_char {
    let names: [&'static std::ffi::CStr; 13] = [
        c"PUMA_STATUS_OK",
        c"PUMA_STATUS_EMPTY",
        c"PUMA_STATUS_NULL_POINTER",
        c"PUMA_STATUS_BAD_NAMESPACE",
        c"PUMA_STATUS_PUBLISHER_TAKEN",
        c"PUMA_STATUS_INCOMPATIBLE",
        c"PUMA_STATUS_OPEN",
        c"PUMA_STATUS_SEND",
        c"PUMA_STATUS_RECEIVE",
        c"PUMA_STATUS_EVENT",
        c"PUMA_STATUS_WRONG_ROLE",
        c"PUMA_STATUS_BAD_ENUM",
        c"PUMA_STATUS_PANIC",
    ];
    names.get(status as usize).copied().unwrap_or(c"(not a puma_status)").as_ptr()
}

/// Opens namespace `ns` as the plant or the controller: cleans the dead nodes of the namespace
/// first, then creates the ports. A second plant (or controller) on the same namespace is
/// refused with `PUMA_STATUS_PUBLISHER_TAKEN`. On success `*out` is a handle for
/// `puma_wire_close`; nothing allocates after this call.
///
/// In the `wire` build only (`AFC_FEATURE_WIRE`).
///
/// # Safety
/// `ns` is null or a NUL-terminated string; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn puma_wire_open(
    ns: *const c_char,
    role: u32,
    out: *mut *mut puma_wire,
) -> puma_status {
    let result = catch_unwind(AssertUnwindSafe(|| {
        if ns.is_null() || out.is_null() {
            return fail_with(PUMA_STATUS_NULL_POINTER, "puma_wire_open: a null pointer");
        }
        // SAFETY: non-null and NUL-terminated by the caller's contract.
        let Ok(ns) = (unsafe { std::ffi::CStr::from_ptr(ns) }).to_str() else {
            return fail_with(PUMA_STATUS_BAD_NAMESPACE, "puma_wire_open: the namespace is not UTF-8");
        };
        let role = match role {
            0 => puma_role::PUMA_ROLE_PLANT,
            1 => puma_role::PUMA_ROLE_CONTROLLER,
            _ => {
                return fail_with(
                    PUMA_STATUS_BAD_ENUM,
                    format!("puma_wire_open: role = {role}: not a puma_role"),
                );
            }
        };
        match open(ns, role) {
            Ok(w) => {
                // SAFETY: checked non-null.
                unsafe { *out = Box::into_raw(Box::new(w)) };
                PUMA_STATUS_OK
            }
            Err(e) => fail_with(wire_status(&e), e),
        }
    }));
    result.unwrap_or_else(|_| fail_with(PUMA_STATUS_PANIC, "a bug: a panic inside puma_wire_open"))
}

/// Closes the namespace: the ports and the node go; the other side sees this one gone.
///
/// In the `wire` build only (`AFC_FEATURE_WIRE`).
///
/// # Safety
/// `wire` is null or a handle from `puma_wire_open`, not used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn puma_wire_close(wire: *mut puma_wire) {
    // SAFETY: null or a handle from Box::into_raw, by the caller's contract.
    unsafe { free_handle(wire) }
}

/// Plant: publishes a state; `publish_ns` is stamped with CLOCK_MONOTONIC as it goes out.
/// Allocation-free.
///
/// In the `wire` build only (`AFC_FEATURE_WIRE`).
///
/// # Safety
/// `wire` is null or a live handle; `state` is null or points to a `puma_state_v1`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn puma_publish_state(
    wire: *mut puma_wire,
    state: *const puma_state_v1,
) -> puma_status {
    // SAFETY: the caller's contract.
    let (Some(w), Some(state)) = (unsafe { (wire.as_mut(), state.as_ref()) }) else {
        return fail_static(PUMA_STATUS_NULL_POINTER, c"puma_publish_state: a null pointer");
    };
    let Ports::Plant { states, .. } = &w.ports else {
        return fail_static(
            PUMA_STATUS_WRONG_ROLE,
            c"puma_publish_state: this wire was opened for the other role",
        );
    };
    // SAFETY: the same layout, checked at compile time above.
    let mut s: StateV1 = unsafe { std::mem::transmute::<puma_state_v1, StateV1>(*state) };
    s.publish_ns = realtime::monotonic_ns();
    send(states, s, c"puma_publish_state: iceoryx2 could not send the state")
}

/// Plant: takes the oldest command not yet taken into `*out`; `PUMA_STATUS_EMPTY` when there is
/// none. Call it until empty to drain, and keep the newest you accept. Allocation-free.
///
/// In the `wire` build only (`AFC_FEATURE_WIRE`).
///
/// # Safety
/// `wire` is null or a live handle; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn puma_receive_command(
    wire: *mut puma_wire,
    out: *mut puma_command_v1,
) -> puma_status {
    // SAFETY: the caller's contract.
    let (Some(w), Some(out)) = (unsafe { (wire.as_mut(), out.as_mut()) }) else {
        return fail_static(PUMA_STATUS_NULL_POINTER, c"puma_receive_command: a null pointer");
    };
    let Ports::Plant { commands, .. } = &w.ports else {
        return fail_static(
            PUMA_STATUS_WRONG_ROLE,
            c"puma_receive_command: this wire was opened for the other role",
        );
    };
    // SAFETY: the same layout, checked at compile time above.
    take(
        commands,
        out,
        |c| unsafe { std::mem::transmute::<CommandV1, puma_command_v1>(c) },
        c"puma_receive_command: iceoryx2 could not receive a command",
    )
}

/// Plant: takes the oldest e-stop request not yet taken into `*out`; `PUMA_STATUS_EMPTY` when
/// there is none. A drive takes them at every latch, before the commands, whatever the
/// controller does; hands each to its drive logic (`afc_drive_offer_estop`) and answers it
/// with [`puma_answer_estop`]. Allocation-free; the first request of a new sender maps that
/// sender's memory in this call (a few hundred microseconds, once per sender).
///
/// In the `wire` build only (`AFC_FEATURE_WIRE`).
///
/// # Safety
/// `wire` is null or a live handle; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn puma_receive_estop(wire: *mut puma_wire, out: *mut puma_estop_v1) -> puma_status {
    // SAFETY: the caller's contract.
    let (Some(w), Some(out)) = (unsafe { (wire.as_mut(), out.as_mut()) }) else {
        return fail_static(PUMA_STATUS_NULL_POINTER, c"puma_receive_estop: a null pointer");
    };
    let Ports::Plant { estops, .. } = &w.ports else {
        return fail_static(
            PUMA_STATUS_WRONG_ROLE,
            c"puma_receive_estop: this wire was opened for the other role",
        );
    };
    // SAFETY: the same layout, checked at compile time above.
    take(
        estops,
        out,
        |e| unsafe { std::mem::transmute::<EstopV1, puma_estop_v1>(e) },
        c"puma_receive_estop: iceoryx2 could not receive an e-stop request",
    )
}

/// Plant: answers an e-stop request on `<ns>/estop_ack` (the sender, `puma-estop`, waits for
/// it). Allocation-free.
///
/// In the `wire` build only (`AFC_FEATURE_WIRE`).
///
/// # Safety
/// `wire` is null or a live handle; `ack` is null or points to a `puma_estop_ack_v1`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn puma_answer_estop(
    wire: *mut puma_wire,
    ack: *const puma_estop_ack_v1,
) -> puma_status {
    // SAFETY: the caller's contract.
    let (Some(w), Some(ack)) = (unsafe { (wire.as_mut(), ack.as_ref()) }) else {
        return fail_static(PUMA_STATUS_NULL_POINTER, c"puma_answer_estop: a null pointer");
    };
    let Ports::Plant { acks, .. } = &w.ports else {
        return fail_static(
            PUMA_STATUS_WRONG_ROLE,
            c"puma_answer_estop: this wire was opened for the other role",
        );
    };
    // SAFETY: the same layout, checked at compile time above.
    let a = unsafe { std::mem::transmute::<puma_estop_ack_v1, EstopAckV1>(*ack) };
    send(acks, a, c"puma_answer_estop: iceoryx2 could not send the answer")
}

/// Controller: publishes a command; `publish_ns` is stamped as it goes out. Allocation-free.
///
/// In the `wire` build only (`AFC_FEATURE_WIRE`).
///
/// # Safety
/// `wire` is null or a live handle; `command` is null or points to a `puma_command_v1`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn puma_publish_command(
    wire: *mut puma_wire,
    command: *const puma_command_v1,
) -> puma_status {
    // SAFETY: the caller's contract.
    let (Some(w), Some(command)) = (unsafe { (wire.as_mut(), command.as_ref()) }) else {
        return fail_static(PUMA_STATUS_NULL_POINTER, c"puma_publish_command: a null pointer");
    };
    let Ports::Controller { commands, .. } = &w.ports else {
        return fail_static(
            PUMA_STATUS_WRONG_ROLE,
            c"puma_publish_command: this wire was opened for the other role",
        );
    };
    // SAFETY: the same layout, checked at compile time above.
    let mut c: CommandV1 = unsafe { std::mem::transmute::<puma_command_v1, CommandV1>(*command) };
    c.publish_ns = realtime::monotonic_ns();
    send(commands, c, c"puma_publish_command: iceoryx2 could not send the command")
}

/// Controller: takes the oldest state not yet taken; `PUMA_STATUS_EMPTY` when there is none.
///
/// In the `wire` build only (`AFC_FEATURE_WIRE`).
///
/// # Safety
/// `wire` is null or a live handle; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn puma_receive_state(wire: *mut puma_wire, out: *mut puma_state_v1) -> puma_status {
    // SAFETY: the caller's contract.
    let (Some(w), Some(out)) = (unsafe { (wire.as_mut(), out.as_mut()) }) else {
        return fail_static(PUMA_STATUS_NULL_POINTER, c"puma_receive_state: a null pointer");
    };
    let Ports::Controller { states, .. } = &w.ports else {
        return fail_static(
            PUMA_STATUS_WRONG_ROLE,
            c"puma_receive_state: this wire was opened for the other role",
        );
    };
    // SAFETY: the same layout, checked at compile time above.
    take(
        states,
        out,
        |s| unsafe { std::mem::transmute::<StateV1, puma_state_v1>(s) },
        c"puma_receive_state: iceoryx2 could not receive a state",
    )
}

/// Tells the other side a sample is out (the plant notifies `state_ready` after each state, for
/// a controller that wakes on it; the controller `command_ready`, for lockstep).
///
/// In the `wire` build only (`AFC_FEATURE_WIRE`).
///
/// # Safety
/// `wire` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn puma_notify(wire: *mut puma_wire) -> puma_status {
    // SAFETY: the caller's contract.
    let Some(w) = (unsafe { wire.as_mut() }) else {
        return fail_static(PUMA_STATUS_NULL_POINTER, c"puma_notify: wire is null");
    };
    match w.notifier.notify() {
        Ok(_) => PUMA_STATUS_OK,
        Err(_) => fail_static(PUMA_STATUS_EVENT, c"puma_notify: iceoryx2 could not notify"),
    }
}

/// Sleeps until the other side notifies, or `timeout_ns` passes (`PUMA_STATUS_EMPTY`); 0 only
/// looks. The plant waits on `command_ready`, the controller on `state_ready` (a real-time
/// controller may wake on the state this way, bounded by its deadline). It does not allocate:
/// it polls the listener's descriptor (`ppoll`), then takes the notification without blocking.
///
/// In the `wire` build only (`AFC_FEATURE_WIRE`).
///
/// # Safety
/// `wire` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn puma_wait(wire: *mut puma_wire, timeout_ns: u64) -> puma_status {
    use iceoryx2::prelude::FileDescriptorBased;
    // SAFETY: the caller's contract.
    let Some(w) = (unsafe { wire.as_mut() }) else {
        return fail_static(PUMA_STATUS_NULL_POINTER, c"puma_wait: wire is null");
    };
    let deadline_ns = realtime::monotonic_ns().saturating_add(timeout_ns);
    loop {
        match w.listener.try_wait_one() {
            Ok(Some(_)) => return PUMA_STATUS_OK,
            Ok(None) => {}
            Err(_) => {
                return fail_static(
                    PUMA_STATUS_EVENT,
                    c"puma_wait: iceoryx2 could not take the notification",
                );
            }
        }
        // SAFETY: the descriptor is only polled; it lives as long as the listener.
        let fd = unsafe { w.listener.file_descriptor().native_handle() };
        if realtime::monotonic_ns() >= deadline_ns || !realtime::clock::sleep_until_readable(fd, deadline_ns)
        {
            // One last look: a notification that came with the timeout.
            return match w.listener.try_wait_one() {
                Ok(Some(_)) => PUMA_STATUS_OK,
                Ok(None) => PUMA_STATUS_EMPTY,
                Err(_) => {
                    fail_static(PUMA_STATUS_EVENT, c"puma_wait: iceoryx2 could not take the notification")
                }
            };
        }
    }
}
