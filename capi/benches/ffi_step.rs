//! `afc_step` through the C ABI against `afc::Controller::step` called from Rust, interleaved
//! in one run, on the same input (scenario D's controller, the arm on the circle), with the
//! kinematic estimator off (the paper's law) and on.
//!
//! Run: `cargo bench -p afc-capi --bench ffi_step`

use afc_capi::{afc_config, afc_controller, afc_input, afc_output, afc_status};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    group(c, "step_improved_sensor", afc_core::EstimatorConfig::OFF);
    group(c, "step_improved_sensor_estimator", afc_core::EstimatorConfig::RLS);
}

fn group(c: &mut Criterion, name: &str, estimator: afc_core::EstimatorConfig) {
    let mut config = std::mem::MaybeUninit::<afc_config>::uninit();
    // SAFETY: a valid out pointer.
    assert_eq!(unsafe { afc_capi::afc_config_preset(3, config.as_mut_ptr()) }, afc_status::AFC_STATUS_OK);
    // SAFETY: filled by the call above.
    let mut config = unsafe { config.assume_init() };
    config.estimator_kind = estimator.kind as u32;
    let mut handle: *mut afc_controller = std::ptr::null_mut();
    // SAFETY: valid pointers.
    assert_eq!(unsafe { afc_capi::afc_controller_new(&config, &mut handle) }, afc_status::AFC_STATUS_OK);
    let circle = afc_core_reference();
    let q = kinematics::ArmGeometry::PUMA560.inverse(&circle.pos, kinematics::IkBranch::default()).unwrap()
        + kinematics::Vector3::repeat(0.01);
    let x = kinematics::ArmGeometry::PUMA560.forward(&q).unwrap();
    let input = afc_input {
        dt_s: 1e-3,
        ref_pos: circle.pos.into(),
        ref_vel: circle.vel.into(),
        q: q.into(),
        qd: [0.1, -0.2, 0.3],
        x: x.into(),
        xd: [0.01, 0.02, 0.0],
        ..Default::default()
    };
    let mut out = afc_output::default();
    let mut group = c.benchmark_group(name);
    group.bench_function("c_abi", |b| {
        // SAFETY: a live handle and valid pointers.
        b.iter(|| unsafe { afc_capi::afc_step(handle, black_box(&input), &mut out) })
    });
    let mut rust = afc_core::Controller::new(afc_core::Config::paper_d().with_estimator(estimator)).unwrap();
    let rust_input = afc_core::Input {
        dt_s: 1e-3,
        reference: circle,
        q,
        qd: kinematics::Vector3::new(0.1, -0.2, 0.3),
        x,
        xd: kinematics::Vector3::new(0.01, 0.02, 0.0),
        hold_adaptation: [false; 3],
    };
    group.bench_function("rust", |b| b.iter(|| rust.step(black_box(&rust_input))));
    group.finish();
    // SAFETY: the handle is not used afterwards.
    unsafe { afc_capi::afc_controller_free(handle) };
}

fn afc_core_reference() -> afc_core::RefPoint {
    afc_core::Reference::paper_circle().at(0.0)
}

criterion_group!(benches, bench);
criterion_main!(benches);
