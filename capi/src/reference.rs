//! The reference trajectories of the paper (`afc::Reference`) as a value a host fills in and
//! evaluates itself: the upstream of a controller that takes its reference from the host
//! (`afc_link_cycle_at`, or `afc_step`'s `ref_*`), with the same numbers as the simulator's.

use crate::{afc_reference_point, afc_status, fail, fail_static, guarded};
use afc_core::{CirclePhase, ConfigError, Reference};
use afc_status::*;

/// The shape of a reference (the `kind` field).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum afc_reference_kind {
    /// Joint space: `q_d = q0 + A (1 - cos(pi t / T)) / 2` (simulation A).
    AFC_REFERENCE_JOINT_COSINE = 0,
    /// Task space: the wrist centre on a circle, `x = cx + R sin(phi)`, `y = cy + R cos(phi)`,
    /// `z = cz` (paper eq. 21; simulations B-D).
    AFC_REFERENCE_CIRCLE = 1,
}

/// How the circle's phase starts (the `phase` field).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum afc_circle_phase {
    /// The paper's `phi = omega t`: full speed from `t = 0`.
    AFC_PHASE_PAPER = 0,
    /// `phi = omega (t - tau (1 - exp(-t / tau)))`: the same circle without the jump in speed.
    AFC_PHASE_SMOOTHED = 1,
}

/// A reference trajectory (`afc::Reference`; a scenario file's `[reference]` keys). The fields
/// of the other kind are ignored.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct afc_reference {
    /// An [`afc_reference_kind`].
    pub kind: u32,
    /// Circle: centre (m, shoulder frame).
    pub center_m: [f64; 3],
    /// Circle: radius `R` (m).
    pub radius_m: f64,
    /// Circle: angular rate `omega` at full speed (rad/s).
    pub rate_rad_s: f64,
    /// Circle: an [`afc_circle_phase`].
    pub phase: u32,
    /// Circle: `tau` of the smoothed phase (s).
    pub smoothing_tau_s: f64,
    /// Joint cosine: start `q0` (rad).
    pub q0_rad: [f64; 3],
    /// Joint cosine: amplitude `A` (rad).
    pub amplitude_rad: [f64; 3],
    /// Joint cosine: half period `T` (s).
    pub half_period_s: f64,
}

fn to_c(r: &Reference) -> afc_reference {
    let mut out = afc_reference {
        kind: afc_reference_kind::AFC_REFERENCE_CIRCLE as u32,
        center_m: [0.0; 3],
        radius_m: 0.0,
        rate_rad_s: 0.0,
        phase: afc_circle_phase::AFC_PHASE_PAPER as u32,
        smoothing_tau_s: 1.0,
        q0_rad: [0.0; 3],
        amplitude_rad: [0.0; 3],
        half_period_s: 1.0,
    };
    match *r {
        Reference::JointCosine { q0_rad, amplitude_rad, half_period_s } => {
            out.kind = afc_reference_kind::AFC_REFERENCE_JOINT_COSINE as u32;
            (out.q0_rad, out.amplitude_rad, out.half_period_s) = (q0_rad, amplitude_rad, half_period_s);
        }
        Reference::Circle { center_m, radius_m, rate_rad_s, phase, smoothing_tau_s } => {
            (out.center_m, out.radius_m, out.rate_rad_s, out.smoothing_tau_s) =
                (center_m, radius_m, rate_rad_s, smoothing_tau_s);
            out.phase = match phase {
                CirclePhase::Paper => afc_circle_phase::AFC_PHASE_PAPER as u32,
                CirclePhase::Smoothed => afc_circle_phase::AFC_PHASE_SMOOTHED as u32,
            };
        }
    }
    out
}

/// The core's reference, or which enumeration field has no such value.
fn from_c(r: &afc_reference) -> Result<Reference, &'static core::ffi::CStr> {
    match r.kind {
        0 => Ok(Reference::JointCosine {
            q0_rad: r.q0_rad,
            amplitude_rad: r.amplitude_rad,
            half_period_s: r.half_period_s,
        }),
        1 => Ok(Reference::Circle {
            center_m: r.center_m,
            radius_m: r.radius_m,
            rate_rad_s: r.rate_rad_s,
            phase: match r.phase {
                0 => CirclePhase::Paper,
                1 => CirclePhase::Smoothed,
                _ => return Err(c"afc_reference.phase: not an afc_circle_phase"),
            },
            smoothing_tau_s: r.smoothing_tau_s,
        }),
        _ => Err(c"afc_reference.kind: not an afc_reference_kind"),
    }
}

/// Fills `out` with the reference of one of the paper's runs: simulation A's joint trajectory,
/// or the circle of B, C and D (`AFC_PRESET_*`).
///
/// # Safety
/// `out` is null or writable for one `afc_reference`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_reference_preset(preset: u32, out: *mut afc_reference) -> afc_status {
    let reference = match preset {
        0 => Reference::paper_joint(),
        1..=3 => Reference::paper_circle(),
        _ => return fail_static(AFC_STATUS_BAD_ENUM, c"afc_reference_preset: preset is not an afc_preset"),
    };
    // SAFETY: the caller's contract.
    match unsafe { out.as_mut() } {
        Some(out) => {
            *out = to_c(&reference);
            AFC_STATUS_OK
        }
        None => fail_static(AFC_STATUS_NULL_POINTER, c"afc_reference_preset: out is null"),
    }
}

/// Checks a reference: `AFC_STATUS_CONFIG` naming the field (`reference.radius_m` ...),
/// `AFC_STATUS_BAD_ENUM`, or `AFC_STATUS_OK`.
///
/// # Safety
/// `reference` is null or points to an `afc_reference`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_reference_validate(reference: *const afc_reference) -> afc_status {
    guarded(|| {
        // SAFETY: the caller's contract.
        let Some(r) = (unsafe { reference.as_ref() }) else {
            return fail(AFC_STATUS_NULL_POINTER, "afc_reference_validate: reference is null");
        };
        match from_c(r) {
            Err(what) => fail_static(AFC_STATUS_BAD_ENUM, what),
            Ok(reference) => match reference.validate() {
                Ok(()) => AFC_STATUS_OK,
                Err(ConfigError::OutOfRange { key, value, expected }) => fail(
                    AFC_STATUS_CONFIG,
                    format!("`reference.{key}` = {value} is out of range: expected {expected}"),
                ),
                Err(e) => fail(AFC_STATUS_CONFIG, format!("reference: {e}")),
            },
        }
    })
}

/// The reference at time `t_s` (s from its start): the numbers the simulator uses, to the bit.
/// Allocation-free; a reference [`afc_reference_validate`] refuses is refused here too
/// (`AFC_STATUS_CONFIG` or `AFC_STATUS_BAD_ENUM`, with a static message), and a non-finite
/// `t_s` is `AFC_STATUS_CONFIG`.
///
/// # Safety
/// `reference` is null or points to an `afc_reference`; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn afc_reference_eval(
    reference: *const afc_reference,
    t_s: f64,
    out: *mut afc_reference_point,
) -> afc_status {
    // SAFETY: the caller's contract.
    let (Some(r), Some(out)) = (unsafe { (reference.as_ref(), out.as_mut()) }) else {
        return fail_static(
            AFC_STATUS_NULL_POINTER,
            c"afc_reference_eval: a null pointer (reference or out)",
        );
    };
    let reference = match from_c(r) {
        Ok(reference) => reference,
        Err(what) => return fail_static(AFC_STATUS_BAD_ENUM, what),
    };
    if reference.validate().is_err() {
        return fail_static(
            AFC_STATUS_CONFIG,
            c"afc_reference_eval: the reference is out of range (afc_reference_validate names the field)",
        );
    }
    if !t_s.is_finite() {
        return fail_static(AFC_STATUS_CONFIG, c"afc_reference_eval: t_s is not finite");
    }
    let p = reference.at(t_s);
    *out = afc_reference_point { pos: p.pos.into(), vel: p.vel.into(), acc: p.acc.into() };
    AFC_STATUS_OK
}
