//! The JSON files of a benchmark folder that `puma-bench` writes, as types: the writer fills
//! them, the report reads them back, so a file of another shape is refused naming the file and
//! the field instead of reading as NaN.

use record::hgrm::Percentiles;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `cyclictest*.json`: cyclictest's wake-up latency, all threads together, then each (thread
/// `k` pinned to CPU `k` in the trio's pattern).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct CyclictestFile {
    /// Wake-ups measured.
    pub cycles: u64,
    /// Their latency.
    pub latency_us: Percentiles,
    /// Wake-ups later than one period.
    pub over_one_period: u64,
    /// Wake-ups beyond the histogram's range.
    pub overflows: u64,
    /// The period (us).
    pub interval_us: u64,
    /// Whether cyclictest held PM QoS at 0 us.
    pub pm_qos: String,
    /// Each thread.
    pub threads: Vec<CyclictestThread>,
}

/// One cyclictest thread.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct CyclictestThread {
    /// Wake-ups measured.
    pub cycles: u64,
    /// Their latency.
    pub latency_us: Percentiles,
    /// Wake-ups later than one period.
    pub over_one_period: u64,
    /// Wake-ups 150 us late or more: a command woken 100 us after the tick would miss the
    /// plant's 250 us latch, the machine's share of the trio's late commands.
    pub over_150_us: u64,
    /// Wake-ups beyond the histogram's range.
    pub overflows: u64,
}

/// `ipc-*.json`: the ping side of a ping-pong.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PingFile {
    /// `raw` or `ours`.
    pub channel: String,
    /// `busy` or `event`.
    pub wake: String,
    /// Pings sent.
    pub pings: u64,
    /// Pings without an answer within a period.
    pub missing: u64,
    /// Ping sent to pong received.
    pub one_way_us: Percentiles,
    /// Ping sent to answer received.
    pub round_trip_us: Percentiles,
    /// What the OS granted the ping side.
    pub rt_options: realtime::RtReport,
}

impl CyclictestFile {
    /// From cyclictest's histogram file (`--histfile`), run at `interval_us`, with PM QoS held
    /// (its default) or not (`--default-system`); and the latency of all threads together.
    pub fn of_histogram(
        text: &str,
        interval_us: u64,
        pm_qos_held: bool,
    ) -> anyhow::Result<(CyclictestFile, hdrhistogram::Histogram<u64>)> {
        let per_thread = crate::cyclictest::parse_threads(text, interval_us)?;
        let c = crate::cyclictest::merge(&per_thread)?;
        let threads = per_thread
            .iter()
            .map(|t| CyclictestThread {
                cycles: t.latency.len(),
                latency_us: record::hgrm::percentiles(&t.latency),
                over_one_period: t.over_one_period,
                over_150_us: t.latency.count_between(150_000, u64::MAX),
                overflows: t.overflows,
            })
            .collect();
        let pm_qos =
            if pm_qos_held { "held at 0 us (cyclictest's default)" } else { "off (--default-system)" };
        let file = CyclictestFile {
            cycles: c.latency.len(),
            latency_us: record::hgrm::percentiles(&c.latency),
            over_one_period: c.over_one_period,
            overflows: c.overflows,
            interval_us,
            pm_qos: pm_qos.into(),
            threads,
        };
        Ok((file, c.latency))
    }
}

impl PingFile {
    /// The ping side of a ping-pong of `pings` pings.
    pub fn of(
        channel: crate::pingpong::Channel,
        wake: crate::pingpong::Wake,
        pings: u64,
        r: &crate::pingpong::PingResult,
        rt_options: realtime::RtReport,
    ) -> Self {
        PingFile {
            channel: crate::pingpong::channel_name(channel).into(),
            wake: crate::pingpong::wake_name(wake).into(),
            pings,
            missing: r.missing,
            one_way_us: record::hgrm::percentiles(&r.one_way),
            round_trip_us: record::hgrm::percentiles(&r.round_trip),
            rt_options,
        }
    }
}

/// Writes `value` as JSON into `out` and the histogram `hgrm` beside it (`.hgrm`).
pub fn write(out: &Path, value: &impl Serialize, hgrm: &hdrhistogram::Histogram<u64>) -> anyhow::Result<()> {
    use anyhow::Context;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        safefile::out_dir(dir).context("the output folder")?;
    }
    safefile::write(out, serde_json::to_string_pretty(value)? + "\n")?;
    safefile::write(&out.with_extension("hgrm"), record::hgrm::percentile_distribution(hgrm))?;
    Ok(())
}

/// Reads one of these files.
pub fn read<T: serde::de::DeserializeOwned>(path: &Path) -> anyhow::Result<T> {
    use anyhow::Context;
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_of_another_shape_is_refused_naming_the_file_and_the_field() {
        let dir = std::env::temp_dir().join(format!("puma-bench-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("cyclictest.json");
        std::fs::write(&path, r#"{"cycles": 1000, "over_one_period": 0}"#).unwrap();
        let error = format!("{:#}", read::<CyclictestFile>(&path).unwrap_err());
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(error.contains("cyclictest.json") && error.contains("latency_us"), "{error}");
    }
}
