//! One process of the trio, started with its stdout and stderr in one pipe: a thread copies
//! the pipe into the process's log line by line (as `>log 2>&1` would, in the same order),
//! and reports the readiness line (`<name>: ready`) and the end of its output. Its exit is
//! waited for through a pidfd, which [`crate::wait`] polls with the others: no polling loop.

use anyhow::{Context, Result, anyhow};
use std::io::{BufRead, BufReader, Write};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

/// What the copying thread saw.
enum Seen {
    Ready,
    EndOfOutput,
}

/// How waiting for readiness ended.
#[derive(Debug, PartialEq, Eq)]
pub enum Readiness {
    /// It said `<name>: ready`.
    Ready,
    /// Its output ended first: it exited.
    Exited,
    /// Not within the time allowed.
    TimedOut,
}

/// A started process.
pub struct Child {
    process: std::process::Child,
    pidfd: OwnedFd,
    seen: Receiver<Seen>,
    /// Its log file.
    pub log: PathBuf,
    status: Option<i32>,
}

/// Lines of a child's output that the launcher forwards to its own messages.
pub type Forward = Box<dyn Fn(&str) + Send>;

impl Child {
    /// Starts `command` with its output copied into `log`; `forward` sees every line.
    pub fn spawn(mut command: Command, log: &Path, forward: Option<Forward>) -> Result<Child> {
        let mut file = safefile::create(log)?;
        let (reader, writer) = std::io::pipe().context("creating a pipe")?;
        command.stdin(Stdio::null()).stdout(writer.try_clone().context("a pipe")?).stderr(writer);
        // The launcher blocks SIGINT and SIGTERM (it reads them from a signalfd); the child
        // must get them: it stops on them.
        // SAFETY: between fork and exec only async-signal-safe calls: sigemptyset and
        // pthread_sigmask on a local set.
        unsafe {
            command.pre_exec(|| {
                let mut set: libc::sigset_t = std::mem::zeroed();
                libc::sigemptyset(&mut set);
                libc::pthread_sigmask(libc::SIG_SETMASK, &set, std::ptr::null_mut());
                Ok(())
            });
        }
        let process = command.spawn().with_context(|| format!("starting {:?}", command.get_program()))?;
        // The write ends are the child's alone now: the copy ends when it exits.
        drop(command);
        // SAFETY: pidfd_open takes a pid and flags and returns a new descriptor or -1.
        let fd = unsafe { libc::syscall(libc::SYS_pidfd_open, process.id() as libc::pid_t, 0) };
        if fd < 0 {
            return Err(anyhow!("pidfd_open: {}", std::io::Error::last_os_error()));
        }
        // SAFETY: a descriptor just returned to us, owned by nothing else.
        let pidfd = unsafe { OwnedFd::from_raw_fd(fd as i32) };
        let (tx, seen) = mpsc::channel();
        std::thread::Builder::new()
            .name("log copy".into())
            .spawn(move || {
                let mut lines = BufReader::new(reader);
                let mut line = Vec::new();
                let mut ready = false;
                while lines.read_until(b'\n', &mut line).is_ok_and(|n| n > 0) {
                    let _ = file.write_all(&line);
                    let text = String::from_utf8_lossy(&line);
                    let text = text.trim_end_matches(['\n', '\r']);
                    if !ready && text.ends_with(": ready") {
                        ready = true;
                        let _ = tx.send(Seen::Ready);
                    }
                    if let Some(forward) = &forward {
                        forward(text);
                    }
                    line.clear();
                }
                let _ = tx.send(Seen::EndOfOutput);
            })
            .context("starting the log-copy thread")?;
        Ok(Child { process, pidfd, seen, log: log.to_path_buf(), status: None })
    }

    /// Waits until it says it is ready, its output ends, or `timeout` passes.
    pub fn wait_ready(&self, timeout: Duration) -> Readiness {
        match self.seen.recv_timeout(timeout) {
            Ok(Seen::Ready) => Readiness::Ready,
            Ok(Seen::EndOfOutput) | Err(RecvTimeoutError::Disconnected) => Readiness::Exited,
            Err(RecvTimeoutError::Timeout) => Readiness::TimedOut,
        }
    }

    /// The descriptor that becomes readable when it exits.
    pub fn pidfd(&self) -> i32 {
        self.pidfd.as_raw_fd()
    }

    /// Its exit status as a shell reports it (128 + the signal), once it has exited.
    pub fn try_status(&mut self) -> Option<i32> {
        if self.status.is_none()
            && let Ok(Some(status)) = self.process.try_wait()
        {
            use std::os::unix::process::ExitStatusExt;
            self.status = Some(status.code().unwrap_or_else(|| 128 + status.signal().unwrap_or(0)));
        }
        self.status
    }

    /// Its exit status if it has been seen to exit (no system call; see [`Child::try_status`]).
    pub fn exit_status(&self) -> Option<i32> {
        self.status
    }

    /// Sends `signal` unless it has been reaped.
    pub fn signal(&mut self, signal: i32) {
        if self.try_status().is_none() {
            // SAFETY: kill takes a pid and a signal number; the pid is our unreaped child's.
            unsafe { libc::kill(self.process.id() as libc::pid_t, signal) };
        }
    }

    /// Blocks until it exits or `deadline` passes; its status if it exited.
    pub fn wait_until(&mut self, deadline: Instant) -> Option<i32> {
        while self.try_status().is_none() {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return None;
            }
            crate::wait::readable(&[self.pidfd()], Some(left));
        }
        self.status
    }
}
