//! The controller's ABI: configure (`afc_config_preset`, `afc_config_validate`,
//! `afc_controller_new`, `afc_controller_from_scenario`), the real-time step (`afc_step`), the
//! scenario's reference (`afc_reference_at`), the learned state (`afc_reset`,
//! `afc_snapshot_take`, `afc_restore`), and the controller's own model (`afc_model_forward`,
//! `afc_model_jacobian`).

#[cfg(feature = "scenario")]
use crate::text;
use crate::{afc_status, fail, fail_static, free_handle, guarded};
use afc_core::{
    Config, Controller, EstimatorConfig, EstimatorKind, Input, Law, Reading, RefPoint, Reference, Snapshot,
    Vector3,
};
use afc_status::*;
use std::ffi::CStr;
#[cfg(feature = "scenario")]
use std::ffi::c_char;
use std::panic::{AssertUnwindSafe, catch_unwind};

/// Update laws (the `law` fields).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum afc_law {
    /// Joint space, eq. (18).
    AFC_LAW_JOINT = 0,
    /// Task space through the inverse Jacobian, eq. (18) on `Jhat^-1 E`.
    AFC_LAW_INVERSE_JACOBIAN = 1,
    /// The improved task-space law, eq. (37).
    AFC_LAW_IMPROVED = 2,
}

/// Where `X` comes from (the `reading` field).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum afc_reading {
    /// Measured (`x`, `xd` of the input).
    AFC_READING_SENSOR = 0,
    /// From the measured joints through the controller's own model.
    AFC_READING_MODEL = 1,
}

/// The kinematic estimator (the `estimator_kind` field): beyond the paper, the arm's lengths
/// learned online from the measured `x` (sensor reading only).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum afc_estimator {
    /// Off: the configured model throughout (the paper's law).
    AFC_ESTIMATOR_OFF = 0,
    /// Recursive least squares on the wrist centre.
    AFC_ESTIMATOR_RLS = 1,
}

/// The paper's runs, for [`afc_config_preset`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum afc_preset {
    /// Simulation A: joint space, joint 2 not adapted.
    AFC_PRESET_A = 0,
    /// Simulation B: inverse Jacobian, exact model.
    AFC_PRESET_B = 1,
    /// Simulation C: inverse Jacobian, every DH length 1.5x.
    AFC_PRESET_C = 2,
    /// Simulation D: the improved law, every DH length 1.5x.
    AFC_PRESET_D = 3,
}

/// The controller's configuration (`afc::Config`; the scenario file's `[controller]` keys).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct afc_config {
    /// An [`afc_law`].
    pub law: u32,
    /// An [`afc_reading`].
    pub reading: u32,
    /// Half-width `a` of the error partition (rad).
    pub a_rad: f64,
    /// Half-width `b` of the error-rate partition (rad/s).
    pub b_rad_s: f64,
    /// `k1` (1/s).
    pub k1: f64,
    /// `k2` (1/s^2).
    pub k2: f64,
    /// `Q`, row major, symmetric positive definite.
    pub q: [[f64; 2]; 2],
    /// Adaptation gain `gamma`.
    pub gamma: f64,
    /// Factor on Table 1's initial rule centres.
    pub theta0_scale: f64,
    /// Non-zero: joint `i` adapts.
    pub adapt: [u8; 3],
    /// DH length factors of the controller's model (a2, a3, d3, d4).
    pub dh_factors: [f64; 4],
    /// Box projection bound on the rule centres; 0 (or less) is none.
    pub projection_bound: f64,
    /// Sigma-modification leak rate (1/s); 0 is off.
    pub sigma: f64,
    /// Dead zone on the adaptation signal; 0 is off.
    pub dead_zone: f64,
    /// Nominal period (s).
    pub period_s: f64,
    /// Longest `dt` the adaptation integrates in one step (s).
    pub max_dt_s: f64,
    /// An [`afc_estimator`]; off in every preset.
    pub estimator_kind: u32,
    /// The prior's standard deviation of each length, relative to it.
    pub estimator_prior_sd: f64,
    /// The sensor noise the estimator assumes (m).
    pub estimator_noise_sd_m: f64,
    /// The box the estimated factors are projected into, `[lowest, highest]`.
    pub estimator_factor_box: [f64; 2],
    /// The estimator updates only while `|qd|` is at least this (rad/s).
    pub estimator_min_speed_rad_s: f64,
    /// The drives' limit per joint (V or N m): the effort is clamped to it. All three 0: none
    /// (the paper's law as written).
    pub effort_limit: [f64; 3],
    /// Non-zero: anti-windup, a joint's adaptation held while its effort is at `effort_limit`
    /// and the adaptation would push it further out; 0 in every preset. Needs `effort_limit`.
    pub anti_windup: u8,
}

/// One step's input (`afc::Input`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct afc_input {
    /// Measured time since the previous step's sample (s); the nominal period at the first.
    pub dt_s: f64,
    /// Reference position: joint angles (rad) or wrist centre (m).
    pub ref_pos: [f64; 3],
    /// Reference velocity.
    pub ref_vel: [f64; 3],
    /// Reference acceleration (not used by the paper's law).
    pub ref_acc: [f64; 3],
    /// Measured joint angles (rad).
    pub q: [f64; 3],
    /// Measured joint speeds (rad/s).
    pub qd: [f64; 3],
    /// Measured wrist-centre position (m), for the sensor reading.
    pub x: [f64; 3],
    /// Measured wrist-centre velocity (m/s).
    pub xd: [f64; 3],
    /// Bit `j` set: hold the adaptation of joint `j + 1` this step (it is braked, or the plant
    /// is without commands: [`AFC_HOLD_ALL`]).
    pub hold_adaptation: u32,
}

/// One step's output (`afc::Output`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct afc_output {
    /// Command per joint (V or N m, joint sense).
    pub effort: [f64; 3],
    /// The position `X` the controller used (task space).
    pub x_used: [f64; 3],
    /// Task-space error `X_d - X` in the controller's coordinates.
    pub task_error: [f64; 3],
    /// Joint error fed to the fuzzy systems (rad).
    pub e: [f64; 3],
    /// Joint error rate (rad/s).
    pub edot: [f64; 3],
    /// The model's factors (a2, a3, d3, d4) this step used: the estimate, or the configured.
    pub factors: [f64; 4],
    /// `AFC_FLAG_*` bits.
    pub flags: u32,
}

// The bits are the core's (`afc::Flags`, `afc::link::LinkFlags`), written out so that cbindgen
// can put them in the header; a test checks they are equal.

/// A measured value or the reference was NaN or infinite: effort held.
pub const AFC_FLAG_NON_FINITE_INPUT: u32 = 1 << 0;
/// `Jhat` could not be inverted: effort held.
pub const AFC_FLAG_SINGULAR_JACOBIAN: u32 = 1 << 1;
/// `dt <= 0` or non-finite: effort held.
pub const AFC_FLAG_STALE_INPUT: u32 = 1 << 2;
/// `dt` was longer than `max_dt_s`; the adaptation integrated `max_dt_s`.
pub const AFC_FLAG_DT_CLAMPED: u32 = 1 << 3;
/// The host held the adaptation.
pub const AFC_FLAG_ADAPTATION_HELD: u32 = 1 << 4;
/// The kinematic estimator updated the model's lengths this step.
pub const AFC_FLAG_ESTIMATE_UPDATED: u32 = 1 << 5;
/// The effort was clamped to `afc_config.effort_limit` on some joint.
pub const AFC_FLAG_EFFORT_CLAMPED: u32 = 1 << 6;
/// `afc_config.anti_windup` held the adaptation of a joint or more (its effort at the limit).
pub const AFC_FLAG_WINDUP_HELD: u32 = 1 << 7;
/// `afc_input.hold_adaptation`: hold every joint's adaptation.
pub const AFC_HOLD_ALL: u32 = 0b111;
/// The flags that mean the effort is the previous one.
pub const AFC_FLAG_HELD: u32 = AFC_FLAG_NON_FINITE_INPUT | AFC_FLAG_SINGULAR_JACOBIAN | AFC_FLAG_STALE_INPUT;

/// The learned state (`afc::Snapshot`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct afc_snapshot {
    /// Format version.
    pub version: u32,
    /// The [`afc_law`] of the controller it came from.
    pub law: u32,
    /// Rule centres of the three joints.
    pub theta: [[f64; 9]; 3],
    /// Steps taken.
    pub cycles: u64,
    /// The last effort.
    pub last_effort: [f64; 3],
    /// The model's factors (a2, a3, d3, d4): what an estimator learned.
    pub dh_factors: [f64; 4],
}

/// A reference at one instant.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct afc_reference_point {
    /// Position (rad or m).
    pub pos: [f64; 3],
    /// Velocity.
    pub vel: [f64; 3],
    /// Acceleration.
    pub acc: [f64; 3],
}

/// A configured controller (opaque), with the scenario's reference when made from one.
pub struct afc_controller {
    pub(crate) controller: Controller,
    pub(crate) reference: Option<Reference>,
}

fn law_of(v: u32) -> Option<Law> {
    [Law::Joint, Law::InverseJacobian, Law::Improved].get(v as usize).copied()
}

fn reading_of(v: u32) -> Option<Reading> {
    [Reading::Sensor, Reading::Model].get(v as usize).copied()
}

fn to_c(c: &Config) -> afc_config {
    afc_config {
        law: c.law as u32,
        reading: c.reading as u32,
        a_rad: c.a_rad,
        b_rad_s: c.b_rad_s,
        k1: c.k1,
        k2: c.k2,
        q: c.q,
        gamma: c.gamma,
        theta0_scale: c.theta0_scale,
        adapt: c.adapt.map(u8::from),
        dh_factors: c.dh_factors,
        projection_bound: c.projection_bound.unwrap_or(0.0),
        sigma: c.sigma,
        dead_zone: c.dead_zone,
        period_s: c.period_s,
        max_dt_s: c.max_dt_s,
        estimator_kind: c.estimator.kind as u32,
        estimator_prior_sd: c.estimator.prior_sd,
        estimator_noise_sd_m: c.estimator.noise_sd_m,
        estimator_factor_box: c.estimator.factor_box,
        estimator_min_speed_rad_s: c.estimator.min_speed_rad_s,
        effort_limit: c.effort_limit.unwrap_or([0.0; 3]),
        anti_windup: u8::from(c.anti_windup),
    }
}

fn from_c(c: &afc_config) -> Result<Config, afc_status> {
    let law =
        law_of(c.law).ok_or_else(|| fail(AFC_STATUS_BAD_ENUM, format!("law = {}: not an afc_law", c.law)))?;
    let reading = reading_of(c.reading)
        .ok_or_else(|| fail(AFC_STATUS_BAD_ENUM, format!("reading = {}: not an afc_reading", c.reading)))?;
    let kind = [EstimatorKind::Off, EstimatorKind::Rls].get(c.estimator_kind as usize).copied().ok_or_else(
        || fail(AFC_STATUS_BAD_ENUM, format!("estimator_kind = {}: not an afc_estimator", c.estimator_kind)),
    )?;
    Ok(Config {
        law,
        reading,
        a_rad: c.a_rad,
        b_rad_s: c.b_rad_s,
        k1: c.k1,
        k2: c.k2,
        q: c.q,
        gamma: c.gamma,
        theta0_scale: c.theta0_scale,
        adapt: c.adapt.map(|a| a != 0),
        dh_factors: c.dh_factors,
        // NaN is not "none": it is refused by the validation.
        projection_bound: (c.projection_bound.is_nan() || c.projection_bound > 0.0)
            .then_some(c.projection_bound),
        sigma: c.sigma,
        dead_zone: c.dead_zone,
        // Any other value than all zeros is a limit, and checked as one (0 or NaN refused).
        effort_limit: (c.effort_limit != [0.0; 3]).then_some(c.effort_limit),
        anti_windup: c.anti_windup != 0,
        period_s: c.period_s,
        max_dt_s: c.max_dt_s,
        estimator: EstimatorConfig {
            kind,
            prior_sd: c.estimator_prior_sd,
            noise_sd_m: c.estimator_noise_sd_m,
            factor_box: c.estimator_factor_box,
            min_speed_rad_s: c.estimator_min_speed_rad_s,
        },
    })
}

/// Fills `out` with a preset of the paper's runs, to adjust before [`afc_controller_new`].
///
/// # Safety
/// `out` is null or points to writable memory for one `afc_config`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_config_preset(preset: u32, out: *mut afc_config) -> afc_status {
    guarded(|| {
        let config = match preset {
            0 => Config::paper_a(),
            1 => Config::paper_b(),
            2 => Config::paper_c(),
            3 => Config::paper_d(),
            _ => return fail(AFC_STATUS_BAD_ENUM, format!("preset = {preset}: not an afc_preset")),
        };
        // SAFETY: the caller's contract.
        match unsafe { out.as_mut() } {
            Some(out) => {
                *out = to_c(&config);
                AFC_STATUS_OK
            }
            None => fail(AFC_STATUS_NULL_POINTER, "afc_config_preset: out is null"),
        }
    })
}

fn boxed_controller(out: *mut *mut afc_controller, controller: afc_controller) -> afc_status {
    // SAFETY: checked non-null by the callers.
    unsafe { *out = Box::into_raw(Box::new(controller)) };
    AFC_STATUS_OK
}

/// Checks a configuration as [`afc_controller_new`] would, without making a controller (a
/// plugin's `on_configure` can refuse a bad parameter before anything exists):
/// `AFC_STATUS_CONFIG` naming the key, `AFC_STATUS_BAD_ENUM`, or `AFC_STATUS_OK`.
///
/// # Safety
/// `config` is null or points to an `afc_config`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_config_validate(config: *const afc_config) -> afc_status {
    guarded(|| {
        // SAFETY: the caller's contract.
        let Some(config) = (unsafe { config.as_ref() }) else {
            return fail(AFC_STATUS_NULL_POINTER, "afc_config_validate: config is null");
        };
        match from_c(config).map(|c| c.validate()) {
            Ok(Ok(())) => AFC_STATUS_OK,
            Ok(Err(e)) => fail(AFC_STATUS_CONFIG, e),
            Err(status) => status,
        }
    })
}

/// Configures a controller: every range check, the Lyapunov solve. On success `*out` is a
/// handle to free with [`afc_controller_free`]; on failure `*out` is left as it was.
///
/// # Safety
/// `config` is null or points to an `afc_config`; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_controller_new(
    config: *const afc_config,
    out: *mut *mut afc_controller,
) -> afc_status {
    guarded(|| {
        // SAFETY: the caller's contract.
        let Some(config) = (unsafe { config.as_ref() }) else {
            return fail(AFC_STATUS_NULL_POINTER, "afc_controller_new: config is null");
        };
        if out.is_null() {
            return fail(AFC_STATUS_NULL_POINTER, "afc_controller_new: out is null");
        }
        let config = match from_c(config) {
            Ok(c) => c,
            Err(status) => return status,
        };
        match Controller::new(config) {
            Ok(controller) => boxed_controller(out, afc_controller { controller, reference: None }),
            Err(e) => fail(AFC_STATUS_CONFIG, e),
        }
    })
}

/// Configures a controller from a scenario file's text: its `[controller]` section, and its
/// `[reference]` as the reference generator of [`afc_reference_at`].
///
/// In the `scenario` build only (`AFC_FEATURE_SCENARIO`).
///
/// # Safety
/// `toml` is null or a NUL-terminated string; `out` is null or writable.
#[cfg(feature = "scenario")]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_controller_from_scenario(
    toml: *const c_char,
    out: *mut *mut afc_controller,
) -> afc_status {
    guarded(|| {
        // SAFETY: the caller's contract.
        let text = match unsafe { text(toml) } {
            Ok(t) => t,
            Err(status) => return status,
        };
        if out.is_null() {
            return fail(AFC_STATUS_NULL_POINTER, "afc_controller_from_scenario: out is null");
        }
        let scenario = match scenario::Scenario::<scenario::DriveView>::parse("scenario", text, &[]) {
            Ok(s) => s,
            Err(e) => return fail(AFC_STATUS_SCENARIO, e),
        };
        match Controller::new(scenario.controller) {
            Ok(controller) => {
                boxed_controller(out, afc_controller { controller, reference: Some(scenario.reference) })
            }
            Err(e) => fail(AFC_STATUS_CONFIG, e),
        }
    })
}

/// Frees a controller (null is ignored).
///
/// # Safety
/// `controller` is null or a handle from this library, not used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_controller_free(controller: *mut afc_controller) {
    // SAFETY: null or a handle from Box::into_raw, by the caller's contract.
    unsafe { free_handle(controller) }
}

/// The configuration a controller runs with.
///
/// # Safety
/// `controller` is null or a live handle; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_controller_config(
    controller: *const afc_controller,
    out: *mut afc_config,
) -> afc_status {
    // SAFETY: the caller's contract.
    match unsafe { (controller.as_ref(), out.as_mut()) } {
        (Some(c), Some(out)) => {
            *out = to_c(c.controller.config());
            AFC_STATUS_OK
        }
        _ => fail(AFC_STATUS_NULL_POINTER, "afc_controller_config: a null pointer"),
    }
}

/// The real-time step. Allocation-free, no system call, bounded time. Problems in the input
/// come back as `AFC_FLAG_*` bits with the previous effort held, not as an error; the only
/// errors are null pointers and (a bug) a caught panic.
///
/// # Safety
/// `controller` is null or a live handle used by this thread only; `input` is null or points
/// to an `afc_input`; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_step(
    controller: *mut afc_controller,
    input: *const afc_input,
    out: *mut afc_output,
) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(c), Some(input), Some(out)) = (unsafe { (controller.as_mut(), input.as_ref(), out.as_mut()) })
    else {
        return fail_static(AFC_STATUS_NULL_POINTER, c"afc_step: a null pointer (controller, input or out)");
    };
    let input = Input {
        dt_s: input.dt_s,
        reference: RefPoint {
            pos: Vector3::from(input.ref_pos),
            vel: Vector3::from(input.ref_vel),
            acc: Vector3::from(input.ref_acc),
        },
        q: Vector3::from(input.q),
        qd: Vector3::from(input.qd),
        x: Vector3::from(input.x),
        xd: Vector3::from(input.xd),
        hold_adaptation: std::array::from_fn(|j| input.hold_adaptation & (1 << j) != 0),
    };
    match catch_unwind(AssertUnwindSafe(|| c.controller.step(&input))) {
        Ok(o) => {
            *out = afc_output {
                effort: o.effort.into(),
                x_used: o.x_used.into(),
                task_error: o.task_error.into(),
                e: o.e.into(),
                edot: o.edot.into(),
                factors: o.factors,
                flags: o.flags.0,
            };
            AFC_STATUS_OK
        }
        Err(_) => fail_static(AFC_STATUS_PANIC, c"afc_step: a bug: a panic inside afc"),
    }
}

/// The scenario's reference at time `t_s`: the controller must come from
/// `afc_controller_from_scenario` (else `AFC_STATUS_NO_REFERENCE`). Allocation-free.
///
/// # Safety
/// `controller` is null or a live handle; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_reference_at(
    controller: *const afc_controller,
    t_s: f64,
    out: *mut afc_reference_point,
) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(c), Some(out)) = (unsafe { (controller.as_ref(), out.as_mut()) }) else {
        return fail_static(AFC_STATUS_NULL_POINTER, c"afc_reference_at: a null pointer (controller or out)");
    };
    let Some(reference) = c.reference else {
        return fail_static(
            AFC_STATUS_NO_REFERENCE,
            c"afc_reference_at: this controller has no reference (it was made from an afc_config, not a scenario)",
        );
    };
    let p = reference.at(t_s);
    *out = afc_reference_point { pos: p.pos.into(), vel: p.vel.into(), acc: p.acc.into() };
    AFC_STATUS_OK
}

/// Makes a live change ([`afc_core::live`]) between steps: checked as
/// [`afc_controller_new`] checks a configuration, then taken whole, the learned state kept; a
/// refused one (`AFC_STATUS_CONFIG`, naming the key) changes nothing. Accepted, it does not
/// allocate (a refusal formats its message for [`crate::afc_last_error`]).
fn change(controller: *mut afc_controller, change: afc_core::Change, what: &'static CStr) -> afc_status {
    // SAFETY: the caller's contract.
    match unsafe { controller.as_mut() } {
        Some(c) => match c.controller.change(&change) {
            Ok(()) => AFC_STATUS_OK,
            Err(e) => fail(AFC_STATUS_CONFIG, e),
        },
        None => fail_static(AFC_STATUS_NULL_POINTER, what),
    }
}

/// Sets the adaptation gain `gamma` of a running controller, from its next step on; the rule
/// centres are kept. `AFC_STATUS_CONFIG` (and nothing changes) unless finite and >= 0.
/// Allocation-free when accepted.
///
/// # Safety
/// `controller` is null or a live handle, not stepped meanwhile by another thread.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_controller_set_gamma(controller: *mut afc_controller, gamma: f64) -> afc_status {
    change(
        controller,
        afc_core::Change { gamma: Some(gamma), ..Default::default() },
        c"afc_controller_set_gamma: controller is null",
    )
}

/// Sets `Q` (row-major, 4 doubles) of a running controller and solves `P` again, from its next
/// step on; the rule centres are kept. `AFC_STATUS_CONFIG` (and nothing changes) unless
/// finite, symmetric and positive definite. Allocation-free when accepted.
///
/// # Safety
/// `controller` is null or a live handle, not stepped meanwhile by another thread; `q` is null
/// or points to 4 doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_controller_set_q(controller: *mut afc_controller, q: *const f64) -> afc_status {
    if q.is_null() {
        return fail_static(AFC_STATUS_NULL_POINTER, c"afc_controller_set_q: q is null");
    }
    // SAFETY: 4 doubles, by the caller's contract.
    let q = unsafe { core::slice::from_raw_parts(q, 4) };
    let q = [[q[0], q[1]], [q[2], q[3]]];
    change(
        controller,
        afc_core::Change { q: Some(q), ..Default::default() },
        c"afc_controller_set_q: controller is null",
    )
}

/// Sets which joints of a running controller adapt (3 bytes, non-zero: adapts), from its next
/// step on; a joint switched off keeps its rule centres where they are. Allocation-free.
///
/// # Safety
/// `controller` is null or a live handle, not stepped meanwhile by another thread; `adapt` is
/// null or points to 3 bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_controller_set_adapt(
    controller: *mut afc_controller,
    adapt: *const u8,
) -> afc_status {
    if adapt.is_null() {
        return fail_static(AFC_STATUS_NULL_POINTER, c"afc_controller_set_adapt: adapt is null");
    }
    // SAFETY: 3 bytes, by the caller's contract.
    let a = unsafe { core::slice::from_raw_parts(adapt, 3) };
    change(
        controller,
        afc_core::Change { adapt: Some([a[0] != 0, a[1] != 0, a[2] != 0]), ..Default::default() },
        c"afc_controller_set_adapt: controller is null",
    )
}

/// Back to the configured start: `theta0`, no steps, zero effort.
///
/// # Safety
/// `controller` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_reset(controller: *mut afc_controller) -> afc_status {
    // SAFETY: the caller's contract.
    match unsafe { controller.as_mut() } {
        Some(c) => {
            c.controller.reset();
            AFC_STATUS_OK
        }
        None => fail_static(AFC_STATUS_NULL_POINTER, c"afc_reset: controller is null"),
    }
}

/// The learned state.
///
/// # Safety
/// `controller` is null or a live handle; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_snapshot_take(
    controller: *const afc_controller,
    out: *mut afc_snapshot,
) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(c), Some(out)) = (unsafe { (controller.as_ref(), out.as_mut()) }) else {
        return fail_static(
            AFC_STATUS_NULL_POINTER,
            c"afc_snapshot_take: a null pointer (controller or out)",
        );
    };
    let s = c.controller.snapshot();
    *out = afc_snapshot {
        version: s.version,
        law: s.law as u32,
        theta: s.theta,
        cycles: s.cycles,
        last_effort: s.last_effort,
        dh_factors: s.dh_factors,
    };
    AFC_STATUS_OK
}

/// Resumes from a snapshot; a refused one changes nothing.
///
/// # Safety
/// `controller` is null or a live handle; `snapshot` is null or points to an `afc_snapshot`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_restore(
    controller: *mut afc_controller,
    snapshot: *const afc_snapshot,
) -> afc_status {
    guarded(|| {
        // SAFETY: the caller's contract.
        let (Some(c), Some(s)) = (unsafe { (controller.as_mut(), snapshot.as_ref()) }) else {
            return fail(AFC_STATUS_NULL_POINTER, "afc_restore: a null pointer");
        };
        let Some(law) = law_of(s.law) else {
            return fail(AFC_STATUS_RESTORE, format!("snapshot law = {}: not an afc_law", s.law));
        };
        let snapshot = Snapshot {
            version: s.version,
            law,
            theta: s.theta,
            cycles: s.cycles,
            last_effort: s.last_effort,
            dh_factors: s.dh_factors,
        };
        match c.controller.restore(&snapshot) {
            Ok(()) => AFC_STATUS_OK,
            Err(e) => fail(AFC_STATUS_RESTORE, e),
        }
    })
}

/// The wrist centre (m) of the controller's own kinematic model at the joint angles `q`
/// (rad): with the kinematic estimator, the current estimate; else the configured model.
/// Under the model reading it is the `X` the controller regulates, so a plugin's `on_activate`
/// holds the pose the arm is in by taking it as the reference (under the sensor reading, the
/// measured `x` is that `X`). Allocation-free.
///
/// # Safety
/// `controller` is null or a live handle; `q` is null or points to 3 doubles; `x` is null or
/// writable for 3 doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_model_forward(
    controller: *const afc_controller,
    q: *const [f64; 3],
    x: *mut [f64; 3],
) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(c), Some(q), Some(x)) = (unsafe { (controller.as_ref(), q.as_ref(), x.as_mut()) }) else {
        return fail_static(
            AFC_STATUS_NULL_POINTER,
            c"afc_model_forward: a null pointer (controller, q or x)",
        );
    };
    match c.controller.model().forward(&Vector3::from(*q)) {
        Ok(p) => {
            *x = p.into();
            AFC_STATUS_OK
        }
        Err(_) => fail_static(AFC_STATUS_CONFIG, c"afc_model_forward: q is not finite"),
    }
}

/// The Jacobian `dX/dq` (m/rad, row-major: `j[3 * row + column]`) of the controller's own
/// model at `q`, as [`afc_model_forward`]'s. Allocation-free.
///
/// # Safety
/// `controller` is null or a live handle; `q` is null or points to 3 doubles; `j` is null or
/// writable for 9 doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_model_jacobian(
    controller: *const afc_controller,
    q: *const [f64; 3],
    j: *mut [f64; 9],
) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(c), Some(q), Some(j)) = (unsafe { (controller.as_ref(), q.as_ref(), j.as_mut()) }) else {
        return fail_static(
            AFC_STATUS_NULL_POINTER,
            c"afc_model_jacobian: a null pointer (controller, q or j)",
        );
    };
    match c.controller.model().jacobian(&Vector3::from(*q)) {
        Ok(m) => {
            for row in 0..3 {
                for col in 0..3 {
                    j[3 * row + col] = m[(row, col)];
                }
            }
            AFC_STATUS_OK
        }
        Err(_) => fail_static(AFC_STATUS_CONFIG, c"afc_model_jacobian: q is not finite"),
    }
}
