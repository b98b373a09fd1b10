//! Read-only telemetry over Zenoh, on loopback only: explicit 127.0.0.1 endpoints, multicast
//! scouting off. A real-time trio's monitor listens and publishes; a second puma-monitor, in
//! another process, connects as a viewer and prints what it receives. Needs puma-monitor built
//! with the feature: `cargo build --release -p monitor --features zenoh`, then
//! `cargo test --release -p system-tests --features zenoh --test zenoh`.
#![cfg(feature = "zenoh")]

use std::collections::HashMap;
use std::time::Duration;
use system_tests::{Proc, SIGINT, bin, namespace, out_dir, read_json, take_turn};

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

#[test]
fn a_viewer_on_another_process_receives_the_telemetry_status_and_summary() {
    let _turn = take_turn();
    let ns = namespace("zenoh");
    let out = out_dir("zenoh");
    let o = out.to_str().unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut monitor = Proc::start(
        "monitor",
        &bin("puma-monitor"),
        // Full rate: every published point is checked against its trace row.
        &["--ns", &ns, "--out", o, "--quiet", "--record-every", "1", "--zenoh-listen", &endpoint],
        &out.join("monitor.log"),
    );
    monitor.wait_ready(Duration::from_secs(20));
    let mut viewer = Proc::start(
        "viewer",
        &bin("puma-monitor"),
        &["--ns", &ns, "--zenoh-connect", &endpoint, "--quiet"],
        &out.join("viewer.log"),
    );
    viewer.wait_ready(Duration::from_secs(20));
    // The viewer's session reaches the listener at once (it is up); give the subscription a
    // moment to be declared to the publisher's side before the loops start.
    std::thread::sleep(Duration::from_millis(500));
    let loops = ["--ns", &ns, "--out", o, "--duration", "3"];
    let mut plant =
        Proc::start("plant", &bin("puma-plant"), &[&["run"], &loops[..]].concat(), &out.join("plant.log"));
    let mut controller = Proc::start(
        "controller",
        &bin("puma-controller"),
        &[&["run"], &loops[..]].concat(),
        &out.join("controller.log"),
    );
    assert!(plant.wait(Duration::from_secs(60)).success());
    assert!(controller.wait(Duration::from_secs(60)).success());
    monitor.signal(SIGINT);
    assert!(monitor.wait(Duration::from_secs(60)).success());
    // The viewer ends by itself once the summary has arrived.
    assert!(viewer.wait(Duration::from_secs(30)).success(), "the viewer did not see the summary");

    let summary = read_json(&out.join("summary.json"));
    let log = std::fs::read_to_string(out.join("viewer.log")).unwrap();
    let mut by_key: HashMap<String, Vec<serde_json::Value>> = HashMap::new();
    for line in log.lines().filter(|l| l.starts_with('{')) {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        by_key.entry(v["key"].as_str().unwrap().to_owned()).or_default().push(v["value"].clone());
    }
    let published = summary["monitor"]["telemetry_points"].as_u64().unwrap();
    let telemetry = by_key.get("telemetry").map_or(&[][..], Vec::as_slice);
    assert!(published > 250, "3 s at 100 Hz: {published}");
    assert!(
        telemetry.len() as f64 >= 0.95 * published as f64,
        "received {} of {published} telemetry samples",
        telemetry.len()
    );
    assert!(!by_key["status"].is_empty(), "a status each second");
    assert_eq!(by_key["summary"].len(), 1);
    assert_eq!(by_key["summary"][0], summary, "the summary as written");

    // The values are the local trace's, to the bit.
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let mut lines = trace.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let rows: HashMap<u64, Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect::<Vec<f64>>())
        .map(|r| (r[col("t_s")].to_bits(), r))
        .collect();
    let three = |v: &serde_json::Value| -> Vec<f64> { (0..3).map(|j| v[j].as_f64().unwrap()).collect() };
    for p in telemetry {
        let t = p["t_s"].as_f64().unwrap();
        let row = rows.get(&t.to_bits()).unwrap_or_else(|| panic!("no trace row at t = {t}"));
        let pick = |prefix: &str, suffix: &str| -> Vec<f64> {
            ["x", "y", "z"].iter().map(|a| row[col(&format!("{prefix}{a}{suffix}"))]).collect()
        };
        assert_eq!(three(&p["x"]), pick("", "_true_m"), "x at t = {t}");
        assert_eq!(three(&p["x_d"]), pick("ref_", "_m"), "x_d at t = {t}");
        let command: Vec<f64> = (1..=3).map(|j| row[col(&format!("command{j}"))]).collect();
        assert_eq!(three(&p["effort"]), command, "effort at t = {t}");
    }
}

#[test]
fn the_viewer_refuses_a_namespace_that_is_not_a_key_and_needs_an_endpoint() {
    let out = std::process::Command::new(bin("puma-monitor"))
        .args(["--ns", "a*b", "--zenoh-connect", "tcp/127.0.0.1:1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--ns `a*b`"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = std::process::Command::new(bin("puma-monitor")).args(["--ns", "x"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--zenoh-connect"));
}
