//! The one error type of the controller crate.

/// What can go wrong when configuring the controller.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// A setting is out of its range.
    #[error("controller setting `{key}` = {value} is out of range: expected {expected}")]
    OutOfRange {
        /// Which setting.
        key: &'static str,
        /// The offending value.
        value: f64,
        /// What is allowed.
        expected: &'static str,
    },
    /// The controller's kinematic model could not be built or used.
    #[error("controller kinematic model: {0}")]
    Kinematics(#[from] kinematics::KinematicsError),
}
