//! cyclictest's histogram (`--histfile`, one line per microsecond bucket, one column per
//! thread) as hdrhistograms: per thread, and all threads together.

use anyhow::{Context, Result, bail};
use hdrhistogram::Histogram;

/// What one cyclictest thread (or all of them) measured.
pub struct Cyclictest {
    /// Wake-up latency (ns, 1 us buckets).
    pub latency: Histogram<u64>,
    /// Wake-ups later than one period (`period_us`).
    pub over_one_period: u64,
    /// Wake-ups beyond the histogram's range (counted at the reported maximum).
    pub overflows: u64,
}

fn numbers(rest: &str) -> Vec<u64> {
    rest.split_whitespace().filter_map(|v| v.parse().ok()).collect()
}

/// Parses a cyclictest histogram file: one entry per thread, in thread order.
pub fn parse_threads(text: &str, period_us: u64) -> Result<Vec<Cyclictest>> {
    let mut threads: Vec<Cyclictest> = Vec::new();
    let (mut max_us, mut overflows) = (Vec::new(), Vec::new());
    for line in text.lines() {
        let line = line.trim();
        if let Some(rest) = line.strip_prefix("# Max Latencies:") {
            max_us = numbers(rest);
        } else if let Some(rest) = line.strip_prefix("# Histogram Overflows:") {
            overflows = numbers(rest);
        } else if !line.starts_with('#') && !line.is_empty() {
            let mut cols = line.split_whitespace();
            let Some(us) = cols.next() else { continue };
            let us: u64 = us.parse().context("bucket")?;
            for (t, count) in cols.enumerate() {
                let count: u64 = count.parse().context("count")?;
                while threads.len() <= t {
                    threads.push(Cyclictest {
                        latency: record::hgrm::new_histogram(),
                        over_one_period: 0,
                        overflows: 0,
                    });
                }
                if count > 0 {
                    threads[t].latency.record_n(us.max(1) * 1000, count).context("recording")?;
                    if us >= period_us {
                        threads[t].over_one_period += count;
                    }
                }
            }
        }
    }
    if threads.is_empty() {
        bail!("no histogram lines (was cyclictest run with --histfile?)");
    }
    for (t, c) in threads.iter_mut().enumerate() {
        let n = overflows.get(t).copied().unwrap_or(0);
        let max = max_us.get(t).copied().unwrap_or(0);
        c.overflows = n;
        if n > 0 {
            c.latency.record_n(max.max(1) * 1000, n).context("recording overflows")?;
            if max >= period_us {
                c.over_one_period += n;
            }
        }
    }
    Ok(threads)
}

/// All threads together.
pub fn merge(threads: &[Cyclictest]) -> Result<Cyclictest> {
    let mut all = Cyclictest { latency: record::hgrm::new_histogram(), over_one_period: 0, overflows: 0 };
    for t in threads {
        all.latency.add(&t.latency).context("merging the threads")?;
        all.over_one_period += t.over_one_period;
        all.overflows += t.overflows;
    }
    Ok(all)
}
