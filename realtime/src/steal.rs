//! Steal time: how long the hypervisor ran something else while this guest's vCPUs had work
//! (`/proc/stat`, the eighth number of each `cpuN` line, in clock ticks of `_SC_CLK_TCK`, 10 ms
//! on most kernels). On a guest it tells the machine's stalls from the loop's own faults: a
//! loop that woke a period late while the steal time grew was held by the hypervisor.

/// Steal time per CPU since a starting point.
#[derive(Debug, Clone)]
pub struct StealClock {
    start_ticks: Vec<u64>,
    ms_per_tick: f64,
}

/// Parses the per-CPU steal ticks of `/proc/stat`'s text, in CPU order.
pub fn parse(stat: &str) -> Vec<u64> {
    stat.lines()
        .filter(|l| l.starts_with("cpu") && l.as_bytes().get(3).is_some_and(u8::is_ascii_digit))
        .map(|l| l.split_whitespace().nth(8).and_then(|v| v.parse().ok()).unwrap_or(0))
        .collect()
}

fn read_ticks() -> Option<Vec<u64>> {
    let ticks = parse(&std::fs::read_to_string("/proc/stat").ok()?);
    (!ticks.is_empty()).then_some(ticks)
}

impl StealClock {
    /// Starts counting now; `None` where `/proc/stat` cannot be read.
    pub fn start() -> Option<Self> {
        // SAFETY: sysconf has no preconditions.
        let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
        let hz = if hz > 0 { hz as f64 } else { 100.0 };
        Some(Self { start_ticks: read_ticks()?, ms_per_tick: 1e3 / hz })
    }

    /// Steal time per CPU since the start (ms, at the clock tick's resolution).
    pub fn per_cpu_ms(&self) -> Option<Vec<f64>> {
        let now = read_ticks()?;
        Some(
            now.iter()
                .zip(&self.start_ticks)
                .map(|(n, s)| n.saturating_sub(*s) as f64 * self.ms_per_tick)
                .collect(),
        )
    }

    /// The resolution (ms).
    pub fn resolution_ms(&self) -> f64 {
        self.ms_per_tick
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_eighth_number_of_each_cpu_line() {
        let stat = "cpu  671 0 472 8814 88 0 7 13 0 0\ncpu0 205 0 194 4623 2 0 1 4 0 0\ncpu1 466 0 278 4191 85 0 6 9 0 0\nintr 1 2\n";
        assert_eq!(parse(stat), vec![4, 9]);
    }

    #[test]
    fn steal_since_the_start_is_never_negative() {
        let Some(clock) = StealClock::start() else { return };
        let ms = clock.per_cpu_ms().unwrap();
        assert_eq!(ms.len(), std::thread::available_parallelism().unwrap().get().max(ms.len()));
        assert!(ms.iter().all(|v| *v >= 0.0));
    }
}
