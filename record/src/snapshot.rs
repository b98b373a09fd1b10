//! The controller's learned state on disk, kept by the monitor so that a restarted controller
//! resumes its learning (`puma-controller run --restore FILE`): the loop itself does no file
//! I/O. The monitor sees theta in every telemetry sample; about once a second it writes the
//! newest as an `afc::Snapshot` in JSON, atomically (a temporary file, then a rename), so a
//! reader never sees half a file, even if the monitor is killed while writing.

use std::io::Write;
use std::path::Path;

/// The file name, in the run's folder.
pub const FILE_NAME: &str = "theta_snapshot.json";

/// Writes `snapshot` to `path` atomically: `path` holds the old snapshot or the new one.
pub fn write_atomically(path: &Path, snapshot: &afc::Snapshot) -> std::io::Result<()> {
    let tmp = path.with_extension("json.tmp");
    let mut file = std::fs::File::create(&tmp)?;
    serde_json::to_writer_pretty(&mut file, snapshot)?;
    file.write_all(b"\n")?;
    file.sync_all()?;
    std::fs::rename(&tmp, path)
}

/// Reads a snapshot file; the error says what is wrong with it.
pub fn read(path: &Path) -> Result<afc::Snapshot, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("reading {}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: not a controller snapshot: {e}", path.display()))
}
