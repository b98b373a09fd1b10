//! The drive link's ABI (`plant::drive`): for a drive written in C, the logic `puma-plant` runs
//! between the wire and the drives: command acceptance, lateness, the grace window, the brake,
//! the e-stop's latch and re-arming, and the joint limits. No clock, no I/O, no allocation:
//! the host offers what it received and asks at each latch what the drives do.
//!
//! The flag bits it reports are the wire's (`PUMA_FAULT_COMMAND_LOST`, `PUMA_FAULT_ESTOP`,
//! `PUMA_FAULT_LIMIT` and its joint masks, ...), which a test keeps equal.

use crate::plant::afc_plant;
use crate::{PUMA_EFFORT_TORQUE, PUMA_EFFORT_VOLTAGE, afc_status, fail, fail_static, free_handle, guarded};
use afc_status::*;
use plant::EffortKind;
use plant::drive::{CommandMode, DriveCommand, DriveLink, DriveSettings, EstopRequest, LimitTrips};

/// `afc_drive_offer_estop`: drives off, brakes on, latched (the wire's `EstopAction::Engage`).
pub const AFC_ESTOP_ENGAGE: u32 = 1;
/// `afc_drive_offer_estop`: unlatch the e-stop and reset tripped limits; the drives re-arm on
/// the first command answering a state published after it.
pub const AFC_ESTOP_RELEASE: u32 = 2;

/// A command as the drive received it (the fields of `puma_command_v1` the drive reads).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct afc_drive_command {
    /// The controller's sequence number.
    pub seq: u64,
    /// The state it answers (`UINT64_MAX`: none).
    pub state_seq: u64,
    /// When that state was sampled (ns).
    pub state_sampled_ns: u64,
    /// Effort per joint (joint sense, V or N m).
    pub effort: [f64; 3],
    /// `PUMA_EFFORT_VOLTAGE` or `PUMA_EFFORT_TORQUE`; another value is rejected.
    pub kind: u32,
    /// `AFC_MODE_RUN` or `AFC_MODE_HOLD` (the values of `PUMA_MODE_*`); another value is
    /// rejected.
    pub mode: u32,
}

/// What the drives do over the coming period.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct afc_drive_output {
    /// The effort to apply (zero when braked).
    pub effort: [f64; 3],
    /// Non-zero: brakes on, every joint.
    pub brake: u32,
    /// Padding, always 0.
    pub reserved: u32,
}

/// The drive link's counters (`plant::drive::DriveCounters`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct afc_drive_counters {
    /// Latches without a fresh command (not counting the first).
    pub stale_command_ticks: u64,
    /// Commands rejected.
    pub rejected_commands: u64,
    /// Periods braked for lack of commands.
    pub command_lost_ticks: u64,
    /// Times the grace window ran out.
    pub command_lost_events: u64,
    /// Commands that arrived after the latch of the state they answer.
    pub late_commands: u64,
    /// The longest run of periods without a fresh command while one was in force.
    pub longest_command_gap: u64,
    /// E-stop engagements.
    pub estop_engagements: u64,
    /// E-stop releases.
    pub estop_releases: u64,
    /// Periods run with the e-stop engaged.
    pub estop_ticks: u64,
    /// Limit trips.
    pub limit_trips: u64,
    /// Periods run with a limit tripped.
    pub limit_ticks: u64,
}

/// The drive link (opaque).
pub struct afc_drive {
    link: DriveLink,
}

/// A drive link for the drives of `plant` (their unit, their limits, and the joint limits of
/// its scenario, `[plant.limits]`): braked until the first command. The brakes go on once
/// `grace_periods` periods in a row have passed without a fresh command (at least 1; 30 at
/// 1 kHz in the trio). `*out` is a handle to free with [`afc_drive_free`].
///
/// In the `emulator` build only (`AFC_FEATURE_EMULATOR`).
///
/// # Safety
/// `plant` is null or a live handle; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_drive_new(
    plant: *const afc_plant,
    grace_periods: u64,
    out: *mut *mut afc_drive,
) -> afc_status {
    guarded(|| {
        // SAFETY: the caller's contract.
        let Some(p) = (unsafe { plant.as_ref() }) else {
            return fail(AFC_STATUS_NULL_POINTER, "afc_drive_new: plant is null");
        };
        if out.is_null() {
            return fail(AFC_STATUS_NULL_POINTER, "afc_drive_new: out is null");
        }
        if grace_periods == 0 {
            return fail(AFC_STATUS_CONFIG, "afc_drive_new: grace_periods = 0, expected at least 1");
        }
        let plant = p.plant();
        let link = DriveLink::new(DriveSettings {
            kind: plant.effort_kinds()[0],
            limits: plant.actuators().map(|a| a.limit()),
            joint_limits: plant.config().enforced_limits(),
            grace_periods,
        });
        // SAFETY: checked non-null.
        unsafe { *out = Box::into_raw(Box::new(afc_drive { link })) };
        AFC_STATUS_OK
    })
}

/// Frees a drive link (null is ignored).
///
/// In the `emulator` build only (`AFC_FEATURE_EMULATOR`).
///
/// # Safety
/// `drive` is null or a handle from this library, not used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_drive_free(drive: *mut afc_drive) {
    // SAFETY: null or a handle from Box::into_raw, by the caller's contract.
    unsafe { free_handle(drive) }
}

/// Offers a received command; call it for every command received since the last latch.
/// `due` is the state whose latch this is (`UINT64_MAX`: none, as in lockstep): a command
/// answering an older one missed its own latch and is counted late. `*accepted` is 1 if it
/// became the command in force, 0 if it was rejected (another unit, an unknown mode, not
/// finite, or beyond 1000 times the drive's limit: counted and flagged, not an error).
/// Allocation-free.
///
/// In the `emulator` build only (`AFC_FEATURE_EMULATOR`).
///
/// # Safety
/// `drive` is null or a live handle; `command` is null or points to an `afc_drive_command`;
/// `accepted` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_drive_offer_command(
    drive: *mut afc_drive,
    command: *const afc_drive_command,
    due: u64,
    accepted: *mut u32,
) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(d), Some(c), Some(accepted)) =
        (unsafe { (drive.as_mut(), command.as_ref(), accepted.as_mut()) })
    else {
        return fail_static(
            AFC_STATUS_NULL_POINTER,
            c"afc_drive_offer_command: a null pointer (drive, command or accepted)",
        );
    };
    let command = DriveCommand {
        seq: c.seq,
        state_seq: c.state_seq,
        state_sampled_ns: c.state_sampled_ns,
        effort: c.effort,
        kind: match c.kind {
            PUMA_EFFORT_VOLTAGE => Some(EffortKind::Voltage),
            PUMA_EFFORT_TORQUE => Some(EffortKind::Torque),
            _ => None,
        },
        mode: match c.mode {
            0 => Some(CommandMode::Run),
            1 => Some(CommandMode::Hold),
            _ => None,
        },
    };
    *accepted = u32::from(d.link.offer_command(&command, (due != u64::MAX).then_some(due)));
    AFC_STATUS_OK
}

/// Offers an e-stop request (`AFC_ESTOP_ENGAGE` or `AFC_ESTOP_RELEASE`; another value is
/// `AFC_STATUS_BAD_ENUM` and changes nothing). It acts from the next latch. `next_seq` is the
/// sequence number of the next state the host will publish: after a release, a command must
/// answer it or a later one to re-arm. A release also resets tripped limits. `*engaged`
/// receives whether the e-stop is engaged after it (null: not wanted). Allocation-free.
///
/// In the `emulator` build only (`AFC_FEATURE_EMULATOR`).
///
/// # Safety
/// `drive` is null or a live handle; `engaged` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_drive_offer_estop(
    drive: *mut afc_drive,
    action: u32,
    next_seq: u64,
    engaged: *mut u32,
) -> afc_status {
    // SAFETY: the caller's contract.
    let Some(d) = (unsafe { drive.as_mut() }) else {
        return fail_static(AFC_STATUS_NULL_POINTER, c"afc_drive_offer_estop: drive is null");
    };
    let request = match action {
        AFC_ESTOP_ENGAGE => EstopRequest::Engage,
        AFC_ESTOP_RELEASE => EstopRequest::Release,
        _ => {
            return fail_static(
                AFC_STATUS_BAD_ENUM,
                c"afc_drive_offer_estop: action is neither AFC_ESTOP_ENGAGE nor AFC_ESTOP_RELEASE",
            );
        }
    };
    let outcome = d.link.offer_estop(request, next_seq);
    // SAFETY: null or writable, by the caller's contract.
    if let Some(e) = unsafe { engaged.as_mut() } {
        *e = u32::from(outcome.engaged);
    }
    AFC_STATUS_OK
}

/// Shows the link a state the drive measured (joint angles and speeds, as its encoders report
/// them); call it for every state, before the latch that follows it. A joint beyond its soft
/// limit moving out, or faster than its speed limit, trips the limit: braked from that latch
/// on, latched until a release. `*tripped` receives the limits this state trips, as flag bits
/// (`PUMA_FAULT_LIMIT` and the joint masks; 0: none; null: not wanted). Allocation-free.
///
/// In the `emulator` build only (`AFC_FEATURE_EMULATOR`).
///
/// # Safety
/// `drive` is null or a live handle; `q` and `qd` are null or point to 3 doubles each;
/// `tripped` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_drive_observe(
    drive: *mut afc_drive,
    q: *const f64,
    qd: *const f64,
    tripped: *mut u32,
) -> afc_status {
    // SAFETY: the caller's contract.
    let Some(d) = (unsafe { drive.as_mut() }) else {
        return fail_static(AFC_STATUS_NULL_POINTER, c"afc_drive_observe: drive is null");
    };
    if q.is_null() || qd.is_null() {
        return fail_static(AFC_STATUS_NULL_POINTER, c"afc_drive_observe: a null pointer (q or qd)");
    }
    // SAFETY: non-null, 3 doubles each by the caller's contract.
    let (q, qd) = unsafe { (*q.cast::<[f64; 3]>(), *qd.cast::<[f64; 3]>()) };
    let trips = d.link.observe(q, qd);
    // SAFETY: null or writable, by the caller's contract.
    if let Some(t) = unsafe { tripped.as_mut() } {
        *t = trips.flags();
    }
    AFC_STATUS_OK
}

/// The latch: what the drives do over the coming period, from the commands, requests and
/// states offered since the last one. `published` is how many states the host has published
/// so far. Allocation-free.
///
/// In the `emulator` build only (`AFC_FEATURE_EMULATOR`).
///
/// # Safety
/// `drive` is null or a live handle; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_drive_latch(
    drive: *mut afc_drive,
    published: u64,
    out: *mut afc_drive_output,
) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(d), Some(out)) = (unsafe { (drive.as_mut(), out.as_mut()) }) else {
        return fail_static(AFC_STATUS_NULL_POINTER, c"afc_drive_latch: a null pointer (drive or out)");
    };
    let drive = d.link.latch(published);
    *out = afc_drive_output { effort: drive.effort, brake: u32::from(drive.brake), reserved: 0 };
    AFC_STATUS_OK
}

/// Lockstep: `*answered` is 1 if the command in force answers state `seq` (the last one
/// published): a lockstep drive latches and advances only then. Allocation-free.
///
/// In the `emulator` build only (`AFC_FEATURE_EMULATOR`).
///
/// # Safety
/// `drive` is null or a live handle; `answered` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_drive_answers(
    drive: *const afc_drive,
    seq: u64,
    answered: *mut u32,
) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(d), Some(answered)) = (unsafe { (drive.as_ref(), answered.as_mut()) }) else {
        return fail_static(
            AFC_STATUS_NULL_POINTER,
            c"afc_drive_answers: a null pointer (drive or answered)",
        );
    };
    *answered = u32::from(d.link.answers(seq));
    AFC_STATUS_OK
}

/// The drive's bits for the state to publish (`PUMA_FAULT_*`): the standing ones (e-stop,
/// limits and their joints, command lost) and the events since the last call (a rejected or
/// a late command), which are then cleared. The host adds its own (braked, saturated, end
/// stop, diverged). Allocation-free.
///
/// In the `emulator` build only (`AFC_FEATURE_EMULATOR`).
///
/// # Safety
/// `drive` is null or a live handle; `flags` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_drive_take_flags(drive: *mut afc_drive, flags: *mut u32) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(d), Some(flags)) = (unsafe { (drive.as_mut(), flags.as_mut()) }) else {
        return fail_static(
            AFC_STATUS_NULL_POINTER,
            c"afc_drive_take_flags: a null pointer (drive or flags)",
        );
    };
    *flags = d.link.take_flags();
    AFC_STATUS_OK
}

/// Starts engaged or not, and with the limits tripped that `limit_flags` carries (flag bits
/// as `afc_drive_take_flags` reports them), as a previous run of the drive left them (its
/// checkpoint): a drive that cannot tell should start engaged.
///
/// In the `emulator` build only (`AFC_FEATURE_EMULATOR`).
///
/// # Safety
/// `drive` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_drive_restore(
    drive: *mut afc_drive,
    estop: u32,
    limit_flags: u32,
) -> afc_status {
    // SAFETY: the caller's contract.
    let Some(d) = (unsafe { drive.as_mut() }) else {
        return fail_static(AFC_STATUS_NULL_POINTER, c"afc_drive_restore: drive is null");
    };
    d.link.restore_estop(estop != 0);
    d.link.restore_limit_trips(LimitTrips::from_flags(limit_flags));
    AFC_STATUS_OK
}

/// The counters so far.
///
/// In the `emulator` build only (`AFC_FEATURE_EMULATOR`).
///
/// # Safety
/// `drive` is null or a live handle; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_drive_get_counters(
    drive: *const afc_drive,
    out: *mut afc_drive_counters,
) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(d), Some(out)) = (unsafe { (drive.as_ref(), out.as_mut()) }) else {
        return fail_static(
            AFC_STATUS_NULL_POINTER,
            c"afc_drive_get_counters: a null pointer (drive or out)",
        );
    };
    let c = d.link.counters();
    *out = afc_drive_counters {
        stale_command_ticks: c.stale_command_ticks,
        rejected_commands: c.rejected_commands,
        command_lost_ticks: c.command_lost_ticks,
        command_lost_events: c.command_lost_events,
        late_commands: c.late_commands,
        longest_command_gap: c.longest_command_gap,
        estop_engagements: c.estop_engagements,
        estop_releases: c.estop_releases,
        estop_ticks: c.estop_ticks,
        limit_trips: c.limit_trips,
        limit_ticks: c.limit_ticks,
    };
    AFC_STATUS_OK
}
