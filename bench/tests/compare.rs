//! `puma-bench compare`: two folders of the same benchmark, the second changed as another
//! machine would change it (one figure doubled, a doctor verdict and a cause count different);
//! the comparison must show the ratio, the difference and the causes, and draw its figure.
//! The fixture is a 2-second `./bench.sh --rt` of this machine (2026-12-23), the doctor's facts
//! left out.

use bench::compare::{Folder, causes, compare, configuration, figures};
use serde_json::Value;

fn fixture() -> Value {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/smoke.bench.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn folder(name: &str, bench: &Value) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("compare-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("bench.json"), serde_json::to_string(bench).unwrap()).unwrap();
    dir
}

#[test]
fn a_changed_folder_shows_its_ratios_differences_and_causes() {
    let a = fixture();
    let mut b = a.clone();
    let p99 =
        a["side_by_side"]["wake_latency_us"]["controller"]["p99"].as_f64().expect("a p99 in the fixture");
    b["side_by_side"]["wake_latency_us"]["controller"]["p99"] = (2.0 * p99).into();
    b["machine"]["preemption"] = "full (PREEMPT_RT)".into();
    b["why"]["by_cause"]["preempted"] = 3.into();
    let (da, db) = (folder("a", &a), folder("b", &b));
    let out = std::env::temp_dir().join(format!("compare-{}-out", std::process::id()));
    let text = compare(&[da.clone(), db.clone()], &out).unwrap();

    let fa = figures(&Folder::read(&da).unwrap().bench);
    assert_eq!(fa["wake_latency_us.controller.p99"], p99);
    let row =
        text.lines().find(|l| l.starts_with("| wake_latency_us.controller.p99 |")).expect("the figure's row");
    assert!(row.trim_end().ends_with("| 2.00 |"), "{row}");
    // The machine's difference is said, the same settings are not.
    assert!(text.contains("| machine.preemption |") && text.contains("full (PREEMPT_RT)"), "{text}");
    assert!(!text.contains("| settings.duration_s |"), "{text}");
    assert_eq!(configuration(&a)["settings.duration_s"], "2");
    // The causes, per folder.
    let ca = causes(&a);
    let row = text.lines().find(|l| l.starts_with("| why.preempted |")).expect("the cause's row");
    assert!(row.contains(&format!("| {:.2} | 3.00 |", ca["why.preempted"])), "{row}");
    assert!(ca.keys().any(|k| k.starts_with("trio.controller.")), "the trio's causes: {ca:?}");
    assert!(std::fs::metadata(out.join("compare.png")).unwrap().len() > 10_000);
    for d in [da, db, out] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn one_folder_is_refused() {
    let err = compare(&[std::path::PathBuf::from("x")], std::path::Path::new("y")).unwrap_err();
    assert!(err.to_string().contains("two benchmark folders or more"), "{err}");
}
