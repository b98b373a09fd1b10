//! The offline simulator: scenario files, the lockstep runner of the real controller and
//! plant code, metrics, figures and Monte Carlo sweeps. Binary `puma-sim`.

#![warn(missing_docs)]

pub mod commands;
pub mod error;
pub mod figures;
pub mod output;
pub mod progress;
pub mod run;
pub mod setup;
pub mod sweep;
pub mod tune;

pub use error::SimError;
pub use record::{TraceRow, metrics};
pub use run::{RunResult, run};
pub use scenario::ScenarioError;
pub use setup::Scenario;
