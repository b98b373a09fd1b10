//! The drive link through the C ABI (`afc_drive_*`), as a C drive calls it: built from an
//! emulator's drives and limits, its transitions the core's (`plant/tests/drive.rs` has them
//! all; here the ABI's conversions: units, modes, `due`, e-stop actions, flags), refusals
//! named, and no allocation in any call a loop makes.

use afc_capi::*;
use realtime::alloc_counter::{CountingAllocator, allocations};
use std::ptr::{null, null_mut};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

use afc_status::*;

mod common;
use common::last_error;

fn drive_of_d(grace_periods: u64) -> (*mut afc_plant, *mut afc_drive) {
    let (mut plant, mut drive) = (null_mut(), null_mut());
    // SAFETY: a static scenario text and valid out pointers.
    unsafe {
        assert_eq!(afc_plant_from_scenario(afc_builtin_scenario(c"D".as_ptr()), &mut plant), AFC_STATUS_OK);
        assert_eq!(afc_drive_new(plant, grace_periods, &mut drive), AFC_STATUS_OK, "{}", last_error());
    }
    (plant, drive)
}

fn command(k: u64, effort: f64) -> afc_drive_command {
    afc_drive_command {
        seq: k,
        state_seq: k,
        state_sampled_ns: 0,
        effort: [effort; 3],
        kind: PUMA_EFFORT_VOLTAGE,
        mode: afc_mode::AFC_MODE_RUN as u32,
    }
}

/// One lockstep tick: state `k` observed at `q`, `qd`, its command offered, the latch.
fn tick(d: *mut afc_drive, k: u64, q: [f64; 3], qd: [f64; 3], c: &afc_drive_command) -> afc_drive_output {
    let (mut accepted, mut out) = (0, afc_drive_output::default());
    // SAFETY: a live handle and valid pointers.
    unsafe {
        assert_eq!(afc_drive_observe(d, q.as_ptr(), qd.as_ptr(), null_mut()), AFC_STATUS_OK);
        assert_eq!(afc_drive_offer_command(d, c, k, &mut accepted), AFC_STATUS_OK);
        assert_eq!(afc_drive_latch(d, k + 1, &mut out), AFC_STATUS_OK);
    }
    out
}

fn flags(d: *mut afc_drive) -> u32 {
    let mut f = 0;
    // SAFETY: a live handle.
    assert_eq!(unsafe { afc_drive_take_flags(d, &mut f) }, AFC_STATUS_OK);
    f
}

const Q0: [f64; 3] = [-2.4026224726634218, 0.8402186633038802, 0.5921219369541861];

#[test]
fn commands_estops_and_limits_through_the_abi() {
    let (plant, d) = drive_of_d(3);
    let braked = afc_drive_output { effort: [0.0; 3], brake: 1, reserved: 0 };
    let running = |e: f64| afc_drive_output { effort: [e; 3], brake: 0, reserved: 0 };
    assert_eq!(tick(d, 0, Q0, [0.0; 3], &command(0, 2.0)), running(2.0));
    let mut answered = 0;
    // SAFETY: a live handle and a valid pointer.
    unsafe {
        assert_eq!(afc_drive_answers(d, 0, &mut answered), AFC_STATUS_OK);
        assert_eq!(answered, 1, "the command in force answers state 0");
        assert_eq!(afc_drive_answers(d, 1, &mut answered), AFC_STATUS_OK);
        assert_eq!(answered, 0);
    }
    // Another unit, an unknown mode, an absurd effort: rejected, the one in force stays.
    for bad in [
        afc_drive_command { kind: PUMA_EFFORT_TORQUE, ..command(1, 1.0) },
        afc_drive_command { mode: 7, ..command(1, 1.0) },
        command(1, 40_001.0),
    ] {
        let mut accepted = 1;
        // SAFETY: a live handle and valid pointers.
        assert_eq!(unsafe { afc_drive_offer_command(d, &bad, u64::MAX, &mut accepted) }, AFC_STATUS_OK);
        assert_eq!(accepted, 0);
    }
    assert_ne!(flags(d) & PUMA_FAULT_COMMAND_REJECTED, 0);
    // A hold command brakes.
    let hold = afc_drive_command { mode: afc_mode::AFC_MODE_HOLD as u32, ..command(1, 5.0) };
    assert_eq!(tick(d, 1, Q0, [0.0; 3], &hold), braked);
    // The e-stop: engaged at once, released on a command answering a later state.
    let mut engaged = 0;
    // SAFETY: a live handle and a valid pointer.
    unsafe {
        assert_eq!(afc_drive_offer_estop(d, AFC_ESTOP_ENGAGE, 3, &mut engaged), AFC_STATUS_OK);
        assert_eq!(engaged, 1);
        assert_eq!(afc_drive_offer_estop(d, 9, 3, &mut engaged), AFC_STATUS_BAD_ENUM);
        assert!(last_error().contains("neither AFC_ESTOP_ENGAGE nor AFC_ESTOP_RELEASE"), "{}", last_error());
    }
    assert_eq!(tick(d, 2, Q0, [0.0; 3], &command(2, 2.0)), braked);
    assert_eq!(flags(d) & PUMA_FAULT_ESTOP, PUMA_FAULT_ESTOP);
    // SAFETY: as above.
    unsafe { assert_eq!(afc_drive_offer_estop(d, AFC_ESTOP_RELEASE, 4, &mut engaged), AFC_STATUS_OK) };
    assert_eq!(engaged, 0);
    assert_eq!(tick(d, 3, Q0, [0.0; 3], &command(3, 2.0)), braked, "a command from before the release");
    assert_eq!(tick(d, 4, Q0, [0.0; 3], &command(4, 2.0)), running(2.0));
    // Joint 2 too fast (its limit is 3.09 rad/s): tripped, named in the flags.
    let mut tripped = 0;
    // SAFETY: a live handle and valid pointers.
    unsafe {
        let qd = [0.0, 3.2, 0.0];
        assert_eq!(afc_drive_observe(d, Q0.as_ptr(), qd.as_ptr(), &mut tripped), AFC_STATUS_OK);
    }
    assert_eq!(tripped, PUMA_FAULT_LIMIT | 0b010 << 20, "joint 2's speed limit");
    assert_eq!(tick(d, 5, Q0, [0.0; 3], &command(5, 2.0)), braked);
    assert_eq!(flags(d) & (PUMA_FAULT_LIMIT | PUMA_FAULT_SPEED_LIMIT_JOINTS), PUMA_FAULT_LIMIT | 0b010 << 20);
    let mut c = afc_drive_counters::default();
    // SAFETY: a live handle and a valid pointer.
    assert_eq!(unsafe { afc_drive_get_counters(d, &mut c) }, AFC_STATUS_OK);
    assert_eq!((c.rejected_commands, c.estop_engagements, c.estop_releases, c.limit_trips), (3, 1, 1, 1));
    // Restored from a previous run: engaged and tripped until released.
    let (plant2, d2) = drive_of_d(3);
    // SAFETY: a live handle.
    assert_eq!(unsafe { afc_drive_restore(d2, 1, PUMA_FAULT_LIMIT | 0b100 << 16) }, AFC_STATUS_OK);
    assert_eq!(tick(d2, 0, Q0, [0.0; 3], &command(0, 2.0)), braked);
    assert_eq!(
        flags(d2) & (PUMA_FAULT_ESTOP | PUMA_FAULT_POSITION_LIMIT_JOINTS),
        PUMA_FAULT_ESTOP | 0b100 << 16
    );
    // SAFETY: handles from this library, not used afterwards.
    unsafe {
        afc_drive_free(d);
        afc_drive_free(d2);
        afc_plant_free(plant);
        afc_plant_free(plant2);
        afc_drive_free(null_mut());
    }
}

#[test]
fn refusals_are_named() {
    let mut d = null_mut();
    // SAFETY: null pointers, which every call refuses.
    unsafe {
        assert_eq!(afc_drive_new(null(), 3, &mut d), AFC_STATUS_NULL_POINTER);
        assert!(last_error().contains("plant is null"));
        let (plant, _) = drive_of_d(3);
        assert_eq!(afc_drive_new(plant, 0, &mut d), AFC_STATUS_CONFIG);
        assert!(last_error().contains("grace_periods = 0"), "{}", last_error());
        let mut out = afc_drive_output::default();
        assert_eq!(afc_drive_latch(null_mut(), 1, &mut out), AFC_STATUS_NULL_POINTER);
        assert_eq!(afc_drive_observe(null_mut(), null(), null(), null_mut()), AFC_STATUS_NULL_POINTER);
        assert_eq!(afc_drive_offer_command(null_mut(), null(), 0, null_mut()), AFC_STATUS_NULL_POINTER);
        assert_eq!(afc_drive_take_flags(null_mut(), null_mut()), AFC_STATUS_NULL_POINTER);
        assert_eq!(afc_drive_answers(null(), 0, null_mut()), AFC_STATUS_NULL_POINTER);
        assert_eq!(afc_drive_get_counters(null(), null_mut()), AFC_STATUS_NULL_POINTER);
        assert_eq!(afc_drive_restore(null_mut(), 0, 0), AFC_STATUS_NULL_POINTER);
        afc_plant_free(plant);
    }
}

#[test]
fn a_drive_loop_does_not_allocate() {
    let (plant, d) = drive_of_d(3);
    for k in 0..100 {
        tick(d, k, Q0, [0.0; 3], &command(k, 1.0));
    }
    let before = allocations();
    for k in 100..10_100u64 {
        if k % 1000 == 0 {
            // SAFETY: a live handle.
            unsafe {
                afc_drive_offer_estop(d, AFC_ESTOP_ENGAGE, k, null_mut());
                afc_drive_offer_estop(d, 0, k, null_mut()); // refused: a static message
                afc_drive_offer_estop(d, AFC_ESTOP_RELEASE, k + 1, null_mut());
            }
        }
        let qd = if k % 2500 == 0 { [9.0; 3] } else { [0.0; 3] };
        tick(d, k, Q0, qd, &command(k, 1.0));
        flags(d);
        let mut c = afc_drive_counters::default();
        // SAFETY: a live handle.
        unsafe { afc_drive_get_counters(d, &mut c) };
    }
    assert_eq!(allocations() - before, 0, "allocations in 10 000 drive latches");
    // SAFETY: handles from this library.
    unsafe {
        afc_drive_free(d);
        afc_plant_free(plant);
    }
}
