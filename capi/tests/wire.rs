//! The wire contract through the C ABI: a plant side and a controller side on one namespace
//! exchange samples and events; the rules of the Rust side hold (one publisher per channel,
//! roles, bad names); nothing allocates after open, `puma_wait` included (it polls the
//! listener's descriptor instead of iceoryx2's timed wait, which allocates once per call).

use afc_capi::*;
use realtime::alloc_counter::{CountingAllocator, allocations};
use std::ffi::{CStr, CString};
use std::ptr::null_mut;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

use puma_status::*;

fn namespace(test: &str) -> CString {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().subsec_nanos();
    CString::new(format!("ffi{}-{test}-{nanos}", std::process::id())).unwrap()
}

fn open(ns: &CStr, role: puma_role) -> (puma_status, *mut puma_wire) {
    let mut w = null_mut();
    // SAFETY: a NUL-terminated name and a valid out pointer.
    let status = unsafe { puma_wire_open(ns.as_ptr(), role as u32, &mut w) };
    (status, w)
}

fn last_error() -> String {
    // SAFETY: a NUL-terminated string.
    unsafe { CStr::from_ptr(puma_last_error()) }.to_string_lossy().into_owned()
}

#[test]
fn the_two_sides_exchange_samples_and_events_without_allocating() {
    let ns = namespace("exchange");
    let (s, plant) = open(&ns, puma_role::PUMA_ROLE_PLANT);
    assert_eq!(s, PUMA_STATUS_OK, "{}", last_error());
    let (s, controller) = open(&ns, puma_role::PUMA_ROLE_CONTROLLER);
    assert_eq!(s, PUMA_STATUS_OK, "{}", last_error());
    // SAFETY: live handles and valid pointers throughout.
    unsafe {
        let mut state = puma_state_v1 { q: [0.1, 0.2, 0.3], faults: PUMA_FAULT_BRAKED, ..Default::default() };
        let mut got_state = puma_state_v1::default();
        let mut command =
            puma_command_v1 { kind: PUMA_EFFORT_VOLTAGE, mode: PUMA_MODE_RUN, ..Default::default() };
        let mut got_command = puma_command_v1::default();
        assert_eq!(puma_receive_state(controller, &mut got_state), PUMA_STATUS_EMPTY);
        // `wait`: each side sleeps on the other's notification, as a lockstep or a state-woken
        // loop does.
        let mut round = |k: u64, wait: bool| {
            state.seq = k;
            state.plant_time_s = k as f64 * 1e-3;
            assert_eq!(puma_publish_state(plant, &state), PUMA_STATUS_OK);
            assert_eq!(puma_notify(plant), PUMA_STATUS_OK);
            if wait {
                assert_eq!(puma_wait(controller, 1_000_000_000), PUMA_STATUS_OK, "state_ready arrives");
            }
            assert_eq!(puma_receive_state(controller, &mut got_state), PUMA_STATUS_OK);
            assert_eq!(puma_receive_state(controller, &mut got_state), PUMA_STATUS_EMPTY);
            command.seq = k;
            command.state_seq = k;
            command.effort = [k as f64, -1.0, 2.5];
            assert_eq!(puma_publish_command(controller, &command), PUMA_STATUS_OK);
            assert_eq!(puma_notify(controller), PUMA_STATUS_OK);
            if wait {
                assert_eq!(puma_wait(plant, 1_000_000_000), PUMA_STATUS_OK, "command_ready arrives");
            }
            assert_eq!(puma_receive_command(plant, &mut got_command), PUMA_STATUS_OK);
        };
        for k in 0..100 {
            round(k, true);
        }
        let before = allocations();
        for k in 100..3100 {
            round(k, k % 2 == 0);
        }
        for k in 3100..3200 {
            round(k, true);
        }
        let after = allocations();
        assert_eq!(after - before, 0, "{} allocations in 3100 exchanges, 1600 with waits", after - before);
        // What went out came in, publish_ns stamped on the way.
        assert!(got_state.publish_ns > 0);
        assert_eq!(
            puma_state_v1 { publish_ns: 0, ..got_state },
            puma_state_v1 { seq: 3199, plant_time_s: 3199.0 * 1e-3, ..state }
        );
        assert_eq!(
            puma_command_v1 { publish_ns: 0, ..got_command },
            puma_command_v1 { seq: 3199, state_seq: 3199, effort: [3199.0, -1.0, 2.5], ..command }
        );
        // The events of the rounds without waits, still pending: take them.
        for _ in 0..10 {
            if puma_wait(plant, 0) != PUMA_STATUS_OK {
                break;
            }
        }
        assert_eq!(puma_wait(plant, 1_000_000), PUMA_STATUS_EMPTY, "no event: a timeout");
        // Each side only its own calls.
        assert_eq!(puma_publish_command(plant, &command), PUMA_STATUS_WRONG_ROLE);
        assert_eq!(puma_publish_state(controller, &state), PUMA_STATUS_WRONG_ROLE);
        assert_eq!(puma_receive_command(controller, &mut got_command), PUMA_STATUS_WRONG_ROLE);
        assert_eq!(puma_publish_state(null_mut(), &state), PUMA_STATUS_NULL_POINTER);
        puma_wire_close(controller);
        puma_wire_close(plant);
    }
}

#[test]
fn a_second_plant_a_bad_namespace_and_a_bad_role_are_refused_with_their_names() {
    let ns = namespace("refused");
    let (s, first) = open(&ns, puma_role::PUMA_ROLE_PLANT);
    assert_eq!(s, PUMA_STATUS_OK, "{}", last_error());
    let (s, second) = open(&ns, puma_role::PUMA_ROLE_PLANT);
    assert_eq!(s, PUMA_STATUS_PUBLISHER_TAKEN);
    assert!(second.is_null());
    assert!(last_error().contains("already has its publisher"), "{}", last_error());
    // SAFETY: a static string.
    assert_eq!(unsafe { CStr::from_ptr(puma_status_name(s as u32)) }, c"PUMA_STATUS_PUBLISHER_TAKEN");
    let (s, _) = open(c"no spaces/here", puma_role::PUMA_ROLE_PLANT);
    assert_eq!(s, PUMA_STATUS_BAD_NAMESPACE);
    let mut w = null_mut();
    // SAFETY: valid pointers; 7 is no role.
    assert_eq!(unsafe { puma_wire_open(ns.as_ptr(), 7, &mut w) }, PUMA_STATUS_BAD_ENUM);
    // SAFETY: the live handle, closed once.
    unsafe { puma_wire_close(first) };
    // Closed: the namespace's plant side is free again.
    let (s, again) = open(&ns, puma_role::PUMA_ROLE_PLANT);
    assert_eq!(s, PUMA_STATUS_OK, "{}", last_error());
    // SAFETY: the live handle, closed once.
    unsafe { puma_wire_close(again) };
}
