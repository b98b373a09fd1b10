//! The C ABI of the `afc` controller core: `libafc`.
//!
//! Configure off the real-time path (these may fail and allocate): [`afc_controller_new`] from
//! an [`afc_config`] (see [`afc_config_preset`], and [`afc_config_validate`] to check one
//! without a controller), or `afc_controller_from_scenario` from a scenario file's text. Then,
//! every period, [`afc_step`]: no allocation, no system call, no lock, never unwinding across
//! the boundary. [`afc_reset`], [`afc_snapshot_take`] and [`afc_restore`] hand the learned
//! state over; [`afc_controller_free`] ends it. [`afc_model_forward`] and
//! [`afc_model_jacobian`] give the controller's own kinematic model. [`afc_reference_preset`]
//! and [`afc_reference_eval`] give the paper's reference trajectories, for a host that makes its
//! own reference.
//!
//! The link logic ([`afc_link_new`], [`afc_link_offer`], [`afc_link_cycle`],
//! [`afc_link_cycle_at`]) is the one the trio's controller node runs: a C host that receives
//! plant samples itself gets acquisition, staleness, loss and re-acquisition from it.
//!
//! **What a build holds.** The default build is the controller alone (the core `afc`,
//! `kinematics` and `libm`). Cargo features add the optional parts, each guarded in the header
//! by a define the build sets: an installed library's `afc_features.h`, beside `afc.h`, defines
//! those it holds (a program compiled against the source tree's header defines them itself):
//! - `scenario` (`AFC_FEATURE_SCENARIO`): configuration from a scenario file's text, the
//!   built-in scenarios;
//! - `emulator` (`AFC_FEATURE_EMULATOR`, with `scenario`): the PUMA 560 emulator
//!   (`afc_plant_*`), the stand-in for a robot's drives in closed-loop examples;
//! - `wire` (`AFC_FEATURE_WIRE`): the trio's wire contract over iceoryx2 (`puma_*`).
//!
//! **Errors.** Every function returns a status; every call that fails sets the message of
//! [`afc_last_error`] to its own (on the real-time paths a static string, so still no
//! allocation). A null pointer is [`afc_status::AFC_STATUS_NULL_POINTER`], never a crash. A
//! Rust panic (a bug) is caught at the boundary and returned as
//! [`afc_status::AFC_STATUS_PANIC`].
//!
//! **Threads.** An object (`afc_controller`, `afc_link`, `afc_plant`, `puma_wire`) is used by
//! one thread at a time: the library takes no lock. It may move between threads, as
//! ros2_control configures on one thread and updates on the real-time one, provided the host
//! orders the hand-over (a mutex or the thread start does). The last error is per thread:
//! read it on the thread of the failing call.

// The C names are the ABI.
#![allow(non_camel_case_types)]

mod controller;
#[cfg(feature = "emulator")]
mod drive;
mod link;
#[cfg(feature = "emulator")]
mod plant;
mod reference;
#[cfg(feature = "wire")]
mod wire;

pub use controller::*;
#[cfg(feature = "emulator")]
pub use drive::*;
pub use link::*;
#[cfg(feature = "emulator")]
pub use plant::*;
pub use reference::*;
#[cfg(feature = "wire")]
pub use wire::*;

use std::cell::RefCell;
use std::ffi::{CStr, CString, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// The library's major version (`afc_version`). 0: every minor version may break the ABI.
pub const AFC_VERSION_MAJOR: u32 = 0;
/// The library's minor version.
pub const AFC_VERSION_MINOR: u32 = 4;
/// The library's patch version.
pub const AFC_VERSION_PATCH: u32 = 0;
/// Format version of `afc_snapshot`: a snapshot of another format is refused by `afc_restore`.
pub const AFC_SNAPSHOT_VERSION: u32 = 2;
/// Joints the controller drives.
pub const AFC_JOINTS: usize = 3;
/// Fuzzy rules per joint (the rule centres `theta` of a joint).
pub const AFC_RULES: usize = 9;

const _: () = {
    assert!(AFC_SNAPSHOT_VERSION == afc_core::controller::SNAPSHOT_VERSION);
    assert!(AFC_RULES == afc_core::fuzzy::RULES);
};

/// `afc_drives.effort_kind`, `puma_command_v1.kind`: volts, joint sense.
pub const PUMA_EFFORT_VOLTAGE: u32 = 0;
/// `afc_drives.effort_kind`, `puma_command_v1.kind`: newton metres at the joint.
pub const PUMA_EFFORT_TORQUE: u32 = 1;

const fn parse_u32(s: &str) -> u32 {
    let (bytes, mut i, mut n) = (s.as_bytes(), 0, 0u32);
    while i < bytes.len() {
        n = n * 10 + (bytes[i] - b'0') as u32;
        i += 1;
    }
    n
}

// The header's numbers are this package's version.
const _: () = {
    assert!(AFC_VERSION_MAJOR == parse_u32(env!("CARGO_PKG_VERSION_MAJOR")));
    assert!(AFC_VERSION_MINOR == parse_u32(env!("CARGO_PKG_VERSION_MINOR")));
    assert!(AFC_VERSION_PATCH == parse_u32(env!("CARGO_PKG_VERSION_PATCH")));
};

macro_rules! features {
    ($($feature:literal),*) => {
        concat!(env!("CARGO_PKG_VERSION"), " controller", $(" ", $feature,)* "\0")
    };
}

/// The version and the parts of this build, e.g. "0.4.0 controller scenario emulator".
const DESCRIPTION: &str =
    match (cfg!(feature = "scenario"), cfg!(feature = "emulator"), cfg!(feature = "wire")) {
        (true, true, true) => features!("scenario", "emulator", "wire"),
        (true, true, false) => features!("scenario", "emulator"),
        (true, false, true) => features!("scenario", "wire"),
        (true, false, false) => features!("scenario"),
        (false, _, true) => features!("wire"),
        (false, _, false) => features!(),
    };

/// The library's version, `MAJOR * 10000 + MINOR * 100 + PATCH` of the build that is running
/// (compare with `AFC_VERSION_*` of the header a host was compiled with); `text`, if not null,
/// receives the version and the parts built, e.g. "0.4.0 controller scenario emulator".
///
/// # Safety
/// `text` is null or writable for one pointer; the string it receives is static.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_version(text: *mut *const c_char) -> u32 {
    if !text.is_null() {
        // SAFETY: checked non-null; writable by the caller's contract.
        unsafe { *text = cstr_of(DESCRIPTION).as_ptr() };
    }
    AFC_VERSION_MAJOR * 10000 + AFC_VERSION_MINOR * 100 + AFC_VERSION_PATCH
}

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
    /// A scenario text could not be read: [`afc_last_error`] names the key and the line of
    /// the text, e.g. "scenario:12: `controller.gamma` = -1 is out of range: ...": for a value
    /// out of range or ruled out, the line where the key is written; for bad TOML, an
    /// unknown key or a wrong type, the line where parsing stopped.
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

/// This thread's last error: a static message (the real-time paths) or a formatted one (the
/// configuring calls). The formatted text is kept when a static message replaces it, so that
/// setting a static one never frees, and the first use allocates nothing either.
struct LastError {
    formatted: Option<CString>,
    current: &'static CStr,
    /// The formatted text is the current one.
    formatted_current: bool,
}

thread_local! {
    static LAST_ERROR: RefCell<LastError> =
        const { RefCell::new(LastError { formatted: None, current: c"", formatted_current: false }) };
}

/// Records `message` as this thread's last error and returns `status` (configuring paths: it
/// allocates).
pub(crate) fn fail_with<S>(status: S, message: impl std::fmt::Display) -> S {
    let text = CString::new(message.to_string().replace('\0', " ")).unwrap_or_default();
    LAST_ERROR.with(|e| {
        let mut e = e.borrow_mut();
        e.formatted = Some(text);
        e.formatted_current = true;
    });
    status
}

pub(crate) fn fail(status: afc_status, message: impl std::fmt::Display) -> afc_status {
    fail_with(status, message)
}

/// Records a static message as this thread's last error and returns `status`: for the
/// real-time paths, which must not allocate.
pub(crate) fn fail_static<S>(status: S, message: &'static CStr) -> S {
    LAST_ERROR.with(|e| {
        let mut e = e.borrow_mut();
        e.current = message;
        e.formatted_current = false;
    });
    status
}

/// Frees a handle this library made with `Box::into_raw` (null is ignored).
///
/// # Safety
/// `p` is null or such a handle, not used afterwards.
pub(crate) unsafe fn free_handle<T>(p: *mut T) {
    if !p.is_null() {
        // SAFETY: a handle from Box::into_raw, by the caller's contract.
        drop(unsafe { Box::from_raw(p) });
    }
}

/// Runs `f`, turning a panic into [`afc_status::AFC_STATUS_PANIC`].
pub(crate) fn guarded(f: impl FnOnce() -> afc_status) -> afc_status {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|_| fail(AFC_STATUS_PANIC, "a bug: a panic inside afc"))
}

/// # Safety
/// `p` is null or points to a NUL-terminated string.
#[cfg(feature = "scenario")]
pub(crate) unsafe fn text<'a>(p: *const c_char) -> Result<&'a str, afc_status> {
    if p.is_null() {
        return Err(fail(AFC_STATUS_NULL_POINTER, "a string argument is null"));
    }
    // SAFETY: non-null and NUL-terminated by the caller's contract.
    unsafe { CStr::from_ptr(p) }.to_str().map_err(|e| fail(AFC_STATUS_SCENARIO, format!("not UTF-8: {e}")))
}

/// The message of the last failing call on this thread ("" if none): every call that fails
/// sets it. Valid until the next failing call on the same thread.
#[unsafe(no_mangle)]
pub extern "C" fn afc_last_error() -> *const c_char {
    LAST_ERROR.with(|e| {
        let e = e.borrow();
        match (&e.formatted, e.formatted_current) {
            (Some(text), true) => text.as_ptr(),
            _ => e.current.as_ptr(),
        }
    })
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
/// NUL-terminated TOML string for `afc_controller_from_scenario` and `afc_plant_from_scenario`.
///
/// In the `scenario` build only (`AFC_FEATURE_SCENARIO`).
///
/// # Safety
/// `name` is null or a NUL-terminated string.
#[cfg(feature = "scenario")]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_builtin_scenario(name: *const c_char) -> *const c_char {
    static TEXTS: [(&str, &CStr); 6] = [
        ("A", cstr_of(concat!(include_str!("../../scenarios/A.toml"), "\0"))),
        ("B", cstr_of(concat!(include_str!("../../scenarios/B.toml"), "\0"))),
        ("C", cstr_of(concat!(include_str!("../../scenarios/C.toml"), "\0"))),
        ("D", cstr_of(concat!(include_str!("../../scenarios/D.toml"), "\0"))),
        ("E", cstr_of(concat!(include_str!("../../scenarios/E.toml"), "\0"))),
        ("D-torque", cstr_of(concat!(include_str!("../../scenarios/D-torque.toml"), "\0"))),
    ];
    // SAFETY: the caller's contract.
    let Ok(name) = (unsafe { text(name) }) else { return std::ptr::null() };
    TEXTS.iter().find(|(n, _)| *n == name).map_or(std::ptr::null(), |(_, t)| t.as_ptr())
}

const fn cstr_of(s: &'static str) -> &'static CStr {
    match CStr::from_bytes_with_nul(s.as_bytes()) {
        Ok(c) => c,
        Err(_) => panic!("a static text holds a NUL byte inside, or none at its end"),
    }
}
