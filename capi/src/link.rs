//! The link logic's ABI (`afc::link`): for a C host that receives plant samples itself, the
//! acquisition, staleness, loss and re-acquisition the trio's controller node runs.

use crate::{afc_controller, afc_reference_point, afc_status, fail, fail_static, free_handle, guarded};
use afc_core::link::{Cycle, Event, Link, LinkSettings, Mode, Offer, PlantSample, Timing};
use afc_core::{RefPoint, Vector3};
use afc_status::*;
use std::panic::{AssertUnwindSafe, catch_unwind};

/// A plant sample as a host received it, for the link.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct afc_link_sample {
    /// Sequence number within the plant's run.
    pub seq: u64,
    /// The plant's tick epoch (ns); a new one is a restarted plant.
    pub tick_epoch_ns: u64,
    /// The plant's tick period (ns).
    pub period_ns: u64,
    /// When sampled (ns).
    pub sampled_ns: u64,
    /// When published (ns).
    pub publish_ns: u64,
    /// Plant time (s).
    pub time_s: f64,
    /// Joint angles (rad).
    pub q: [f64; 3],
    /// Joint speeds (rad/s).
    pub qd: [f64; 3],
    /// Wrist-centre position (m).
    pub x: [f64; 3],
    /// Wrist-centre velocity (m/s).
    pub xd: [f64; 3],
    /// Non-zero: the plant is braked or without commands.
    pub not_following: u32,
    /// Non-zero: the plant is shutting down.
    pub shutting_down: u32,
}

/// What [`afc_link_offer`] did with a sample.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum afc_offer {
    /// Kept as the newest.
    AFC_OFFER_ACCEPTED = 0,
    /// Not finite or out of bounds: rejected and counted.
    AFC_OFFER_IMPLAUSIBLE = 1,
    /// Another tick period: rejected and counted.
    AFC_OFFER_WRONG_PERIOD = 2,
    /// Not newer than the last one used.
    AFC_OFFER_OLD = 3,
}

/// Run or hold.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum afc_mode {
    /// Apply the effort.
    AFC_MODE_RUN = 0,
    /// Hold (brake); the effort is zero.
    AFC_MODE_HOLD = 1,
}

/// What the link decided this cycle.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct afc_cycle {
    /// An [`afc_mode`].
    pub mode: u32,
    /// The effort to send.
    pub effort: [f64; 3],
    /// Non-zero: the command answers a fresh sample, `answered_seq`.
    pub answered: u32,
    /// The sample answered.
    pub answered_seq: u64,
    /// Plant time of the sample answered, or of the last one (s).
    pub time_s: f64,
    /// Link flags: `AFC_LINK_*` bits.
    pub link_flags: u32,
    /// The controller's `AFC_FLAG_*` bits, when it stepped.
    pub step_flags: u32,
    /// Non-zero: a plant was acquired this cycle (1: the first, 2: a restarted one).
    pub acquired: u32,
    /// Non-zero: the plant was declared lost this cycle.
    pub lost: u32,
}

/// No fresh sample for `lost_after_ns`: holding.
pub const AFC_LINK_PLANT_LOST: u32 = 1 << 8;
/// A sample was rejected since the last cycle.
pub const AFC_LINK_STATE_REJECTED: u32 = 1 << 9;
/// The controller held its effort.
pub const AFC_LINK_OUTPUT_HELD: u32 = 1 << 10;
/// The host woke a whole period or more late.
pub const AFC_LINK_LATE: u32 = 1 << 11;

/// The link logic (opaque).
pub struct afc_link {
    link: Link,
}

/// A link waiting for its first sample; `*out` is a handle to free with [`afc_link_free`].
/// The plant is lost after `lost_after_ns` without a fresh sample, measured on the times the
/// host gives [`afc_link_cycle`] (at least one period; 30 ms in the trio): a plant that stalls
/// for less rides on the last effort.
///
/// # Safety
/// `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_link_new(
    period_ns: u64,
    lost_after_ns: u64,
    out: *mut *mut afc_link,
) -> afc_status {
    guarded(|| {
        if out.is_null() {
            return fail(AFC_STATUS_NULL_POINTER, "afc_link_new: out is null");
        }
        if period_ns == 0 {
            return fail(AFC_STATUS_CONFIG, "afc_link_new: period_ns = 0, expected > 0");
        }
        let link = Link::new(LinkSettings { period_ns, lost_after_ns });
        // SAFETY: checked non-null.
        unsafe { *out = Box::into_raw(Box::new(afc_link { link })) };
        AFC_STATUS_OK
    })
}

/// Frees a link (null is ignored).
///
/// # Safety
/// `link` is null or a handle from this library, not used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_link_free(link: *mut afc_link) {
    // SAFETY: null or a handle from Box::into_raw, by the caller's contract.
    unsafe { free_handle(link) }
}

/// Offers a received sample; call it for every sample received since the last cycle. `*result`
/// receives what the link did with it (an [`afc_offer`]); a rejected sample is not an error,
/// it is counted and flagged at the next cycle. Allocation-free.
///
/// # Safety
/// `link` is null or a live handle; `sample` is null or points to an `afc_link_sample`;
/// `result` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_link_offer(
    link: *mut afc_link,
    sample: *const afc_link_sample,
    result: *mut afc_offer,
) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(l), Some(s), Some(result)) = (unsafe { (link.as_mut(), sample.as_ref(), result.as_mut()) })
    else {
        return fail_static(
            AFC_STATUS_NULL_POINTER,
            c"afc_link_offer: a null pointer (link, sample or result)",
        );
    };
    let sample = PlantSample {
        seq: s.seq,
        tick_epoch_ns: s.tick_epoch_ns,
        period_ns: s.period_ns,
        sampled_ns: s.sampled_ns,
        publish_ns: s.publish_ns,
        time_s: s.time_s,
        q: s.q,
        qd: s.qd,
        x: s.x,
        xd: s.xd,
        not_following: s.not_following != 0,
        shutting_down: s.shutting_down != 0,
    };
    *result = match l.link.offer(&sample) {
        Offer::Accepted => afc_offer::AFC_OFFER_ACCEPTED,
        Offer::Implausible => afc_offer::AFC_OFFER_IMPLAUSIBLE,
        Offer::WrongPeriod => afc_offer::AFC_OFFER_WRONG_PERIOD,
        Offer::Old => afc_offer::AFC_OFFER_OLD,
    };
    AFC_STATUS_OK
}

fn to_c_cycle(cycle: &Cycle) -> afc_cycle {
    afc_cycle {
        mode: match cycle.mode {
            Mode::Run => afc_mode::AFC_MODE_RUN as u32,
            Mode::Hold => afc_mode::AFC_MODE_HOLD as u32,
        },
        effort: cycle.effort,
        answered: u32::from(cycle.answered.is_some()),
        answered_seq: cycle.answered.map_or(u64::MAX, |a| a.seq),
        time_s: cycle.time_s,
        link_flags: cycle.flags,
        step_flags: cycle.output.map_or(0, |o| o.flags.0),
        acquired: match cycle.event {
            Some(Event::Acquired { reacquired, .. }) => 1 + u32::from(reacquired),
            _ => 0,
        },
        lost: u32::from(cycle.event == Some(Event::Lost)),
    }
}

/// One cycle of the link: steps the controller on the newest sample offered, with the
/// controller's scenario reference on the link's clock (plant time since where the arm stood
/// at the first sample, outside pauses), or holds. The controller must come
/// from a scenario (else `AFC_STATUS_NO_REFERENCE`; a host with its own reference calls
/// [`afc_link_cycle_at`]). Allocation-free.
///
/// # Safety
/// `link` and `controller` are null or live handles; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_link_cycle(
    link: *mut afc_link,
    controller: *mut afc_controller,
    deadline_ns: u64,
    wake_ns: u64,
    skipped: u64,
    out: *mut afc_cycle,
) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(l), Some(c), Some(out)) = (unsafe { (link.as_mut(), controller.as_mut(), out.as_mut()) })
    else {
        return fail_static(
            AFC_STATUS_NULL_POINTER,
            c"afc_link_cycle: a null pointer (link, controller or out)",
        );
    };
    let Some(reference) = c.reference else {
        return fail_static(
            AFC_STATUS_NO_REFERENCE,
            c"afc_link_cycle: this controller has no reference (made from an afc_config): use afc_link_cycle_at",
        );
    };
    let timing = Timing { deadline_ns, wake_ns, skipped };
    let Ok(cycle) = catch_unwind(AssertUnwindSafe(|| l.link.cycle(&mut c.controller, &reference, timing)))
    else {
        return fail_static(AFC_STATUS_PANIC, c"afc_link_cycle: a bug: a panic inside afc");
    };
    *out = to_c_cycle(&cycle);
    AFC_STATUS_OK
}

/// As [`afc_link_cycle`], with the host's own reference (joint angles for the joint law, the
/// wrist centre for the task-space laws), which is what a ros2_control controller has: any
/// controller, from an `afc_config` or a scenario. `reference` is the reference at the time of
/// the newest sample offered (its `time_s`), which the cycle steps on; it is not read when the
/// cycle holds. Allocation-free.
///
/// # Safety
/// `link` and `controller` are null or live handles; `reference` is null or points to an
/// `afc_reference_point`; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_link_cycle_at(
    link: *mut afc_link,
    controller: *mut afc_controller,
    reference: *const afc_reference_point,
    deadline_ns: u64,
    wake_ns: u64,
    skipped: u64,
    out: *mut afc_cycle,
) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(l), Some(c), Some(r), Some(out)) =
        (unsafe { (link.as_mut(), controller.as_mut(), reference.as_ref(), out.as_mut()) })
    else {
        return fail_static(
            AFC_STATUS_NULL_POINTER,
            c"afc_link_cycle_at: a null pointer (link, controller, reference or out)",
        );
    };
    let point = RefPoint { pos: Vector3::from(r.pos), vel: Vector3::from(r.vel), acc: Vector3::from(r.acc) };
    let timing = Timing { deadline_ns, wake_ns, skipped };
    let Ok(cycle) =
        catch_unwind(AssertUnwindSafe(|| l.link.cycle_with(&mut c.controller, |_| point, timing)))
    else {
        return fail_static(AFC_STATUS_PANIC, c"afc_link_cycle_at: a bug: a panic inside afc");
    };
    *out = to_c_cycle(&cycle);
    AFC_STATUS_OK
}

/// Records when the cycle's command went out (deadline misses are counted from it).
///
/// # Safety
/// `link` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_link_published(
    link: *mut afc_link,
    deadline_ns: u64,
    published_ns: u64,
) -> afc_status {
    // SAFETY: the caller's contract.
    match unsafe { link.as_mut() } {
        Some(l) => {
            l.link.published(deadline_ns, published_ns);
            AFC_STATUS_OK
        }
        None => fail_static(AFC_STATUS_NULL_POINTER, c"afc_link_published: link is null"),
    }
}
