//! The one error type of the kinematics crate.

/// What can go wrong in a kinematic query.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    /// An input held NaN or an infinity.
    #[error("non-finite input: {what} = {value}")]
    NonFinite {
        /// Which input (`q`, `qd`, `position`, ...).
        what: &'static str,
        /// The offending value.
        value: f64,
    },
    /// The requested wrist-centre position is outside the arm's reachable shell.
    #[error(
        "position out of reach: distance from the waist axis {radial_m:.4} m (needs > d3 = {d3_m:.4} m), \
         elbow cosine {elbow_cos:.4} (needs |.| <= 1)"
    )]
    Unreachable {
        /// Distance of the point from the waist axis.
        radial_m: f64,
        /// The shoulder offset d3 that the radial distance must exceed.
        d3_m: f64,
        /// Cosine of the elbow angle that the point would need.
        elbow_cos: f64,
    },
    /// A DH length factor was not a finite positive number.
    #[error("DH length factor {name} = {value}: must be finite and > 0")]
    BadFactor {
        /// Which length (`a2`, `a3`, `d3`, `d4`).
        name: &'static str,
        /// The offending value.
        value: f64,
    },
}

/// Returns an error naming the first non-finite component of `v`.
pub(crate) fn check_finite(what: &'static str, v: &[f64]) -> Result<(), KinematicsError> {
    match v.iter().find(|x| !x.is_finite()) {
        Some(&value) => Err(KinematicsError::NonFinite { what, value }),
        None => Ok(()),
    }
}
