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
//! The checks ([`check_private_dir`]): owned by the effective uid, not a symbolic link, a
//! directory, not writable by group or others. The directory is created mode 0700 where it is
//! missing. The shared-memory segments, which live in `/dev/shm` beside every other user's,
//! carry a per-uid prefix (`puma<uid>_`).

use std::os::unix::fs::{DirBuilderExt, MetadataExt};
use std::path::{Path, PathBuf};

/// Why a private directory cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PrivacyError {
    /// Owned by another user.
    #[error(
        "{}: owned by uid {owner}, not by this process's uid {uid}: another user could read and write the trio's channels there (remove it, or name another with PUMA_RUNTIME_DIR)",
        path.display()
    )]
    ForeignOwner {
        /// The directory.
        path: PathBuf,
        /// Its owner.
        owner: u32,
        /// This process's effective uid.
        uid: u32,
    },
    /// A symbolic link (it could be turned to point elsewhere).
    #[error("{}: a symbolic link, not a directory of its own (remove it)", path.display())]
    Symlink {
        /// The link.
        path: PathBuf,
    },
    /// Not a directory.
    #[error("{}: not a directory", path.display())]
    NotADirectory {
        /// The path.
        path: PathBuf,
    },
    /// Writable by group or others.
    #[error(
        "{}: mode {mode:o} lets group or others write into it (chmod 700 it, or remove it)",
        path.display()
    )]
    Writable {
        /// The directory.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
    /// It could not be created or inspected.
    #[error("{}: {message}", path.display())]
    Io {
        /// The directory.
        path: PathBuf,
        /// What the OS said.
        message: String,
    },
}

/// The effective uid of this process.
pub fn effective_uid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// Checks that `path` is a directory of this process's user alone: owned by the effective
/// uid, not a symbolic link, not writable by group or others.
pub fn check_private_dir(path: &Path) -> Result<(), PrivacyError> {
    let meta = std::fs::symlink_metadata(path)
        .map_err(|e| PrivacyError::Io { path: path.to_path_buf(), message: e.to_string() })?;
    let path = path.to_path_buf();
    if meta.file_type().is_symlink() {
        return Err(PrivacyError::Symlink { path });
    }
    if !meta.is_dir() {
        return Err(PrivacyError::NotADirectory { path });
    }
    let uid = effective_uid();
    if meta.uid() != uid {
        return Err(PrivacyError::ForeignOwner { path, owner: meta.uid(), uid });
    }
    let mode = meta.mode() & 0o7777;
    if mode & 0o022 != 0 {
        return Err(PrivacyError::Writable { path, mode });
    }
    Ok(())
}

/// Creates `path` mode 0700 if it is missing (its parent must exist), then checks it.
pub fn private_dir(path: &Path) -> Result<PathBuf, PrivacyError> {
    match std::fs::DirBuilder::new().mode(0o700).create(path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(PrivacyError::Io { path: path.to_path_buf(), message: e.to_string() }),
    }
    check_private_dir(path)?;
    Ok(path.to_path_buf())
}

/// The trio's runtime directory (see the module doc), created where it is missing and
/// checked.
pub fn runtime_dir() -> Result<PathBuf, PrivacyError> {
    let env = |k| std::env::var_os(k).filter(|v| !v.is_empty()).map(PathBuf::from);
    if let Some(dir) = env("PUMA_RUNTIME_DIR") {
        return private_dir(&dir);
    }
    if let Some(dir) = env("RUNTIME_DIRECTORY") {
        return private_dir(&dir);
    }
    // A session directory that is not this user's (sudo keeps the caller's) is passed over.
    if let Some(session) = env("XDG_RUNTIME_DIR")
        && check_private_dir(&session).is_ok()
    {
        return private_dir(&session.join("puma"));
    }
    let uid = effective_uid();
    if uid == 0 {
        return private_dir(Path::new("/run/puma"));
    }
    private_dir(&std::env::temp_dir().join(format!("puma-{uid}")))
}

/// The prefix of the trio's shared-memory segments: per uid, so that no other user's
/// segments share their names.
pub fn shm_prefix() -> String {
    format!("puma{}_", effective_uid())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn scratch(name: &str) -> PathBuf {
        let p = std::env::temp_dir().join(format!("puma-root-test-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        let _ = std::fs::remove_file(&p);
        p
    }

    #[test]
    fn a_new_directory_is_created_owner_only() {
        let p = scratch("new");
        private_dir(&p).unwrap();
        let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o700);
        std::fs::remove_dir(&p).unwrap();
    }

    #[test]
    fn a_writable_directory_a_symlink_and_a_file_are_refused() {
        let p = scratch("writable");
        std::fs::create_dir(&p).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o777)).unwrap();
        assert!(matches!(private_dir(&p), Err(PrivacyError::Writable { mode: 0o777, .. })));
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o750)).unwrap();
        private_dir(&p).unwrap();
        let link = scratch("link");
        std::os::unix::fs::symlink(&p, &link).unwrap();
        let refused = private_dir(&link).unwrap_err();
        assert!(matches!(refused, PrivacyError::Symlink { .. }));
        assert!(refused.to_string().contains(&*link.to_string_lossy()), "{refused}");
        let file = scratch("file");
        std::fs::write(&file, b"").unwrap();
        assert!(matches!(private_dir(&file), Err(PrivacyError::NotADirectory { .. })));
        for f in [&link, &file] {
            std::fs::remove_file(f).unwrap();
        }
        std::fs::remove_dir(&p).unwrap();
    }
}
