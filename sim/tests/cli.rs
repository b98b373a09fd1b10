//! `puma-sim run` end to end: the files it writes and the schema of summary.json.

use std::process::Command;

#[test]
fn run_writes_summary_trace_and_figures() {
    let dir = std::env::temp_dir().join(format!("puma-sim-cli-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_puma-sim"))
        .args([
            "run",
            "D",
            "--duration",
            "2.5",
            "--reading",
            "model",
            "--set",
            "plant.limits.enforce=false",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for key in [
        "scenario",
        "reading",
        "duration_s",
        "stable",
        "task_error_m",
        "task_error_model_m",
        "joint_error_rad",
        "voltage_v",
        "torque_nm",
        "saturation_fraction",
        "theta_final",
        "wall_time_s",
    ] {
        assert!(summary.get(key).is_some(), "summary lacks {key}");
    }
    assert_eq!(summary["reading"], "model");
    assert_eq!(summary["duration_s"], 2.5);
    for block in ["task_error_m", "task_error_model_m"] {
        for stat in ["rms", "max", "steady_max"] {
            assert!(summary[block][stat].is_f64(), "{block}.{stat}");
        }
    }
    assert_eq!(summary["joint_error_rad"]["rms"].as_array().unwrap().len(), 3);
    assert_eq!(summary["theta_final"].as_array().unwrap().len(), 3);
    assert_eq!(summary["theta_final"][0].as_array().unwrap().len(), 9);
    let trace = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    assert_eq!(trace.lines().count(), 1 + 2500, "header + one row per period");
    for fig in ["path_3d.png", "path_xy.png", "task_error.png", "effort.png", "theta.png", "joint_error.png"]
    {
        let bytes = std::fs::read(dir.join(fig)).unwrap_or_else(|_| panic!("{fig} missing"));
        assert_eq!(&bytes[1..4], b"PNG", "{fig}");
    }
    std::fs::remove_dir_all(&dir).ok();
    // A bad scenario is a clear error and a non-zero exit.
    let out =
        Command::new(env!("CARGO_BIN_EXE_puma-sim")).args(["run", "nope", "--out", "x"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown scenario `nope`"));
}

#[test]
fn an_unknown_integrator_is_refused_naming_the_key_and_the_choices() {
    let out = Command::new(env!("CARGO_BIN_EXE_puma-sim"))
        .args(["run", "D", "--out", "x", "--no-figures", "--set", "plant.integrator=\"rk5\""])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    for needle in ["plant.integrator", "rk5", "tsit5", "rk4_dp5", "rk4_rk6"] {
        assert!(err.contains(needle), "{needle} missing from: {err}");
    }
}

#[test]
fn out_of_range_options_are_refused_naming_the_option_before_anything_runs() {
    let dir = std::env::temp_dir().join(format!("puma-sim-ranges-{}", std::process::id()));
    let out = dir.to_string_lossy().into_owned();
    for (args, needle) in [
        (&["run", "D", "--duration", "0"][..], "'--duration <DURATION>'"),
        (&["run", "D", "--duration", "inf"], "expected 0 < duration <= 3600 s"),
        (&["run", "D", "--reading", "camera"], "expected sensor or model"),
        (&["sweep", "D", "--trials", "0"], "'--trials <TRIALS>'"),
        (&["sweep", "D", "--factor-range", "0", "1"], "expected a factor in (0, 10]"),
        (&["sweep", "D", "--factor-range", "1.5", "0.5"], "--factor-range 1.5 0.5: expected LOW < HIGH"),
        (&["tune", "D", "--holdout", "0"], "'--holdout <HOLDOUT>'"),
        (&["sweep", "D", "--shard", "0/3"], "shard 0/3: I must be between 1 and N"),
        (&["sweep", "D", "--shard", "4/3"], "shard 4/3: I must be between 1 and N"),
        (&["sweep", "D", "--shard", "2"], "shard 2: expected I/N"),
        (&["sweep", "D", "--trials", "2", "--shard", "1/3"], "--shard 1/3: more shards than the 2 trials"),
    ] {
        let run =
            Command::new(env!("CARGO_BIN_EXE_puma-sim")).args(args).args(["--out", &out]).output().unwrap();
        assert!(!run.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(err.contains(needle), "{args:?}: {needle} missing from: {err}");
        assert!(!dir.exists(), "{args:?} wrote its output folder");
    }
}
