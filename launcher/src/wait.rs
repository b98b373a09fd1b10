//! The launcher's one blocking wait: `poll(2)` on the children's pidfds, a signalfd for SIGINT
//! and SIGTERM, and an inotify descriptor on the output folder (the dashboard's stop request),
//! with a timeout at the next thing due. Between events the launcher does not run.

use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::time::Duration;

/// Blocks until one of `fds` is readable or `timeout` passes; the readable ones.
pub fn readable(fds: &[i32], timeout: Option<Duration>) -> Vec<i32> {
    let mut polled: Vec<libc::pollfd> =
        fds.iter().map(|&fd| libc::pollfd { fd, events: libc::POLLIN, revents: 0 }).collect();
    // Rounded up: a timeout that fell due is not an early wake-up repeated.
    let ms = timeout.map_or(-1, |t| t.as_micros().div_ceil(1000).min(i32::MAX as u128) as i32);
    // SAFETY: a valid array of pollfd of that length.
    let n = unsafe { libc::poll(polled.as_mut_ptr(), polled.len() as libc::nfds_t, ms) };
    if n <= 0 {
        return Vec::new();
    }
    polled.iter().filter(|p| p.revents != 0).map(|p| p.fd).collect()
}

/// SIGINT and SIGTERM as a descriptor: blocked for the whole launcher (its threads inherit the
/// mask; [`crate::child::Child::spawn`] clears it in the children).
pub struct Signals(OwnedFd);

impl Signals {
    /// Blocks SIGINT and SIGTERM and opens the descriptor; call before starting any thread.
    pub fn block() -> std::io::Result<Signals> {
        // SAFETY: sigset operations on a local set; pthread_sigmask and signalfd with valid
        // arguments.
        unsafe {
            let mut set: libc::sigset_t = std::mem::zeroed();
            libc::sigemptyset(&mut set);
            libc::sigaddset(&mut set, libc::SIGINT);
            libc::sigaddset(&mut set, libc::SIGTERM);
            if libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            let fd = libc::signalfd(-1, &set, libc::SFD_CLOEXEC | libc::SFD_NONBLOCK);
            if fd < 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(Signals(OwnedFd::from_raw_fd(fd)))
        }
    }

    /// The descriptor to poll.
    pub fn fd(&self) -> i32 {
        self.0.as_raw_fd()
    }

    /// Whether a signal arrived (consumes it).
    pub fn take(&self) -> bool {
        let mut info = std::mem::MaybeUninit::<libc::signalfd_siginfo>::uninit();
        let size = std::mem::size_of::<libc::signalfd_siginfo>();
        // SAFETY: reading at most one siginfo into a buffer of its size.
        let n = unsafe { libc::read(self.fd(), info.as_mut_ptr().cast(), size) };
        n == size as isize
    }
}

/// Files created in one folder, as a descriptor (inotify, IN_CREATE).
pub struct Created(OwnedFd);

impl Created {
    /// Watches `dir`.
    pub fn watch(dir: &std::path::Path) -> std::io::Result<Created> {
        let path = std::ffi::CString::new(dir.as_os_str().as_encoded_bytes())
            .map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidInput, "a NUL in the path"))?;
        // SAFETY: inotify_init1 with flags; inotify_add_watch with a NUL-terminated path.
        unsafe {
            let fd = libc::inotify_init1(libc::IN_CLOEXEC | libc::IN_NONBLOCK);
            if fd < 0 {
                return Err(std::io::Error::last_os_error());
            }
            let owned = OwnedFd::from_raw_fd(fd);
            if libc::inotify_add_watch(fd, path.as_ptr(), libc::IN_CREATE | libc::IN_MOVED_TO) < 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(Created(owned))
        }
    }

    /// The descriptor to poll.
    pub fn fd(&self) -> i32 {
        self.0.as_raw_fd()
    }

    /// Drains the pending events.
    pub fn drain(&self) {
        let mut buf = [0u8; 4096];
        // SAFETY: reading into a local buffer of its size, non-blocking.
        while unsafe { libc::read(self.fd(), buf.as_mut_ptr().cast(), buf.len()) } > 0 {}
    }
}
