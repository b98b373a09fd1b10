//! The monitor's streaming recordings: run.mcap and trace.csv are complete and agree with each
//! other and with the summary, and the monitor's memory stays flat however long the run.

use std::collections::HashMap;
use std::path::Path;
use std::time::Duration;
use system_tests::{OutDir, Proc, SIGINT, begin, bin, namespace, out_dir, read_json, take_turn};

/// A lockstep trio of `seconds` (simulated) on scenario D; returns the output folder.
fn lockstep(name: &str, seconds: &str) -> OutDir {
    lockstep_with(name, seconds, &[])
}

/// The same, the monitor with `monitor_extra`.
fn lockstep_with(name: &str, seconds: &str, monitor_extra: &[&str]) -> OutDir {
    let ns = namespace(name);
    let out = out_dir(name);
    let loops = ["--lockstep", "--duration", seconds];
    let monitor = [&["--mode", "lockstep"], monitor_extra].concat();
    let args = system_tests::TrioArgs { monitor: &monitor, loops: &loops, controller: &[] };
    let (mut monitor, mut plant, mut controller): (Proc, Proc, Proc) =
        system_tests::start_trio(&ns, &out, (bin("puma-plant"), &["run"]), args);
    assert!(plant.wait(Duration::from_secs(300)).success(), "plant failed: {}", out.display());
    assert!(controller.wait(Duration::from_secs(60)).success());
    monitor.signal(SIGINT);
    assert!(monitor.wait(Duration::from_secs(60)).success(), "monitor failed: {}", out.display());
    out
}

fn csv_rows(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(str::to_owned).collect();
    let rows = lines.map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect()).collect();
    (header, rows)
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    match v {
        serde_json::Value::Array(a) => a.iter().flat_map(floats).collect(),
        other => vec![other.as_f64().unwrap_or(f64::NAN)],
    }
}

#[test]
fn run_mcap_and_trace_csv_are_complete_and_agree_with_the_summary() {
    let _turn = take_turn();
    let out = lockstep("mcap", "3");
    let summary = read_json(&out.join("summary.json"));
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();

    // The summary section is there, and its statistics count what the stream holds.
    let mcap_summary = mcap::Summary::read(&bytes).unwrap().expect("run.mcap has a summary section");
    let stats = mcap_summary.stats.expect("statistics");
    let mut per_topic: HashMap<String, Vec<serde_json::Value>> = HashMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.channel.message_encoding, "json");
        let schema = m.channel.schema.as_ref().expect("every channel has a schema");
        assert_eq!(schema.encoding, "jsonschema");
        per_topic.entry(m.channel.topic.clone()).or_default().push(serde_json::from_slice(&m.data).unwrap());
    }
    let total: usize = per_topic.values().map(Vec::len).sum();
    assert_eq!(stats.message_count, total as u64);
    let channels = &summary["monitor"]["channels"];
    for (topic, channel) in
        [("/puma/state", "state"), ("/puma/command", "command"), ("/puma/telemetry", "telemetry")]
    {
        let n = per_topic.get(topic).map_or(0, Vec::len) as u64;
        assert_eq!(n, channels[channel]["received"].as_u64().unwrap(), "{topic} against the summary");
    }
    assert_eq!(channels["telemetry"]["received"], 3000, "3 s at 1 kHz");

    // trace.csv: one row per cycle that answered a state, as the summary counts them; its
    // fields are those of the samples in run.mcap.
    let (header, rows) = csv_rows(&out.join("trace.csv"));
    assert_eq!(rows.len() as u64, summary["monitor"]["trace_rows"].as_u64().unwrap());
    let col =
        |name: &str| header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"));
    let states: HashMap<u64, &serde_json::Value> =
        per_topic["/puma/state"].iter().map(|s| (s["seq"].as_u64().unwrap(), s)).collect();
    let answered: Vec<&serde_json::Value> =
        per_topic["/puma/telemetry"].iter().filter(|t| t["state_seq"].as_u64() != Some(u64::MAX)).collect();
    assert_eq!(answered.len(), rows.len());
    for (k, (t, row)) in answered.iter().zip(&rows).enumerate() {
        let command: Vec<f64> = (1..=3).map(|j| row[col(&format!("command{j}"))]).collect();
        assert_eq!(floats(&t["effort"]), command, "row {k}: command");
        let theta: Vec<f64> = (1..=3)
            .flat_map(|j| (1..=9).map(move |i| (j, i)))
            .map(|(j, i)| row[col(&format!("theta{j}_{i}"))])
            .collect();
        assert_eq!(floats(&t["theta"]), theta, "row {k}: theta");
        let state = states[&t["state_seq"].as_u64().unwrap()];
        let x: Vec<f64> = ["x", "y", "z"].iter().map(|a| row[col(&format!("{a}_true_m"))]).collect();
        assert_eq!(floats(&state["x"]), x, "row {k}: true position");
        assert_eq!(state["plant_time_s"].as_f64().unwrap(), row[col("t_s")], "row {k}: time");
        // The effort applied over the period is in the next state.
        if let Some(next) = states.get(&(t["state_seq"].as_u64().unwrap() + 1)) {
            let applied: Vec<f64> = (1..=3).map(|j| row[col(&format!("applied{j}"))]).collect();
            assert_eq!(floats(&next["applied_effort"]), applied, "row {k}: applied");
        }
    }
}

#[test]
fn the_monitor_memory_stays_flat_over_a_long_run() {
    let _turn = take_turn();
    // The old monitor kept every sample, about 0.7 kB per cycle: 35 MB more for the 50 000
    // cycles between these two runs. Streaming, only the warm-up (buffers, the zstd context,
    // the rings) separates start and end, and the longer run ends where the shorter one does.
    let resident = |name: &str, seconds: &str| {
        let out = lockstep(name, seconds);
        let summary = read_json(&out.join("summary.json"));
        let rss = &summary["monitor"]["resident_kb"];
        let cycles = (seconds.parse::<u64>().unwrap()) * 1000;
        assert_eq!(summary["monitor"]["trace_rows"], cycles);
        (rss["start"].as_u64().unwrap(), rss["end"].as_u64().unwrap())
    };
    let (start10, end10) = resident("flat-10", "10");
    let (start60, end60) = resident("flat-60", "60");
    assert!(end60 < start60 + 20 * 1024, "60 s: from {start60} to {end60} kB");
    assert!(end60 < end10 + 4 * 1024, "10 s ended at {end10} kB (from {start10}), 60 s at {end60} kB");
}

/// Messages per topic in one MCAP file, which must be whole: its summary section's statistics
/// count what its stream holds.
fn mcap_counts(path: &Path) -> HashMap<String, u64> {
    let bytes = std::fs::read(path).unwrap();
    let stats = mcap::Summary::read(&bytes)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .expect("a summary section")
        .stats
        .expect("statistics");
    let mut counts: HashMap<String, u64> = HashMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        *counts.entry(m.unwrap().channel.topic.clone()).or_default() += 1;
    }
    assert_eq!(stats.message_count, counts.values().sum::<u64>(), "{}", path.display());
    counts
}

#[test]
fn run_mcap_splits_into_whole_files_that_together_hold_every_sample() {
    let _turn = take_turn();
    let out = lockstep_with("mcap-split", "10", &["--mcap-split-mb", "1"]);
    let summary = read_json(&out.join("summary.json"));
    let recording = &summary["monitor"]["recording"];
    let files: Vec<String> =
        recording["mcap_files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap().to_owned()).collect();
    assert!(files.len() >= 3, "10 s at full rate in files of 1 MB: {files:?}");
    assert_eq!(files[0], "run.mcap");
    assert_eq!(files[1], "run.1.mcap");
    let mut total: HashMap<String, u64> = HashMap::new();
    let mut bytes = 0;
    for f in &files {
        let size = std::fs::metadata(out.join(f)).unwrap().len();
        bytes += size;
        // About the split size: a chunk more at most.
        assert!(size < 3 << 20, "{f} is {size} B");
        for (topic, n) in mcap_counts(&out.join(f)) {
            *total.entry(topic).or_default() += n;
        }
    }
    assert_eq!(recording["mcap_bytes"], bytes);
    let channels = &summary["monitor"]["channels"];
    for (topic, channel) in
        [("/puma/state", "state"), ("/puma/command", "command"), ("/puma/telemetry", "telemetry")]
    {
        assert_eq!(total[topic], channels[channel]["received"].as_u64().unwrap(), "{topic}");
    }
}

#[test]
fn a_real_time_run_records_one_tick_in_five_and_summarises_every_one() {
    let (_turn, ns, out) = begin("rec-every");
    let args = system_tests::TrioArgs { monitor: &[], loops: &["--duration", "3"], controller: &[] };
    let (mut monitor, mut plant, mut controller): (Proc, Proc, Proc) =
        system_tests::start_trio(&ns, &out, (bin("puma-plant"), &["run"]), args);
    assert!(plant.wait(Duration::from_secs(60)).success());
    assert!(controller.wait(Duration::from_secs(60)).success());
    monitor.signal(SIGINT);
    assert!(monitor.wait(Duration::from_secs(60)).success());
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary["monitor"]["recording"]["every"], 5);
    let received = |c: &str| summary["monitor"]["channels"][c]["received"].as_u64().unwrap();
    let counts = mcap_counts(&out.join("run.mcap"));
    // One tick in five: the states of seq 0, 5, 10 ..., the commands and telemetry answering them.
    let states = received("state");
    assert_eq!(counts["/puma/state"], states.div_ceil(5), "{states} states received");
    for (topic, channel) in [("/puma/command", "command"), ("/puma/telemetry", "telemetry")] {
        let (n, all) = (counts[topic], received(channel));
        // They go by the state they answer: a cycle after a stall may answer an old one again.
        assert!((n * 5).abs_diff(all) <= all / 50 + 10, "{topic}: {n} of {all}");
    }
    let (header, rows) = csv_rows(&out.join("trace.csv"));
    assert_eq!(rows.len() as u64, summary["monitor"]["trace_rows"].as_u64().unwrap());
    // A cycle without a fresh state answers an old one again: its telemetry makes no row of a
    // state of its own (CI's host once stole 800 ms of a 3 s run: 282 such cycles, 538 rows).
    let all = received("telemetry");
    let stale = summary["controller"]["stale_state_cycles"].as_u64().unwrap_or(0);
    let fresh = all.saturating_sub(stale);
    assert!(
        (rows.len() as u64 * 5).abs_diff(fresh) <= fresh / 50 + 20,
        "{} rows of {all} cycles, {stale} of them without a fresh state",
        rows.len()
    );
    // The summary is over every tick; the rows kept are a fair sample of them: their rms task
    // error is the summary's within 5 %.
    let tracking = &summary["tracking"];
    assert!(tracking["simulated_s"].as_f64().unwrap() > 2.9, "{tracking}");
    let col = |n: &str| header.iter().position(|h| h == n).unwrap();
    let sq: Vec<f64> = rows
        .iter()
        .map(|r| {
            (0..3)
                .map(|i| {
                    (r[col(["ref_x_m", "ref_y_m", "ref_z_m"][i])]
                        - r[col(["x_true_m", "y_true_m", "z_true_m"][i])])
                    .powi(2)
                })
                .sum()
        })
        .collect();
    let rms = (sq.iter().sum::<f64>() / sq.len() as f64).sqrt();
    let summary_rms = tracking["task_error_m"]["rms"].as_f64().unwrap();
    assert!((rms / summary_rms - 1.0).abs() < 0.05, "rows {rms} m against the summary's {summary_rms} m");
}
