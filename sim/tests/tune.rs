//! `puma-sim sweep` and `puma-sim tune` end to end, on small budgets: the files they write, that
//! a seed gives the same draws, that the search never ends worse than where it started, and
//! that the tuned file's held-out rate is what a sweep of that file over the same draws finds.

use std::path::{Path, PathBuf};
use std::process::Command;

fn dir(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("puma-sim-{name}-{}", std::process::id()))
}

fn puma_sim(args: &[&str], out: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_puma-sim")).args(args).arg("--out").arg(out).output().unwrap()
}

fn json(path: PathBuf) -> serde_json::Value {
    serde_json::from_str(
        &std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    )
    .unwrap()
}

#[test]
fn a_sweep_is_reproducible_and_draws_its_figures() {
    let (a, b) = (dir("sweep-a"), dir("sweep-b"));
    for d in [&a, &b] {
        let out = puma_sim(&["sweep", "D", "--trials", "6", "--seed", "3"], d);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let (ja, jb) = (json(a.join("sweep.json")), json(b.join("sweep.json")));
    assert_eq!(ja["trial"], jb["trial"], "the same seed gives the same trials and outcomes");
    assert_eq!(ja["trial"].as_array().unwrap().len(), 6);
    for t in ja["trial"].as_array().unwrap() {
        for f in t["dh_factors"].as_array().unwrap() {
            assert!((0.5..=1.5).contains(&f.as_f64().unwrap()));
        }
        let success = t["success"].as_bool().unwrap();
        let implied = t["stable"].as_bool().unwrap()
            && t["steady_max_m"].as_f64().is_some_and(|e| e < 1e-4)
            && t["late_saturation_fraction"].as_f64() == Some(0.0);
        assert_eq!(success, implied, "the success rule, trial {t}");
    }
    assert!(ja["trials_per_second_per_thread"].as_f64().unwrap() > 0.0);
    for fig in ["sweep_cdf.png", "sweep_factors.png"] {
        assert_eq!(&std::fs::read(a.join(fig)).unwrap()[1..4], b"PNG", "{fig}");
    }
    for d in [a, b] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn tune_writes_a_scenario_whose_held_out_rate_a_sweep_reproduces() {
    let out_dir = dir("tune");
    let out = puma_sim(
        &[
            "tune",
            "D",
            "--train",
            "4",
            "--random",
            "3",
            "--refine",
            "3",
            "--holdout",
            "6",
            "--holdout-seed",
            "11",
        ],
        &out_dir,
    );
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{log}");
    assert!(log.contains("held-out success"), "{log}");
    let result = json(out_dir.join("tune.json"));
    let evaluations = result["evaluations"].as_array().unwrap();
    assert_eq!(evaluations.len(), 1 + 3 + 3);
    let best: Vec<f64> = evaluations.iter().map(|e| e["best_cost"].as_f64().unwrap()).collect();
    assert!(best.windows(2).all(|w| w[1] <= w[0]), "the best cost never rises: {best:?}");
    let (start, chosen) = (&result["start"]["score"]["cost"], &result["best"]["score"]["cost"]);
    assert!(chosen.as_f64() <= start.as_f64(), "chosen {chosen} vs start {start}");
    for fig in ["tune_cost.png", "holdout_sweep_cdf.png", "holdout_sweep_factors.png"] {
        assert_eq!(&std::fs::read(out_dir.join(fig)).unwrap()[1..4], b"PNG", "{fig}");
    }

    // The file runs as any scenario, and a sweep of it over the held-out seed finds the rate
    // tune reported: the same draws, the same rule.
    let file = out_dir.join("D-tuned.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(text.starts_with("# Written by `puma-sim tune D"), "{text}");
    let sweep = sweep_of(&file, &["--trials", "6", "--seed", "11"], &result);
    assert_eq!(sweep["scenario"], "D-tuned");
    assert_eq!(sweep["success_rate"], result["holdout"]["success_rate"]);
    std::fs::remove_dir_all(out_dir).ok();
}

/// `puma-sim sweep FILE ARGS`, which must run tune's held-out trials (`result`) again, to the
/// bit; its sweep.json.
fn sweep_of(file: &Path, args: &[&str], result: &serde_json::Value) -> serde_json::Value {
    let sweep_dir = dir(&format!("tune-check-{}", file.file_stem().unwrap().to_string_lossy()));
    let out = puma_sim(&[&["sweep", file.to_str().unwrap()], args].concat(), &sweep_dir);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let sweep = json(sweep_dir.join("sweep.json"));
    assert_eq!(sweep["trial"], result["holdout_trials"]);
    std::fs::remove_dir_all(sweep_dir).ok();
    sweep
}

#[test]
fn tune_trains_and_holds_out_on_the_plants_a_sweep_draws() {
    let out_dir = dir("tune-plant");
    let plant = ["--payload-range", "0", "2.5", "--friction-range", "0.5", "1.5"];
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/D-estimator.toml");
    let mut args = vec!["tune", scenario, "--train", "3", "--random", "1", "--refine", "1"];
    args.extend(["--holdout", "4", "--holdout-seed", "12"]);
    args.extend(plant);
    let out = puma_sim(&args, &out_dir);
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{log}");
    assert!(log.contains("3 training draws, a payload in [0, 2.5] kg"), "{log}");
    let result = json(out_dir.join("tune.json"));
    assert_eq!(result["options"]["payload_range"], serde_json::json!([0.0, 2.5]));
    assert_eq!(result["options"]["friction_range"], serde_json::json!([0.5, 1.5]));
    let held = result["holdout_trials"].as_array().unwrap();
    assert!(held.iter().all(|t| t["plant"]["payload_kg"].as_f64().is_some_and(|m| (0.0..=2.5).contains(&m))));
    assert_eq!(&std::fs::read(out_dir.join("holdout_sweep_plant.png")).unwrap()[1..4], b"PNG");

    // The file says what it was tuned on, and a sweep of it over the held-out seed and the same
    // ranges runs the held-out trials again, plants and outcomes, to the bit.
    let file = out_dir.join("D-estimator-tuned.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(text.contains("--payload-range 0 2.5 --friction-range 0.5 1.5`"), "{text}");
    assert!(text.contains("draws of the DH factors, a payload in [0, 2.5] kg"), "{text}");
    sweep_of(&file, &[&["--trials", "4", "--seed", "12"][..], &plant].concat(), &result);
    std::fs::remove_dir_all(out_dir).ok();
}

#[test]
fn tune_refuses_a_held_out_set_drawn_from_the_training_seed() {
    let out_dir = dir("tune-refused");
    let out = puma_sim(&["tune", "D", "--seed", "5", "--holdout-seed", "5"], &out_dir);
    assert!(!out.status.success());
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(log.contains("--holdout-seed 5 must differ from --seed"), "{log}");
    assert!(!out_dir.join("tune.json").exists());
}

#[test]
fn tune_refuses_a_joint_space_scenario_and_an_empty_training_set() {
    let out_dir = dir("tune-joint");
    let out = puma_sim(&["tune", "A"], &out_dir);
    assert!(!out.status.success());
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(log.contains("joint space") && log.contains("scenarios/A.toml"), "{log}");
    let out = puma_sim(&["tune", "D", "--train", "0"], &out_dir);
    assert!(!out.status.success());
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(log.contains("'--train <TRAIN>'") && log.contains("at least 1"), "{log}");
    assert!(!out_dir.join("tune.json").exists());
}
