//! What a plugin author meets, through the controller-only library (no feature needed): every
//! failing call's own message, the version, configuration validated without a controller, the
//! paper's reference and the controller's model to the bit of the core's, per-joint adaptation
//! hold, and the link cycle on the host's reference equal to the core's link on its own.

use afc_capi::*;
use afc_core::link::{Link, LinkSettings, PlantSample, Timing};
use afc_core::{Config, Controller, Reference, Vector3};
use std::ffi::CStr;
use std::ptr::{null, null_mut};

use afc_status::*;

mod common;
use common::{last_error, preset};

fn reference(p: afc_preset) -> afc_reference {
    let mut r = std::mem::MaybeUninit::uninit();
    // SAFETY: a valid out pointer.
    assert_eq!(unsafe { afc_reference_preset(p as u32, r.as_mut_ptr()) }, AFC_STATUS_OK);
    // SAFETY: filled above.
    unsafe { r.assume_init() }
}

fn controller(config: &afc_config) -> *mut afc_controller {
    let mut h = null_mut();
    // SAFETY: valid pointers.
    assert_eq!(unsafe { afc_controller_new(config, &mut h) }, AFC_STATUS_OK, "{}", last_error());
    h
}

/// Sets a formatted (allocated) message, so that each check below sees it replaced.
fn set_a_formatted_error() {
    let mut c = preset(afc_preset::AFC_PRESET_D);
    c.gamma = -1.0;
    // SAFETY: a valid pointer.
    assert_eq!(unsafe { afc_config_validate(&c) }, AFC_STATUS_CONFIG);
    assert!(last_error().contains("`gamma` = -1"), "{}", last_error());
}

#[test]
fn every_failing_call_sets_its_own_message() {
    let d = controller(&preset(afc_preset::AFC_PRESET_D));
    let mut link = null_mut();
    let (input, mut output) = (afc_input::default(), afc_output::default());
    let (mut point, mut cycle) = (afc_reference_point::default(), afc_cycle::default());
    let mut offer = afc_offer::AFC_OFFER_OLD;
    let nan = [f64::NAN; 3];
    let mut x = [0.0; 3];
    let mut bad_kind = reference(afc_preset::AFC_PRESET_D);
    bad_kind.kind = 7;
    /// Each call after a formatted message: its own message replaces it.
    macro_rules! fails_naming {
        ($name:literal, $why:literal, $call:expr) => {{
            set_a_formatted_error();
            assert_ne!($call, AFC_STATUS_OK, $name);
            let message = last_error();
            assert!(
                message.contains($name) && message.contains($why),
                "{}: the last error is `{message}`",
                $name
            );
        }};
    }
    // SAFETY: valid pointers, and null ones where the contract allows them.
    unsafe {
        assert_eq!(afc_link_new(1_000_000, 30_000_000, &mut link), AFC_STATUS_OK);
        fails_naming!("afc_step", "null", afc_step(null_mut(), &input, &mut output));
        fails_naming!("afc_reference_at", "no reference", afc_reference_at(d, 0.0, &mut point));
        fails_naming!("afc_link_offer", "null", afc_link_offer(link, null(), &mut offer));
        fails_naming!("afc_link_cycle", "afc_link_cycle_at", afc_link_cycle(link, d, 1, 1, 0, &mut cycle));
        fails_naming!("afc_link_cycle_at", "null", afc_link_cycle_at(link, d, null(), 1, 1, 0, &mut cycle));
        fails_naming!("afc_model_forward", "not finite", afc_model_forward(d, &nan, &mut x));
        fails_naming!("afc_model_jacobian", "null", afc_model_jacobian(d, &nan, null_mut()));
        fails_naming!("afc_reference", "kind", afc_reference_eval(&bad_kind, 0.0, &mut point));
        fails_naming!("afc_snapshot_take", "null", afc_snapshot_take(d, null_mut()));
        fails_naming!("afc_reset", "null", afc_reset(null_mut()));
        // A formatted message after a static one is the new one, not the first.
        set_a_formatted_error();
        afc_link_free(link);
        afc_controller_free(d);
    }
}

#[test]
fn the_last_error_is_per_thread_and_a_controller_moves_between_threads() {
    struct Handle(*mut afc_controller);
    // SAFETY: the contract lets a controller move between threads, one at a time.
    unsafe impl Send for Handle {}
    let handle = Handle(controller(&preset(afc_preset::AFC_PRESET_D)));
    set_a_formatted_error();
    // Configured here, stepped on another thread (ros2_control's on_configure and update).
    let stepped = std::thread::spawn(move || {
        let handle = handle;
        assert_eq!(last_error(), "", "a new thread has no last error");
        let input = afc_input {
            dt_s: 1e-3,
            x: [0.0, 0.203, 0.4013],
            ref_pos: [0.0, 0.203, 0.4013],
            ..Default::default()
        };
        let mut out = afc_output::default();
        // SAFETY: a live handle, used by this thread only now.
        assert_eq!(unsafe { afc_step(handle.0, &input, &mut out) }, AFC_STATUS_OK);
        handle
    })
    .join()
    .unwrap();
    assert!(last_error().contains("gamma"), "this thread's message stays: {}", last_error());
    let mut snapshot = std::mem::MaybeUninit::uninit();
    // SAFETY: the handle is back on this thread; a valid out pointer.
    unsafe {
        assert_eq!(afc_snapshot_take(stepped.0, snapshot.as_mut_ptr()), AFC_STATUS_OK);
        assert_eq!(snapshot.assume_init().cycles, 1);
        afc_controller_free(stepped.0);
    }
}

#[test]
fn the_version_is_the_header_s() {
    let mut text = null();
    // SAFETY: a valid out pointer; the string is static.
    let version = unsafe { afc_version(&mut text) };
    assert_eq!(version, AFC_VERSION_MAJOR * 10000 + AFC_VERSION_MINOR * 100 + AFC_VERSION_PATCH);
    // SAFETY: a static NUL-terminated string.
    let text = unsafe { CStr::from_ptr(text) }.to_str().unwrap();
    assert!(
        text.starts_with(&format!("{AFC_VERSION_MAJOR}.{AFC_VERSION_MINOR}.{AFC_VERSION_PATCH} controller"))
    );
    assert_eq!(text.contains("emulator"), cfg!(feature = "emulator"), "{text}");
    // SAFETY: null is allowed.
    assert_eq!(unsafe { afc_version(null_mut()) }, version);
    let d = controller(&preset(afc_preset::AFC_PRESET_D));
    let mut s = std::mem::MaybeUninit::uninit();
    // SAFETY: a live handle and a valid out pointer.
    unsafe {
        assert_eq!(afc_snapshot_take(d, s.as_mut_ptr()), AFC_STATUS_OK);
        assert_eq!(s.assume_init().version, AFC_SNAPSHOT_VERSION);
        afc_controller_free(d);
    }
    assert_eq!((AFC_JOINTS, AFC_RULES), (3, 9));
}

#[test]
fn a_configuration_is_validated_without_a_controller() {
    let mut c = preset(afc_preset::AFC_PRESET_D);
    // SAFETY: valid pointers, and null where the contract allows it.
    unsafe {
        assert_eq!(afc_config_validate(&c), AFC_STATUS_OK);
        c.k1 = f64::NAN;
        assert_eq!(afc_config_validate(&c), AFC_STATUS_CONFIG);
        assert!(last_error().contains("k1"), "{}", last_error());
        c = preset(afc_preset::AFC_PRESET_D);
        c.law = 9;
        assert_eq!(afc_config_validate(&c), AFC_STATUS_BAD_ENUM);
        assert!(last_error().contains("law"), "{}", last_error());
        assert_eq!(afc_config_validate(null()), AFC_STATUS_NULL_POINTER);
    }
}

#[test]
fn the_paper_s_references_are_the_core_s_to_the_bit() {
    for (p, core) in [
        (afc_preset::AFC_PRESET_A, Reference::paper_joint()),
        (afc_preset::AFC_PRESET_D, Reference::paper_circle()),
    ] {
        let r = reference(p);
        // SAFETY: a valid pointer.
        assert_eq!(unsafe { afc_reference_validate(&r) }, AFC_STATUS_OK);
        for k in 0..10_000 {
            let t = k as f64 * 1e-3;
            let mut point = afc_reference_point::default();
            // SAFETY: valid pointers.
            assert_eq!(unsafe { afc_reference_eval(&r, t, &mut point) }, AFC_STATUS_OK);
            let expected = core.at(t);
            assert_eq!(
                (point.pos, point.vel, point.acc),
                (expected.pos.into(), expected.vel.into(), expected.acc.into())
            );
        }
    }
    let mut r = reference(afc_preset::AFC_PRESET_D);
    r.radius_m = -0.2;
    let mut point = afc_reference_point::default();
    // SAFETY: valid pointers.
    unsafe {
        assert_eq!(afc_reference_validate(&r), AFC_STATUS_CONFIG);
        assert!(last_error().contains("`reference.radius_m` = -0.2"), "{}", last_error());
        assert_eq!(afc_reference_eval(&r, 0.0, &mut point), AFC_STATUS_CONFIG);
        let good = reference(afc_preset::AFC_PRESET_D);
        assert_eq!(afc_reference_eval(&good, f64::NAN, &mut point), AFC_STATUS_CONFIG);
        assert!(last_error().contains("t_s"), "{}", last_error());
        assert_eq!(afc_reference_preset(4, &mut r), AFC_STATUS_BAD_ENUM);
    }
}

#[test]
fn the_model_s_kinematics_are_the_controller_s() {
    let d = controller(&preset(afc_preset::AFC_PRESET_D));
    let core = Controller::new(Config::paper_d()).unwrap();
    let q = [0.3, -0.6, 0.9];
    let (mut x, mut j) = ([0.0; 3], [0.0; 9]);
    // SAFETY: a live handle and valid pointers.
    unsafe {
        assert_eq!(afc_model_forward(d, &q, &mut x), AFC_STATUS_OK);
        assert_eq!(afc_model_jacobian(d, &q, &mut j), AFC_STATUS_OK);
    }
    assert_eq!(Vector3::from(x), core.model().forward(&Vector3::from(q)).unwrap());
    // The Jacobian is the derivative of the forward kinematics (central differences).
    let h = 1e-6;
    for col in 0..3 {
        let (mut plus, mut minus) = (q, q);
        plus[col] += h;
        minus[col] -= h;
        let (mut xp, mut xm) = ([0.0; 3], [0.0; 3]);
        // SAFETY: as above.
        unsafe {
            afc_model_forward(d, &plus, &mut xp);
            afc_model_forward(d, &minus, &mut xm);
        }
        for row in 0..3 {
            let numeric = (xp[row] - xm[row]) / (2.0 * h);
            assert!(
                (j[3 * row + col] - numeric).abs() < 1e-8,
                "J[{row}][{col}] = {} vs {numeric}",
                j[3 * row + col]
            );
        }
    }
    // SAFETY: a live handle.
    unsafe { afc_controller_free(d) };
}

#[test]
fn adaptation_is_held_per_joint() {
    let config = preset(afc_preset::AFC_PRESET_D);
    let (free, held) = (controller(&config), controller(&config));
    let r = reference(afc_preset::AFC_PRESET_D);
    let mut flags = 0;
    for k in 0..500 {
        let t = k as f64 * 1e-3;
        let mut point = afc_reference_point::default();
        // SAFETY: valid pointers.
        assert_eq!(unsafe { afc_reference_eval(&r, t, &mut point) }, AFC_STATUS_OK);
        // The arm lags the reference by 5 mm in x: every joint has an error to adapt on.
        let x = [point.pos[0] - 0.005, point.pos[1], point.pos[2]];
        let q = [0.1 * t, -0.5, 0.8];
        let mut input = afc_input {
            dt_s: 1e-3,
            ref_pos: point.pos,
            ref_vel: point.vel,
            ref_acc: point.acc,
            q,
            x,
            ..Default::default()
        };
        let mut out = afc_output::default();
        // SAFETY: live handles and valid pointers.
        unsafe {
            assert_eq!(afc_step(free, &input, &mut out), AFC_STATUS_OK);
            input.hold_adaptation = 0b010; // joint 2 braked
            assert_eq!(afc_step(held, &input, &mut out), AFC_STATUS_OK);
        }
        flags |= out.flags;
    }
    assert_ne!(flags & AFC_FLAG_ADAPTATION_HELD, 0);
    let theta = |h| {
        let mut s = std::mem::MaybeUninit::uninit();
        // SAFETY: a live handle and a valid out pointer.
        assert_eq!(unsafe { afc_snapshot_take(h, s.as_mut_ptr()) }, AFC_STATUS_OK);
        // SAFETY: filled above.
        unsafe { s.assume_init() }.theta
    };
    let initial = {
        let fresh = controller(&config);
        let t = theta(fresh);
        // SAFETY: a live handle.
        unsafe { afc_controller_free(fresh) };
        t
    };
    let (free_theta, held_theta) = (theta(free), theta(held));
    assert_eq!(held_theta[1], initial[1], "joint 2 held: its rule centres did not move");
    assert_ne!(free_theta[1], initial[1], "unheld, joint 2 adapts");
    assert_eq!(
        (held_theta[0], held_theta[2]),
        (free_theta[0], free_theta[2]),
        "joints 1 and 3 adapt as without a hold"
    );
    assert_ne!(held_theta[0], initial[0]);
    // SAFETY: live handles.
    unsafe {
        afc_controller_free(free);
        afc_controller_free(held);
    }
}

#[test]
fn the_link_on_the_host_s_reference_is_the_core_s_link_on_its_own() {
    let config = preset(afc_preset::AFC_PRESET_B);
    let host = controller(&config);
    let r = reference(afc_preset::AFC_PRESET_B);
    let mut link = null_mut();
    let mut core = Controller::new(Config::paper_b()).unwrap();
    let mut core_link = Link::new(LinkSettings { period_ns: 1_000_000, lost_after_ns: 30_000_000 });
    // SAFETY: valid pointers.
    assert_eq!(unsafe { afc_link_new(1_000_000, 30_000_000, &mut link) }, AFC_STATUS_OK);
    let mut steps = 0;
    for k in 0..3000u64 {
        let t = k as f64 * 1e-3;
        // The arm follows the circle's joints with a small wobble; every 7th sample is lost.
        let q = [0.3 + 0.02 * t.sin(), -0.6 + 0.01 * t.cos(), 0.9];
        let mut x = [0.0; 3];
        // SAFETY: a live handle and valid pointers.
        unsafe { afc_model_forward(host, &q, &mut x) };
        let sample = PlantSample {
            seq: k,
            tick_epoch_ns: 7,
            period_ns: 1_000_000,
            sampled_ns: 7 + k * 1_000_000,
            publish_ns: 8 + k * 1_000_000,
            time_s: t,
            q,
            qd: [0.0; 3],
            x,
            xd: [0.0; 3],
            not_following: false,
            shutting_down: false,
        };
        let c_sample = afc_link_sample {
            seq: sample.seq,
            tick_epoch_ns: sample.tick_epoch_ns,
            period_ns: sample.period_ns,
            sampled_ns: sample.sampled_ns,
            publish_ns: sample.publish_ns,
            time_s: t,
            q,
            x,
            ..Default::default()
        };
        let timing =
            Timing { deadline_ns: 300_000 + k * 1_000_000, wake_ns: 300_000 + k * 1_000_000, skipped: 0 };
        if k % 7 != 3 {
            core_link.offer(&sample);
            let mut offer = afc_offer::AFC_OFFER_OLD;
            // SAFETY: valid pointers.
            assert_eq!(unsafe { afc_link_offer(link, &c_sample, &mut offer) }, AFC_STATUS_OK);
            assert_eq!(offer, afc_offer::AFC_OFFER_ACCEPTED);
        }
        // The host's reference at the newest sample's time.
        let newest = if k % 7 != 3 { t } else { t - 1e-3 };
        let mut point = afc_reference_point::default();
        let mut cycle = afc_cycle::default();
        // SAFETY: valid pointers and live handles.
        unsafe {
            assert_eq!(afc_reference_eval(&r, newest, &mut point), AFC_STATUS_OK);
            assert_eq!(
                afc_link_cycle_at(link, host, &point, timing.deadline_ns, timing.wake_ns, 0, &mut cycle),
                AFC_STATUS_OK
            );
        }
        let expected = core_link.cycle(&mut core, &Reference::paper_circle(), timing);
        assert_eq!(cycle.effort, expected.effort, "cycle {k}");
        assert_eq!(
            (cycle.answered != 0, cycle.link_flags),
            (expected.answered.is_some(), expected.flags),
            "cycle {k}"
        );
        steps += u32::from(cycle.answered != 0);
    }
    assert!(steps > 2500, "the controller stepped on {steps} samples");
    // SAFETY: live handles.
    unsafe {
        afc_link_free(link);
        afc_controller_free(host);
    }
}
