//! The controller's learned state on disk, kept by the monitor so that a restarted controller
//! resumes its learning (`puma-controller run --restore FILE`): the loop itself does no file
//! I/O. The monitor sees theta in every telemetry sample; about once a second it writes the
//! newest as an `afc::Snapshot` in JSON, atomically (a temporary file, then a rename), so a
//! reader never sees half a file, even if the monitor is killed while writing. The file is
//! private (0600, written without following a link); a reader takes it only when it is this
//! user's, not writable by group or others, and not larger than [`crate::MAX_REPORT_BYTES`].

use std::io::Write;
use std::path::Path;

/// The file name, in the run's folder.
pub const FILE_NAME: &str = "theta_snapshot.json";

/// Writes `snapshot` to `path` atomically: `path` holds the old snapshot or the new one.
pub fn write_atomically(path: &Path, snapshot: &afc::Snapshot) -> std::io::Result<()> {
    let tmp = path.with_extension("json.tmp");
    let mut file = safefile::create_private(&tmp).map_err(std::io::Error::other)?;
    serde_json::to_writer_pretty(&mut file, snapshot)?;
    file.write_all(b"\n")?;
    file.sync_all()?;
    std::fs::rename(&tmp, path)
}

/// Reads a snapshot file; the error says what is wrong with it.
pub fn read(path: &Path) -> Result<afc::Snapshot, crate::ReadError> {
    let text = safefile::read_private_to_string(path, crate::MAX_REPORT_BYTES)?;
    serde_json::from_str(&text).map_err(|source| crate::ReadError::Json {
        path: path.to_path_buf(),
        what: "not a controller snapshot",
        source,
    })
}
