//! A sweep that draws the plant too (`--payload-range`, `--friction-range`): the DH factors of
//! a seed stay those of the sweep without it, the plant draws keep to their ranges and the
//! pick-up to the run's second half, each trial runs on the plant it drew, shards merge to
//! the whole, and a trial with another plant than the seed's is refused.

use sim::sweep::{self, MergeError, Shard, SweepId};

const TRIALS: usize = 12;

fn scenario() -> sim::Scenario {
    sim::Scenario::load("D", &["duration_s=3".into(), "controller.estimator.kind=rls".into()]).unwrap()
}

fn id(scenario: &sim::Scenario) -> SweepId {
    SweepId::new(scenario, TRIALS, 11, sweep::DEFAULT_FACTOR_RANGE).with_plant(
        Some([0.0, 2.5]),
        Some([0.5, 1.5]),
        scenario.duration_s,
    )
}

#[test]
fn the_plant_is_drawn_in_its_ranges_beside_the_same_dh_factors() {
    let scenario = scenario();
    let plain = SweepId::new(&scenario, TRIALS, 11, sweep::DEFAULT_FACTOR_RANGE);
    let with = id(&scenario);
    let factors = |i: &SweepId| {
        let s =
            sweep::sweep(&scenario, i.clone(), Some(Shard { index: 1, count: TRIALS }), |_, _| {}).unwrap();
        s.trial[0].dh_factors
    };
    assert_eq!(factors(&plain), factors(&with), "the plant's draws take nothing from the factors' stream");
    assert!(plain.plant_draws().iter().all(Option::is_none));
    let draws = with.plant_draws();
    assert_eq!(draws, with.plant_draws(), "seeded");
    for d in draws.iter().map(|d| d.unwrap()) {
        assert!((0.0..=2.5).contains(&d.payload_kg), "{d:?}");
        assert!((1.5..3.0).contains(&d.pick_up_s), "in the second half of 3 s: {d:?}");
        assert!((0.5..=1.5).contains(&d.friction_scale), "{d:?}");
    }
}

#[test]
fn each_trial_runs_on_its_plant_and_shards_merge_to_the_whole() {
    let scenario = scenario();
    let whole = sweep::sweep(&scenario, id(&scenario), None, |_, _| {}).unwrap();
    let pick_up = whole.pick_up.expect("the pick-ups summarised");
    assert!(pick_up.trials > 0 && pick_up.trials <= TRIALS);
    for t in &whole.trial {
        let plant = t.plant.expect("a plant per trial");
        // The same run by hand: the scenario with the trial's factors and plant.
        let s = plant.apply(scenario.with_dh_factors(t.dh_factors));
        let again = sweep::judge(&s, None).unwrap();
        assert_eq!(again, t.outcome, "trial {}", t.index);
        if let Some(p) = t.outcome.pick_up {
            assert_eq!((p.payload_kg, p.at_s), (plant.payload_kg, plant.pick_up_s));
        }
    }
    let parts: Vec<_> = (1..=3)
        .map(|index| {
            let s =
                sweep::sweep(&scenario, id(&scenario), Some(Shard { index, count: 3 }), |_, _| {}).unwrap();
            let text = serde_json::to_string(&s).unwrap();
            (format!("shard{index}"), serde_json::from_str(&text).unwrap())
        })
        .collect();
    let merged = sweep::merge(parts).unwrap();
    assert_eq!(serde_json::to_string(&merged.trial).unwrap(), serde_json::to_string(&whole.trial).unwrap());
    assert_eq!(merged.pick_up, whole.pick_up);
    let mut foreign = whole.trial.clone();
    foreign[4].plant.as_mut().unwrap().payload_kg += 0.1;
    assert_eq!(sweep::gather(id(&scenario), foreign, 2, 1.0).unwrap_err(), MergeError::ForeignTrial(4));
    let other = SweepId { friction_range: Some([0.5, 2.0]), ..id(&scenario) };
    assert_ne!(other.plant_draws(), id(&scenario).plant_draws());
}
