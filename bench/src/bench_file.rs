//! `bench.json`, as a type: [`crate::report`] builds a [`Bench`] and writes it, the table is
//! rendered from it, and `puma-bench check` reads a folder's file back as it (unknown or
//! missing keys are refused, naming them). A figure that could not be measured (a run that is
//! not there, a ratio over zero) is `null`.

use crate::files::{CyclictestFile, PingFile};
use record::hgrm::Percentiles;
use record::report::WakeOn;
use record::summary::{RtOptions, Stalls};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A figure: `None` (null) where it could not be measured.
pub type Num = Option<f64>;

/// `x`, or `None` where it is not finite.
pub fn num(x: f64) -> Num {
    x.is_finite().then_some(x)
}

/// The four percentiles every comparison uses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ByPercentile<T> {
    /// Median.
    pub p50: T,
    /// 99th percentile.
    pub p99: T,
    /// 99.9th percentile.
    pub p999: T,
    /// Maximum.
    pub max: T,
}

/// Which percentile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pct {
    /// Median.
    P50,
    /// 99th.
    P99,
    /// 99.9th.
    P999,
    /// Maximum.
    Max,
}

impl Pct {
    /// The four, in the table's order.
    pub const ALL: [Pct; 4] = [Pct::P50, Pct::P99, Pct::P999, Pct::Max];

    /// This percentile of `p`.
    pub fn of(self, p: &Percentiles) -> f64 {
        match self {
            Pct::P50 => p.p50,
            Pct::P99 => p.p99,
            Pct::P999 => p.p999,
            Pct::Max => p.max,
        }
    }
}

impl<T> ByPercentile<T> {
    /// Each percentile's `f`.
    pub fn from_fn(mut f: impl FnMut(Pct) -> T) -> Self {
        ByPercentile { p50: f(Pct::P50), p99: f(Pct::P99), p999: f(Pct::P999), max: f(Pct::Max) }
    }

    /// The one of `p`.
    pub fn get(&self, p: Pct) -> &T {
        match p {
            Pct::P50 => &self.p50,
            Pct::P99 => &self.p99,
            Pct::P999 => &self.p999,
            Pct::Max => &self.max,
        }
    }
}

/// The median, minimum and maximum over the pairs, and the pairs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Spread {
    /// Median.
    pub median: Num,
    /// Minimum.
    pub min: Num,
    /// Maximum.
    pub max: Num,
}

impl Spread {
    /// Over the finite `values`.
    pub fn of(values: &[f64]) -> Self {
        let mut finite: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        finite.sort_by(f64::total_cmp);
        let n = finite.len();
        let median = match n {
            0 => None,
            n if n % 2 == 1 => Some(finite[n / 2]),
            n => Some(0.5 * (finite[n / 2 - 1] + finite[n / 2])),
        };
        Spread { median, min: finite.first().copied(), max: finite.last().copied() }
    }
}

/// Ours over the reference, pair by pair (each pair from the same repetition).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Ratio {
    /// Of the ratios.
    #[serde(flatten)]
    pub spread: Spread,
    /// (ours, the reference), per repetition.
    pub pairs: Vec<[Num; 2]>,
    /// ours / the reference, per repetition.
    pub ratios: Vec<Num>,
}

/// `compare` of each (ours, the reference) pair: their spread, the pairs and the values.
fn compared(pairs: &[(f64, f64)], compare: impl Fn(f64, f64) -> f64) -> (Spread, Vec<[Num; 2]>, Vec<Num>) {
    let values: Vec<f64> = pairs.iter().map(|&(ours, reference)| compare(ours, reference)).collect();
    let pairs = pairs.iter().map(|&(a, b)| [num(a), num(b)]).collect();
    (Spread::of(&values), pairs, values.into_iter().map(num).collect())
}

impl Ratio {
    /// Of the (ours, the reference) pairs.
    pub fn of(pairs: &[(f64, f64)]) -> Self {
        let (spread, pairs, ratios) = compared(pairs, |ours, reference| ours / reference);
        Ratio { spread, pairs, ratios }
    }
}

/// Ours minus the reference, pair by pair (for counts, often both 0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Difference {
    /// Of the differences.
    #[serde(flatten)]
    pub spread: Spread,
    /// (ours, the reference), per repetition.
    pub pairs: Vec<[Num; 2]>,
    /// ours - the reference, per repetition.
    pub differences: Vec<Num>,
}

impl Difference {
    /// Of the (ours, the reference) pairs.
    pub fn of(pairs: &[(f64, f64)]) -> Self {
        let (spread, pairs, differences) = compared(pairs, |ours, reference| ours - reference);
        Difference { spread, pairs, differences }
    }
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Bench {
    /// What the machine is.
    pub machine: Machine,
    /// What bench.sh ran with (its own JSON).
    pub settings: serde_json::Value,
    /// What each pairing of a trio run with a cyclictest run holds equal.
    pub pairings: Vec<PairingNote>,
    /// The median over repetitions of each figure.
    pub side_by_side: SideBySide,
    /// Ours against the reference, pair by pair.
    pub ratios: Ratios,
    /// The benchmark's goals, measured.
    pub goals: Vec<Goal>,
    /// Each repetition's figures.
    pub runs: Vec<Run>,
    /// The machine check bench.sh ran first (`puma-bench doctor`); absent from older files.
    #[serde(default)]
    pub doctor: Option<crate::doctor::Doctor>,
    /// Why the loop's wake-ups were late (`puma-bench why`, once a repetition, with `--rt`).
    #[serde(default)]
    pub why: Option<Causes>,
    /// Why the trio's late events were late (the trio as run.sh runs it, with `--why`, each
    /// repetition's summed): its counts per loop and cause, and the worst.
    #[serde(default)]
    pub trio_why: Option<lateness::trio::Lateness>,
}

/// The late wake-ups of `puma-bench why` over the repetitions, by cause.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Causes {
    /// Cycles run.
    pub cycles: u64,
    /// Wake-ups 100 us late or more.
    pub late_wakeups: u64,
    /// How many of them were classified (the rest the reader did not keep up with).
    pub classified: usize,
    /// Per cause kind (`preempted`, `vcpu_not_running`, ...).
    pub by_cause: BTreeMap<String, usize>,
    /// The share of the classified ones with a named cause (not `unexplained`, not
    /// `not_recorded`).
    pub named: Num,
}

/// What this machine is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Machine {
    /// `uname -r`.
    pub kernel: String,
    /// The kernel's build string.
    pub kernel_version: String,
    /// The preemption model, and how it was found.
    pub preemption: String,
    /// CPUs available.
    pub cores: usize,
    /// The CPU's model name.
    pub cpu: String,
    /// Whether the kernel runs under a hypervisor.
    pub hypervisor: bool,
    /// Whether the trio's controller ran under SCHED_FIFO in every repetition.
    pub sched_fifo_in_force: bool,
}

/// A pairing's name suffix and what it holds equal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PairingNote {
    /// `""` or `"_no_pm_qos"`.
    pub suffix: String,
    /// The PM QoS state on both sides.
    pub pm_qos: String,
}

/// The median over repetitions of each figure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SideBySide {
    /// Wake-up latency, the trio's loops beside cyclictest.
    pub wake_latency_us: WakeLatencies,
    /// The transport: raw iceoryx2 and the state channel.
    pub one_way_latency_us: OneWay,
    /// The controller's compute per cycle.
    pub controller_compute_us: ByPercentile<Num>,
    /// A state's sampling to the command answering it applied (the timer-woken trio).
    pub sensor_to_actuator_us: ByPercentile<Num>,
    /// Deadline misses beside cyclictest's wake-ups later than one period.
    pub deadline_misses_per_100k: Misses,
    /// The trio as run.sh runs it: does it track as the simulator does?
    pub trio_default: TrioDefault,
}

/// Wake-up latencies side by side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct WakeLatencies {
    /// cyclictest, one thread.
    pub cyclictest: ByPercentile<Num>,
    /// cyclictest in the trio's pattern, its thread on the plant's CPU, PM QoS held.
    pub cyclictest_pattern_plant_cpu: ByPercentile<Num>,
    /// The same on the controller's CPU.
    pub cyclictest_pattern_controller_cpu: ByPercentile<Num>,
    /// The timer-woken controller, PM QoS held.
    pub controller: ByPercentile<Num>,
    /// The plant's tick, PM QoS held.
    pub plant: ByPercentile<Num>,
    /// cyclictest in the pattern on the plant's CPU, no PM QoS.
    pub cyclictest_pattern_no_pm_qos_plant_cpu: ByPercentile<Num>,
    /// The same on the controller's CPU.
    pub cyclictest_pattern_no_pm_qos_controller_cpu: ByPercentile<Num>,
    /// The timer-woken controller, no PM QoS.
    pub controller_no_pm_qos: ByPercentile<Num>,
    /// The plant's tick, no PM QoS.
    pub plant_no_pm_qos: ByPercentile<Num>,
}

/// One-way latency of the transport.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct OneWay {
    /// Raw iceoryx2, the reader busy-polling.
    pub raw_busy: ByPercentile<Num>,
    /// The state channel, busy-polling.
    pub ours_busy: ByPercentile<Num>,
    /// Raw iceoryx2, event-woken.
    pub raw_event: ByPercentile<Num>,
    /// The state channel, event-woken.
    pub ours_event: ByPercentile<Num>,
}

/// Deadline misses per 100 000 cycles, side by side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Misses {
    /// The controller's.
    pub controller: Num,
    /// cyclictest's wake-ups later than one period, one thread.
    pub cyclictest_over_one_period: Num,
    /// The same in the trio's pattern on the controller's CPU, PM QoS held.
    pub cyclictest_pattern_over_one_period: Num,
    /// The same without PM QoS.
    pub cyclictest_pattern_no_pm_qos_over_one_period: Num,
}

/// The trio as run.sh runs it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TrioDefault {
    /// What woke its controller.
    pub wake: Option<WakeOn>,
    /// The last 2 s's largest task error (mm).
    pub last_2s_max_error_mm: Num,
    /// Commands that missed the plant's latch, per 10 000 ticks.
    pub late_commands_per_10k: Num,
    /// The machine's floor for them: cyclictest's wake-ups 150 us late or more on the
    /// controller's CPU in the trio's pattern, per 10 000.
    pub cyclictest_over_150_us_per_10k: Num,
    /// The plant's brakes for lost commands.
    pub brakes_for_lost_commands: Num,
    /// Sensor to actuator.
    pub sensor_to_actuator_us: ByPercentile<Num>,
}

/// Ours against the reference, pair by pair; absent where a repetition lacked the runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Ratios {
    /// The controller's wake-up over one-thread cyclictest's.
    pub wake_latency: ByPercentile<Ratio>,
    /// The controller's wake-up over cyclictest's in the trio's pattern on its CPU, PM QoS held.
    pub wake_latency_vs_pattern: Option<ByPercentile<Ratio>>,
    /// The same, no PM QoS on either side.
    pub wake_latency_vs_pattern_no_pm_qos: Option<ByPercentile<Ratio>>,
    /// The plant's tick over cyclictest's in the pattern on its CPU, PM QoS held.
    pub plant_tick_vs_pattern: Option<ByPercentile<Ratio>>,
    /// The same, no PM QoS.
    pub plant_tick_vs_pattern_no_pm_qos: Option<ByPercentile<Ratio>>,
    /// The state channel's one-way latency over raw iceoryx2's, busy-polling.
    pub one_way_busy: Option<ByPercentile<Ratio>>,
    /// The same, event-woken.
    pub one_way_event: Option<ByPercentile<Ratio>>,
    /// The controller's deadline misses over cyclictest's wake-ups later than one period.
    pub deadline_misses_per_100k: Ratio,
    /// The controller's deadline misses minus the pattern's, PM QoS held.
    pub deadline_misses_minus_pattern_per_100k: Option<Difference>,
    /// The same, no PM QoS.
    pub deadline_misses_minus_pattern_no_pm_qos_per_100k: Option<Difference>,
}

/// A goal of the benchmark.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Goal {
    /// What it asks.
    pub goal: String,
    /// What was measured.
    pub measured: Num,
    /// At most this.
    pub limit: f64,
    /// Whether it was met; null when not measured.
    pub met: Option<bool>,
}

/// One repetition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Run {
    /// From 1.
    pub rep: usize,
    /// cyclictest, one thread.
    pub cyclictest: CyclictestFile,
    /// cyclictest in the trio's pattern, PM QoS held.
    pub cyclictest_pattern: Option<CyclictestFile>,
    /// The same, no PM QoS.
    pub cyclictest_pattern_no_pm_qos: Option<CyclictestFile>,
    /// The ping-pongs, by name (`raw_busy`, `ours_event`, ...).
    pub ipc: BTreeMap<String, PingFile>,
    /// The trio run the one-figure comparisons use.
    pub trio: TrioFigures,
    /// The timer-woken trio without PM QoS.
    pub trio_no_pm_qos: Option<Outcome>,
    /// The timer-woken trio holding PM QoS.
    pub trio_timer: Option<Outcome>,
    /// The trio as run.sh runs it.
    pub trio_default: Option<Outcome>,
}

/// The timing of the trio run the one-figure comparisons use.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TrioFigures {
    /// Controller cycles.
    pub cycles: u64,
    /// Its deadline misses (null: its report is missing).
    pub deadline_misses: Option<u64>,
    /// Per 100 000 cycles.
    pub deadline_misses_per_100k: Num,
    /// Periods skipped.
    pub skipped_periods: Option<u64>,
    /// Wake-up latency.
    pub wake_latency_us: Percentiles,
    /// Compute.
    pub compute_us: Percentiles,
    /// Sensor to actuator.
    pub sensor_to_actuator_us: Percentiles,
    /// What the OS granted.
    pub rt_options: RtOptions,
    /// Where a cycle's time goes.
    pub breakdown_us: Breakdown,
}

/// Where a controller cycle's time goes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Breakdown {
    /// The wake-up's lateness.
    pub wake_up: Percentiles,
    /// Taking the newest state.
    pub drain: Percentiles,
    /// The law.
    pub compute: Percentiles,
    /// Publishing the command.
    pub publish: Percentiles,
    /// How old the state was when taken.
    pub state_age_at_drain: Percentiles,
    /// The plant's tick to the command applied.
    pub plant_tick_to_command_applied: Percentiles,
}

/// The figures of a trio run that tell whether it tracked as the simulator does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Outcome {
    /// What woke its controller.
    pub wake: Option<WakeOn>,
    /// The last 2 s's largest task error (mm).
    pub last_2s_max_error_mm: Num,
    /// The plant's brakes for lost commands.
    pub brakes_for_lost_commands: Option<u64>,
    /// The controller's plant-lost events.
    pub plant_lost_events: Option<u64>,
    /// Commands that missed the latch, per 10 000 ticks.
    pub late_commands_per_10k: Num,
    /// The controller's deadline misses.
    pub deadline_misses: Option<u64>,
    /// Sensor to actuator.
    pub sensor_to_actuator_us: Percentiles,
    /// The state's arrival to the controller's wake-up.
    pub state_to_wake_us: Percentiles,
    /// What the machine did.
    pub stalls: Stalls,
    /// What the OS granted.
    pub rt_options: RtOptions,
}

/// bench.json's JSON Schema (draft 2020-12), generated from [`Bench`]: `bench/bench.schema.json`
/// is this, and a test keeps it so.
pub fn schema() -> String {
    serde_json::to_string_pretty(&schemars::schema_for!(Bench)).expect("a schema serialises") + "\n"
}

/// What a benchmark folder lacks: bench.json read as [`Bench`] (a missing or unknown key is
/// refused, naming it), every side-by-side figure measured, the 8 goals, the first
/// repetition's runs, and the files beside it. Empty when nothing is missing.
pub fn check(dir: &std::path::Path) -> anyhow::Result<Vec<String>> {
    let bench: Bench = crate::files::read(&dir.join(record::files::BENCH))?;
    let mut missing = Vec::new();
    unmeasured(&serde_json::to_value(&bench.side_by_side)?, "side_by_side", &mut missing);
    if bench.goals.len() != 8 {
        missing.push(format!("goals: {} of 8", bench.goals.len()));
    }
    if bench.doctor.is_none() {
        missing.push("doctor".into());
    }
    if bench.settings["rt"] == true && bench.why.is_none() {
        missing.push("why (the flight recorder's causes, with --rt)".into());
    }
    if bench.settings["rt"] == true && bench.trio_why.as_ref().is_none_or(|w| !w.recorded) {
        missing.push("trio_why (the trio's late events under the flight recorder, with --rt)".into());
    }
    match bench.runs.first() {
        None => missing.push("runs: none".into()),
        Some(run) => {
            for (name, there) in [
                ("trio_timer", run.trio_timer.is_some()),
                ("trio_no_pm_qos", run.trio_no_pm_qos.is_some()),
                ("trio_default", run.trio_default.is_some()),
                ("cyclictest_pattern", run.cyclictest_pattern.is_some()),
                ("cyclictest_pattern_no_pm_qos", run.cyclictest_pattern_no_pm_qos.is_some()),
            ] {
                if !there {
                    missing.push(format!("runs[0].{name}"));
                }
            }
        }
    }
    for f in [
        record::files::DOCTOR,
        "percentiles.png",
        "table.md",
        "rep-1/cyclictest.hgrm",
        "rep-1/ipc-raw-busy.hgrm",
        "rep-1/ipc-ours-busy.hgrm",
        "rep-1/trio/controller_wake_latency.hgrm",
        "rep-1/trio/summary.json",
        "rep-1/trio-no-pm-qos/summary.json",
        "rep-1/trio-default/summary.json",
        "rep-1/cyclictest-pattern-no-pm-qos.hgrm",
    ] {
        if !dir.join(f).exists() {
            missing.push(f.to_owned());
        }
    }
    Ok(missing)
}

/// The null figures under `value`, by their path (`side_by_side.controller_compute_us.p99`).
fn unmeasured(value: &serde_json::Value, path: &str, out: &mut Vec<String>) {
    match value {
        serde_json::Value::Null => out.push(format!("{path} (not measured)")),
        serde_json::Value::Object(map) => {
            for (k, v) in map {
                unmeasured(v, &format!("{path}.{k}"), out);
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spreads_and_ratios_leave_out_what_was_not_measured() {
        let s = Spread::of(&[3.0, f64::NAN, 1.0, 2.0, 10.0]);
        assert_eq!((s.median, s.min, s.max), (Some(2.5), Some(1.0), Some(10.0)));
        assert_eq!(Spread::of(&[f64::NAN]).median, None);
        let r = Ratio::of(&[(2.0, 1.0), (1.0, 0.0)]);
        assert_eq!(r.ratios, [Some(2.0), None]);
        assert_eq!(r.spread.median, Some(2.0));
        let json = serde_json::to_value(&r).unwrap();
        assert_eq!(
            json,
            serde_json::json!({"median": 2.0, "min": 2.0, "max": 2.0,
            "pairs": [[2.0, 1.0], [1.0, 0.0]], "ratios": [2.0, null]})
        );
        assert_eq!(serde_json::from_value::<Ratio>(json).unwrap(), r);
    }

    #[test]
    fn each_percentile_reads_its_own_field() {
        let p = Percentiles { p50: 1.0, p99: 2.0, p999: 3.0, max: 4.0, count: 5 };
        assert_eq!(Pct::ALL.map(|k| k.of(&p)), [1.0, 2.0, 3.0, 4.0]);
        let block = ByPercentile::from_fn(|k| k.of(&p));
        assert_eq!(Pct::ALL.map(|k| *block.get(k)), [1.0, 2.0, 3.0, 4.0]);
    }

    #[test]
    fn a_figure_left_unmeasured_is_named_by_its_path() {
        let block = ByPercentile::from_fn(|p| (p != Pct::P999).then_some(1.0));
        let mut out = Vec::new();
        unmeasured(&serde_json::to_value(block).unwrap(), "side_by_side.x", &mut out);
        assert_eq!(out, ["side_by_side.x.p999 (not measured)"]);
    }
}
