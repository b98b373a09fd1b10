//! The gain search (`puma-sim tune`): adaptation gains that make a scenario robust to the
//! controller's DH errors, beyond the paper's one draw.
//!
//! Four gains, searched in log space: `gamma * q11` (the adaptation's scale), the ratio
//! `q22 / q11` (how much of `s = p12 E + p22 Edot` comes from the error rate), and the
//! partition half-widths `a` (error) and `b` (error rate). `gamma` stays the scenario's; `Q`
//! stays diagonal.
//!
//! The method: a seeded random search over the whole box, then a compass (pattern) search from
//! the best point, halving the step when no neighbour improves. Why these: the objective is a
//! success *rate* on a fixed training set, piecewise constant in the gains, so there is no
//! gradient to follow and a model-based method (CMA-ES) would spend its budget learning a
//! covariance of four nearly independent, log-scaled axes; random search finds the basin,
//! the compass search is deterministic, needs no tuning of its own, and every evaluation it
//! makes is on the same draws, so two candidates differ only by their gains. The cost adds a
//! small term for the size of the errors, so that ties in the rate are broken by how close
//! the failures came.
//!
//! The chosen gains are then run on a held-out set drawn from another seed, never seen by the
//! search: that rate is the one to quote.
//!
//! The draws can include the plant's (`payload_range`, `friction_range`): a payload picked up
//! in the run's second half and a friction scale per draw, drawn as `puma-sim sweep` draws
//! them, so that the gains are chosen for an arm whose dynamics are unknown too.

use crate::SimError;
use crate::run::ReferencePath;
use crate::setup::Scenario;
use crate::sweep::{self, Draw, Outcome, SUCCESS_ERROR_M};
use rand::{Rng, SeedableRng};
use serde::Serialize;

/// The searched gains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Gains {
    /// `gamma * q11`.
    pub gamma_q11: f64,
    /// `q22 / q11`.
    pub q_ratio: f64,
    /// Error partition half-width `a` (rad, or m in task space).
    pub a_rad: f64,
    /// Error-rate partition half-width `b`.
    pub b_rad_s: f64,
}

/// The search box, log10 of each gain: `[low, high]`.
pub const BOX: [[f64; 2]; 4] = [[5.0, 8.0], [-5.0, -2.0], [-2.5, -0.5], [-1.0, 1.0]];

/// The names of the gains, in the order of [`BOX`].
pub const NAMES: [&str; 4] = ["gamma*q11", "q22/q11", "a", "b"];

impl Gains {
    /// The gains of `scenario`.
    pub fn of(scenario: &Scenario) -> Self {
        let c = &scenario.controller;
        Self {
            gamma_q11: c.gamma * c.q[0][0],
            q_ratio: c.q[1][1] / c.q[0][0],
            a_rad: c.a_rad,
            b_rad_s: c.b_rad_s,
        }
    }

    fn log(&self) -> [f64; 4] {
        [self.gamma_q11, self.q_ratio, self.a_rad, self.b_rad_s].map(f64::log10)
    }

    fn from_log(x: [f64; 4]) -> Self {
        let [g, r, a, b] = x.map(|v| 10f64.powf(v));
        Self { gamma_q11: g, q_ratio: r, a_rad: a, b_rad_s: b }
    }

    /// `Q` for the scenario's `gamma`.
    pub fn q(&self, gamma: f64) -> [[f64; 2]; 2] {
        let q11 = self.gamma_q11 / gamma;
        [[q11, 0.0], [0.0, q11 * self.q_ratio]]
    }

    /// `scenario` with these gains.
    pub fn apply(&self, scenario: &Scenario) -> Scenario {
        let mut s = scenario.clone();
        s.controller.q = self.q(s.controller.gamma);
        s.controller.a_rad = self.a_rad;
        s.controller.b_rad_s = self.b_rad_s;
        s
    }
}

/// How a candidate does on a set of draws.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Score {
    /// Fraction of draws that succeed.
    pub success_rate: f64,
    /// Fraction that are stable.
    pub stable_rate: f64,
    /// Fraction of draws with a drive saturated after the start transient.
    pub late_saturation_rate: f64,
    /// The search's cost: the failure fraction plus 0.1 times the mean error score (below).
    pub cost: f64,
}

/// `log10` of the steady error against the 0.1 mm threshold, mapped to [0, 1]: 0 at 1 um or
/// less, 1 at 10 mm or more (and for an unstable or saturating run).
fn error_score(o: &Outcome) -> f64 {
    if !o.stable || o.late_saturation_fraction > 0.0 || !o.steady_max_m.is_finite() {
        return 1.0;
    }
    ((o.steady_max_m / SUCCESS_ERROR_M).log10() + 2.0).clamp(0.0, 4.0) / 4.0
}

fn score(outcomes: &[Outcome]) -> Score {
    let n = outcomes.len().max(1) as f64;
    let rate = |f: &dyn Fn(&Outcome) -> bool| outcomes.iter().filter(|o| f(o)).count() as f64 / n;
    let success_rate = rate(&|o| o.success);
    let mean_error = outcomes.iter().map(error_score).sum::<f64>() / n;
    Score {
        success_rate,
        stable_rate: rate(&|o| o.stable),
        late_saturation_rate: rate(&|o| o.late_saturation_fraction > 0.0),
        cost: (1.0 - success_rate) + 0.1 * mean_error,
    }
}

/// Every draw's outcome under `gains`, on every core.
pub fn outcomes(scenario: &Scenario, gains: &Gains, draws: &[Draw]) -> Result<Vec<Outcome>, SimError> {
    let tuned = gains.apply(scenario);
    // Neither the gains nor the draws change the reference: one for all.
    let path = ReferencePath::new(&tuned, None);
    let judge =
        |(f, plant): &Draw| sweep::judge(&sweep::trial_scenario(&tuned, f.to_array(), *plant), Some(&path));
    sweep::par_map(draws, judge, |_| {})
}

/// The search's budget and data.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Options {
    /// Training draws.
    pub train: usize,
    /// Seed of the training draws and of the random search.
    pub seed: u64,
    /// Random candidates (the scenario's own gains are evaluated first, in addition).
    pub random: usize,
    /// Evaluations of the compass search.
    pub refine: usize,
    /// Held-out draws.
    pub holdout: usize,
    /// Seed of the held-out draws (must differ from `seed`).
    pub holdout_seed: u64,
    /// Each draw's payload too (kg, picked up in the run's second half), from this range.
    pub payload_range: Option<[f64; 2]>,
    /// Each draw's friction scale too, from this range.
    pub friction_range: Option<[f64; 2]>,
}

impl Options {
    /// `n` draws from `seed`: the DH factors, and the plant where these options draw it, as
    /// `puma-sim sweep` draws them (the same seed gives the same draws).
    pub fn draws(&self, scenario: &Scenario, n: usize, seed: u64) -> Vec<Draw> {
        self.sweep(scenario, n, seed).trial_draws()
    }

    /// The sweep of `n` draws from `seed` that these options train or hold out on.
    pub fn sweep(&self, scenario: &Scenario, n: usize, seed: u64) -> sweep::SweepId {
        sweep::SweepId::new(scenario, n, seed, sweep::DEFAULT_FACTOR_RANGE).with_plant(
            self.payload_range,
            self.friction_range,
            scenario.duration_s,
        )
    }
}

/// One evaluation of the search.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Evaluation {
    /// 0, 1, ...
    pub index: usize,
    /// "start", "random" or "compass".
    pub phase: &'static str,
    /// The candidate.
    pub gains: Gains,
    /// Its training score.
    pub score: Score,
    /// The best cost so far.
    pub best_cost: f64,
}

/// What `tune` found.
#[derive(Debug, Clone, Serialize)]
pub struct TuneResult {
    /// The scenario tuned.
    pub scenario: String,
    /// The budget.
    pub options: Options,
    /// The search box (log10 of each gain).
    pub search_box_log10: [[f64; 2]; 4],
    /// The scenario's own gains and their training score.
    pub start: Evaluation,
    /// The chosen gains and their training score.
    pub best: Evaluation,
    /// The chosen gains on the held-out draws.
    pub holdout: Score,
    /// The scenario's own gains on the held-out draws (the same draws).
    pub holdout_start: Score,
    /// The held-out trials of the chosen gains.
    pub holdout_trials: Vec<sweep::Trial>,
    /// Every evaluation, in order: the cost curve.
    pub evaluations: Vec<Evaluation>,
    /// Wall time (s).
    pub wall_time_s: f64,
    /// Trials per wall second.
    pub trials_per_second: f64,
}

/// Compass search from `best`, at most `refine` evaluations: try +- step on each axis in turn,
/// move to the first improvement, halve the step after a full round without one.
fn compass(
    best: Evaluation,
    refine: usize,
    evaluate: &mut impl FnMut(Gains, &'static str) -> Result<Evaluation, SimError>,
) -> Result<Evaluation, SimError> {
    let mut best = best;
    let mut step: [f64; 4] = BOX.map(|[lo, hi]| (hi - lo) / 8.0);
    let mut used = 0;
    'search: while used < refine && step.iter().any(|&s| s > 0.01) {
        let mut improved = false;
        for axis in 0..4 {
            for sign in [1.0, -1.0] {
                if used >= refine {
                    break 'search;
                }
                let mut x = best.gains.log();
                x[axis] = (x[axis] + sign * step[axis]).clamp(BOX[axis][0] - 1.0, BOX[axis][1] + 1.0);
                used += 1;
                let e = evaluate(Gains::from_log(x), "compass")?;
                if e.score.cost < best.score.cost {
                    best = e;
                    improved = true;
                    break;
                }
            }
        }
        if !improved {
            step = step.map(|s| s / 2.0);
        }
    }
    Ok(best)
}

/// What the search refuses: a held-out seed equal to the training one, a joint-space law (the
/// gains searched are the task-space law's), no draws.
fn check(scenario: &Scenario, options: &Options) -> Result<(), SimError> {
    if options.seed == options.holdout_seed {
        return Err(SimError::HoldoutSeedReused(options.seed));
    }
    if !scenario.controller.law.is_task_space() {
        return Err(SimError::JointSpaceLaw {
            file: scenario.source.clone(),
            law: scenario.controller.law.name(),
        });
    }
    if options.train == 0 || options.holdout == 0 {
        return Err(SimError::NoDraws);
    }
    Ok(())
}

/// Runs the search. `progress(message)` is called after every evaluation with a one-line
/// account of it.
pub fn tune(scenario: &Scenario, options: Options, progress: impl Fn(&str)) -> Result<TuneResult, SimError> {
    check(scenario, &options)?;
    let started = std::time::Instant::now();
    let train = options.draws(scenario, options.train, options.seed);
    let mut trials = 0usize;
    let mut evaluations: Vec<Evaluation> = Vec::new();
    let mut evaluate = |gains: Gains, phase: &'static str| -> Result<Evaluation, SimError> {
        let score = score(&outcomes(scenario, &gains, &train)?);
        trials += train.len();
        let best_cost = evaluations.iter().map(|e| e.score.cost).fold(score.cost, f64::min);
        let e = Evaluation { index: evaluations.len(), phase, gains, score, best_cost };
        evaluations.push(e);
        progress(&format!(
            "  {:>3} {:<7} gamma*q11 {:9.3e}  q22/q11 {:9.3e}  a {:7.4}  b {:7.4}: success {:5.1} %, cost {:.4} (best {:.4})",
            e.index,
            phase,
            gains.gamma_q11,
            gains.q_ratio,
            gains.a_rad,
            gains.b_rad_s,
            score.success_rate * 100.0,
            score.cost,
            best_cost
        ));
        Ok(e)
    };

    let start = evaluate(Gains::of(scenario), "start")?;
    let mut best = start;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(options.seed ^ 0x7475_6e65);
    for _ in 0..options.random {
        let x: [f64; 4] = std::array::from_fn(|k| rng.random_range(BOX[k][0]..=BOX[k][1]));
        let e = evaluate(Gains::from_log(x), "random")?;
        if e.score.cost < best.score.cost {
            best = e;
        }
    }
    let best = compass(best, options.refine, &mut evaluate)?;

    progress(&format!("  held-out: {} draws, seed {}", options.holdout, options.holdout_seed));
    let holdout_draws = options.draws(scenario, options.holdout, options.holdout_seed);
    let threads = sweep::threads_for(holdout_draws.len());
    let holdout_trials =
        sweep::run_draws_on(threads, &best.gains.apply(scenario), &holdout_draws, 0, |_| {})?;
    let held: Vec<Outcome> = holdout_trials.iter().map(|t| t.outcome).collect();
    let held_start = outcomes(scenario, &start.gains, &holdout_draws)?;
    trials += 2 * holdout_draws.len();
    let wall_time_s = started.elapsed().as_secs_f64();
    Ok(TuneResult {
        scenario: scenario.name.clone(),
        options,
        search_box_log10: BOX,
        start,
        best,
        holdout: score(&held),
        holdout_start: score(&held_start),
        holdout_trials,
        evaluations,
        wall_time_s,
        trials_per_second: trials as f64 / wall_time_s.max(1e-9),
    })
}

/// The scenario file `text` with the chosen gains written into its `[controller]` table, its
/// name and description changed, and a header saying where the gains came from. Comments and
/// layout are kept (toml_edit).
pub fn tuned_file(
    text: &str,
    result: &TuneResult,
    gamma: f64,
    duration_s: f64,
    command: &str,
) -> Result<String, SimError> {
    let mut doc: toml_edit::DocumentMut = text.parse()?;
    let g = &result.best.gains;
    let q = g.q(gamma);
    let controller =
        doc.get_mut("controller").and_then(|c| c.as_table_mut()).ok_or(SimError::NoControllerTable)?;
    let keep = |item: &mut toml_edit::Item, value: toml_edit::Value| {
        let decor = item.as_value().map(|v| v.decor().clone());
        *item = toml_edit::value(value);
        if let (Some(d), Some(v)) = (decor, item.as_value_mut()) {
            *v.decor_mut() = d;
        }
    };
    let mut q_rows = toml_edit::Array::new();
    for row in q {
        q_rows.push(toml_edit::Array::from_iter(row));
    }
    keep(&mut controller["q"], toml_edit::Value::Array(q_rows));
    keep(&mut controller["a_rad"], g.a_rad.into());
    keep(&mut controller["b_rad_s"], g.b_rad_s.into());
    keep(&mut controller["gamma"], gamma.into());
    let name = format!("{}-tuned", result.scenario);
    doc["name"] = toml_edit::value(name);
    let description = format!(
        "{}, gains tuned by puma-sim tune ({:.1} % held-out success)",
        doc.get("description").and_then(|d| d.as_str()).unwrap_or(&result.scenario),
        result.holdout.success_rate * 100.0
    );
    doc["description"] = toml_edit::value(description);
    let plant = sweep::plant_phrase(result.options.payload_range, result.options.friction_range);
    let header = format!(
        "# Written by `{command}`.\n\
         # Gains tuned on {} training draws of the DH factors{plant} (seed {}): success {:.1} % (the scenario's own gains: {:.1} %).\n\
         # Held out, {} draws (seed {}), never seen by the search: success {:.1} %, stable {:.1} %, drives saturated after {} s in {:.1} % (own gains: {:.1} % success).\n\
         # Success: stable, steady true task error < 0.1 mm over the last 2 s of {} s, no drive saturated after {} s.\n\
         # gamma * Q = diag({:.6e}, {:.6e}), a = {:.6}, b = {:.6}.\n\n",
        result.options.train,
        result.options.seed,
        result.best.score.success_rate * 100.0,
        result.start.score.success_rate * 100.0,
        result.options.holdout,
        result.options.holdout_seed,
        result.holdout.success_rate * 100.0,
        result.holdout.stable_rate * 100.0,
        sweep::TRANSIENT_S,
        result.holdout.late_saturation_rate * 100.0,
        result.holdout_start.success_rate * 100.0,
        duration_s,
        sweep::TRANSIENT_S,
        g.gamma_q11,
        g.gamma_q11 * g.q_ratio,
        g.a_rad,
        g.b_rad_s,
    );
    Ok(header + &doc.to_string())
}
