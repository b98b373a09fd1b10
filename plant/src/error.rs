//! The one error type of the plant crate.

/// What can go wrong in the plant model or emulator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    /// An input held NaN or an infinity.
    #[error("non-finite {what} on joint {joint}: {value}")]
    NonFinite {
        /// Which quantity (`q`, `qd`, `tau`, `effort`, ...).
        what: &'static str,
        /// Joint number, 1 to 3.
        joint: usize,
        /// The offending value.
        value: f64,
    },
    /// The mass matrix was not positive definite (it always is for finite `q`; this reports
    /// arithmetic that went wrong rather than hiding it).
    #[error("mass matrix not positive definite at q = {q:?}")]
    SingularMassMatrix {
        /// The configuration.
        q: [f64; 3],
    },
    /// The integration produced a non-finite state; the step was not taken.
    #[error("integration diverged at t = {time_s} s: the state became non-finite; the step was rejected")]
    Diverged {
        /// Plant time at the start of the rejected step.
        time_s: f64,
    },
    /// A configuration value is out of its range.
    #[error("plant configuration: {key} = {value} is out of range ({expected})")]
    Config {
        /// Which setting.
        key: &'static str,
        /// The offending value.
        value: f64,
        /// What is allowed.
        expected: &'static str,
    },
    /// A fixed-capacity list is full.
    #[error("too many {what}: at most {capacity}")]
    CapacityExceeded {
        /// What was being added.
        what: &'static str,
        /// The fixed capacity.
        capacity: usize,
    },
}
