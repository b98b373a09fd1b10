//! SIGINT and SIGTERM as a flag: the loops end their cycle, write what they owe, and exit.

use std::sync::atomic::{AtomicBool, Ordering};

static TERMINATE: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    TERMINATE.store(true, Ordering::SeqCst);
}

/// Installs the handler for SIGINT and SIGTERM (idempotent).
pub fn install() {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe. No SA_RESTART,
    // so a clock_nanosleep in progress returns and the loop sees the flag at once.
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_signal as *const () as usize;
        libc::sigemptyset(&mut action.sa_mask);
        libc::sigaction(libc::SIGINT, &action, std::ptr::null_mut());
        libc::sigaction(libc::SIGTERM, &action, std::ptr::null_mut());
    }
}

/// Whether SIGINT or SIGTERM has arrived.
pub fn termination_requested() -> bool {
    TERMINATE.load(Ordering::Relaxed)
}

/// Raises the flag from inside the process (tests, and loops that end on their own).
pub fn request_termination() {
    TERMINATE.store(true, Ordering::SeqCst);
}
