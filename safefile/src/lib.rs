//! Files and folders that only the trio's user can enter.
//!
//! What the trio reads steers the arm (a checkpoint says where it stands, a snapshot what the
//! controller has learned, a scenario what it does), and what it writes lands in folders a
//! `/tmp` race could prepare. So:
//!
//! - **Every output** is opened with `O_NOFOLLOW`: a symbolic link planted where a file is
//!   about to be written is refused, not followed ([`create`], [`write`]).
//! - **An output folder** ([`out_dir`]) is created 0700 when new; an existing one must be a
//!   folder of this user that group and others cannot write, and not a symbolic link.
//! - **Private files** (the checkpoint, the controller's snapshot) are created 0600
//!   ([`create_private`], [`write_private`]) and, when read ([`read_private`]), must be this
//!   user's, not writable by group or others, and not a symbolic link.
//! - **Every read** is bounded in size and opened without blocking: a file that is not a
//!   regular file (a FIFO, a device such as `/dev/zero`, a folder) is refused at once instead
//!   of hanging or filling the memory ([`read`], [`read_to_string`]).
//!
//! Errors name the path and what was wrong ([`FileError`]).

#![warn(missing_docs)]

use std::fs::File;
use std::io::{Read, Write};
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// What was wrong with a file or folder.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// Not a regular file (or, for a folder, not a folder).
    #[error("{}: {what}, not a {expected}", path.display())]
    WrongKind {
        /// The path.
        path: PathBuf,
        /// What it is.
        what: &'static str,
        /// What was expected.
        expected: &'static str,
    },
    /// A symbolic link where none may be.
    #[error("{}: a symbolic link, refused (it could point anywhere); remove it", path.display())]
    Symlink {
        /// The link.
        path: PathBuf,
    },
    /// Larger than a read allows.
    #[error("{}: larger than the {max} bytes allowed", path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// The bound.
        max: u64,
    },
    /// Owned by another user.
    #[error("{}: owned by uid {owner}, not by this process's uid {uid}", path.display())]
    ForeignOwner {
        /// The path.
        path: PathBuf,
        /// Its owner.
        owner: u32,
        /// This process's effective uid.
        uid: u32,
    },
    /// Writable by group or others.
    #[error("{}: mode {mode:o} lets group or others write it (chmod go-w, or remove it)", path.display())]
    Writable {
        /// The path.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
    /// Not valid UTF-8 text.
    #[error("{}: not UTF-8 text", path.display())]
    NotText {
        /// The file.
        path: PathBuf,
    },
    /// The OS refused.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
}

impl FileError {
    /// Whether the file does not exist.
    pub fn is_not_found(&self) -> bool {
        matches!(self, FileError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound)
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> FileError + '_ {
    move |source| match source.raw_os_error() {
        // O_NOFOLLOW on a link.
        Some(libc::ELOOP) => FileError::Symlink { path: path.to_path_buf() },
        _ => FileError::Io { path: path.to_path_buf(), source },
    }
}

/// The effective uid of this process.
pub fn effective_uid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

fn kind_of(meta: &std::fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = meta.file_type();
    if t.is_dir() {
        "a folder"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_char_device() || t.is_block_device() {
        "a device"
    } else if t.is_socket() {
        "a socket"
    } else if t.is_symlink() {
        "a symbolic link"
    } else {
        "a regular file"
    }
}

/// The metadata of the open `file`, which must be a regular file.
fn regular_file(path: &Path, file: &File) -> Result<std::fs::Metadata, FileError> {
    let meta = file.metadata().map_err(io(path))?;
    if !meta.is_file() {
        return Err(FileError::WrongKind {
            path: path.to_path_buf(),
            what: kind_of(&meta),
            expected: "regular file",
        });
    }
    Ok(meta)
}

/// Owned by this user.
fn check_uid(path: &Path, meta: &std::fs::Metadata) -> Result<(), FileError> {
    let uid = effective_uid();
    if meta.uid() != uid {
        return Err(FileError::ForeignOwner { path: path.to_path_buf(), owner: meta.uid(), uid });
    }
    Ok(())
}

/// Owned by this user and not writable by group or others.
fn check_owner(path: &Path, meta: &std::fs::Metadata) -> Result<(), FileError> {
    check_uid(path, meta)?;
    let mode = meta.mode() & 0o7777;
    if mode & 0o022 != 0 {
        return Err(FileError::Writable { path: path.to_path_buf(), mode });
    }
    Ok(())
}

/// Reads at most `max` bytes of the regular file `path`; a larger file, or one that is not a
/// regular file, is refused at once. Symbolic links are followed (an input the user names).
pub fn read(path: &Path, max: u64) -> Result<Vec<u8>, FileError> {
    read_checked(path, max, false)
}

/// [`read`], as UTF-8 text.
pub fn read_to_string(path: &Path, max: u64) -> Result<String, FileError> {
    String::from_utf8(read(path, max)?).map_err(|_| FileError::NotText { path: path.to_path_buf() })
}

/// Reads a private file: as [`read`], and it must not be a symbolic link, must be this user's
/// and not writable by group or others.
pub fn read_private(path: &Path, max: u64) -> Result<Vec<u8>, FileError> {
    read_checked(path, max, true)
}

/// [`read_private`], as UTF-8 text.
pub fn read_private_to_string(path: &Path, max: u64) -> Result<String, FileError> {
    String::from_utf8(read_private(path, max)?).map_err(|_| FileError::NotText { path: path.to_path_buf() })
}

fn read_checked(path: &Path, max: u64, private: bool) -> Result<Vec<u8>, FileError> {
    let mut flags = libc::O_NONBLOCK | libc::O_CLOEXEC;
    if private {
        flags |= libc::O_NOFOLLOW;
    }
    // O_NONBLOCK: opening a FIFO does not wait for a writer; it is refused below.
    let file = std::fs::OpenOptions::new().read(true).custom_flags(flags).open(path).map_err(io(path))?;
    let meta = regular_file(path, &file)?;
    if private {
        check_owner(path, &meta)?;
    }
    if meta.len() > max {
        return Err(FileError::TooLarge { path: path.to_path_buf(), max });
    }
    // The size may change under us: read one byte past the bound to know.
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(max + 1).read_to_end(&mut bytes).map_err(io(path))?;
    if bytes.len() as u64 > max {
        return Err(FileError::TooLarge { path: path.to_path_buf(), max });
    }
    Ok(bytes)
}

fn create_with_mode(path: &Path, mode: u32) -> Result<File, FileError> {
    open_new(path, mode, false)
}

fn open_new(path: &Path, mode: u32, read: bool) -> Result<File, FileError> {
    let file = std::fs::OpenOptions::new()
        .read(read)
        .write(true)
        .create(true)
        .truncate(true)
        .mode(mode)
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
        .open(path)
        .map_err(io(path))?;
    let meta = regular_file(path, &file)?;
    // An existing file of this user's keeps its mode through open(2): set it.
    check_uid(path, &meta)?;
    if meta.mode() & 0o777 != mode {
        file.set_permissions(std::fs::Permissions::from_mode(mode)).map_err(io(path))?;
    }
    Ok(file)
}

/// Creates (or truncates) the output `path`, mode 0644, without following a symbolic link;
/// an existing file must be this user's.
pub fn create(path: &Path) -> Result<File, FileError> {
    create_with_mode(path, 0o644)
}

/// Creates (or truncates) the private file `path`, mode 0600, without following a link.
pub fn create_private(path: &Path) -> Result<File, FileError> {
    create_with_mode(path, 0o600)
}

/// As [`create_private`], open for reading too (a file to be mapped into memory).
pub fn create_private_read_write(path: &Path) -> Result<File, FileError> {
    open_new(path, 0o600, true)
}

/// Writes `bytes` to the output `path` ([`create`]).
pub fn write(path: &Path, bytes: impl AsRef<[u8]>) -> Result<(), FileError> {
    create(path)?.write_all(bytes.as_ref()).map_err(io(path))
}

/// Writes `bytes` to the private file `path` ([`create_private`]).
pub fn write_private(path: &Path, bytes: impl AsRef<[u8]>) -> Result<(), FileError> {
    create_private(path)?.write_all(bytes.as_ref()).map_err(io(path))
}

/// Opens the output `path` for appending (created 0644), without following a link.
pub fn append(path: &Path) -> Result<File, FileError> {
    let file = std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .mode(0o644)
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
        .open(path)
        .map_err(io(path))?;
    let meta = file.metadata().map_err(io(path))?;
    check_uid(path, &meta)?;
    if meta.mode() & 0o022 != 0 {
        file.set_permissions(std::fs::Permissions::from_mode(0o644)).map_err(io(path))?;
    }
    Ok(file)
}

/// Checks that `path` is a folder of this user alone: not a symbolic link, owned by the
/// effective uid, not writable by group or others.
pub fn check_private_dir(path: &Path) -> Result<(), FileError> {
    let meta = std::fs::symlink_metadata(path).map_err(io(path))?;
    if meta.file_type().is_symlink() {
        return Err(FileError::Symlink { path: path.to_path_buf() });
    }
    if !meta.is_dir() {
        return Err(FileError::WrongKind {
            path: path.to_path_buf(),
            what: kind_of(&meta),
            expected: "folder",
        });
    }
    check_owner(path, &meta)
}

/// An output folder: created mode 0700 (its missing parents as `mkdir -p` makes them) when it
/// is new; an existing one must pass [`check_private_dir`]'s checks, which name what is wrong.
pub fn out_dir(path: &Path) -> Result<PathBuf, FileError> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty() && !p.exists()) {
        std::fs::create_dir_all(parent).map_err(io(parent))?;
    }
    match std::fs::DirBuilder::new().mode(0o700).create(path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(io(path)(e)),
    }
    check_private_dir(path)?;
    Ok(path.to_path_buf())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::CString;
    use std::os::unix::ffi::OsStrExt;

    fn scratch(name: &str) -> PathBuf {
        let p = std::env::temp_dir().join(format!("safefile-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        let _ = std::fs::remove_file(&p);
        p
    }

    #[test]
    fn a_planted_link_is_not_followed_by_an_output() {
        let target = scratch("target");
        std::fs::write(&target, b"precious").unwrap();
        let link = scratch("link");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        assert!(matches!(write(&link, b"x"), Err(FileError::Symlink { .. })));
        assert!(matches!(write_private(&link, b"x"), Err(FileError::Symlink { .. })));
        assert!(matches!(append(&link), Err(FileError::Symlink { .. })));
        assert_eq!(std::fs::read(&target).unwrap(), b"precious", "the target is untouched");
        assert!(matches!(read_private(&link, 100), Err(FileError::Symlink { .. })));
        std::fs::remove_file(&link).unwrap();
        std::fs::remove_file(&target).unwrap();
    }

    #[test]
    fn private_files_are_0600_even_when_they_existed() {
        let p = scratch("private");
        std::fs::write(&p, b"old").unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o666)).unwrap();
        write_private(&p, b"new").unwrap();
        assert_eq!(std::fs::metadata(&p).unwrap().mode() & 0o777, 0o600);
        assert_eq!(read_private(&p, 3).unwrap(), b"new");
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o622)).unwrap();
        assert!(matches!(read_private(&p, 3), Err(FileError::Writable { mode: 0o622, .. })));
        std::fs::remove_file(&p).unwrap();
    }

    #[test]
    fn reads_are_bounded_and_refuse_what_is_not_a_regular_file_at_once() {
        let p = scratch("big");
        std::fs::write(&p, vec![b'a'; 101]).unwrap();
        assert!(matches!(read(&p, 100), Err(FileError::TooLarge { max: 100, .. })));
        assert_eq!(read(&p, 101).unwrap().len(), 101);
        std::fs::remove_file(&p).unwrap();
        let e = read(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert!(matches!(e, FileError::WrongKind { what: "a device", .. }), "{e}");
        let fifo = scratch("fifo");
        let c = CString::new(fifo.as_os_str().as_bytes()).unwrap();
        // SAFETY: a valid C string.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let started = std::time::Instant::now();
        let e = read(&fifo, 100).unwrap_err();
        assert!(matches!(e, FileError::WrongKind { what: "a FIFO", .. }), "{e}");
        assert!(
            started.elapsed() < std::time::Duration::from_secs(5),
            "refused without waiting for a writer"
        );
        std::fs::remove_file(&fifo).unwrap();
        assert!(matches!(read(Path::new("/"), 100), Err(FileError::WrongKind { what: "a folder", .. })));
    }

    #[test]
    fn a_new_out_dir_is_0700_and_a_writable_one_is_refused() {
        let p = scratch("out").join("run");
        out_dir(&p).unwrap();
        assert_eq!(std::fs::metadata(&p).unwrap().mode() & 0o777, 0o700);
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = out_dir(&p).unwrap_err();
        assert!(matches!(e, FileError::Writable { mode: 0o777, .. }), "{e}");
        assert!(e.to_string().contains(&*p.to_string_lossy()), "{e}");
        let link = scratch("outlink");
        std::os::unix::fs::symlink(&p, &link).unwrap();
        assert!(matches!(out_dir(&link), Err(FileError::Symlink { .. })));
        std::fs::remove_file(&link).unwrap();
        std::fs::remove_dir_all(p.parent().unwrap()).unwrap();
    }
}
