//! Where the launcher's own messages go: stderr, or (while the dashboard owns the terminal)
//! `run.sh.log` in the output folder. Each carries the name the user typed (`run.sh`).

use std::fs::File;
use std::io::Write;
use std::path::Path;
use std::sync::Mutex;

static LOG: Mutex<Option<File>> = Mutex::new(None);
static NAME: Mutex<String> = Mutex::new(String::new());

/// The name the messages carry from now on.
pub fn set_name(name: &str) {
    if let Ok(mut n) = NAME.lock() {
        name.clone_into(&mut n);
    }
}

/// Sends the messages to `file` (`Some`), or back to stderr (`None`).
pub fn redirect(file: Option<File>) {
    if let Ok(mut log) = LOG.lock() {
        *log = file;
    }
}

/// `<name>: <message>`.
pub fn say(message: impl std::fmt::Display) {
    let name = NAME.lock().map(|n| n.clone()).unwrap_or_default();
    say_raw(&format!("{name}: {message}"));
}

/// One line as it is.
pub fn say_raw(line: &str) {
    match LOG.lock().as_deref_mut() {
        Ok(Some(file)) => {
            let _ = writeln!(file, "{line}");
        }
        _ => eprintln!("{line}"),
    }
}

/// The last `lines` lines of a process's log.
pub fn print_tail(log: &Path, lines: usize) {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let all: Vec<&str> = text.lines().collect();
    for line in &all[all.len().saturating_sub(lines)..] {
        say_raw(line);
    }
}
