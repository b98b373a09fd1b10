//! The monitor's command line and its histogram format. (Also what makes `cargo test` build
//! `puma-monitor` before the system tests, which start it.)

use std::process::Command;

#[test]
fn help_names_every_option() {
    let out = Command::new(env!("CARGO_BIN_EXE_puma-monitor")).arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for option in ["--scenario", "--ns", "--out", "--mode", "--set", "--reading", "--quiet"] {
        assert!(text.contains(option), "--help lacks {option}:\n{text}");
    }
}

#[test]
fn a_bad_namespace_is_refused_with_a_message() {
    let dir = std::env::temp_dir().join(format!("puma-monitor-cli-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_puma-monitor"))
        .args(["--ns", "no spaces/allowed", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("namespace `no spaces/allowed`"));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn histograms_are_written_in_hdrhistogram_percentile_format() {
    let mut h = record::hgrm::new_histogram();
    for v in 1..=1000u64 {
        h.record(v * 1000).unwrap(); // 1 to 1000 us
    }
    let text = record::hgrm::percentile_distribution(&h);
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].contains("Value") && lines[0].contains("Percentile") && lines[0].contains("TotalCount"));
    // Rows: value (us), percentile, cumulative count, 1/(1-p); the last row reaches 1.0 and the total.
    let rows: Vec<Vec<f64>> = lines
        .iter()
        .filter(|l| !l.starts_with('#') && !l.contains("Value") && !l.trim().is_empty())
        .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
        .collect();
    assert!(rows.windows(2).all(|w| w[1][0] >= w[0][0] && w[1][1] >= w[0][1]), "monotone");
    let last = rows.last().unwrap();
    assert_eq!(last[1], 1.0);
    assert_eq!(last[2], 1000.0);
    assert!((last[0] - 1000.0).abs() < 1.0, "max 1000 us, got {}", last[0]);
    assert!(text.contains("#[Max     =") && text.contains("Total count    =         1000"));
    let p = record::hgrm::percentiles(&h);
    assert!((p.p50 - 500.0).abs() < 1.0 && (p.p99 - 990.0).abs() < 1.0, "{p:?}");
}
