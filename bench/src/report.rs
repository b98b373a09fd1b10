//! `bench.json` ([`Bench`]), the percentile plot and the table of docs/benchmark.md, from a
//! benchmark folder: `DIR/rep-N/{cyclictest.json, ipc-*.json, trio/summary.json}` and their
//! `.hgrm` files.

use crate::bench_file::{
    Bench, Breakdown, ByPercentile, Difference, Goal, Machine, Misses, Num, OneWay, Outcome, PairingNote,
    Pct, Ratio, Ratios, Run, SideBySide, TrioDefault, TrioFigures, WakeLatencies, num,
};
use crate::doctor::Verdict;
use crate::files::{self, CyclictestFile, CyclictestThread, PingFile};
use anyhow::{Context, Result, anyhow, bail};
use plotters::prelude::*;
use record::hgrm::Percentiles;
use record::summary::TrioSummary;
use std::path::{Path, PathBuf};

/// The median of the finite values.
fn median(values: Vec<f64>) -> Num {
    crate::bench_file::Spread::of(&values).median
}

/// What the machine is: the doctor's facts where the folder has the doctor's report, else this
/// machine's, read now without the steal sample or rtla.
pub fn machine(fifo_in_force: bool, doctor: Option<&crate::doctor::Doctor>) -> Machine {
    let facts = doctor.map_or_else(|| crate::doctor::Facts::read(0.0, 0, 0), |d| d.facts.clone());
    let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let model = cpuinfo
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .unwrap_or("")
        .trim();
    Machine {
        preemption: crate::doctor::preemption_line(&facts),
        kernel: facts.kernel,
        kernel_version: facts.kernel_version,
        cores: std::thread::available_parallelism().map_or(0, |n| n.get()),
        cpu: model.to_owned(),
        hypervisor: facts.hypervisor,
        sched_fifo_in_force: fifo_in_force,
    }
}

struct Rep {
    dir: PathBuf,
    cyclictest: CyclictestFile,
    /// cyclictest in the trio's pattern: two threads, one per CPU (thread 0 on the plant's,
    /// thread 1 on the controller's), with the trio's scheduling, holding PM QoS (its default);
    /// `None` where the run had none (without `--rt`).
    pattern: Option<CyclictestFile>,
    /// The same with `--default-system`: no PM QoS.
    pattern_no_pm_qos: Option<CyclictestFile>,
    ipc: Vec<(String, PingFile)>,
    /// The trio woken by its timer, holding PM QoS (its default); `None` where not run.
    trio: Option<TrioSummary>,
    /// The trio woken by its timer, `--pm-qos off`.
    trio_no_pm_qos: Option<TrioSummary>,
    /// The trio as `run.sh` runs it by default.
    trio_default: Option<TrioSummary>,
    /// The trio run the one-figure comparisons use: the one holding PM QoS if there is one.
    main_trio: TrioSummary,
}

/// Which trio run pairs with which cyclictest run: like with like in PM QoS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pairing {
    /// The trio holding PM QoS, cyclictest holding it (its default).
    Held,
    /// Neither.
    Off,
}

impl Pairing {
    const ALL: [Pairing; 2] = [Pairing::Held, Pairing::Off];

    /// As bench.json names it: the suffix of its keys, and what it holds equal.
    fn note(self) -> PairingNote {
        let (suffix, pm_qos) = match self {
            Pairing::Held => ("", "PM QoS held on both sides"),
            Pairing::Off => ("_no_pm_qos", "no PM QoS on either side"),
        };
        PairingNote { suffix: suffix.into(), pm_qos: pm_qos.into() }
    }
}

impl Rep {
    /// The pair of a pairing: (the trio, cyclictest in its pattern).
    fn pair(&self, pairing: Pairing) -> (Option<&TrioSummary>, Option<&CyclictestFile>) {
        match pairing {
            Pairing::Held => (self.trio.as_ref(), self.pattern.as_ref()),
            Pairing::Off => (self.trio_no_pm_qos.as_ref(), self.pattern_no_pm_qos.as_ref()),
        }
    }

    /// Whether it has both runs of `pairing`.
    fn has(&self, pairing: Pairing) -> bool {
        matches!(self.pair(pairing), (Some(_), Some(_)))
    }

    fn ipc(&self, name: &str) -> Option<&PingFile> {
        self.ipc.iter().find(|(n, _)| n == name).map(|(_, v)| v)
    }
}

/// Reads a file of the folder (a trio run's `summary.json` as a [`TrioSummary`], a cyclictest
/// run's file), or `None` where it does not exist; a file of another shape is refused, naming
/// the file and the field.
fn read_optional<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Option<T>> {
    if path.exists() { files::read(path).map(Some) } else { Ok(None) }
}

fn reps(dir: &Path) -> Result<Vec<Rep>> {
    let mut out = Vec::new();
    let mut k = 1;
    loop {
        let rep = dir.join(format!("rep-{k}"));
        if !rep.is_dir() {
            break;
        }
        let mut ipc = Vec::new();
        for name in ["raw-busy", "ours-busy", "raw-event", "ours-event"] {
            let p = rep.join(format!("ipc-{name}.json"));
            if p.exists() {
                ipc.push((name.replace('-', "_"), files::read(&p)?));
            }
        }
        let trio = read_optional(&rep.join("trio").join(record::files::SUMMARY))?;
        let trio_no_pm_qos = read_optional(&rep.join("trio-no-pm-qos").join(record::files::SUMMARY))?;
        let pattern: Option<CyclictestFile> = read_optional(&rep.join("cyclictest-pattern.json"))?;
        let pattern_no_pm_qos = read_optional(&rep.join("cyclictest-pattern-no-pm-qos.json"))?;
        let Some(main_trio) = trio.clone().or_else(|| trio_no_pm_qos.clone()) else {
            bail!("{}: no trio run (trio/ or trio-no-pm-qos/)", rep.display());
        };
        if pattern.is_none() && pattern_no_pm_qos.is_none() {
            bail!("{}: no cyclictest run in the trio's pattern", rep.display());
        }
        out.push(Rep {
            cyclictest: files::read(&rep.join("cyclictest.json"))?,
            pattern,
            pattern_no_pm_qos,
            trio,
            trio_no_pm_qos,
            trio_default: read_optional(&rep.join("trio-default").join(record::files::SUMMARY))?,
            main_trio,
            ipc,
            dir: rep,
        });
        k += 1;
    }
    if out.is_empty() {
        bail!("no rep-1 folder in {}", dir.display());
    }
    Ok(out)
}

/// `count` events per `scale` of `n` (NaN where `n` is 0).
fn per(scale: f64, count: f64, n: f64) -> f64 {
    if n > 0.0 { count * scale / n } else { f64::NAN }
}

/// Cyclictest's thread on CPU `cpu` in the trio's pattern (0 the plant's, 1 the controller's).
fn on_cpu(pattern: Option<&CyclictestFile>, cpu: usize) -> Option<&CyclictestThread> {
    pattern.and_then(|c| c.threads.get(cpu))
}

/// One latency figure of a trio run.
type Figure = fn(&TrioSummary) -> &Percentiles;

/// The controller's wake-up latency.
const WAKE: Figure = |t| &t.controller.wake_latency_us;
/// The plant's tick latency.
const TICK: Figure = |t| &t.plant.tick_latency_us;
/// A state's sampling to the command answering it applied.
const SENSOR_TO_ACTUATOR: Figure = |t| &t.latency.sensor_to_actuator_us;

/// `p` of a trio run's `figure`, NaN where the run is missing.
fn of_trio(trio: Option<&TrioSummary>, figure: Figure, p: Pct) -> f64 {
    trio.map_or(f64::NAN, |t| p.of(figure(t)))
}

/// A count the summary may lack, as a figure (NaN where it does).
fn count(c: Option<u64>) -> f64 {
    c.map_or(f64::NAN, |c| c as f64)
}

/// The controller's deadline misses per 100 000 cycles.
fn misses(trio: &TrioSummary) -> f64 {
    per(1e5, count(trio.controller.deadline_misses), trio.controller.cycles as f64)
}

/// The figures of a trio run that tell whether it tracked as the simulator does.
fn outcome(trio: &TrioSummary) -> Outcome {
    let steady_max_m = trio.tracking.task_error_m.as_ref().map_or(f64::NAN, |e| e.steady_max);
    Outcome {
        wake: trio.controller.wake,
        last_2s_max_error_mm: num(1e3 * steady_max_m),
        brakes_for_lost_commands: trio.plant.brakes_for_lost_commands,
        plant_lost_events: trio.controller.plant_lost_events,
        late_commands_per_10k: num(per(1e4, count(trio.plant.late_commands), trio.plant.ticks as f64)),
        deadline_misses: trio.controller.deadline_misses,
        sensor_to_actuator_us: trio.latency.sensor_to_actuator_us,
        state_to_wake_us: trio.controller.state_to_wake_us,
        stalls: trio.stalls.clone(),
        rt_options: trio.rt_options.clone(),
    }
}

/// Builds the report from the folder's repetitions; writes bench.json, percentiles.png and
/// table.md into it.
pub fn report(dir: &Path, settings: serde_json::Value) -> Result<Bench> {
    let reps = reps(dir)?;
    let ratios = ratios(&reps);
    let side_by_side = side_by_side(&reps);
    let latch_us = settings["latch_us"].as_f64().filter(|l| l.is_finite()).unwrap_or(250.0);
    let goals = goals(&ratios, &side_by_side, &reps, latch_us);
    let fifo =
        reps.iter().all(|r| r.main_trio.rt_options.controller.as_ref().is_some_and(|c| c.fifo.is_on()));
    let doctor = doctor(dir)?;
    let bench = Bench {
        machine: machine(fifo, doctor.as_ref()),
        settings,
        pairings: Pairing::ALL.map(Pairing::note).to_vec(),
        side_by_side,
        ratios,
        goals,
        runs: reps.iter().enumerate().map(|(k, r)| run_of(k + 1, r)).collect(),
        doctor,
        why: causes(&reps)?,
        trio_why: trio_causes(&reps),
    };
    safefile::write(&dir.join(record::files::BENCH), serde_json::to_string_pretty(&bench)? + "\n")?;
    plot(dir, &reps[0].dir).context("drawing the percentile plot")?;
    crate::plots::draw(dir).context("drawing the histograms, causes and time line")?;
    safefile::write(&dir.join("table.md"), table(&bench))?;
    Ok(bench)
}

/// The doctor's report bench.sh wrote first, where there is one.
fn doctor(dir: &Path) -> Result<Option<crate::doctor::Doctor>> {
    let path = dir.join(record::files::DOCTOR);
    if !path.exists() {
        return Ok(None);
    }
    files::read(&path).map(Some)
}

/// The repetitions' `why.json` summed, where there are any.
fn causes(reps: &[Rep]) -> Result<Option<crate::bench_file::Causes>> {
    let mut out: Option<crate::bench_file::Causes> = None;
    for r in reps {
        let Some(why) = read_optional::<crate::why::WhyReport>(&r.dir.join("why.json"))? else { continue };
        let c = out.get_or_insert_with(|| crate::bench_file::Causes {
            cycles: 0,
            late_wakeups: 0,
            classified: 0,
            by_cause: Default::default(),
            named: None,
        });
        c.cycles += why.cycles;
        c.late_wakeups += why.late_wakeups;
        c.classified += why.late.len();
        for (cause, n) in why.by_cause {
            *c.by_cause.entry(cause).or_insert(0) += n;
        }
    }
    if let Some(c) = &mut out {
        let unnamed: usize = ["unexplained", "not_recorded"].iter().filter_map(|k| c.by_cause.get(*k)).sum();
        c.named = (c.classified > 0).then(|| 1.0 - unnamed as f64 / c.classified as f64);
    }
    Ok(out)
}

/// The trio-default runs' late events summed, where any ran with `--why`.
fn trio_causes(reps: &[Rep]) -> Option<lateness::trio::Lateness> {
    let mut out: Option<lateness::trio::Lateness> = None;
    for l in reps.iter().filter_map(|r| r.trio_default.as_ref()?.lateness.as_ref()) {
        out.get_or_insert_with(Default::default).merge(l);
    }
    out
}

/// One repetition's figures, as bench.json keeps them.
fn run_of(rep: usize, r: &Rep) -> Run {
    let trio = &r.main_trio;
    let c = &trio.controller;
    Run {
        rep,
        cyclictest: r.cyclictest.clone(),
        cyclictest_pattern: r.pattern.clone(),
        cyclictest_pattern_no_pm_qos: r.pattern_no_pm_qos.clone(),
        ipc: r.ipc.iter().cloned().collect(),
        trio: TrioFigures {
            cycles: c.cycles,
            deadline_misses: c.deadline_misses,
            deadline_misses_per_100k: num(misses(trio)),
            skipped_periods: c.skipped_periods,
            wake_latency_us: c.wake_latency_us,
            compute_us: c.compute_us,
            sensor_to_actuator_us: trio.latency.sensor_to_actuator_us,
            rt_options: trio.rt_options.clone(),
            breakdown_us: Breakdown {
                wake_up: c.wake_latency_us,
                drain: c.drain_us,
                compute: c.compute_us,
                publish: c.publish_us,
                state_age_at_drain: c.state_age_us,
                plant_tick_to_command_applied: trio.latency.sensor_to_actuator_us,
            },
        },
        trio_no_pm_qos: r.trio_no_pm_qos.as_ref().map(outcome),
        trio_timer: r.trio.as_ref().map(outcome),
        trio_default: r.trio_default.as_ref().map(outcome),
    }
}

/// cyclictest's thread on `cpu` of `pattern`, at `p`; NaN where there is none.
fn thread(pattern: Option<&CyclictestFile>, cpu: usize, p: Pct) -> f64 {
    on_cpu(pattern, cpu).map_or(f64::NAN, |t| p.of(&t.latency_us))
}

/// cyclictest's wake-ups later than one period per 100 000, one thread.
fn over(r: &Rep) -> f64 {
    per(1e5, r.cyclictest.over_one_period as f64, r.cyclictest.cycles as f64)
}

/// The same on the controller's CPU (thread 1) of the trio's pattern.
fn over_pattern(pattern: Option<&CyclictestFile>) -> f64 {
    on_cpu(pattern, 1).map_or(f64::NAN, |t| per(1e5, t.over_one_period as f64, t.cycles as f64))
}

/// Ours over the reference at each percentile, over the repetitions that have both; `None`
/// where none has.
fn by_percentile(
    reps: &[&Rep],
    pair: impl Fn(&Rep, Pct) -> Option<(f64, f64)>,
) -> Option<ByPercentile<Ratio>> {
    let pairs = |p| reps.iter().filter_map(|r| pair(r, p)).collect::<Vec<_>>();
    (!pairs(Pct::P50).is_empty()).then(|| ByPercentile::from_fn(|p| Ratio::of(&pairs(p))))
}

/// Ratios, ours over the reference, pair by pair (each pair from one repetition).
fn ratios(reps: &[Rep]) -> Ratios {
    let all: Vec<&Rep> = reps.iter().collect();
    let paired = |pairing| reps.iter().filter(|r| r.has(pairing)).collect::<Vec<_>>();
    // Like with like: the controller's wake-up against cyclictest's thread on the controller's
    // CPU, the plant's against the thread on the plant's, from the two-thread run with the same
    // PM QoS, in the same repetition.
    let vs_pattern = |pairing, figure: Figure, cpu| {
        by_percentile(&paired(pairing), |r, p| {
            let (trio, pattern) = r.pair(pairing);
            Some((of_trio(trio, figure, p), thread(pattern, cpu, p)))
        })
    };
    let one_way = |wake: &str| {
        by_percentile(&all, |r, p| {
            Some((
                p.of(&r.ipc(&format!("ours_{wake}"))?.one_way_us),
                p.of(&r.ipc(&format!("raw_{wake}"))?.one_way_us),
            ))
        })
    };
    // Differences, not ratios (both are often 0): controller minus cyclictest, pair by pair.
    let minus_pattern = |pairing| {
        let pairs: Vec<(f64, f64)> = paired(pairing)
            .iter()
            .map(|r| {
                let (trio, pattern) = r.pair(pairing);
                (trio.map_or(f64::NAN, misses), over_pattern(pattern))
            })
            .collect();
        (!pairs.is_empty()).then(|| Difference::of(&pairs))
    };
    let wake = |r: &Rep, p: Pct| Some((p.of(WAKE(&r.main_trio)), p.of(&r.cyclictest.latency_us)));
    Ratios {
        wake_latency: ByPercentile::from_fn(|p| {
            Ratio::of(&reps.iter().filter_map(|r| wake(r, p)).collect::<Vec<_>>())
        }),
        wake_latency_vs_pattern: vs_pattern(Pairing::Held, WAKE, 1),
        wake_latency_vs_pattern_no_pm_qos: vs_pattern(Pairing::Off, WAKE, 1),
        plant_tick_vs_pattern: vs_pattern(Pairing::Held, TICK, 0),
        plant_tick_vs_pattern_no_pm_qos: vs_pattern(Pairing::Off, TICK, 0),
        one_way_busy: one_way("busy"),
        one_way_event: one_way("event"),
        deadline_misses_per_100k: Ratio::of(
            &reps.iter().map(|r| (misses(&r.main_trio), over(r))).collect::<Vec<_>>(),
        ),
        deadline_misses_minus_pattern_per_100k: minus_pattern(Pairing::Held),
        deadline_misses_minus_pattern_no_pm_qos_per_100k: minus_pattern(Pairing::Off),
    }
}

/// Side by side: the median over repetitions of each figure.
fn side_by_side(reps: &[Rep]) -> SideBySide {
    let med = |get: &dyn Fn(&Rep) -> f64| median(reps.iter().map(get).collect());
    let block = |get: &dyn Fn(&Rep, Pct) -> f64| ByPercentile::from_fn(|p| med(&|r| get(r, p)));
    let ipc = |name: &str| block(&|r, p| r.ipc(name).map_or(f64::NAN, |v| p.of(&v.one_way_us)));
    let default = |figure: fn(&Outcome) -> Num| {
        med(&|r| r.trio_default.as_ref().and_then(|t| figure(&outcome(t))).unwrap_or(f64::NAN))
    };
    SideBySide {
        wake_latency_us: WakeLatencies {
            cyclictest: block(&|r, p| p.of(&r.cyclictest.latency_us)),
            cyclictest_pattern_plant_cpu: block(&|r, p| thread(r.pattern.as_ref(), 0, p)),
            cyclictest_pattern_controller_cpu: block(&|r, p| thread(r.pattern.as_ref(), 1, p)),
            controller: block(&|r, p| of_trio(r.trio.as_ref(), WAKE, p)),
            plant: block(&|r, p| of_trio(r.trio.as_ref(), TICK, p)),
            cyclictest_pattern_no_pm_qos_plant_cpu: block(&|r, p| thread(r.pattern_no_pm_qos.as_ref(), 0, p)),
            cyclictest_pattern_no_pm_qos_controller_cpu: block(&|r, p| {
                thread(r.pattern_no_pm_qos.as_ref(), 1, p)
            }),
            controller_no_pm_qos: block(&|r, p| of_trio(r.trio_no_pm_qos.as_ref(), WAKE, p)),
            plant_no_pm_qos: block(&|r, p| of_trio(r.trio_no_pm_qos.as_ref(), TICK, p)),
        },
        one_way_latency_us: OneWay {
            raw_busy: ipc("raw_busy"),
            ours_busy: ipc("ours_busy"),
            raw_event: ipc("raw_event"),
            ours_event: ipc("ours_event"),
        },
        controller_compute_us: block(&|r, p| p.of(&r.main_trio.controller.compute_us)),
        sensor_to_actuator_us: block(&|r, p| p.of(SENSOR_TO_ACTUATOR(&r.main_trio))),
        deadline_misses_per_100k: Misses {
            controller: med(&|r| misses(&r.main_trio)),
            cyclictest_over_one_period: med(&over),
            cyclictest_pattern_over_one_period: med(&|r| over_pattern(r.pattern.as_ref())),
            cyclictest_pattern_no_pm_qos_over_one_period: med(&|r| {
                over_pattern(r.pattern_no_pm_qos.as_ref())
            }),
        },
        trio_default: TrioDefault {
            wake: reps[0].trio_default.as_ref().and_then(|t| t.controller.wake),
            last_2s_max_error_mm: default(|o| o.last_2s_max_error_mm),
            late_commands_per_10k: default(|o| o.late_commands_per_10k),
            // The machine's floor for them: cyclictest's wake-ups 150 us late or more, on the
            // controller's CPU in the trio's pattern, in the same minutes.
            cyclictest_over_150_us_per_10k: med(&|r| {
                on_cpu(r.pattern.as_ref(), 1)
                    .map_or(f64::NAN, |t| per(1e4, t.over_150_us as f64, t.cycles as f64))
            }),
            brakes_for_lost_commands: default(|o| o.brakes_for_lost_commands.map(|b| b as f64)),
            sensor_to_actuator_us: block(&|r, p| of_trio(r.trio_default.as_ref(), SENSOR_TO_ACTUATOR, p)),
        },
    }
}

/// The benchmark's goals, measured.
fn goals(ratios: &Ratios, side: &SideBySide, reps: &[Rep], latch_us: f64) -> Vec<Goal> {
    let goal = |text: &str, measured: Num, limit: f64| Goal {
        goal: text.into(),
        measured,
        limit,
        met: measured.map(|m| m <= limit),
    };
    let p99 = |r: &Option<ByPercentile<Ratio>>| r.as_ref().and_then(|r| r.p99.spread.median);
    let p50 = |r: &Option<ByPercentile<Ratio>>| r.as_ref().and_then(|r| r.p50.spread.median);
    vec![
        goal(
            "controller wake-up p99 / same-pattern cyclictest p99 (controller's CPU), both holding PM QoS, <= 1.1, median of pairs",
            p99(&ratios.wake_latency_vs_pattern),
            1.1,
        ),
        goal(
            "controller wake-up p99 / same-pattern cyclictest p99 (controller's CPU), neither holding PM QoS, <= 1.1, median of pairs",
            p99(&ratios.wake_latency_vs_pattern_no_pm_qos),
            1.1,
        ),
        goal(
            "deadline misses per 100k - same-pattern cyclictest over-one-period per 100k <= 0, PM QoS held, median of pairs",
            ratios.deadline_misses_minus_pattern_per_100k.as_ref().and_then(|d| d.spread.median),
            0.0,
        ),
        goal(
            "state channel one-way p50, reader awake (busy) / raw ping-pong p50 <= 1.2",
            p50(&ratios.one_way_busy),
            1.2,
        ),
        goal(
            "state channel one-way p99, reader awake (busy) / raw ping-pong p99 <= 1.2",
            p99(&ratios.one_way_busy),
            1.2,
        ),
        goal(
            "controller compute p99.9 < 5 us",
            median(reps.iter().map(|r| r.main_trio.controller.compute_us.p999).collect()),
            5.0,
        ),
        goal(
            "sensor-to-actuator p99 <= latch + 50 us (the trio as run.sh runs it)",
            side.trio_default.sensor_to_actuator_us.p99,
            latch_us + 50.0,
        ),
        goal(
            "last-2-s max error <= 0.05 mm (1.5x offline; the trio as run.sh runs it), median of repetitions",
            side.trio_default.last_2s_max_error_mm,
            0.05,
        ),
    ]
}

/// Parses a `.hgrm` into (percentile, value in us) points.
fn hgrm_points(path: &Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .filter_map(|l| {
            let mut c = l.split_whitespace();
            let value: f64 = c.next()?.parse().ok()?;
            let pct: f64 = c.next()?.parse().ok()?;
            Some((pct, value))
        })
        .collect()
}

fn plot(dir: &Path, rep: &Path) -> Result<()> {
    let curves = [
        ("cyclictest wake-up, one thread", rep.join("cyclictest.hgrm")),
        ("cyclictest wake-up, trio's pattern (2 threads), PM QoS held", rep.join("cyclictest-pattern.hgrm")),
        ("controller wake-up, PM QoS held", rep.join("trio").join("controller_wake_latency.hgrm")),
        ("cyclictest wake-up, trio's pattern, no PM QoS", rep.join("cyclictest-pattern-no-pm-qos.hgrm")),
        ("controller wake-up, no PM QoS", rep.join("trio-no-pm-qos").join("controller_wake_latency.hgrm")),
        ("raw iceoryx2 one-way, busy", rep.join("ipc-raw-busy.hgrm")),
        ("state channel one-way, busy", rep.join("ipc-ours-busy.hgrm")),
        ("raw iceoryx2 one-way, event", rep.join("ipc-raw-event.hgrm")),
        ("state channel one-way, event", rep.join("ipc-ours-event.hgrm")),
        ("sensor to actuator", rep.join("trio").join("sensor_to_actuator.hgrm")),
    ];
    let colors = [
        RED,
        RGBColor(140, 86, 75),
        BLUE,
        RGBColor(188, 189, 34),
        RGBColor(127, 127, 255),
        GREEN,
        MAGENTA,
        CYAN,
        RGBColor(255, 127, 14),
        BLACK,
    ];
    let curves: Vec<(String, PathBuf, RGBColor, u32)> = curves
        .iter()
        .zip(colors)
        .map(|((label, file), color)| (label.to_string(), file.clone(), color, 2))
        .collect();
    percentile_plot(&dir.join("percentiles.png"), "Latency by percentile (first repetition)", &curves)
}

/// Curves by percentile, OSADL's and HdrHistogram's way: each `(label, .hgrm file, color,
/// width)` on a log scale of 1 / (1 - p) against a log latency axis; a curve whose file is
/// missing or empty is left out.
pub(crate) fn percentile_plot(
    path: &Path,
    caption: &str,
    curves: &[(String, PathBuf, RGBColor, u32)],
) -> Result<()> {
    let root = BitMapBackend::new(path, (1100, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 22))
        .margin(15)
        .margin_right(45)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d((1.0f64..1e6).log_scale(), (0.1f64..1e5).log_scale())
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .x_desc("percentile (on a log scale of 1 / (1 - p))")
        .x_label_formatter(&|x| percentile_label(*x))
        .y_desc("latency (us)")
        .y_label_formatter(&|y| if *y >= 1.0 { format!("{y:.0}") } else { format!("{y}") })
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    for (label, file, color, width) in curves {
        let (color, width) = (*color, *width);
        let pts: Vec<(f64, f64)> = hgrm_points(file)
            .into_iter()
            .map(|(p, v)| ((1.0 / (1.0 - p.min(0.999_999))).max(1.0), v.max(0.1)))
            .collect();
        if pts.is_empty() {
            continue;
        }
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(width)))
            .map_err(|e| anyhow!("{e}"))?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(width)));
    }
    crate::plots::legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    root.present().map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

/// The percentile at `x = 1 / (1 - p)` with as many decimals as it needs: 1 -> "0 %",
/// 10 -> "90 %", 1000 -> "99.9 %", 1e6 -> "99.9999 %".
fn percentile_label(x: f64) -> String {
    let decimals = (x.log10().round() as usize).saturating_sub(2);
    format!("{:.*} %", decimals, 100.0 * (1.0 - 1.0 / x.max(1.0)))
}

/// A figure in the table: no decimals from 100 on, two below, "-" where not measured.
fn fmt(v: Num) -> String {
    match v {
        Some(x) if x >= 100.0 => format!("{x:.0}"),
        Some(x) => format!("{x:.2}"),
        None => "-".into(),
    }
}

/// A small number with four significant digits (an error in mm).
fn fmt4(v: Num) -> String {
    v.map_or("-".into(), |x| format!("{x:.4}"))
}

/// A row of the table: a figure's percentiles and, against its reference, the median ratios.
fn row(name: &str, block: &ByPercentile<Num>, ratios: Option<&ByPercentile<Ratio>>) -> String {
    let ratios = ratios.map_or(String::new(), |r| Pct::ALL.map(|p| fmt(r.get(p).spread.median)).join(" / "));
    format!(
        "| {name} | {} | {} | {} | {} | {ratios} |\n",
        fmt(block.p50),
        fmt(block.p99),
        fmt(block.p999),
        fmt(block.max)
    )
}

/// The table of docs/benchmark.md.
pub fn table(bench: &Bench) -> String {
    let m = &bench.machine;
    let mut out = format!(
        "Machine: {} cores, {}, kernel {} ({}), hypervisor: {}, SCHED_FIFO in force: {}. Settings: {}.\n\n",
        m.cores, m.cpu, m.kernel, m.preemption, m.hypervisor, m.sched_fifo_in_force, bench.settings
    );
    out += "| figure (us unless said) | p50 | p99 | p99.9 | max | ratio p50 / p99 / p99.9 / max (median over pairs) |\n";
    out += "| --- | --- | --- | --- | --- | --- |\n";
    out += &latency_rows(bench);
    out += &prose(bench);
    out += "| goal | measured | met |\n| --- | --- | --- |\n";
    for g in &bench.goals {
        let met = g.met.map_or("null".to_owned(), |m| m.to_string());
        out += &format!("| {} | {} | {met} |\n", g.goal, fmt(g.measured));
    }
    if let Some(c) = &bench.why {
        let by: Vec<String> = c.by_cause.iter().map(|(k, n)| format!("{k} {n}")).collect();
        out += &format!(
            "\nWhy the loop's wake-ups were late (`puma-bench why`, the controller's CPU and priority, a repetition each): {} cycles, {} woke 100 us late or more, {} classified: {}; a named cause for {}.\n",
            c.cycles,
            c.late_wakeups,
            c.classified,
            by.join(", "),
            c.named.map_or("none".to_owned(), |n| format!("{:.1} %", 100.0 * n))
        );
    }
    if let Some(l) = &bench.trio_why {
        out += &format!(
            "\nWhy the trio was late (the trio as run.sh runs it, `--why`, every repetition): {} late events, a named cause for {}{}\n\n",
            l.events,
            if l.events > 0 {
                format!("{:.1} %", 100.0 * l.named as f64 / l.events as f64)
            } else {
                "none".into()
            },
            if l.recorded { "." } else { " (no flight recorder: the telemetry's causes only)." }
        );
        for line in l.lines() {
            out += &format!("- {line}\n");
        }
    }
    if let Some(d) = &bench.doctor {
        out += &format!(
            "\nMachine check (`puma-bench doctor`): {} to change, {} unknown, {} ok.\n\n| check | verdict | found | change |\n| --- | --- | --- | --- |\n",
            d.count(Verdict::Change),
            d.count(Verdict::Unknown),
            d.count(Verdict::Ok)
        );
        for c in &d.checks {
            let to = c.change.as_deref().unwrap_or("");
            out += &format!("| {} | {} | {} | {} |\n", c.id, c.verdict.name(), cell(&c.found), cell(to));
        }
    }
    out
}

/// Text for a markdown table's cell.
fn cell(text: &str) -> String {
    text.replace('|', "\\|").replace('\n', " ")
}

/// The table's latency rows.
fn latency_rows(bench: &Bench) -> String {
    let s = &bench.side_by_side;
    let r = &bench.ratios;
    let w = &s.wake_latency_us;
    let mut out = row("cyclictest wake-up, one thread", &w.cyclictest, None);
    let pairings = [
        (
            Pairing::Held,
            [&w.cyclictest_pattern_controller_cpu, &w.controller, &w.cyclictest_pattern_plant_cpu, &w.plant],
            [&r.wake_latency_vs_pattern, &r.plant_tick_vs_pattern],
        ),
        (
            Pairing::Off,
            [
                &w.cyclictest_pattern_no_pm_qos_controller_cpu,
                &w.controller_no_pm_qos,
                &w.cyclictest_pattern_no_pm_qos_plant_cpu,
                &w.plant_no_pm_qos,
            ],
            [&r.wake_latency_vs_pattern_no_pm_qos, &r.plant_tick_vs_pattern_no_pm_qos],
        ),
    ];
    for (pairing, [c_pattern, controller, p_pattern, plant], [c_ratio, p_ratio]) in pairings {
        if controller.p50.is_none() {
            continue;
        }
        let what = pairing.note().pm_qos;
        out +=
            &row(&format!("cyclictest wake-up, trio's pattern, controller's CPU ({what})"), c_pattern, None);
        out += &row(
            &format!("controller wake-up, timer ({what}; ratio: against the pattern)"),
            controller,
            c_ratio.as_ref(),
        );
        out += &row(&format!("cyclictest wake-up, trio's pattern, plant's CPU ({what})"), p_pattern, None);
        out += &row(&format!("plant wake-up ({what}; ratio: against the pattern)"), plant, p_ratio.as_ref());
    }
    let o = &s.one_way_latency_us;
    out += &row("raw iceoryx2 one-way, busy-polling", &o.raw_busy, None);
    out += &row("state channel one-way, busy-polling", &o.ours_busy, r.one_way_busy.as_ref());
    out += &row("raw iceoryx2 one-way, event-woken", &o.raw_event, None);
    out += &row("state channel one-way, event-woken", &o.ours_event, r.one_way_event.as_ref());
    out += &row("controller compute", &s.controller_compute_us, None);
    out += &row("sensor to actuator (timer wake-ups)", &s.sensor_to_actuator_us, None);
    let t = &s.trio_default;
    let wake = t.wake.map_or("?", |w| w.name());
    out += &row(
        &format!("sensor to actuator (as run.sh runs it: woken by the {wake})"),
        &t.sensor_to_actuator_us,
        None,
    );
    out
}

/// The paragraphs after the latency rows: deadline misses, the pairs' ranges, the trio as
/// run.sh runs it.
fn prose(bench: &Bench) -> String {
    let s = &bench.side_by_side;
    let r = &bench.ratios;
    let d = &s.deadline_misses_per_100k;
    let t = &s.trio_default;
    let range = |v: Option<&crate::bench_file::Spread>| {
        v.map_or("median -, range - to -".to_owned(), |v| {
            format!("median {}, range {} to {}", fmt(v.median), fmt(v.min), fmt(v.max))
        })
    };
    let p99 = |v: &Option<ByPercentile<Ratio>>| range(v.as_ref().map(|v| &v.p99.spread));
    format!(
        "\nDeadline misses per 100 000 cycles: controller {}, cyclictest wake-ups later than one period {} (one thread), {} (trio's pattern, controller's CPU, PM QoS held), {} (no PM QoS); controller minus pattern, pair by pair: {}.\n\nController wake-up p99 over the pattern's, pair by pair, PM QoS held: {}; neither holding it: {}. Plant's, PM QoS held: {}.\n\nThe trio as run.sh runs it (median of repetitions): last-2-s max error {} mm, late commands {} per 10 000 ticks (cyclictest's wake-ups 150 us late or more, which would miss the latch: {} per 10 000), brakes for lost commands {}.\n\n",
        fmt(d.controller),
        fmt(d.cyclictest_over_one_period),
        fmt(d.cyclictest_pattern_over_one_period),
        fmt(d.cyclictest_pattern_no_pm_qos_over_one_period),
        range(r.deadline_misses_minus_pattern_per_100k.as_ref().map(|d| &d.spread)),
        p99(&r.wake_latency_vs_pattern),
        p99(&r.wake_latency_vs_pattern_no_pm_qos),
        p99(&r.plant_tick_vs_pattern),
        fmt4(t.last_2s_max_error_mm),
        fmt(t.late_commands_per_10k),
        fmt(t.cyclictest_over_150_us_per_10k),
        fmt(t.brakes_for_lost_commands),
    )
}

#[cfg(test)]
mod tests {
    use super::percentile_label;

    #[test]
    fn percentile_labels_read_as_percentiles() {
        let labels: Vec<String> =
            [1.0, 10.0, 100.0, 1e3, 1e4, 1e6].into_iter().map(percentile_label).collect();
        assert_eq!(labels, ["0 %", "90 %", "99 %", "99.9 %", "99.99 %", "99.9999 %"]);
    }
}
