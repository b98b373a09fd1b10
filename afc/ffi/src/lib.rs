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

mod controller;
mod link;
mod plant;
mod wire;

pub use controller::*;
pub use link::*;
pub use plant::*;
pub use wire::*;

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

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

/// Records `message` as this thread's last error and returns `status` (error paths only: it
/// allocates).
pub(crate) fn fail_with<S>(status: S, message: impl std::fmt::Display) -> S {
    let text = CString::new(message.to_string().replace('\0', " ")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = text);
    status
}

pub(crate) fn fail(status: afc_status, message: impl std::fmt::Display) -> afc_status {
    fail_with(status, message)
}

/// Runs `f`, turning a panic into [`afc_status::AFC_STATUS_PANIC`].
pub(crate) fn guarded(f: impl FnOnce() -> afc_status) -> afc_status {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|_| fail(AFC_STATUS_PANIC, "a bug: a panic inside afc"))
}

/// # Safety
/// `p` is null or points to a NUL-terminated string.
pub(crate) unsafe fn text<'a>(p: *const c_char) -> Result<&'a str, afc_status> {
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
