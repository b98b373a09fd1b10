//! cyclictest's histogram (`--histfile`, one line per microsecond bucket) as an hdrhistogram.

use anyhow::{Context, Result};
use hdrhistogram::Histogram;

/// What one cyclictest run measured.
pub struct Cyclictest {
    /// Wake-up latency (ns, 1 us buckets).
    pub latency: Histogram<u64>,
    /// Wake-ups later than one period (`period_us`).
    pub over_one_period: u64,
    /// Wake-ups beyond the histogram's range (counted at the reported maximum).
    pub overflows: u64,
}

/// Parses a cyclictest histogram file of one thread.
pub fn parse(text: &str, period_us: u64) -> Result<Cyclictest> {
    let mut latency = record::hgrm::new_histogram();
    let mut over = 0;
    let mut overflows = 0;
    let mut max_us = 0u64;
    for line in text.lines() {
        let line = line.trim();
        if let Some(rest) = line.strip_prefix("# Max Latencies:") {
            max_us = rest.split_whitespace().next().and_then(|v| v.parse().ok()).unwrap_or(0);
        } else if let Some(rest) = line.strip_prefix("# Histogram Overflows:") {
            overflows = rest.split_whitespace().next().and_then(|v| v.parse().ok()).unwrap_or(0);
        } else if !line.starts_with('#') && !line.is_empty() {
            let mut cols = line.split_whitespace();
            let (Some(us), Some(count)) = (cols.next(), cols.next()) else { continue };
            let (us, count): (u64, u64) = (us.parse().context("bucket")?, count.parse().context("count")?);
            if count > 0 {
                latency.record_n(us.max(1) * 1000, count).context("recording")?;
                if us >= period_us {
                    over += count;
                }
            }
        }
    }
    if overflows > 0 {
        latency.record_n(max_us.max(1) * 1000, overflows).context("recording overflows")?;
        if max_us >= period_us {
            over += overflows;
        }
    }
    Ok(Cyclictest { latency, over_one_period: over, overflows })
}
