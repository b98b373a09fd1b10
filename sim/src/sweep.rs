//! Monte Carlo over the controller's DH errors: every factor drawn uniformly in [0.5, 1.5]
//! (seeded, ChaCha8, so a seed gives the same trials on any machine), each trial a full run,
//! spread over every core. A trial succeeds when it stays stable and its steady-state true
//! task error is below 0.1 mm.

use crate::run;
use crate::setup::Scenario;
use kinematics::LengthFactors;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The success threshold on the steady-state true task error (m).
pub const SUCCESS_ERROR_M: f64 = 1e-4;

/// One trial.
#[derive(Debug, Clone, Serialize)]
pub struct Trial {
    /// Index in the sweep.
    pub index: usize,
    /// DH factors a2, a3, d3, d4.
    pub dh_factors: [f64; 4],
    /// The run's verdict.
    pub stable: bool,
    /// Steady-state maximum true task error (m); NaN in joint space.
    pub steady_max_m: f64,
    /// Stable and below [`SUCCESS_ERROR_M`].
    pub success: bool,
}

/// The sweep's result.
#[derive(Debug, Clone, Serialize)]
pub struct SweepSummary {
    /// Scenario name.
    pub scenario: String,
    /// Number of trials.
    pub trials: usize,
    /// Seed.
    pub seed: u64,
    /// Success threshold (m).
    pub success_error_m: f64,
    /// Fraction of trials that succeeded.
    pub success_rate: f64,
    /// Fraction that were stable.
    pub stable_rate: f64,
    /// Percentiles of the steady-state error (m) over all trials: p0, p10, p50, p90, p100.
    pub steady_error_percentiles_m: [f64; 5],
    /// Worker threads used (one per core).
    pub threads: usize,
    /// Wall time (s).
    pub wall_time_s: f64,
    /// Throughput: trials per wall second.
    pub trials_per_second: f64,
    /// Throughput per worker thread.
    pub trials_per_second_per_thread: f64,
    /// Every trial.
    pub trial: Vec<Trial>,
}

/// The factors of each trial, drawn in order from the seed.
pub fn draw_factors(trials: usize, seed: u64) -> Vec<LengthFactors> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..trials)
        .map(|_| LengthFactors::from_array(std::array::from_fn(|_| rng.random_range(0.5..=1.5))))
        .collect()
}

/// Runs the sweep; `progress(done, total)` is called after every trial.
pub fn sweep(
    scenario: &Scenario,
    trials: usize,
    seed: u64,
    progress: impl Fn(usize, usize) + Sync,
) -> Result<SweepSummary, String> {
    let started = std::time::Instant::now();
    let factors = draw_factors(trials, seed);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(trials.max(1));
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Trial>> = Mutex::new(Vec::with_capacity(trials));
    let first_error: Mutex<Option<String>> = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                loop {
                    let index = next.fetch_add(1, Ordering::Relaxed);
                    if index >= trials {
                        break;
                    }
                    let trial_scenario = scenario.with_dh_factors(factors[index].to_array());
                    match run::run(&trial_scenario, None, |_| {}) {
                        Ok(result) => {
                            let steady = result.summary.task_error_m.map_or(f64::NAN, |e| e.steady_max);
                            let stable = result.summary.stable;
                            let trial = Trial {
                                index,
                                dh_factors: factors[index].to_array(),
                                stable,
                                steady_max_m: steady,
                                success: stable && steady < SUCCESS_ERROR_M,
                            };
                            results.lock().map(|mut r| r.push(trial)).ok();
                        }
                        Err(e) => {
                            if let Ok(mut f) = first_error.lock() {
                                f.get_or_insert(e);
                            }
                        }
                    }
                    progress(done.fetch_add(1, Ordering::Relaxed) + 1, trials);
                }
            });
        }
    });
    if let Some(e) = first_error.into_inner().ok().flatten() {
        return Err(e);
    }
    let wall_time_s = started.elapsed().as_secs_f64();
    let mut trial = results.into_inner().map_err(|_| "a sweep worker panicked".to_string())?;
    trial.sort_by_key(|t| t.index);
    let n = trial.len().max(1) as f64;
    let mut errors: Vec<f64> = trial
        .iter()
        .map(|t| if t.steady_max_m.is_finite() { t.steady_max_m } else { f64::INFINITY })
        .collect();
    errors.sort_by(f64::total_cmp);
    let pct = |p: f64| {
        errors.get(((errors.len().max(1) - 1) as f64 * p).round() as usize).copied().unwrap_or(f64::NAN)
    };
    Ok(SweepSummary {
        scenario: scenario.name.clone(),
        trials,
        seed,
        success_error_m: SUCCESS_ERROR_M,
        success_rate: trial.iter().filter(|t| t.success).count() as f64 / n,
        stable_rate: trial.iter().filter(|t| t.stable).count() as f64 / n,
        steady_error_percentiles_m: [pct(0.0), pct(0.1), pct(0.5), pct(0.9), pct(1.0)],
        threads,
        wall_time_s,
        trials_per_second: trials as f64 / wall_time_s.max(1e-9),
        trials_per_second_per_thread: trials as f64 / wall_time_s.max(1e-9) / threads as f64,
        trial,
    })
}
