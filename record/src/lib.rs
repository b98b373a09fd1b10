//! What a run leaves behind, shared by the offline simulator (`sim`) and the monitor:
//!
//! - [`TraceRow`], one controller period, and [`csv`], `trace.csv` written as the run goes;
//! - [`metrics`], the summary's tracking figures, computed as the rows stream in fixed memory;
//! - [`hgrm`], latency histograms and their percentiles;
//! - [`report`], the typed reports of the plant and the controller (`plant.json`,
//!   `controller.json`);
//! - [`snapshot`], the controller's learned state on disk;
//! - [`summary`], the trio's `summary.json`, typed.

#![warn(missing_docs)]

pub mod csv;
pub mod hgrm;
pub mod metrics;
pub mod report;
pub mod row;
pub mod snapshot;
pub mod summary;

pub use metrics::{Summariser, Summary};
pub use row::TraceRow;
