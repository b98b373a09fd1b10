//! A sweep cut into shards and merged is the sweep run whole: the same trials to the bit,
//! whatever the number of shards and the order they come in, through their files as
//! `puma-sim merge` reads them; shards that do not make one sweep are refused, naming why.

use sim::sweep::{self, MergeError, Shard, SweepId, SweepSummary};
use std::process::Command;

const TRIALS: usize = 24;

fn scenario() -> sim::Scenario {
    sim::Scenario::load("D", &["duration_s=3".into()]).unwrap()
}

fn id(scenario: &sim::Scenario, seed: u64) -> SweepId {
    SweepId::new(scenario, TRIALS, seed, sweep::DEFAULT_FACTOR_RANGE)
}

/// The shard's summary as its file holds it, read back as `merge` reads it.
fn through_file(s: &SweepSummary) -> SweepSummary {
    serde_json::from_str(&serde_json::to_string_pretty(s).unwrap()).unwrap()
}

fn shards(scenario: &sim::Scenario, seed: u64, count: usize) -> Vec<(String, SweepSummary)> {
    (1..=count)
        .rev()
        .map(|index| {
            let s =
                sweep::sweep(scenario, id(scenario, seed), Some(Shard { index, count }), |_, _| {}).unwrap();
            (format!("shard{index}"), through_file(&s))
        })
        .collect()
}

/// Serialised, a float is written in the fewest digits that read back as the same bits.
fn trials_json(s: &SweepSummary) -> String {
    serde_json::to_string(&s.trial).unwrap()
}

#[test]
fn merged_shards_equal_the_whole_sweep_to_the_bit() {
    let scenario = scenario();
    let whole = sweep::sweep(&scenario, id(&scenario, 7), None, |_, _| {}).unwrap();
    assert_eq!(whole.trial.len(), TRIALS);
    for count in [1, 3, 5, TRIALS] {
        let parts = shards(&scenario, 7, count);
        let sizes: usize = parts.iter().map(|(_, s)| s.trial.len()).sum();
        assert_eq!(sizes, TRIALS, "{count} shards hold every trial once");
        let merged = sweep::merge(parts).unwrap();
        assert_eq!(trials_json(&merged), trials_json(&whole), "{count} shards");
        assert_eq!(merged.id, whole.id);
        assert_eq!(
            (merged.success_rate, merged.stable_rate, merged.steady_error_percentiles_m),
            (whole.success_rate, whole.stable_rate, whole.steady_error_percentiles_m)
        );
        assert_eq!(merged.merged_from.len(), count);
        assert!(merged.shard.is_none());
    }
}

#[test]
fn shards_that_are_not_one_sweep_are_refused_naming_why() {
    let scenario = scenario();
    let three = shards(&scenario, 7, 3);
    let missing = sweep::merge(three[..2].to_vec()).unwrap_err();
    assert_eq!(missing, MergeError::Missing("1/3".into()));
    let twice = sweep::merge([three.clone(), vec![three[0].clone()]].concat()).unwrap_err();
    assert!(
        matches!(twice, MergeError::Twice(ref f, Shard { index: 3, count: 3 }) if f == "shard3"),
        "{twice}"
    );
    let mut other_seed = three.clone();
    other_seed[1] = shards(&scenario, 8, 3).remove(1);
    let err = sweep::merge(other_seed).unwrap_err();
    assert_eq!(err.to_string(), "shard2: another sweep than shard3's (the seed differs)");
    let mut tampered = three.clone();
    tampered[0].1.trial[0].dh_factors[0] += 1e-12;
    let err = sweep::merge(tampered).unwrap_err();
    assert_eq!(
        err.to_string(),
        "shard3: its trials are not those of shard 3/3 (indices 16 to 23, with this seed's draws)"
    );
    let mut unsharded = three;
    unsharded[2].1.shard = None;
    assert_eq!(sweep::merge(unsharded).unwrap_err(), MergeError::NotAShard("shard1".into()));
    assert_eq!(sweep::merge(Vec::new()).unwrap_err(), MergeError::Empty);
}

#[test]
fn the_command_line_merges_shard_folders_into_the_sweep() {
    let dir = std::env::temp_dir().join(format!("puma-sim-shards-{}", std::process::id()));
    let sim = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_puma-sim")).args(args).current_dir(&dir).output().unwrap();
        (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned())
    };
    std::fs::create_dir_all(&dir).unwrap();
    let common = ["D", "--trials", "6", "--seed", "3", "--set", "duration_s=3"];
    for (shard, out) in [("2/2", "b"), ("1/2", "a")] {
        let (ok, err) = sim(&[&["sweep"][..], &common, &["--shard", shard, "--out", out]].concat());
        assert!(ok, "{err}");
        assert!(err.contains(&format!("shard {shard}: trials ")), "{err}");
        assert!(!dir.join(out).join("sweep_cdf.png").exists(), "a shard draws no figures");
    }
    let (ok, err) = sim(&[&["sweep"][..], &common, &["--out", "whole"]].concat());
    assert!(ok, "{err}");
    let (ok, err) = sim(&["merge", "b", "a", "--out", "merged"]);
    assert!(ok, "{err}");
    assert!(err.contains("merged 2 shards of the sweep of D over 6 trials, seed 3"), "{err}");
    let trials = |d: &str| {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(d).join("sweep.json")).unwrap()).unwrap();
        v["trial"].clone()
    };
    assert_eq!(trials("merged"), trials("whole"));
    assert!(dir.join("merged/sweep_cdf.png").exists() && dir.join("whole/sweep_cdf.png").exists());
    let (ok, err) = sim(&["merge", "a", "--out", "lacking"]);
    assert!(!ok && err.contains("shards missing: 2/2"), "{err}");
    let (ok, err) = sim(&["merge", "whole", "a", "--out", "mixed"]);
    assert!(!ok && err.contains("whole/sweep.json: not a shard"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn trials_gathered_from_batches_are_the_sweep_only_when_each_comes_once() {
    let scenario = scenario();
    let whole = sweep::sweep(&scenario, id(&scenario, 7), None, |_, _| {}).unwrap();
    let mut shuffled = whole.trial.clone();
    shuffled.reverse();
    let gathered = sweep::gather(id(&scenario, 7), shuffled.clone(), 2, 1.0).unwrap();
    assert_eq!(trials_json(&gathered), trials_json(&whole));
    assert_eq!(gathered.success_rate, whole.success_rate);
    let mut missing = shuffled.clone();
    missing.retain(|t| t.index != 5);
    assert_eq!(sweep::gather(id(&scenario, 7), missing, 2, 1.0).unwrap_err(), MergeError::TrialMissing(5));
    let mut twice = shuffled.clone();
    twice.push(whole.trial[9].clone());
    assert_eq!(sweep::gather(id(&scenario, 7), twice, 2, 1.0).unwrap_err(), MergeError::TrialTwice(9));
    let mut foreign = shuffled;
    foreign[0].dh_factors[2] *= 1.0 + 1e-9;
    let last = TRIALS - 1;
    assert_eq!(sweep::gather(id(&scenario, 7), foreign, 2, 1.0).unwrap_err(), MergeError::ForeignTrial(last));
    let short = whole.trial[..TRIALS - 1].to_vec();
    assert_eq!(sweep::gather(id(&scenario, 7), short, 2, 1.0).unwrap_err(), MergeError::TrialMissing(last));
}
