//! The C ABI called as a C host calls it: configuration errors named, null pointers refused,
//! presets equal to the core's, snapshot and restore, the link, and no allocation in the
//! real-time calls (afc_step, afc_reference_at, afc_reference_eval, afc_link_offer, afc_link_cycle,
//! afc_link_cycle_at, afc_model_forward, afc_model_jacobian, and failing calls' messages).

use afc_capi::*;
use realtime::alloc_counter::{CountingAllocator, allocations};
use std::ffi::{CStr, CString};
use std::ptr::{null, null_mut};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

use afc_status::*;

mod common;
use common::{last_error, preset};

fn scenario_d() -> *mut afc_controller {
    let mut h = null_mut();
    // SAFETY: a static scenario text and a valid out pointer.
    let status = unsafe { afc_controller_from_scenario(afc_builtin_scenario(c"D".as_ptr()), &mut h) };
    assert_eq!(status, AFC_STATUS_OK, "{}", last_error());
    h
}

/// The arm near the start of `controller`'s circle, 1 ms into the run.
fn near_the_start(controller: *mut afc_controller) -> afc_input {
    let mut r = afc_reference_point::default();
    // SAFETY: a live handle and a valid out pointer.
    assert_eq!(unsafe { afc_reference_at(controller, 0.0, &mut r) }, AFC_STATUS_OK);
    afc_input {
        dt_s: 1e-3,
        ref_pos: r.pos,
        ref_vel: r.vel,
        q: [-2.4, 0.84, 0.59],
        x: [0.01, 0.2, 0.4],
        ..Default::default()
    }
}

#[test]
fn the_flag_bits_are_the_core_s() {
    assert_eq!(AFC_FLAG_NON_FINITE_INPUT, afc_core::Flags::NON_FINITE_INPUT);
    assert_eq!(AFC_FLAG_SINGULAR_JACOBIAN, afc_core::Flags::SINGULAR_JACOBIAN);
    assert_eq!(AFC_FLAG_STALE_INPUT, afc_core::Flags::STALE_INPUT);
    assert_eq!(AFC_FLAG_DT_CLAMPED, afc_core::Flags::DT_CLAMPED);
    assert_eq!(AFC_FLAG_ADAPTATION_HELD, afc_core::Flags::ADAPTATION_HELD);
    assert_eq!(AFC_FLAG_ESTIMATE_UPDATED, afc_core::Flags::ESTIMATE_UPDATED);
    assert_eq!(AFC_FLAG_EFFORT_CLAMPED, afc_core::Flags::EFFORT_CLAMPED);
    assert_eq!(AFC_FLAG_WINDUP_HELD, afc_core::Flags::WINDUP_HELD);
    assert_eq!(AFC_FLAG_HELD, afc_core::Flags::HELD);
    assert_eq!(AFC_LINK_PLANT_LOST, afc_core::link::LinkFlags::PLANT_LOST);
    assert_eq!(AFC_LINK_STATE_REJECTED, afc_core::link::LinkFlags::STATE_REJECTED);
    assert_eq!(AFC_LINK_OUTPUT_HELD, afc_core::link::LinkFlags::OUTPUT_HELD);
    assert_eq!(AFC_LINK_LATE, afc_core::link::LinkFlags::LATE);
}

#[test]
fn presets_and_scenarios_configure_the_same_controller() {
    let d = scenario_d();
    let mut from_scenario = std::mem::MaybeUninit::uninit();
    // SAFETY: a live handle and a valid out pointer.
    assert_eq!(unsafe { afc_controller_config(d, from_scenario.as_mut_ptr()) }, AFC_STATUS_OK);
    // SAFETY: filled above.
    assert_eq!(unsafe { from_scenario.assume_init() }, preset(afc_preset::AFC_PRESET_D));
    // SAFETY: live handle, freed once.
    unsafe { afc_controller_free(d) };
}

#[test]
fn bad_configuration_is_named_and_nothing_is_created() {
    let mut h = null_mut();
    let mut c = preset(afc_preset::AFC_PRESET_D);
    c.gamma = -1.0;
    // SAFETY: valid pointers.
    assert_eq!(unsafe { afc_controller_new(&c, &mut h) }, AFC_STATUS_CONFIG);
    assert!(h.is_null() && last_error().contains("`gamma` = -1"), "{}", last_error());
    let mut c = preset(afc_preset::AFC_PRESET_D);
    c.law = 7;
    // SAFETY: valid pointers.
    assert_eq!(unsafe { afc_controller_new(&c, &mut h) }, AFC_STATUS_BAD_ENUM);
    assert!(last_error().contains("law = 7"), "{}", last_error());
    let mut c = preset(afc_preset::AFC_PRESET_D);
    c.projection_bound = f64::NAN;
    // SAFETY: valid pointers.
    assert_eq!(unsafe { afc_controller_new(&c, &mut h) }, AFC_STATUS_CONFIG, "NaN is not `none`");
    // SAFETY: a valid out pointer.
    assert_eq!(unsafe { afc_config_preset(9, &mut c) }, AFC_STATUS_BAD_ENUM);
    let text =
        CString::new(include_str!("../../scenarios/D.toml").replace("k1 = 20.0", "k1 = -20.0")).unwrap();
    // SAFETY: valid pointers.
    assert_eq!(unsafe { afc_controller_from_scenario(text.as_ptr(), &mut h) }, AFC_STATUS_SCENARIO);
    // The key and its line: the header's promise.
    let line = text.to_str().unwrap().lines().position(|l| l.starts_with("k1 = -20.0")).unwrap() + 1;
    assert!(last_error().starts_with(&format!("scenario:{line}: `controller.k1`")), "{}", last_error());
    let mut p = null_mut();
    let text =
        CString::new(include_str!("../../scenarios/D.toml").replace("substeps = 4", "substeps = 0")).unwrap();
    // SAFETY: valid pointers.
    assert_eq!(unsafe { afc_plant_from_scenario(text.as_ptr(), &mut p) }, AFC_STATUS_SCENARIO);
    let line = text.to_str().unwrap().lines().position(|l| l.starts_with("substeps = 0")).unwrap() + 1;
    assert!(
        p.is_null() && last_error().starts_with(&format!("scenario:{line}: `plant.substeps`")),
        "{}",
        last_error()
    );
    // SAFETY: null name.
    assert!(unsafe { afc_builtin_scenario(null()) }.is_null());
    // SAFETY: a NUL-terminated name.
    assert!(unsafe { afc_builtin_scenario(c"Z".as_ptr()) }.is_null());
    // SAFETY: afc_status_name returns a static string.
    assert_eq!(unsafe { CStr::from_ptr(afc_status_name(AFC_STATUS_CONFIG as u32)) }, c"AFC_STATUS_CONFIG");
}

#[test]
fn null_pointers_are_refused_not_dereferenced() {
    let d = scenario_d();
    let input = afc_input::default();
    let mut out = afc_output::default();
    // SAFETY: null pointers are part of the contract.
    unsafe {
        assert_eq!(afc_step(null_mut(), &input, &mut out), AFC_STATUS_NULL_POINTER);
        assert_eq!(afc_step(d, null(), &mut out), AFC_STATUS_NULL_POINTER);
        assert_eq!(afc_step(d, &input, null_mut()), AFC_STATUS_NULL_POINTER);
        assert_eq!(afc_controller_new(null(), &mut null_mut()), AFC_STATUS_NULL_POINTER);
        assert_eq!(afc_controller_from_scenario(null(), &mut null_mut()), AFC_STATUS_NULL_POINTER);
        assert_eq!(afc_reset(null_mut()), AFC_STATUS_NULL_POINTER);
        assert_eq!(afc_restore(d, null()), AFC_STATUS_NULL_POINTER);
        assert_eq!(afc_plant_tick(null_mut(), null(), null_mut()), AFC_STATUS_NULL_POINTER);
        let mut offer = afc_offer::AFC_OFFER_OLD;
        assert_eq!(afc_link_offer(null_mut(), null(), &mut offer), AFC_STATUS_NULL_POINTER);
        assert!(last_error().contains("afc_link_offer"), "{}", last_error());
        afc_controller_free(null_mut());
        afc_plant_free(null_mut());
        afc_link_free(null_mut());
        // A controller from a C struct has no reference generator.
        let mut h = null_mut();
        assert_eq!(afc_controller_new(&preset(afc_preset::AFC_PRESET_A), &mut h), AFC_STATUS_OK);
        let mut r = afc_reference_point::default();
        assert_eq!(afc_reference_at(h, 0.0, &mut r), AFC_STATUS_NO_REFERENCE);
        afc_controller_free(h);
        afc_controller_free(d);
    }
}

#[test]
fn snapshot_restore_and_reset_through_the_abi() {
    let (a, b) = (scenario_d(), scenario_d());
    let input = near_the_start(a);
    // SAFETY: live handles and valid pointers throughout.
    unsafe {
        let mut out = afc_output::default();
        for _ in 0..20 {
            assert_eq!(afc_step(a, &input, &mut out), AFC_STATUS_OK);
        }
        let mut snap = std::mem::zeroed::<afc_snapshot>();
        afc_snapshot_take(a, &mut snap);
        assert_eq!(snap.cycles, 20);
        assert_eq!(afc_restore(b, &snap), AFC_STATUS_OK);
        let (mut oa, mut ob) = (afc_output::default(), afc_output::default());
        afc_step(a, &input, &mut oa);
        afc_step(b, &input, &mut ob);
        assert_eq!(oa, ob, "restored: the same bits");
        let mut bad = snap;
        bad.theta[0][0] = f64::INFINITY;
        assert_eq!(afc_restore(b, &bad), AFC_STATUS_RESTORE);
        assert!(last_error().contains("non-finite"), "{}", last_error());
        assert_eq!(afc_reset(a), AFC_STATUS_OK);
        afc_snapshot_take(a, &mut snap);
        assert_eq!((snap.cycles, snap.theta[0], snap.last_effort), (0, afc_core::fuzzy::theta0(), [0.0; 3]));
        let stale = afc_input { dt_s: 0.0, ..input };
        afc_step(a, &stale, &mut out);
        assert_ne!(out.flags & AFC_FLAG_STALE_INPUT, 0);
        afc_controller_free(a);
        afc_controller_free(b);
    }
}

#[test]
fn the_real_time_calls_do_not_allocate() {
    let controller = scenario_d();
    let linked = scenario_d();
    let toml = CString::new(include_str!("../../scenarios/D.toml")).unwrap();
    let mut plant = null_mut();
    let mut link = null_mut();
    // A plugin's controller, from a C struct, with its own reference and link.
    let (mut own, mut own_link) = (null_mut(), null_mut());
    let mut circle = std::mem::MaybeUninit::uninit();
    // SAFETY: live handles and valid pointers throughout.
    unsafe {
        assert_eq!(afc_controller_new(&preset(afc_preset::AFC_PRESET_D), &mut own), AFC_STATUS_OK);
        assert_eq!(afc_link_new(1_000_000, 30_000_000, &mut own_link), AFC_STATUS_OK);
        assert_eq!(afc_reference_preset(afc_preset::AFC_PRESET_D as u32, circle.as_mut_ptr()), AFC_STATUS_OK);
        let circle = circle.assume_init();
        assert_eq!(afc_plant_from_scenario(toml.as_ptr(), &mut plant), AFC_STATUS_OK);
        assert_eq!(afc_link_new(1_000_000, 3_000_000, &mut link), AFC_STATUS_OK);
        let mut state = afc_plant_state::default();
        afc_plant_sample(plant, &mut state);
        let mut cycle = afc_cycle::default();
        let mut run = |k: u64, state: &mut afc_plant_state| {
            let mut r = afc_reference_point::default();
            assert_eq!(afc_reference_at(controller, state.time_s, &mut r), AFC_STATUS_OK);
            let input = afc_input {
                dt_s: 1e-3,
                ref_pos: r.pos,
                ref_vel: r.vel,
                ref_acc: r.acc,
                q: state.q_measured,
                qd: state.qd,
                x: state.x,
                xd: state.xd,
                hold_adaptation: state.braked,
            };
            let mut out = afc_output::default();
            assert_eq!(afc_step(controller, &input, &mut out), AFC_STATUS_OK);
            let sample = afc_link_sample {
                seq: k,
                tick_epoch_ns: 1,
                period_ns: 1_000_000,
                time_s: state.time_s,
                q: state.q_measured,
                qd: state.qd,
                x: state.x,
                xd: state.xd,
                ..Default::default()
            };
            if !k.is_multiple_of(10) {
                let mut offer = afc_offer::AFC_OFFER_OLD;
                assert_eq!(afc_link_offer(link, &sample, &mut offer), AFC_STATUS_OK);
                assert_eq!(offer, afc_offer::AFC_OFFER_ACCEPTED);
                assert_eq!(afc_link_offer(own_link, &sample, &mut offer), AFC_STATUS_OK);
            }
            let deadline = 1 + k * 1_000_000;
            assert_eq!(afc_link_cycle(link, linked, deadline, deadline, 0, &mut cycle), AFC_STATUS_OK);
            // The plugin's calls: the model's kinematics, the host's reference, and failing
            // calls, whose messages are static.
            let (mut x, mut j) = ([0.0; 3], [0.0; 9]);
            assert_eq!(afc_model_forward(controller, &state.q_measured, &mut x), AFC_STATUS_OK);
            assert_eq!(afc_model_jacobian(controller, &state.q_measured, &mut j), AFC_STATUS_OK);
            let mut host = afc_reference_point::default();
            assert_eq!(afc_reference_eval(&circle, state.time_s, &mut host), AFC_STATUS_OK);
            assert_eq!(afc_step(null_mut(), &input, &mut out), AFC_STATUS_NULL_POINTER);
            assert_eq!(afc_reference_at(own, 0.0, &mut host), AFC_STATUS_NO_REFERENCE);
            assert_eq!(
                afc_link_cycle_at(own_link, own, &host, deadline, deadline, 0, &mut cycle),
                AFC_STATUS_OK
            );
            afc_link_published(link, deadline, deadline + 1000);
            assert_eq!(afc_plant_tick(plant, out.effort.as_ptr(), state), AFC_STATUS_OK);
        };
        for k in 0..200 {
            run(k, &mut state);
        }
        let before = allocations();
        for k in 200..5200 {
            run(k, &mut state);
        }
        let after = allocations();
        assert_eq!(after - before, 0, "{} allocations in 5000 ABI cycles", after - before);
        assert!(state.time_s > 5.0 && cycle.mode == afc_mode::AFC_MODE_RUN as u32);
        afc_plant_free(plant);
        afc_link_free(link);
        afc_link_free(own_link);
        afc_controller_free(own);
        afc_controller_free(controller);
        afc_controller_free(linked);
    }
}

#[test]
fn live_changes_through_the_abi_are_the_configuration_from_the_start_or_refused_naming_the_key() {
    let (a, b) = (scenario_d(), scenario_d());
    // SAFETY: live handles and valid pointers throughout; null pointers are part of the contract.
    unsafe {
        let mut config = std::mem::zeroed::<afc_config>();
        afc_controller_config(a, &mut config);
        config.gamma = 40.0;
        config.q = [[100000.0, 0.0], [0.0, 80.0]];
        config.adapt = [1, 0, 1];
        let mut c = null_mut();
        assert_eq!(afc_controller_new(&config, &mut c), AFC_STATUS_OK);
        assert_eq!(afc_controller_set_gamma(b, 40.0), AFC_STATUS_OK);
        assert_eq!(afc_controller_set_q(b, [100000.0, 0.0, 0.0, 80.0].as_ptr()), AFC_STATUS_OK);
        assert_eq!(afc_controller_set_adapt(b, [1u8, 0, 1].as_ptr()), AFC_STATUS_OK);
        let input = near_the_start(a);
        let (mut oc, mut ob) = (afc_output::default(), afc_output::default());
        for k in 0..20 {
            afc_step(c, &input, &mut oc);
            afc_step(b, &input, &mut ob);
            assert_eq!(oc, ob, "step {k}: the changed controller is the one configured so");
        }
        // Refused, naming the key, and nothing changes.
        let before = {
            let mut s = std::mem::zeroed::<afc_config>();
            afc_controller_config(b, &mut s);
            s
        };
        assert_eq!(afc_controller_set_gamma(b, f64::NAN), AFC_STATUS_CONFIG);
        assert!(last_error().contains("gamma"), "{}", last_error());
        assert_eq!(afc_controller_set_q(b, [1.0, 2.0, 2.0, 1.0].as_ptr()), AFC_STATUS_CONFIG);
        assert!(last_error().contains("`q`"), "{}", last_error());
        assert_eq!(afc_controller_set_q(b, null()), AFC_STATUS_NULL_POINTER);
        assert_eq!(afc_controller_set_adapt(null_mut(), [1u8; 3].as_ptr()), AFC_STATUS_NULL_POINTER);
        let mut after = std::mem::zeroed::<afc_config>();
        afc_controller_config(b, &mut after);
        assert_eq!((after.gamma, after.q, after.adapt), (before.gamma, before.q, before.adapt));
        for h in [a, b, c] {
            afc_controller_free(h);
        }
    }
}
