//! Resident memory of this process, for the soak's "flat memory" check.

/// Resident set size (kB), from /proc/self/status; `None` where it cannot be read.
pub fn resident_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}
