//! Latency histograms (hdrhistogram, nanoseconds), and their text form: HdrHistogram's
//! percentile distribution (`.hgrm`), in microseconds, as its plotter reads it.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use std::fmt::Write;

/// A latency histogram of 1 ns to 100 s at 3 significant digits.
pub fn new_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 100_000_000_000, 3).expect("constant bounds are valid")
}

/// Percentiles in microseconds.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Maximum.
    pub max: f64,
    /// Number of values.
    pub count: u64,
}

/// The summary percentiles of `h` (ns) in microseconds; zeros when empty.
pub fn percentiles(h: &Histogram<u64>) -> Percentiles {
    let us = |ns: u64| ns as f64 / 1000.0;
    Percentiles {
        p50: us(h.value_at_quantile(0.5)),
        p99: us(h.value_at_quantile(0.99)),
        p999: us(h.value_at_quantile(0.999)),
        max: us(h.max()),
        count: h.len(),
    }
}

/// The samples per 1 us bin, as cyclictest's histogram counts them: a line `us count` for each
/// bin that holds any (`# us count` first). The plots of the latency benchmark draw it with a
/// log count axis, as OSADL's latency plots do.
pub fn counts_per_us(h: &Histogram<u64>) -> String {
    let mut bins: std::collections::BTreeMap<u64, u64> = std::collections::BTreeMap::new();
    for v in h.iter_recorded() {
        // A recorded bucket (3 significant digits: 128 ns wide at 150 us) goes to the 1 us bin
        // of its highest value.
        *bins.entry(v.value_iterated_to() / 1000).or_insert(0) += v.count_at_value();
    }
    let mut out = String::from("# us count\n");
    for (us, n) in bins {
        let _ = writeln!(out, "{us} {n}");
    }
    out
}

/// Reads [`counts_per_us`]'s text back: (us, count) pairs.
pub fn read_counts(text: &str) -> Vec<(u64, u64)> {
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| {
            let mut w = l.split_whitespace();
            Some((w.next()?.parse().ok()?, w.next()?.parse().ok()?))
        })
        .collect()
}

/// HdrHistogram's percentile-distribution text, values in microseconds.
pub fn percentile_distribution(h: &Histogram<u64>) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:>12} {:>14} {:>10} {:>14}\n",
        "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
    );
    let mut total = 0u64;
    if !h.is_empty() {
        for v in h.iter_quantiles(5) {
            total += v.count_since_last_iteration();
            let q = v.quantile_iterated_to();
            let value = v.value_iterated_to() as f64 / 1000.0;
            if q < 1.0 {
                let _ = writeln!(out, "{value:12.3} {q:2.12} {total:10} {:14.2}", 1.0 / (1.0 - q));
            } else {
                let _ = writeln!(out, "{value:12.3} {q:2.12} {total:10}");
            }
        }
    }
    let _ = writeln!(
        out,
        "#[Mean    = {:12.3}, StdDeviation   = {:12.3}]",
        h.mean() / 1000.0,
        h.stdev() / 1000.0
    );
    let _ = writeln!(out, "#[Max     = {:12.3}, Total count    = {:12}]", h.max() as f64 / 1000.0, h.len());
    let _ = writeln!(out, "#[Buckets = {:12}, SubBuckets     = {:12}]", h.buckets(), h.distinct_values());
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_per_us_bins_each_sample_once_and_reads_back() {
        let mut h = new_histogram();
        for ns in [20_100, 20_900, 21_500, 150_016, 150_400] {
            h.record(ns).unwrap();
        }
        let bins = read_counts(&counts_per_us(&h));
        assert_eq!(bins.iter().map(|b| b.1).sum::<u64>(), 5);
        // 20.1 and 20.9 us in the bin of 20 us, 21.5 in the next, both 150 us values together.
        assert_eq!(bins, [(20, 2), (21, 1), (150, 2)]);
    }
}
