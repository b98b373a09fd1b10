//! The PUMA 560 emulator behind the same ABI, for closed-loop examples: the stand-in for a
//! robot's drives (`afc_plant_from_scenario`, `afc_plant_sample`, `afc_plant_tick`,
//! `afc_plant_set_brake`, `afc_plant_drives`).

use crate::{
    PUMA_EFFORT_TORQUE, PUMA_EFFORT_VOLTAGE, afc_status, fail, fail_static, free_handle, guarded, text,
};
use afc_core::Vector3;
use afc_status::*;
use plant::{Plant, PlantConfig};
use std::ffi::c_char;
use std::panic::{AssertUnwindSafe, catch_unwind};

/// The emulator's sample after a tick.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct afc_plant_state {
    /// Plant time (s).
    pub time_s: f64,
    /// True joint angles (rad).
    pub q: [f64; 3],
    /// Joint angles as the encoders report them (rad).
    pub q_measured: [f64; 3],
    /// Joint speeds (rad/s).
    pub qd: [f64; 3],
    /// True wrist-centre position (m).
    pub x: [f64; 3],
    /// The wrist-centre position as the sensor measures it: `x` plus the scenario's
    /// `[plant.noise]` (what a bridge publishes).
    pub x_measured: [f64; 3],
    /// True wrist-centre velocity (m/s).
    pub xd: [f64; 3],
    /// The command in force over the last tick, after saturation.
    pub applied_effort: [f64; 3],
    /// Joint torque of the drives (N m).
    pub joint_torque_nm: [f64; 3],
    /// Armature current, motor side (A).
    pub motor_current_a: [f64; 3],
    /// Applied armature voltage, motor side (V); zero for torque drives.
    pub motor_voltage_v: [f64; 3],
    /// Bit `j`: joint `j + 1` braked.
    pub braked: u32,
    /// Bit `j`: joint `j + 1`'s drive at its limit.
    pub saturated: u32,
    /// Bit `j`: joint `j + 1` on an end stop.
    pub at_end_stop: u32,
}

/// What the emulator's drives take.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct afc_drives {
    /// `PUMA_EFFORT_VOLTAGE` or `PUMA_EFFORT_TORQUE`: the unit of the commands.
    pub effort_kind: u32,
    /// The drives' limits (V or N m at the joint): commands beyond are saturated.
    pub effort_limit: [f64; 3],
    /// The tick period (s).
    pub period_s: f64,
    /// The drives' output latch into the tick (s): `afc_plant_tick` integrates up to it with
    /// the command in force and from it with the new one. A real-time loop takes the command
    /// at `kT + latch_s`. 0 (offline only) means no dead time.
    pub latch_s: f64,
}

/// The emulator (opaque): the robot's stand-in for examples.
pub struct afc_plant {
    plant: Plant,
}

impl afc_plant {
    /// The emulator inside.
    pub(crate) fn plant(&self) -> &Plant {
        &self.plant
    }
}

/// The emulator of a scenario's plant, at rest at the scenario's start: the robot's stand-in.
///
/// In the `emulator` build only (`AFC_FEATURE_EMULATOR`).
///
/// # Safety
/// `toml` is null or a NUL-terminated string; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_plant_from_scenario(
    toml: *const c_char,
    out: *mut *mut afc_plant,
) -> afc_status {
    guarded(|| {
        // SAFETY: the caller's contract.
        let text = match unsafe { text(toml) } {
            Ok(t) => t,
            Err(status) => return status,
        };
        if out.is_null() {
            return fail(AFC_STATUS_NULL_POINTER, "afc_plant_from_scenario: out is null");
        }
        let scenario = match scenario::Scenario::<PlantConfig>::parse("scenario", text, &[]) {
            Ok(s) => s,
            Err(e) => return fail(AFC_STATUS_SCENARIO, e),
        };
        match Plant::new(scenario.plant) {
            Ok(plant) => {
                // SAFETY: checked non-null.
                unsafe { *out = Box::into_raw(Box::new(afc_plant { plant })) };
                AFC_STATUS_OK
            }
            Err(e) => fail(AFC_STATUS_PLANT, e),
        }
    })
}

/// Frees an emulator (null is ignored).
///
/// In the `emulator` build only (`AFC_FEATURE_EMULATOR`).
///
/// # Safety
/// `plant` is null or a handle from this library, not used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_plant_free(plant: *mut afc_plant) {
    // SAFETY: null or a handle from Box::into_raw, by the caller's contract.
    unsafe { free_handle(plant) }
}

fn plant_state(s: &plant::PlantSample) -> afc_plant_state {
    afc_plant_state {
        time_s: s.time_s,
        q: s.q.into(),
        q_measured: s.q_measured.into(),
        qd: s.qd.into(),
        x: s.x.into(),
        x_measured: s.x_measured.into(),
        xd: s.xd.into(),
        applied_effort: s.applied_effort.into(),
        joint_torque_nm: s.joint_torque_nm.into(),
        motor_current_a: s.motor_current_a.into(),
        motor_voltage_v: s.motor_voltage_v.into(),
        braked: plant::joint_mask(s.braked),
        saturated: plant::joint_mask(s.saturated),
        at_end_stop: plant::joint_mask(s.at_end_stop),
    }
}

/// What the emulator's sensors show now.
///
/// In the `emulator` build only (`AFC_FEATURE_EMULATOR`).
///
/// # Safety
/// `plant` is null or a live handle; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_plant_sample(plant: *const afc_plant, out: *mut afc_plant_state) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(p), Some(out)) = (unsafe { (plant.as_ref(), out.as_mut()) }) else {
        return fail_static(AFC_STATUS_NULL_POINTER, c"afc_plant_sample: a null pointer (plant or out)");
    };
    *out = plant_state(&p.plant.sample());
    AFC_STATUS_OK
}

/// Advances the emulator one period with `effort` (3 values, joint sense) held throughout.
/// A non-finite effort or a diverging step is refused and nothing changes.
///
/// In the `emulator` build only (`AFC_FEATURE_EMULATOR`).
///
/// # Safety
/// `plant` is null or a live handle; `effort` is null or points to 3 doubles; `out` is null
/// or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_plant_tick(
    plant: *mut afc_plant,
    effort: *const f64,
    out: *mut afc_plant_state,
) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(p), Some(out)) = (unsafe { (plant.as_mut(), out.as_mut()) }) else {
        return fail_static(AFC_STATUS_NULL_POINTER, c"afc_plant_tick: a null pointer (plant or out)");
    };
    if effort.is_null() {
        return fail_static(AFC_STATUS_NULL_POINTER, c"afc_plant_tick: effort is null");
    }
    // SAFETY: non-null, 3 doubles by the caller's contract.
    let effort = Vector3::from(unsafe { *effort.cast::<[f64; 3]>() });
    match catch_unwind(AssertUnwindSafe(|| p.plant.tick(&effort))) {
        Ok(Ok(sample)) => {
            *out = plant_state(&sample);
            AFC_STATUS_OK
        }
        Ok(Err(e)) => fail(AFC_STATUS_PLANT, e),
        Err(_) => fail_static(AFC_STATUS_PANIC, c"afc_plant_tick: a bug: a panic inside the emulator"),
    }
}

/// The emulator's unit of command, drive limits and period.
///
/// In the `emulator` build only (`AFC_FEATURE_EMULATOR`).
///
/// # Safety
/// `plant` is null or a live handle; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_plant_drives(plant: *const afc_plant, out: *mut afc_drives) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(p), Some(out)) = (unsafe { (plant.as_ref(), out.as_mut()) }) else {
        return fail_static(AFC_STATUS_NULL_POINTER, c"afc_plant_drives: a null pointer (plant or out)");
    };
    *out = afc_drives {
        effort_kind: match p.plant.config().actuation {
            plant::EffortKind::Voltage => PUMA_EFFORT_VOLTAGE,
            plant::EffortKind::Torque => PUMA_EFFORT_TORQUE,
        },
        effort_limit: p.plant.actuators().map(|a| a.limit()),
        period_s: p.plant.config().period_s,
        latch_s: p.plant.config().period_s * f64::from(p.plant.config().latch_substeps)
            / f64::from(p.plant.config().substeps),
    };
    AFC_STATUS_OK
}

/// Engages (bit set) or releases the brake of each joint; engaging stops the joint at once.
///
/// In the `emulator` build only (`AFC_FEATURE_EMULATOR`).
///
/// # Safety
/// `plant` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_plant_set_brake(plant: *mut afc_plant, joints: u32) -> afc_status {
    // SAFETY: the caller's contract.
    let Some(p) = (unsafe { plant.as_mut() }) else {
        return fail_static(AFC_STATUS_NULL_POINTER, c"afc_plant_set_brake: plant is null");
    };
    p.plant.set_brake(core::array::from_fn(|j| joints & (1 << j) != 0));
    AFC_STATUS_OK
}
