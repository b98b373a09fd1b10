//! Where a trio's shared resources live: a directory that its user alone can enter.
//!
//! Whoever can write into iceoryx2's root can command the arm: iceoryx2 opens an existing
//! directory or service as it finds it, checking mode bits but never the owner, so a root
//! another user made first (iceoryx2's default is the world-shared `/tmp/iceoryx2`) would
//! carry the trio's commands through that user's files. The trio therefore builds its
//! iceoryx2 configuration in code (no `./config/iceoryx2.toml` is read) and roots it in a
//! private directory, checked before every use:
//!
//! | in order | directory |
//! | --- | --- |
//! | `$PUMA_RUNTIME_DIR` | as named (it must pass the checks, or the trio refuses to start) |
//! | `$RUNTIME_DIRECTORY` | a systemd unit's `RuntimeDirectory=puma`, i.e. `/run/puma` |
//! | `$XDG_RUNTIME_DIR/puma` | the user's session directory, when it is the user's own |
//! | `/run/puma` | root without a session |
//! | `<temp>/puma-<uid>` | any other user |
//!
//! The checks ([`safefile::check_private_dir`]): owned by the effective uid, not a symbolic
//! link, a directory, not writable by group or others. The directory is created mode 0700
//! where it is missing. The shared-memory segments, which live in `/dev/shm` beside every other user's,
//! carry a per-uid prefix (`puma<uid>_`).

use safefile::FileError;
use std::path::{Path, PathBuf};

/// The trio's runtime directory (see the module doc), created where it is missing and
/// checked ([`safefile::out_dir`]: a folder of this user alone).
pub fn runtime_dir() -> Result<PathBuf, FileError> {
    let env = |k| std::env::var_os(k).filter(|v| !v.is_empty()).map(PathBuf::from);
    if let Some(dir) = env("PUMA_RUNTIME_DIR") {
        return safefile::out_dir(&dir);
    }
    if let Some(dir) = env("RUNTIME_DIRECTORY") {
        return safefile::out_dir(&dir);
    }
    // A session directory that is not this user's (sudo keeps the caller's) is passed over.
    if let Some(session) = env("XDG_RUNTIME_DIR")
        && safefile::check_private_dir(&session).is_ok()
    {
        return safefile::out_dir(&session.join("puma"));
    }
    let uid = safefile::effective_uid();
    if uid == 0 {
        return safefile::out_dir(Path::new("/run/puma"));
    }
    safefile::out_dir(&std::env::temp_dir().join(format!("puma-{uid}")))
}

/// The prefix of the trio's shared-memory segments: per uid, so that no other user's
/// segments share their names.
pub fn shm_prefix() -> String {
    format!("puma{}_", safefile::effective_uid())
}
