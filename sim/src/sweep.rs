//! Monte Carlo over the controller's DH errors: every factor drawn uniformly in [0.5, 1.5], or
//! another range (seeded, ChaCha8, so a seed gives the same trials on any machine), each trial
//! a full run,
//! spread over every core. A trial succeeds when it stays stable, its steady-state true task
//! error is below 0.1 mm, and no drive saturates after the start transient (the first second).

use crate::SimError;
use crate::run::{self, ReferencePath};
use crate::setup::Scenario;
use kinematics::LengthFactors;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The success threshold on the steady-state true task error (m).
pub const SUCCESS_ERROR_M: f64 = 1e-4;

/// The start transient (s): a drive may saturate before this, not after.
pub const TRANSIENT_S: f64 = 1.0;

/// What one run of a scenario shows, for sweeps and the gain search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// The run's stability verdict.
    pub stable: bool,
    /// Steady-state maximum true task error (m); NaN in joint space.
    #[serde(deserialize_with = "nan_as_null::f64")]
    pub steady_max_m: f64,
    /// Fraction of the periods after [`TRANSIENT_S`] in which a drive saturated.
    #[serde(deserialize_with = "nan_as_null::f64")]
    pub late_saturation_fraction: f64,
    /// Stable, below [`SUCCESS_ERROR_M`], and no saturation after the transient.
    pub success: bool,
    /// What the kinematic estimator learned, when the scenario has one.
    pub estimation: Option<EstimationOutcome>,
    /// What the payload's pick-up cost, when the trial drew one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pick_up: Option<record::metrics::PickUpError>,
}

/// The plant a trial drew (`--payload-range`, `--friction-range`): the controller knows none
/// of it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlantDraw {
    /// The payload picked up at the wrist centre (kg; 0: none).
    pub payload_kg: f64,
    /// When it is picked up (s).
    pub pick_up_s: f64,
    /// Viscous and Coulomb friction together, every joint, times this.
    pub friction_scale: f64,
}

impl PlantDraw {
    /// `scenario` with this plant.
    pub fn apply(&self, mut s: Scenario) -> Scenario {
        s.plant.payload_kg = self.payload_kg;
        s.plant.payload_offset_m = [0.0; 3];
        s.plant.payload_at_s = self.pick_up_s;
        s.plant.friction_scale = plant::plant::FrictionScale::All(self.friction_scale);
        s
    }
}

/// The scenario a trial runs: `scenario` with the model's DH factors `dh_factors`, on the plant
/// `plant` where one is drawn (`None`: the scenario's).
pub fn trial_scenario(scenario: &Scenario, dh_factors: [f64; 4], plant: Option<PlantDraw>) -> Scenario {
    let s = scenario.with_dh_factors(dh_factors);
    match plant {
        Some(p) => p.apply(s),
        None => s,
    }
}

/// A trial's draw: the model's DH factors, and the plant where the sweep draws one.
pub type Draw = (LengthFactors, Option<PlantDraw>);

/// What a trial's kinematic estimator learned.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EstimationOutcome {
    /// The model's factors at the end (the truth is 1).
    #[serde(deserialize_with = "nan_as_null::array")]
    pub factors_final: [f64; 4],
    /// From when on every factor stayed within 1 % of the truth (s); null if not at the end.
    pub factors_within_1pct_s: Option<f64>,
    /// From when on the model's wrist centre stayed within 0.1 mm of the truth (s).
    pub fit_within_0p1mm_s: Option<f64>,
    /// The steering margin of the model learned by the end (see [`Steering`]).
    #[serde(deserialize_with = "nan_as_null::f64")]
    pub steering_margin_end: f64,
}

/// How well the controller's model steers, along the reference: with `e = Jhat^-1 E`, a joint
/// correction `e` moves the wrist by `J e = J Jhat^-1 E`, so the loop's task-space gain is
/// `G = J Jhat^-1`. Where the symmetric part of `G` has a negative eigenvalue, some task-error
/// direction is pushed the wrong way.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Steering {
    /// Smallest eigenvalue of `(G + G^T) / 2` over the reference (1 for a perfect model).
    #[serde(deserialize_with = "nan_as_null::f64")]
    pub gain_margin: f64,
    /// Smallest singular value of the model's `Jhat` over the reference (m/rad).
    #[serde(deserialize_with = "nan_as_null::f64")]
    pub jhat_sigma_min: f64,
}

/// [`Steering`] of `scenario`'s model on 200 points of its reference's first 2 s (one turn of
/// the paper's circle), at the true joint angles of each point; NaN where a point is out of
/// reach or `Jhat` is singular.
pub fn steering(scenario: &Scenario) -> Steering {
    const UNKNOWN: Steering = Steering { gain_margin: f64::NAN, jhat_sigma_min: f64::NAN };
    let truth = kinematics::ArmGeometry::PUMA560;
    if !scenario.controller.law.is_task_space() {
        return UNKNOWN;
    }
    let Ok(model) = truth.scaled(LengthFactors::from_array(scenario.controller.dh_factors)) else {
        return UNKNOWN;
    };
    let mut s = Steering { gain_margin: f64::INFINITY, jhat_sigma_min: f64::INFINITY };
    for k in 0..200 {
        let x = scenario.reference.at(k as f64 * 0.01).pos;
        let Ok(q) = truth.inverse(&x, scenario.branch) else {
            return UNKNOWN;
        };
        let (Ok(j), Ok(jhat)) = (truth.jacobian(&q), model.jacobian(&q)) else {
            return UNKNOWN;
        };
        let Some(inverse) = jhat.try_inverse() else {
            return Steering { jhat_sigma_min: 0.0, ..UNKNOWN };
        };
        let g = j * inverse;
        let symmetric = (g + g.transpose()) * 0.5;
        s.gain_margin = s.gain_margin.min(symmetric.symmetric_eigenvalues().min());
        s.jhat_sigma_min = s.jhat_sigma_min.min(jhat.singular_values().min());
    }
    s
}

/// Runs `scenario` without keeping its trace and judges it, along `path` if given:
/// [`ReferencePath::new`] of this scenario or of one that differs from it only in the
/// controller (a path that does not fit the run is not used).
pub fn judge(scenario: &Scenario, path: Option<&ReferencePath>) -> Result<Outcome, SimError> {
    let (mut late, mut late_saturated) = (0u64, 0u64);
    let summary = run::simulate(
        scenario,
        None,
        path,
        |_| {},
        |row| {
            if row.t >= TRANSIENT_S {
                late += 1;
                late_saturated += u64::from(row.saturated.iter().any(|&s| s));
            }
        },
    )?;
    let steady_max_m = summary.task_error_m.map_or(f64::NAN, |e| e.steady_max);
    let late_saturation_fraction = late_saturated as f64 / late.max(1) as f64;
    let estimation = summary.estimation.as_ref().map(|e| EstimationOutcome {
        factors_final: e.factors_final,
        factors_within_1pct_s: e.factors_within_1pct_s,
        fit_within_0p1mm_s: e.fit_within_0p1mm_s,
        steering_margin_end: steering(&scenario.with_dh_factors(e.factors_final)).gain_margin,
    });
    Ok(Outcome {
        stable: summary.stable,
        steady_max_m,
        late_saturation_fraction,
        success: summary.stable && steady_max_m < SUCCESS_ERROR_M && late_saturated == 0,
        estimation,
        pick_up: summary.pick_up,
    })
}

/// Trial `first + i` of `scenario` with the model's DH factors `factors[i]`, for every `i`, on
/// every core; `progress(done)` after each.
pub fn run_trials(
    scenario: &Scenario,
    factors: &[LengthFactors],
    first: usize,
    progress: impl Fn(usize) + Sync,
) -> Result<Vec<Trial>, SimError> {
    run_trials_on(threads_for(factors.len()), scenario, factors, first, progress)
}

/// [`run_trials`] on `threads` worker threads.
pub fn run_trials_on(
    threads: usize,
    scenario: &Scenario,
    factors: &[LengthFactors],
    first: usize,
    progress: impl Fn(usize) + Sync,
) -> Result<Vec<Trial>, SimError> {
    let draws: Vec<Draw> = factors.iter().map(|f| (*f, None)).collect();
    run_draws_on(threads, scenario, &draws, first, progress)
}

/// [`run_trials_on`] with a plant drawn per trial (`None`: the scenario's).
pub fn run_draws_on(
    threads: usize,
    scenario: &Scenario,
    draws: &[Draw],
    first: usize,
    progress: impl Fn(usize) + Sync,
) -> Result<Vec<Trial>, SimError> {
    let indexed: Vec<(usize, [f64; 4], Option<PlantDraw>)> =
        draws.iter().enumerate().map(|(i, (f, p))| (first + i, f.to_array(), *p)).collect();
    // Every trial follows the same reference: computed once (the plant does not change it).
    let path = ReferencePath::new(scenario, None);
    par_map_on(threads, &indexed, |(i, f, p)| Trial::run_with(scenario, *i, *f, *p, Some(&path)), progress)
}

/// `f` of every item, on every core (each worker takes the next item), in the items' order;
/// `progress(done)` after each. The first error, if any, is returned instead.
pub fn par_map<T: Sync, R: Send>(
    items: &[T],
    f: impl Fn(&T) -> Result<R, SimError> + Sync,
    progress: impl Fn(usize) + Sync,
) -> Result<Vec<R>, SimError> {
    par_map_on(threads_for(items.len()), items, f, progress)
}

/// [`par_map`] on `threads` worker threads (at least one).
pub fn par_map_on<T: Sync, R: Send>(
    threads: usize,
    items: &[T],
    f: impl Fn(&T) -> Result<R, SimError> + Sync,
    progress: impl Fn(usize) + Sync,
) -> Result<Vec<R>, SimError> {
    let threads = threads.max(1);
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, R)>> = Mutex::new(Vec::with_capacity(items.len()));
    let first_error: Mutex<Option<SimError>> = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                loop {
                    let index = next.fetch_add(1, Ordering::Relaxed);
                    if index >= items.len() {
                        break;
                    }
                    match f(&items[index]) {
                        Ok(r) => {
                            results.lock().map(|mut v| v.push((index, r))).ok();
                        }
                        Err(e) => {
                            if let Ok(mut first) = first_error.lock() {
                                first.get_or_insert(e);
                            }
                        }
                    }
                    progress(done.fetch_add(1, Ordering::Relaxed) + 1);
                }
            });
        }
    });
    if let Some(e) = first_error.into_inner().ok().flatten() {
        return Err(e);
    }
    let mut results = results.into_inner().map_err(|_| SimError::WorkerPanicked)?;
    results.sort_by_key(|(i, _)| *i);
    Ok(results.into_iter().map(|(_, r)| r).collect())
}

/// The number of worker threads [`par_map`] uses for `n` items.
pub fn threads_for(n: usize) -> usize {
    std::thread::available_parallelism().map_or(1, |c| c.get()).min(n.max(1))
}

/// One trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    /// Index in the sweep.
    pub index: usize,
    /// DH factors a2, a3, d3, d4.
    pub dh_factors: [f64; 4],
    /// The run's verdict (its fields appear in the trial's JSON object).
    #[serde(flatten)]
    pub outcome: Outcome,
    /// How well the model steers along the reference.
    pub steering: Steering,
    /// The plant it drew; none where the sweep draws none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant: Option<PlantDraw>,
}

impl Trial {
    /// Trial `index` of `scenario` with the model's `dh_factors`, judged ([`judge`]: `path`
    /// is `scenario`'s reference, if computed).
    pub fn run(
        scenario: &Scenario,
        index: usize,
        dh_factors: [f64; 4],
        path: Option<&ReferencePath>,
    ) -> Result<Self, SimError> {
        Self::run_with(scenario, index, dh_factors, None, path)
    }

    /// [`Trial::run`] on the plant `plant` (`None`: the scenario's).
    pub fn run_with(
        scenario: &Scenario,
        index: usize,
        dh_factors: [f64; 4],
        plant: Option<PlantDraw>,
        path: Option<&ReferencePath>,
    ) -> Result<Self, SimError> {
        let s = trial_scenario(scenario, dh_factors, plant);
        Ok(Self { index, dh_factors, outcome: judge(&s, path)?, steering: steering(&s), plant })
    }
}

/// The sweep's result: of all its trials, or of a shard's (`shard`), or merged from shards
/// (`merged_from`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SweepSummary {
    /// Which sweep.
    #[serde(flatten)]
    pub id: SweepId,
    /// The slice of the trials this file holds, if it is a shard's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
    /// The shards a merged sweep was joined from, in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub merged_from: Vec<ShardRun>,
    /// Success threshold (m).
    pub success_error_m: f64,
    /// The start transient (s) after which no drive may saturate.
    pub transient_s: f64,
    /// Fraction of trials that succeeded.
    pub success_rate: f64,
    /// Fraction that were stable.
    pub stable_rate: f64,
    /// Percentiles of the steady-state error (m) over all trials: p0, p10, p50, p90, p100.
    #[serde(deserialize_with = "nan_as_null::array")]
    pub steady_error_percentiles_m: [f64; 5],
    /// Fraction of trials with a drive saturated after the transient.
    pub late_saturation_rate: f64,
    /// The kinematic estimator over the trials, when the scenario has one.
    pub estimation: Option<EstimationRates>,
    /// What the trials' pick-ups cost, when the sweep draws a payload.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pick_up: Option<PickUpRates>,
    /// Worker threads used (one per core; merged: the most any shard used).
    pub threads: usize,
    /// Wall time (s; merged: the shards' added, the work whether they ran at once or not).
    pub wall_time_s: f64,
    /// Throughput: trials per wall second.
    pub trials_per_second: f64,
    /// Throughput per worker thread.
    pub trials_per_second_per_thread: f64,
    /// Every trial (of the shard, if a shard's), in index order.
    pub trial: Vec<Trial>,
}

/// One shard of a merged sweep: which, and what it took.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShardRun {
    /// Which shard.
    pub shard: Shard,
    /// Its worker threads.
    pub threads: usize,
    /// Its wall time (s).
    pub wall_time_s: f64,
}

/// The payloads' pick-ups over a sweep's trials.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PickUpRates {
    /// Trials that picked one up (the others drew none, or ended before the pick-up).
    pub trials: usize,
    /// Fraction of those whose task error was back under 0.1 mm for good by the end.
    pub recovered_rate: f64,
    /// How long after the pick-up that took (s): p50, p90 and the largest, over the recovered
    /// (0: it never left 0.1 mm); null where none recovered.
    pub recovery_s: Option<[f64; 3]>,
    /// The peak task error from the pick-up on (m): p50, p90 and the largest.
    #[serde(deserialize_with = "nan_as_null::array")]
    pub peak_error_m: [f64; 3],
}

impl PickUpRates {
    fn of(trials: &[Trial]) -> Option<Self> {
        let p: Vec<&record::metrics::PickUpError> =
            trials.iter().filter_map(|t| t.outcome.pick_up.as_ref()).collect();
        if p.is_empty() {
            return None;
        }
        let spread = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            let at = |q: f64| {
                v.get(((v.len().max(1) - 1) as f64 * q).round() as usize).copied().unwrap_or(f64::NAN)
            };
            [at(0.5), at(0.9), at(1.0)]
        };
        let recovered: Vec<f64> = p.iter().filter_map(|p| p.recovered_after_s).collect();
        Some(Self {
            trials: p.len(),
            recovered_rate: recovered.len() as f64 / p.len() as f64,
            recovery_s: (!recovered.is_empty()).then(|| spread(recovered)),
            peak_error_m: spread(
                p.iter()
                    .map(|p| if p.peak_error_m.is_nan() { f64::INFINITY } else { p.peak_error_m })
                    .collect(),
            ),
        })
    }
}

/// The kinematic estimator over a sweep's trials.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EstimationRates {
    /// Fraction of trials whose every factor ended within 1 % of the truth.
    pub factors_within_1pct_rate: f64,
    /// Median time from which every factor stayed within 1 %, over those trials (s).
    pub factors_within_1pct_median_s: Option<f64>,
    /// Fraction of trials whose model's wrist centre ended within 0.1 mm of the truth.
    pub fit_within_0p1mm_rate: f64,
    /// Median time from which it stayed so, over those trials (s).
    pub fit_within_0p1mm_median_s: Option<f64>,
    /// Smallest steering margin of the models learned by the end, and the median.
    #[serde(deserialize_with = "nan_as_null::f64")]
    pub steering_margin_end_min: f64,
    /// The median of the same.
    #[serde(deserialize_with = "nan_as_null::f64")]
    pub steering_margin_end_median: f64,
    /// Fraction of trials whose learned model still steers some direction the wrong way.
    pub negative_margin_end_rate: f64,
}

impl EstimationRates {
    fn of(trials: &[Trial]) -> Option<Self> {
        let e: Vec<&EstimationOutcome> =
            trials.iter().filter_map(|t| t.outcome.estimation.as_ref()).collect();
        if e.is_empty() {
            return None;
        }
        let n = e.len() as f64;
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            (!v.is_empty()).then(|| v[v.len() / 2])
        };
        let factors: Vec<f64> = e.iter().filter_map(|e| e.factors_within_1pct_s).collect();
        let fit: Vec<f64> = e.iter().filter_map(|e| e.fit_within_0p1mm_s).collect();
        let margins: Vec<f64> = e.iter().map(|e| e.steering_margin_end).collect();
        Some(Self {
            factors_within_1pct_rate: factors.len() as f64 / n,
            factors_within_1pct_median_s: median(factors),
            fit_within_0p1mm_rate: fit.len() as f64 / n,
            fit_within_0p1mm_median_s: median(fit),
            steering_margin_end_min: margins.iter().copied().fold(f64::INFINITY, f64::min),
            steering_margin_end_median: median(margins.clone()).unwrap_or(f64::NAN),
            // A NaN margin (the model singular on the circle) counts as negative.
            negative_margin_end_rate: margins.iter().filter(|m| m.is_nan() || **m <= 0.0).count() as f64 / n,
        })
    }
}

/// The factors drawn by default: 50 % either way, the paper's uncertainty.
pub const DEFAULT_FACTOR_RANGE: [f64; 2] = [0.5, 1.5];

/// The factors of each trial, drawn in order from the seed, uniformly in `range`.
pub fn draw_factors(trials: usize, seed: u64, range: [f64; 2]) -> Vec<LengthFactors> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..trials)
        .map(|_| LengthFactors::from_array(std::array::from_fn(|_| rng.random_range(range[0]..=range[1]))))
        .collect()
}

/// Draws of the plant from these ranges in words, to follow "over N random DH factor sets":
/// empty where there are none.
pub fn plant_phrase(payload_range: Option<[f64; 2]>, friction_range: Option<[f64; 2]>) -> String {
    let mut plant = String::new();
    if let Some([lo, hi]) = payload_range {
        plant += &format!(", a payload in [{lo}, {hi}] kg picked up in the second half");
    }
    if let Some([lo, hi]) = friction_range {
        plant += &format!(", friction x[{lo}, {hi}]");
    }
    plant
}

/// Which sweep: the scenario, how many trials, and how they are drawn. Two shards of one
/// sweep have the same.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepId {
    /// Scenario name.
    pub scenario: String,
    /// Where the scenario came from (a built-in file name or a path).
    #[serde(default)]
    pub source: String,
    /// The `KEY=VALUE` overrides applied to it.
    #[serde(default)]
    pub overrides: Vec<String>,
    /// Number of trials of the whole sweep (a shard runs its slice of them).
    pub trials: usize,
    /// Seed of the draws.
    pub seed: u64,
    /// The range every factor is drawn from.
    pub factor_range: [f64; 2],
    /// The range each trial's payload is drawn from (kg), if the sweep draws one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub payload_range: Option<[f64; 2]>,
    /// When the payload is picked up: uniformly in this window (s), the run's second half.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pick_up_window_s: Option<[f64; 2]>,
    /// The range each trial's friction scale is drawn from, if the sweep draws one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_range: Option<[f64; 2]>,
}

/// The seed of the plant's draws is the sweep's, mixed with this: the DH factors of a seed stay
/// the same whether a sweep draws the plant too or not.
const PLANT_STREAM: u64 = 0x9e37_79b9_7f4a_7c15;

impl SweepId {
    /// The sweep of `trials` trials of `scenario`, drawn from `seed` in `factor_range`.
    pub fn new(scenario: &Scenario, trials: usize, seed: u64, factor_range: [f64; 2]) -> Self {
        Self {
            scenario: scenario.name.clone(),
            source: scenario.source.clone(),
            overrides: scenario.overrides.clone(),
            trials,
            seed,
            factor_range,
            payload_range: None,
            pick_up_window_s: None,
            friction_range: None,
        }
    }

    /// This sweep drawing each trial's plant too: a payload in `payload_range` (kg) picked up
    /// in the second half of a run of `duration_s`, a friction scale in `friction_range`.
    pub fn with_plant(
        mut self,
        payload_range: Option<[f64; 2]>,
        friction_range: Option<[f64; 2]>,
        duration_s: f64,
    ) -> Self {
        self.payload_range = payload_range;
        self.pick_up_window_s = payload_range.map(|_| [0.5 * duration_s, duration_s]);
        self.friction_range = friction_range;
        self
    }

    /// Every trial's plant, in order from the seed's own stream; `None` each where the sweep
    /// draws none.
    pub fn plant_draws(&self) -> Vec<Option<PlantDraw>> {
        if self.payload_range.is_none() && self.friction_range.is_none() {
            return vec![None; self.trials];
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.seed ^ PLANT_STREAM);
        let mut uniform = |r: Option<[f64; 2]>, otherwise: f64| {
            let u: f64 = rng.random_range(0.0..1.0);
            r.map_or(otherwise, |[lo, hi]| lo + (hi - lo) * u)
        };
        (0..self.trials)
            .map(|_| {
                let payload_kg = uniform(self.payload_range, 0.0);
                let pick_up_s = uniform(self.pick_up_window_s, 0.0);
                let friction_scale = uniform(self.friction_range, 1.0);
                Some(PlantDraw { payload_kg, pick_up_s, friction_scale })
            })
            .collect()
    }

    /// Every trial's draw, in order: its DH factors and its plant.
    pub fn trial_draws(&self) -> Vec<Draw> {
        self.draws().into_iter().zip(self.plant_draws()).collect()
    }

    /// The plant's draws in words ([`plant_phrase`]).
    pub fn plant_phrase(&self) -> String {
        plant_phrase(self.payload_range, self.friction_range)
    }

    /// What differs from `other`, if anything.
    fn differs_from(&self, other: &Self) -> Option<&'static str> {
        [
            (self.scenario != other.scenario, "the scenario"),
            (self.source != other.source, "the scenario's source"),
            (self.overrides != other.overrides, "the scenario's overrides"),
            (self.trials != other.trials, "the number of trials"),
            (self.seed != other.seed, "the seed"),
            (self.factor_range != other.factor_range, "the factor range"),
            (self.payload_range != other.payload_range, "the payload range"),
            (self.pick_up_window_s != other.pick_up_window_s, "the pick-up window"),
            (self.friction_range != other.friction_range, "the friction range"),
        ]
        .into_iter()
        .find_map(|(d, what)| d.then_some(what))
    }

    /// Every trial's factors.
    fn draws(&self) -> Vec<LengthFactors> {
        draw_factors(self.trials, self.seed, self.factor_range)
    }
}

/// Runs the sweep's trials, or a shard's slice of them (`shard`), every factor drawn in
/// `range` from the full sequence of the seed, so that a trial is the same whichever shard
/// runs it; `progress(done, total)` is called after every trial of this run.
pub fn sweep(
    scenario: &Scenario,
    id: SweepId,
    shard: Option<Shard>,
    progress: impl Fn(usize, usize) + Sync,
) -> Result<SweepSummary, SimError> {
    let slice = shard.map_or(0..id.trials, |s| s.trials(id.trials));
    let mut summary = sweep_range(scenario, id, slice, None, progress)?;
    summary.shard = shard;
    Ok(summary)
}

/// Runs the trials `indices` of the sweep `id` (any contiguous range of `0..id.trials`: a
/// shard's, or a batch of a distributed engine's), as [`sweep`] does, on `threads` worker
/// threads (default: one per core).
pub fn sweep_range(
    scenario: &Scenario,
    id: SweepId,
    indices: Range<usize>,
    threads: Option<usize>,
    progress: impl Fn(usize, usize) + Sync,
) -> Result<SweepSummary, SimError> {
    if indices.start > indices.end || indices.end > id.trials {
        return Err(SimError::TrialsOutOfRange { start: indices.start, end: indices.end, trials: id.trials });
    }
    let started = std::time::Instant::now();
    let draws = id.trial_draws();
    let n = indices.len();
    let threads = threads.unwrap_or_else(|| threads_for(n)).clamp(1, n.max(1));
    let trial =
        run_draws_on(threads, scenario, &draws[indices.clone()], indices.start, |done| progress(done, n))?;
    Ok(SweepSummary::of(id, trial, threads, started.elapsed().as_secs_f64()))
}

impl SweepSummary {
    /// The summary of `trial`, trials of the sweep `id`, run on `threads` in `wall_time_s`.
    pub fn of(id: SweepId, trial: Vec<Trial>, threads: usize, wall_time_s: f64) -> Self {
        let n = trial.len().max(1) as f64;
        let rate = |f: &dyn Fn(&Trial) -> bool| trial.iter().filter(|t| f(t)).count() as f64 / n;
        let mut errors: Vec<f64> = trial
            .iter()
            .map(|t| if t.outcome.steady_max_m.is_finite() { t.outcome.steady_max_m } else { f64::INFINITY })
            .collect();
        errors.sort_by(f64::total_cmp);
        let pct = |p: f64| {
            errors.get(((errors.len().max(1) - 1) as f64 * p).round() as usize).copied().unwrap_or(f64::NAN)
        };
        let per_second = trial.len() as f64 / wall_time_s.max(1e-9);
        Self {
            id,
            shard: None,
            merged_from: Vec::new(),
            success_error_m: SUCCESS_ERROR_M,
            transient_s: TRANSIENT_S,
            success_rate: rate(&|t| t.outcome.success),
            stable_rate: rate(&|t| t.outcome.stable),
            steady_error_percentiles_m: [pct(0.0), pct(0.1), pct(0.5), pct(0.9), pct(1.0)],
            late_saturation_rate: rate(&|t| t.outcome.late_saturation_fraction > 0.0),
            estimation: EstimationRates::of(&trial),
            pick_up: PickUpRates::of(&trial),
            threads,
            wall_time_s,
            trials_per_second: per_second,
            trials_per_second_per_thread: per_second / threads.max(1) as f64,
            trial,
        }
    }
}

/// A slice of a sweep: shard `index` of `count`, 1-based (`I/N` on the command line). The
/// shards `1/N` to `N/N` are contiguous blocks of the trial indices, together each index once.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which shard, 1 to `count`.
    pub index: usize,
    /// How many shards the sweep is cut into.
    pub count: usize,
}

impl Shard {
    /// The trial indices of this shard among `trials`.
    pub fn trials(self, trials: usize) -> Range<usize> {
        (self.index - 1) * trials / self.count..self.index * trials / self.count
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Why a shard's `I/N` was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ShardError {
    /// Not two numbers around a slash.
    #[error("shard {0}: expected I/N, e.g. 2/3")]
    Form(String),
    /// I outside 1..=N.
    #[error("shard {0}: I must be between 1 and N")]
    Range(String),
}

impl std::str::FromStr for Shard {
    type Err = ShardError;

    fn from_str(s: &str) -> Result<Self, ShardError> {
        let parsed = s.split_once('/').and_then(|(i, n)| Some((i.parse().ok()?, n.parse().ok()?)));
        match parsed {
            Some((index, count)) if (1..=count).contains(&index) => Ok(Self { index, count }),
            Some(_) => Err(ShardError::Range(s.to_owned())),
            None => Err(ShardError::Form(s.to_owned())),
        }
    }
}

/// Why shards, or gathered trials, cannot make a sweep.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MergeError {
    /// A trial index with no trial.
    #[error("trial {0} is missing")]
    TrialMissing(usize),
    /// A trial index with more than one, or beyond the sweep.
    #[error("trial {0} is there twice, or is not one of the sweep's")]
    TrialTwice(usize),
    /// A trial whose factors are not the seed's draw.
    #[error("trial {0} has other factors than this sweep's draw")]
    ForeignTrial(usize),
    /// Nothing to merge.
    #[error("no shards given")]
    Empty,
    /// A file is not a shard's.
    #[error("{0}: not a shard (a sweep run without --shard)")]
    NotAShard(String),
    /// A shard of another sweep.
    #[error("{file}: another sweep than {first}'s ({what} differs)")]
    OtherSweep {
        /// The file.
        file: String,
        /// The first file, the one the others are compared with.
        first: String,
        /// What differs.
        what: &'static str,
    },
    /// A shard given twice.
    #[error("{0}: shard {1} given twice")]
    Twice(String, Shard),
    /// Shards missing.
    #[error("shards missing: {0}")]
    Missing(String),
    /// A shard's trials are not its slice, or not the sweep's draws.
    #[error(
        "{file}: its trials are not those of shard {shard} (indices {from} to {to}, with this seed's draws)"
    )]
    WrongTrials {
        /// The file.
        file: String,
        /// Its shard.
        shard: Shard,
        /// The first index of its slice.
        from: usize,
        /// The last.
        to: usize,
    },
}

/// The summary of the sweep `id` from its trials, gathered in any order from any batches (a
/// distributed engine's): what [`sweep`] returns had it run them all, `threads` and
/// `wall_time_s` being the engine's. Refuses trials that are not every index of the sweep
/// exactly once, each with the seed's draw.
pub fn gather(
    id: SweepId,
    mut trial: Vec<Trial>,
    threads: usize,
    wall_time_s: f64,
) -> Result<SweepSummary, MergeError> {
    trial.sort_by_key(|t| t.index);
    let (draws, plants) = (id.draws(), id.plant_draws());
    let mut expected = 0..id.trials;
    for t in &trial {
        match expected.next() {
            Some(i) if t.index == i && t.dh_factors == draws[i].to_array() && t.plant == plants[i] => {}
            Some(i) if t.index == i => return Err(MergeError::ForeignTrial(i)),
            Some(i) if t.index > i => return Err(MergeError::TrialMissing(i)),
            _ => return Err(MergeError::TrialTwice(t.index)),
        }
    }
    if let Some(i) = expected.next() {
        return Err(MergeError::TrialMissing(i));
    }
    Ok(SweepSummary::of(id, trial, threads, wall_time_s))
}

/// Joins the shards of one sweep (`(file name, summary)` each, in any order) into the summary
/// of the whole, as if it had run unsharded: the same trials, to the bit, and the rates over
/// all of them. Refuses shards of different sweeps, a shard twice or missing, and a shard
/// whose trials are not its slice of the seed's draws.
pub fn merge(shards: Vec<(String, SweepSummary)>) -> Result<SweepSummary, MergeError> {
    let (first_file, first) = shards.first().ok_or(MergeError::Empty)?.clone();
    let id = first.id;
    let (draws, plants) = (id.draws(), id.plant_draws());
    let count = first.shard.ok_or_else(|| MergeError::NotAShard(first_file.clone()))?.count;
    let mut by_index: Vec<Option<(Shard, SweepSummary)>> = vec![None; count];
    for (file, s) in shards {
        let shard = s.shard.ok_or_else(|| MergeError::NotAShard(file.clone()))?;
        let differs = s.id.differs_from(&id).or((shard.count != count).then_some("the number of shards"));
        if let Some(what) = differs {
            return Err(MergeError::OtherSweep { file, first: first_file, what });
        }
        let expected = shard.trials(id.trials);
        let right = s.trial.len() == expected.len()
            && s.trial
                .iter()
                .zip(expected.clone())
                .all(|(t, i)| t.index == i && t.dh_factors == draws[i].to_array() && t.plant == plants[i]);
        if !right {
            return Err(MergeError::WrongTrials { file, shard, from: expected.start, to: expected.end - 1 });
        }
        if by_index[shard.index - 1].is_some() {
            return Err(MergeError::Twice(file, shard));
        }
        by_index[shard.index - 1] = Some((shard, s));
    }
    let missing: Vec<String> = (1..=count)
        .filter(|i| by_index[i - 1].is_none())
        .map(|index| Shard { index, count }.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(MergeError::Missing(missing.join(", ")));
    }
    let parts: Vec<(Shard, SweepSummary)> = by_index.into_iter().flatten().collect();
    let merged_from: Vec<ShardRun> = parts
        .iter()
        .map(|(shard, s)| ShardRun { shard: *shard, threads: s.threads, wall_time_s: s.wall_time_s })
        .collect();
    let threads = merged_from.iter().map(|r| r.threads).max().unwrap_or(1);
    let wall_time_s = merged_from.iter().map(|r| r.wall_time_s).sum();
    let trial = parts.into_iter().flat_map(|(_, s)| s.trial).collect();
    let mut summary = SweepSummary::of(id, trial, threads, wall_time_s);
    summary.merged_from = merged_from;
    Ok(summary)
}

/// Reading back what serde_json wrote: a NaN or an infinity is written as `null`, read as NaN.
mod nan_as_null {
    use serde::{Deserialize, Deserializer};

    pub fn f64<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }

    pub fn array<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
        let values: Vec<Option<f64>> = Vec::deserialize(d)?;
        let n = values.len();
        <[Option<f64>; N]>::try_from(values)
            .map(|a| a.map(|v| v.unwrap_or(f64::NAN)))
            .map_err(|_| serde::de::Error::invalid_length(n, &"an array of the right length"))
    }
}
