//! The errors of the core: configuration (at configure time) and restore.

/// What can be wrong with a configuration. Found once, in [`crate::Controller::new`] (or
/// [`crate::Reference::validate`]); never in the real-time step.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A setting is out of its range.
    #[error("`{key}` = {value} is out of range: expected {expected}")]
    OutOfRange {
        /// Which setting, as named in a scenario file's section (`gamma`, `radius_m`).
        key: &'static str,
        /// The offending value.
        value: f64,
        /// What is allowed.
        expected: &'static str,
    },
    /// The controller's kinematic model could not be built.
    #[error("the controller's kinematic model: {0}")]
    Kinematics(#[from] kinematics::KinematicsError),
    /// A setting that the rest of the configuration rules out.
    #[error("`{key}` = {value}: {why}")]
    Incompatible {
        /// Which setting (`estimator.kind`).
        key: &'static str,
        /// Its value, as named in a scenario file.
        value: &'static str,
        /// Why it cannot be, and what to change.
        why: &'static str,
    },
}

impl ConfigError {
    /// The setting's name, if the error is about one.
    pub fn key(&self) -> Option<&'static str> {
        match self {
            Self::OutOfRange { key, .. } | Self::Incompatible { key, .. } => Some(key),
            Self::Kinematics(_) => Some("dh_factors"),
        }
    }
}

/// Why a snapshot was refused by [`crate::Controller::restore`].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum RestoreError {
    /// The snapshot's format version is not this crate's.
    #[error("snapshot format {found}, expected {expected}")]
    Version {
        /// In the snapshot.
        found: u32,
        /// This crate's.
        expected: u32,
    },
    /// The snapshot was taken from a controller with another update law.
    #[error("snapshot of a controller with the {found:?} law, this one has the {expected:?} law")]
    Law {
        /// In the snapshot.
        found: crate::Law,
        /// This controller's.
        expected: crate::Law,
    },
    /// A rule centre, the last effort or a model factor is NaN or infinite.
    #[error("snapshot holds a non-finite value (joint {joint}, index {index})")]
    NonFinite {
        /// Joint (0-based), or the factor's index (a2, a3, d3, d4) for the model's factors.
        joint: usize,
        /// Rule index (0 to 8), 9 for the last effort, 10 for the model's factors.
        index: usize,
    },
    /// A model factor outside the estimator's box.
    #[error("snapshot's model factor {index} (a2, a3, d3, d4) is {value}, outside the estimator's box")]
    FactorOutsideBox {
        /// The factor's index (0: a2, 1: a3, 2: d3, 3: d4).
        index: usize,
        /// Its value.
        value: f64,
    },
}
