//! The C ABI of the `afc` controller core.
//!
//! Configure off the real-time path (these may fail and allocate): [`afc_controller_new`] from
//! an [`afc_config`] (see [`afc_config_preset`]), or [`afc_controller_from_scenario`] from a
//! scenario file's text. Then, every period, [`afc_step`]: no allocation, no system call, no
//! lock, never unwinding across the boundary. [`afc_reset`], [`afc_snapshot_take`] and
//! [`afc_restore`] hand the learned state over; [`afc_controller_free`] ends it.
//!
//! The link logic ([`afc_link_new`], [`afc_link_offer`], [`afc_link_cycle`]) is the one the
//! trio's controller node runs: a C host that receives plant samples itself gets acquisition,
//! staleness, loss and re-acquisition from it.
//!
//! For closed-loop examples only, the PUMA 560 emulator is behind the same ABI
//! ([`afc_plant_from_scenario`], [`afc_plant_tick`]): the stand-in for a robot's drives.
//!
//! Every function returns an [`afc_status`]; on an error, [`afc_last_error`] says what and where.
//! A null pointer is [`afc_status::AFC_STATUS_NULL_POINTER`], never a crash. A Rust panic
//! (a bug) is caught at the boundary and returned as [`afc_status::AFC_STATUS_PANIC`].

// The C names are the ABI.
#![allow(non_camel_case_types)]

mod wire;
pub use wire::*;

use afc_core::link::{Event, Link, LinkSettings, Mode, Offer, PlantSample, Timing};
use afc_core::{Config, Controller, Input, Law, Reading, RefPoint, Reference, Snapshot, Vector3};
use plant::{Plant, PlantConfig};
use std::cell::RefCell;
use std::ffi::{CStr, CString, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// What a call did.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum afc_status {
    /// Done.
    AFC_STATUS_OK = 0,
    /// A pointer argument was null.
    AFC_STATUS_NULL_POINTER = 1,
    /// A configuration value is out of range ([`afc_last_error`] names it).
    AFC_STATUS_CONFIG = 2,
    /// A scenario text could not be read ([`afc_last_error`] names the key and the line).
    AFC_STATUS_SCENARIO = 3,
    /// A snapshot was refused (another law or version, or a non-finite value).
    AFC_STATUS_RESTORE = 4,
    /// The emulator refused a command or diverged.
    AFC_STATUS_PLANT = 5,
    /// An enumeration argument had no such value.
    AFC_STATUS_BAD_ENUM = 6,
    /// The controller has no reference generator (it was not made from a scenario).
    AFC_STATUS_NO_REFERENCE = 7,
    /// A bug: a Rust panic, caught at the boundary.
    AFC_STATUS_PANIC = 8,
}
use afc_status::*;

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
    /// Non-zero: hold the adaptation (the plant is braked or without commands).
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
}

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

/// No fresh sample for `lost_after_periods` cycles: holding.
pub const AFC_LINK_PLANT_LOST: u32 = 1 << 8;
/// A sample was rejected since the last cycle.
pub const AFC_LINK_STATE_REJECTED: u32 = 1 << 9;
/// The controller held its effort.
pub const AFC_LINK_OUTPUT_HELD: u32 = 1 << 10;
/// The host woke a whole period or more late.
pub const AFC_LINK_LATE: u32 = 1 << 11;

/// A configured controller (opaque), with the scenario's reference when made from one.
pub struct afc_controller {
    controller: Controller,
    reference: Option<Reference>,
}

/// The emulator (opaque): the robot's stand-in for examples.
pub struct afc_plant {
    plant: Plant,
}

/// The link logic (opaque).
pub struct afc_link {
    link: Link,
}

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

/// Records `message` as this thread's last error and returns `status` (error paths only: it
/// allocates).
fn fail_with<S>(status: S, message: impl std::fmt::Display) -> S {
    let text = CString::new(message.to_string().replace('\0', " ")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = text);
    status
}

fn fail(status: afc_status, message: impl std::fmt::Display) -> afc_status {
    fail_with(status, message)
}

/// Runs `f`, turning a panic into [`afc_status::AFC_STATUS_PANIC`].
fn guarded(f: impl FnOnce() -> afc_status) -> afc_status {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|_| fail(AFC_STATUS_PANIC, "a bug: a panic inside afc"))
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
    }
}

fn from_c(c: &afc_config) -> Result<Config, afc_status> {
    let law =
        law_of(c.law).ok_or_else(|| fail(AFC_STATUS_BAD_ENUM, format!("law = {}: not an afc_law", c.law)))?;
    let reading = reading_of(c.reading)
        .ok_or_else(|| fail(AFC_STATUS_BAD_ENUM, format!("reading = {}: not an afc_reading", c.reading)))?;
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
        period_s: c.period_s,
        max_dt_s: c.max_dt_s,
    })
}

/// # Safety
/// `p` is null or points to a NUL-terminated string.
unsafe fn text<'a>(p: *const c_char) -> Result<&'a str, afc_status> {
    if p.is_null() {
        return Err(fail(AFC_STATUS_NULL_POINTER, "a string argument is null"));
    }
    // SAFETY: non-null and NUL-terminated by the caller's contract.
    unsafe { CStr::from_ptr(p) }.to_str().map_err(|e| fail(AFC_STATUS_SCENARIO, format!("not UTF-8: {e}")))
}

/// The message of the last error on this thread ("" if none); valid until the next failing
/// call on the same thread.
#[unsafe(no_mangle)]
pub extern "C" fn afc_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}

/// The name of a status, e.g. "AFC_STATUS_CONFIG" (a static string).
#[unsafe(no_mangle)]
pub extern "C" fn afc_status_name(status: u32) -> *const c_char {
    let name: &'static CStr = match status {
        0 => c"AFC_STATUS_OK",
        1 => c"AFC_STATUS_NULL_POINTER",
        2 => c"AFC_STATUS_CONFIG",
        3 => c"AFC_STATUS_SCENARIO",
        4 => c"AFC_STATUS_RESTORE",
        5 => c"AFC_STATUS_PLANT",
        6 => c"AFC_STATUS_BAD_ENUM",
        7 => c"AFC_STATUS_NO_REFERENCE",
        8 => c"AFC_STATUS_PANIC",
        _ => c"(not an afc_status)",
    };
    name.as_ptr()
}

/// The text of a built-in scenario ("A", "B", "C", "D", "E", "D-torque"), or null: a static,
/// NUL-terminated TOML string for [`afc_controller_from_scenario`] and [`afc_plant_from_scenario`].
///
/// # Safety
/// `name` is null or a NUL-terminated string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_builtin_scenario(name: *const c_char) -> *const c_char {
    static TEXTS: [(&str, &CStr); 6] = [
        ("A", cstr_of(concat!(include_str!("../../../scenarios/A.toml"), "\0"))),
        ("B", cstr_of(concat!(include_str!("../../../scenarios/B.toml"), "\0"))),
        ("C", cstr_of(concat!(include_str!("../../../scenarios/C.toml"), "\0"))),
        ("D", cstr_of(concat!(include_str!("../../../scenarios/D.toml"), "\0"))),
        ("E", cstr_of(concat!(include_str!("../../../scenarios/E.toml"), "\0"))),
        ("D-torque", cstr_of(concat!(include_str!("../../../scenarios/D-torque.toml"), "\0"))),
    ];
    // SAFETY: the caller's contract.
    let Ok(name) = (unsafe { text(name) }) else { return std::ptr::null() };
    TEXTS.iter().find(|(n, _)| *n == name).map_or(std::ptr::null(), |(_, t)| t.as_ptr())
}

const fn cstr_of(s: &'static str) -> &'static CStr {
    match CStr::from_bytes_with_nul(s.as_bytes()) {
        Ok(c) => c,
        Err(_) => panic!("a scenario file holds a NUL byte"),
    }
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
/// # Safety
/// `toml` is null or a NUL-terminated string; `out` is null or writable.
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
    if !controller.is_null() {
        // SAFETY: a handle from Box::into_raw, by the caller's contract.
        drop(unsafe { Box::from_raw(controller) });
    }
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
        return AFC_STATUS_NULL_POINTER;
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
        hold_adaptation: input.hold_adaptation != 0,
    };
    match catch_unwind(AssertUnwindSafe(|| c.controller.step(&input))) {
        Ok(o) => {
            *out = afc_output {
                effort: o.effort.into(),
                x_used: o.x_used.into(),
                task_error: o.task_error.into(),
                e: o.e.into(),
                edot: o.edot.into(),
                flags: o.flags.0,
            };
            AFC_STATUS_OK
        }
        Err(_) => AFC_STATUS_PANIC,
    }
}

/// The scenario's reference at time `t_s`: the controller must come from
/// [`afc_controller_from_scenario`]. Allocation-free.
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
        return AFC_STATUS_NULL_POINTER;
    };
    let Some(reference) = c.reference else { return AFC_STATUS_NO_REFERENCE };
    let p = reference.at(t_s);
    *out = afc_reference_point { pos: p.pos.into(), vel: p.vel.into(), acc: p.acc.into() };
    AFC_STATUS_OK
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
        None => AFC_STATUS_NULL_POINTER,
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
        return AFC_STATUS_NULL_POINTER;
    };
    let s = c.controller.snapshot();
    *out = afc_snapshot {
        version: s.version,
        law: s.law as u32,
        theta: s.theta,
        cycles: s.cycles,
        last_effort: s.last_effort,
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
        };
        match c.controller.restore(&snapshot) {
            Ok(()) => AFC_STATUS_OK,
            Err(e) => fail(AFC_STATUS_RESTORE, e),
        }
    })
}

/// A link waiting for its first sample; `*out` is a handle to free with [`afc_link_free`].
///
/// # Safety
/// `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_link_new(
    period_ns: u64,
    lost_after_periods: u64,
    out: *mut *mut afc_link,
) -> afc_status {
    guarded(|| {
        if out.is_null() {
            return fail(AFC_STATUS_NULL_POINTER, "afc_link_new: out is null");
        }
        if period_ns == 0 {
            return fail(AFC_STATUS_CONFIG, "afc_link_new: period_ns = 0, expected > 0");
        }
        let link = Link::new(LinkSettings { period_ns, lost_after_periods });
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
    if !link.is_null() {
        // SAFETY: a handle from Box::into_raw, by the caller's contract.
        drop(unsafe { Box::from_raw(link) });
    }
}

/// Offers a received sample; call it for every sample received since the last cycle. Returns
/// an [`afc_offer`] (or `u32::MAX` for a null pointer). Allocation-free.
///
/// # Safety
/// `link` is null or a live handle; `sample` is null or points to an `afc_link_sample`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_link_offer(link: *mut afc_link, sample: *const afc_link_sample) -> u32 {
    // SAFETY: the caller's contract.
    let (Some(l), Some(s)) = (unsafe { (link.as_mut(), sample.as_ref()) }) else { return u32::MAX };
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
    (match l.link.offer(&sample) {
        Offer::Accepted => afc_offer::AFC_OFFER_ACCEPTED,
        Offer::Implausible => afc_offer::AFC_OFFER_IMPLAUSIBLE,
        Offer::WrongPeriod => afc_offer::AFC_OFFER_WRONG_PERIOD,
        Offer::Old => afc_offer::AFC_OFFER_OLD,
    }) as u32
}

/// One cycle of the link: steps the controller on the newest sample offered, with the
/// controller's scenario reference, or holds. Allocation-free.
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
        return AFC_STATUS_NULL_POINTER;
    };
    let Some(reference) = c.reference else { return AFC_STATUS_NO_REFERENCE };
    let timing = Timing { deadline_ns, wake_ns, skipped };
    let Ok(cycle) = catch_unwind(AssertUnwindSafe(|| l.link.cycle(&mut c.controller, &reference, timing)))
    else {
        return AFC_STATUS_PANIC;
    };
    *out = afc_cycle {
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
    };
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
        None => AFC_STATUS_NULL_POINTER,
    }
}

/// The emulator of a scenario's plant, at rest at the scenario's start: the robot's stand-in.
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
/// # Safety
/// `plant` is null or a handle from this library, not used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_plant_free(plant: *mut afc_plant) {
    if !plant.is_null() {
        // SAFETY: a handle from Box::into_raw, by the caller's contract.
        drop(unsafe { Box::from_raw(plant) });
    }
}

fn plant_state(s: &plant::PlantSample) -> afc_plant_state {
    let bits = |b: [bool; 3]| b.iter().enumerate().map(|(j, &x)| u32::from(x) << j).sum();
    afc_plant_state {
        time_s: s.time_s,
        q: s.q.into(),
        q_measured: s.q_measured.into(),
        qd: s.qd.into(),
        x: s.x.into(),
        xd: s.xd.into(),
        applied_effort: s.applied_effort.into(),
        joint_torque_nm: s.joint_torque_nm.into(),
        motor_current_a: s.motor_current_a.into(),
        motor_voltage_v: s.motor_voltage_v.into(),
        braked: bits(s.braked),
        saturated: bits(s.saturated),
        at_end_stop: bits(s.at_end_stop),
    }
}

/// What the emulator's sensors show now.
///
/// # Safety
/// `plant` is null or a live handle; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_plant_sample(plant: *const afc_plant, out: *mut afc_plant_state) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(p), Some(out)) = (unsafe { (plant.as_ref(), out.as_mut()) }) else {
        return AFC_STATUS_NULL_POINTER;
    };
    *out = plant_state(&p.plant.sample());
    AFC_STATUS_OK
}

/// Advances the emulator one period with `effort` (3 values, joint sense) held throughout.
/// A non-finite effort or a diverging step is refused and nothing changes.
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
        return AFC_STATUS_NULL_POINTER;
    };
    if effort.is_null() {
        return AFC_STATUS_NULL_POINTER;
    }
    // SAFETY: non-null, 3 doubles by the caller's contract.
    let effort = Vector3::from(unsafe { *effort.cast::<[f64; 3]>() });
    match catch_unwind(AssertUnwindSafe(|| p.plant.tick(&effort))) {
        Ok(Ok(sample)) => {
            *out = plant_state(&sample);
            AFC_STATUS_OK
        }
        Ok(Err(e)) => fail(AFC_STATUS_PLANT, e),
        Err(_) => AFC_STATUS_PANIC,
    }
}

/// The emulator's unit of command, drive limits and period.
///
/// # Safety
/// `plant` is null or a live handle; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_plant_drives(plant: *const afc_plant, out: *mut afc_drives) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(p), Some(out)) = (unsafe { (plant.as_ref(), out.as_mut()) }) else {
        return AFC_STATUS_NULL_POINTER;
    };
    *out = afc_drives {
        effort_kind: match p.plant.config().actuation {
            plant::EffortKind::Voltage => PUMA_EFFORT_VOLTAGE,
            plant::EffortKind::Torque => PUMA_EFFORT_TORQUE,
        },
        effort_limit: p.plant.actuators().map(|a| a.limit()),
        period_s: p.plant.config().period_s,
    };
    AFC_STATUS_OK
}

/// Engages (bit set) or releases the brake of each joint; engaging stops the joint at once.
///
/// # Safety
/// `plant` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_plant_set_brake(plant: *mut afc_plant, joints: u32) -> afc_status {
    // SAFETY: the caller's contract.
    let Some(p) = (unsafe { plant.as_mut() }) else { return AFC_STATUS_NULL_POINTER };
    p.plant.set_brake(core::array::from_fn(|j| joints & (1 << j) != 0));
    AFC_STATUS_OK
}
