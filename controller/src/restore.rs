//! A snapshot from a file, checked before it is restored: the learned rule centres and the last
//! effort steer the arm's first commands, so a value no run could have learned is refused.
//!
//! The bound is the drive's acceptance bound, [`MAX_EFFORT_FACTOR`] times its limit: the drive
//! rejects a command beyond it as absurd (`plant::drive::ABSURD_FACTOR`; a test keeps the two
//! equal). Not the limit itself: learned centres exceed it in ordinary runs (the effort is a
//! convex combination of them, saturated by the drive): D reaches 68 V against the 40 V drives,
//! D-torque 2 565 N m (`puma-sim run`, the trace's theta columns).

use afc::Snapshot;

/// A rule centre or last effort beyond this many times the drive's limit is refused.
pub const MAX_EFFORT_FACTOR: f64 = 1000.0;

/// The bound where the drive's limit is not known to the controller (torque drives: the
/// limit depends on the gears, which are the plant's): a million N m or V.
pub const UNKNOWN_LIMIT_BOUND: f64 = 1e6;

/// A snapshot value beyond the bound.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "snapshot field {field} (joint {joint}) is {value}, beyond {bound} (the drive's acceptance bound): refused"
)]
pub struct OutOfBounds {
    /// `theta[k]` or `last_effort`.
    pub field: &'static str,
    /// Joint, from 1.
    pub joint: usize,
    /// The value.
    pub value: f64,
    /// The bound.
    pub bound: f64,
}

/// Checks every rule centre and the last effort of `s` against the drive's limits (`None`:
/// not known, [`UNKNOWN_LIMIT_BOUND`]).
pub fn check_bounds(s: &Snapshot, limits: Option<[f64; 3]>) -> Result<(), OutOfBounds> {
    const THETA: [&str; 9] = [
        "theta[0]", "theta[1]", "theta[2]", "theta[3]", "theta[4]", "theta[5]", "theta[6]", "theta[7]",
        "theta[8]",
    ];
    for j in 0..3 {
        let bound = limits.map_or(UNKNOWN_LIMIT_BOUND, |l| MAX_EFFORT_FACTOR * l[j]);
        let out = |field, value: f64| {
            (value.abs() > bound).then_some(OutOfBounds { field, joint: j + 1, value, bound })
        };
        if let Some(e) = s.theta[j].iter().enumerate().find_map(|(k, &v)| out(THETA[k], v)) {
            return Err(e);
        }
        if let Some(e) = out("last_effort", s.last_effort[j]) {
            return Err(e);
        }
    }
    Ok(())
}
