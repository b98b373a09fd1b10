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
pub mod files;
pub mod hgrm;
pub mod metrics;
pub mod report;
pub mod row;
pub mod snapshot;
pub mod summary;

pub use metrics::{Summariser, Summary};
pub use row::TraceRow;

/// The most a report, a summary or a snapshot may weigh when read back (64 MiB): the files
/// are a few kB; a larger one is not one of them.
pub const MAX_REPORT_BYTES: u64 = 64 << 20;

/// Why a file of a run could not be read back.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be read (missing, not a regular file, too large, not ours).
    #[error("reading {0}")]
    File(#[from] safefile::FileError),
    /// Not the JSON it should be.
    #[error("{}: {what}: {source}", path.display())]
    Json {
        /// The file.
        path: std::path::PathBuf,
        /// What it should have been.
        what: &'static str,
        /// serde's error.
        source: serde_json::Error,
    },
}
