//! `bench.json`, the percentile plot and the table of docs/benchmark.md, from a benchmark folder:
//! `DIR/rep-N/{cyclictest.json, ipc-*.json, trio/summary.json}` and their `.hgrm` files.

use crate::files::{self, CyclictestFile, CyclictestThread, PingFile, percentile};
use anyhow::{Context, Result, anyhow, bail};
use plotters::prelude::*;
use record::hgrm::Percentiles;
use record::report::WakeOn;
use record::summary::{RtOptions, Stalls, TrioSummary};
use serde::Serialize;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// The percentiles every comparison uses.
const PCTS: [&str; 4] = files::PERCENTILES;

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

/// The median, minimum and maximum of the finite values, as the report gives every pairing.
fn spread(values: &[f64]) -> Value {
    let finite: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    json!({
        "median": median(finite.clone()),
        "min": finite.iter().copied().reduce(f64::min),
        "max": finite.iter().copied().reduce(f64::max),
    })
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// What this machine is.
pub fn machine(fifo_in_force: bool) -> Value {
    let read = |p: &str| std::fs::read_to_string(p).unwrap_or_default().trim().to_owned();
    let cpuinfo = read("/proc/cpuinfo");
    let model = cpuinfo
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .unwrap_or("")
        .trim();
    let version = read("/proc/sys/kernel/version");
    let preempt_debug = read("/sys/kernel/debug/sched/preempt");
    let cmdline = read("/proc/cmdline");
    // The kernel's build configuration says which preemption model a dynamic kernel boots
    // with, and HZ; debugfs (closed in some sandboxes) would say which one is active now.
    let config = std::process::Command::new("zcat")
        .arg("/proc/config.gz")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
        .unwrap_or_default();
    let set = |key: &str| config.lines().any(|l| l == format!("{key}=y"));
    let hz = config.lines().find_map(|l| l.strip_prefix("CONFIG_HZ=")).unwrap_or("?").to_owned();
    let default_model = ["NONE", "VOLUNTARY", "PREEMPT"]
        .into_iter()
        .find(|m| set(&format!("CONFIG_PREEMPT_{m}")) || (*m == "PREEMPT" && set("CONFIG_PREEMPT")))
        .map(|m| m.to_lowercase());
    let preempt = if version.contains("PREEMPT_RT") || set("CONFIG_PREEMPT_RT") {
        "PREEMPT_RT".to_owned()
    } else if !preempt_debug.is_empty() {
        format!("{preempt_debug} (dynamic; the active one in parentheses), HZ {hz}")
    } else if let Some(p) = cmdline.split_whitespace().find(|w| w.starts_with("preempt=")) {
        format!("{p} (kernel command line), HZ {hz}")
    } else if let Some(m) = default_model {
        let dynamic = if version.contains("PREEMPT_DYNAMIC") { "PREEMPT_DYNAMIC, " } else { "" };
        format!(
            "{dynamic}{m} (the build's default; no preempt= on the command line), HZ {hz}, not PREEMPT_RT"
        )
    } else {
        "unknown (no /proc/config.gz, no debugfs), not PREEMPT_RT".to_owned()
    };
    json!({
        "kernel": read("/proc/sys/kernel/osrelease"),
        "kernel_version": version,
        "preemption": preempt,
        "cores": std::thread::available_parallelism().map_or(0, |n| n.get()),
        "cpu": model,
        "hypervisor": cpuinfo.contains(" hypervisor"),
        "sched_fifo_in_force": fifo_in_force,
    })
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
const PAIRINGS: [(&str, &str); 2] =
    [("", "PM QoS held on both sides"), ("_no_pm_qos", "no PM QoS on either side")];

impl Rep {
    /// The pair of a pairing: (the trio, cyclictest in its pattern).
    fn pair(&self, suffix: &str) -> (Option<&TrioSummary>, Option<&CyclictestFile>) {
        match suffix {
            "" => (self.trio.as_ref(), self.pattern.as_ref()),
            _ => (self.trio_no_pm_qos.as_ref(), self.pattern_no_pm_qos.as_ref()),
        }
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
        let trio = read_optional(&rep.join("trio").join("summary.json"))?;
        let trio_no_pm_qos = read_optional(&rep.join("trio-no-pm-qos").join("summary.json"))?;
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
            trio_default: read_optional(&rep.join("trio-default").join("summary.json"))?,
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

fn ipc_of<'a>(rep: &'a Rep, name: &str) -> Option<&'a PingFile> {
    rep.ipc.iter().find(|(n, _)| n == name).map(|(_, v)| v)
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
fn of_trio(trio: Option<&TrioSummary>, figure: Figure, p: &str) -> f64 {
    trio.map_or(f64::NAN, |t| percentile(figure(t), p))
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
#[derive(Serialize)]
struct Outcome<'a> {
    wake: Option<WakeOn>,
    last_2s_max_error_mm: f64,
    brakes_for_lost_commands: Option<u64>,
    plant_lost_events: Option<u64>,
    late_commands_per_10k: f64,
    deadline_misses: Option<u64>,
    sensor_to_actuator_us: &'a Percentiles,
    state_to_wake_us: &'a Percentiles,
    stalls: &'a Stalls,
    rt_options: &'a RtOptions,
}

impl<'a> Outcome<'a> {
    fn of(trio: &'a TrioSummary) -> Self {
        let steady_max_m = trio.tracking.task_error_m.as_ref().map_or(f64::NAN, |e| e.steady_max);
        Self {
            wake: trio.controller.wake,
            last_2s_max_error_mm: 1e3 * steady_max_m,
            brakes_for_lost_commands: trio.plant.brakes_for_lost_commands,
            plant_lost_events: trio.controller.plant_lost_events,
            late_commands_per_10k: per(1e4, count(trio.plant.late_commands), trio.plant.ticks as f64),
            deadline_misses: trio.controller.deadline_misses,
            sensor_to_actuator_us: &trio.latency.sensor_to_actuator_us,
            state_to_wake_us: &trio.controller.state_to_wake_us,
            stalls: &trio.stalls,
            rt_options: &trio.rt_options,
        }
    }
}

/// Builds the report; returns `bench.json`'s value.
pub fn report(dir: &Path, settings: Value) -> Result<Value> {
    let reps = reps(dir)?;
    let mut runs = Vec::new();
    // Per repetition: the figures side by side.
    for (k, r) in reps.iter().enumerate() {
        let trio = &r.main_trio;
        let c = &trio.controller;
        let breakdown = json!({
            "wake_up": c.wake_latency_us,
            "drain": c.drain_us,
            "compute": c.compute_us,
            "publish": c.publish_us,
            "state_age_at_drain": c.state_age_us,
            "plant_tick_to_command_applied": trio.latency.sensor_to_actuator_us,
        });
        runs.push(json!({
            "rep": k + 1,
            "cyclictest": r.cyclictest,
            "cyclictest_pattern": r.pattern,
            "cyclictest_pattern_no_pm_qos": r.pattern_no_pm_qos,
            "ipc": r.ipc.iter().map(|(n, v)| Ok((n.clone(), serde_json::to_value(v)?))).collect::<Result<serde_json::Map<_, _>>>()?,
            "trio": {
                "cycles": c.cycles,
                "deadline_misses": c.deadline_misses,
                "deadline_misses_per_100k": misses(trio),
                "skipped_periods": c.skipped_periods,
                "wake_latency_us": c.wake_latency_us,
                "compute_us": c.compute_us,
                "sensor_to_actuator_us": trio.latency.sensor_to_actuator_us,
                "rt_options": trio.rt_options,
                "breakdown_us": breakdown,
            },
            "trio_no_pm_qos": r.trio_no_pm_qos.as_ref().map(Outcome::of),
            "trio_timer": r.trio.as_ref().map(Outcome::of),
            "trio_default": r.trio_default.as_ref().map(Outcome::of),
        }));
    }
    // Ratios, ours over the reference, pair by pair, then the median.
    let mut ratios = serde_json::Map::new();
    let mut ratio = |name: String, pairs: Vec<(f64, f64)>| {
        let r: Vec<f64> = pairs.iter().map(|(ours, reference)| ours / reference).collect();
        let mut entry = spread(&r);
        entry["pairs"] = json!(pairs.iter().map(|(o, r)| json!([o, r])).collect::<Vec<_>>());
        entry["ratios"] = json!(r);
        ratios.insert(name, entry);
    };
    for p in PCTS {
        ratio(
            format!("wake_latency_{p}"),
            reps.iter()
                .map(|r| (percentile(WAKE(&r.main_trio), p), percentile(&r.cyclictest.latency_us, p)))
                .collect(),
        );
    }
    // Like with like: the controller's wake-up against cyclictest's thread on the controller's
    // CPU, the plant's against the thread on the plant's, from the two-thread run with the same
    // PM QoS, in the same repetition.
    let thread = |pattern: Option<&CyclictestFile>, t: usize, p: &str| {
        on_cpu(pattern, t).map_or(f64::NAN, |t| percentile(&t.latency_us, p))
    };
    let paired =
        |suffix: &'static str| reps.iter().filter(move |r| matches!(r.pair(suffix), (Some(_), Some(_))));
    for (suffix, _) in PAIRINGS {
        if paired(suffix).next().is_none() {
            continue;
        }
        // (the ratio's name, the trio's figure, cyclictest's thread on the same CPU)
        for (name, figure, cpu) in [("wake_latency_vs_pattern", WAKE, 1), ("plant_tick_vs_pattern", TICK, 0)]
        {
            for p in PCTS {
                ratio(
                    format!("{name}{suffix}_{p}"),
                    paired(suffix)
                        .map(|r| {
                            let (trio, pattern) = r.pair(suffix);
                            (of_trio(trio, figure, p), thread(pattern, cpu, p))
                        })
                        .collect(),
                );
            }
        }
    }
    for wake in ["busy", "event"] {
        for p in PCTS {
            let pairs: Vec<(f64, f64)> = reps
                .iter()
                .filter_map(|r| {
                    Some((
                        percentile(&ipc_of(r, &format!("ours_{wake}"))?.one_way_us, p),
                        percentile(&ipc_of(r, &format!("raw_{wake}"))?.one_way_us, p),
                    ))
                })
                .collect();
            if !pairs.is_empty() {
                ratio(format!("one_way_{wake}_{p}"), pairs);
            }
        }
    }
    let over = |r: &Rep| per(1e5, r.cyclictest.over_one_period as f64, r.cyclictest.cycles as f64);
    ratio("deadline_misses_per_100k".into(), reps.iter().map(|r| (misses(&r.main_trio), over(r))).collect());
    // On the controller's CPU (thread 1).
    let over_pattern = |pattern: Option<&CyclictestFile>| {
        on_cpu(pattern, 1).map_or(f64::NAN, |t| per(1e5, t.over_one_period as f64, t.cycles as f64))
    };
    // Differences, not ratios (both are often 0): controller minus cyclictest, pair by pair.
    for (suffix, _) in PAIRINGS {
        let pairs: Vec<(f64, f64)> = paired(suffix)
            .map(|r| {
                let (trio, pattern) = r.pair(suffix);
                (trio.map_or(f64::NAN, misses), over_pattern(pattern))
            })
            .collect();
        if pairs.is_empty() {
            continue;
        }
        let differences: Vec<f64> = pairs.iter().map(|(a, b)| a - b).collect();
        let mut entry = spread(&differences);
        entry["pairs"] = json!(pairs.iter().map(|(a, b)| json!([a, b])).collect::<Vec<_>>());
        entry["differences"] = json!(differences);
        ratios.insert(format!("deadline_misses_minus_pattern{suffix}_per_100k"), entry);
    }

    // Side by side: the median over repetitions of each figure.
    let med = |get: &dyn Fn(&Rep) -> f64| median(reps.iter().map(get).collect());
    let block = |get: &dyn Fn(&Rep, &str) -> f64| {
        PCTS.iter().map(|p| (p.to_string(), json!(med(&|r| get(r, p))))).collect::<serde_json::Map<_, _>>()
    };
    let ipc_block = |name: &'static str| {
        block(&move |r, p| ipc_of(r, name).map_or(f64::NAN, |v| percentile(&v.one_way_us, p)))
    };
    let of_default = |figure: fn(&Outcome) -> f64| {
        med(&move |r| r.trio_default.as_ref().map_or(f64::NAN, |t| figure(&Outcome::of(t))))
    };
    let side = json!({
        "wake_latency_us": {
            "cyclictest": block(&|r, p| percentile(&r.cyclictest.latency_us, p)),
            "cyclictest_pattern_plant_cpu": block(&|r, p| thread(r.pattern.as_ref(), 0, p)),
            "cyclictest_pattern_controller_cpu": block(&|r, p| thread(r.pattern.as_ref(), 1, p)),
            "controller": block(&|r, p| of_trio(r.trio.as_ref(), WAKE, p)),
            "plant": block(&|r, p| of_trio(r.trio.as_ref(), TICK, p)),
            "cyclictest_pattern_no_pm_qos_plant_cpu": block(&|r, p| thread(r.pattern_no_pm_qos.as_ref(), 0, p)),
            "cyclictest_pattern_no_pm_qos_controller_cpu": block(&|r, p| thread(r.pattern_no_pm_qos.as_ref(), 1, p)),
            "controller_no_pm_qos": block(&|r, p| of_trio(r.trio_no_pm_qos.as_ref(), WAKE, p)),
            "plant_no_pm_qos": block(&|r, p| of_trio(r.trio_no_pm_qos.as_ref(), TICK, p)),
        },
        "one_way_latency_us": {
            "raw_busy": ipc_block("raw_busy"),
            "ours_busy": ipc_block("ours_busy"),
            "raw_event": ipc_block("raw_event"),
            "ours_event": ipc_block("ours_event"),
        },
        "controller_compute_us": block(&|r, p| percentile(&r.main_trio.controller.compute_us, p)),
        "sensor_to_actuator_us": block(&|r, p| percentile(SENSOR_TO_ACTUATOR(&r.main_trio), p)),
        "deadline_misses_per_100k": {
            "controller": med(&|r| misses(&r.main_trio)),
            "cyclictest_over_one_period": med(&over),
            "cyclictest_pattern_over_one_period": med(&|r| over_pattern(r.pattern.as_ref())),
            "cyclictest_pattern_no_pm_qos_over_one_period": med(&|r| over_pattern(r.pattern_no_pm_qos.as_ref())),
        },
        // The trio as run.sh runs it by default: does it track as the simulator does?
        "trio_default": {
            "wake": reps[0].trio_default.as_ref().map(|t| t.controller.wake),
            "last_2s_max_error_mm": of_default(|o| o.last_2s_max_error_mm),
            "late_commands_per_10k": of_default(|o| o.late_commands_per_10k),
            // The machine's floor for them: cyclictest's wake-ups 150 us late or more, on the
            // controller's CPU in the trio's pattern, in the same minutes.
            "cyclictest_over_150_us_per_10k": med(&|r| {
                on_cpu(r.pattern.as_ref(), 1).map_or(f64::NAN, |t| per(1e4, t.over_150_us as f64, t.cycles as f64))
            }),
            "brakes_for_lost_commands": of_default(|o| count(o.brakes_for_lost_commands)),
            "sensor_to_actuator_us": block(&|r, p| of_trio(r.trio_default.as_ref(), SENSOR_TO_ACTUATOR, p)),
        },
    });
    let r = |name: &str| ratios.get(name).and_then(|v| v["median"].as_f64());
    let goal = |text: &str, measured: Option<f64>, limit: f64| json!({ "goal": text, "measured": measured, "limit": limit, "met": measured.map(|m| m <= limit) });
    let latch_us = f(&settings["latch_us"]);
    let latch_us = if latch_us.is_finite() { latch_us } else { 250.0 };
    let goals = vec![
        goal(
            "controller wake-up p99 / same-pattern cyclictest p99 (controller's CPU), both holding PM QoS, <= 1.1, median of pairs",
            r("wake_latency_vs_pattern_p99"),
            1.1,
        ),
        goal(
            "controller wake-up p99 / same-pattern cyclictest p99 (controller's CPU), neither holding PM QoS, <= 1.1, median of pairs",
            r("wake_latency_vs_pattern_no_pm_qos_p99"),
            1.1,
        ),
        goal(
            "deadline misses per 100k - same-pattern cyclictest over-one-period per 100k <= 0, PM QoS held, median of pairs",
            r("deadline_misses_minus_pattern_per_100k"),
            0.0,
        ),
        goal(
            "state channel one-way p50, reader awake (busy) / raw ping-pong p50 <= 1.2",
            r("one_way_busy_p50"),
            1.2,
        ),
        goal(
            "state channel one-way p99, reader awake (busy) / raw ping-pong p99 <= 1.2",
            r("one_way_busy_p99"),
            1.2,
        ),
        goal("controller compute p99.9 < 5 us", med(&|r| r.main_trio.controller.compute_us.p999), 5.0),
        goal(
            "sensor-to-actuator p99 <= latch + 50 us (the trio as run.sh runs it)",
            med(&|r| of_trio(r.trio_default.as_ref(), SENSOR_TO_ACTUATOR, "p99")),
            latch_us + 50.0,
        ),
        goal(
            "last-2-s max error <= 0.05 mm (1.5x offline; the trio as run.sh runs it), median of repetitions",
            of_default(|o| o.last_2s_max_error_mm),
            0.05,
        ),
    ];
    let fifo =
        reps.iter().all(|r| r.main_trio.rt_options.controller.as_ref().is_some_and(|c| c.fifo.is_on()));
    let bench = json!({
        "machine": machine(fifo),
        "settings": settings,
        "pairings": PAIRINGS.iter().map(|(s, what)| json!({"suffix": s, "pm_qos": what})).collect::<Vec<_>>(),
        "side_by_side": side,
        "ratios": ratios,
        "goals": goals,
        "runs": runs,
    });
    safefile::write(&dir.join("bench.json"), serde_json::to_string_pretty(&bench)? + "\n")?;
    plot(dir, &reps[0].dir).context("drawing the percentile plot")?;
    safefile::write(&dir.join("table.md"), table(&bench))?;
    Ok(bench)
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
    let path = dir.join("percentiles.png");
    let root = BitMapBackend::new(&path, (1100, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Latency by percentile (first repetition)", ("sans-serif", 22))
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
    for ((label, file), color) in curves.iter().zip(colors) {
        let pts: Vec<(f64, f64)> = hgrm_points(file)
            .into_iter()
            .map(|(p, v)| ((1.0 / (1.0 - p.min(0.999_999))).max(1.0), v.max(0.1)))
            .collect();
        if pts.is_empty() {
            continue;
        }
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(2)))
            .map_err(|e| anyhow!("{e}"))?
            .label(*label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    root.present().map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

/// The percentile at `x = 1 / (1 - p)` with as many decimals as it needs: 1 -> "0 %",
/// 10 -> "90 %", 1000 -> "99.9 %", 1e6 -> "99.9999 %".
fn percentile_label(x: f64) -> String {
    let decimals = (x.log10().round() as usize).saturating_sub(2);
    format!("{:.*} %", decimals, 100.0 * (1.0 - 1.0 / x.max(1.0)))
}

fn fmt(v: &Value) -> String {
    match v.as_f64() {
        Some(x) if x.is_finite() && x >= 100.0 => format!("{x:.0}"),
        Some(x) if x.is_finite() => format!("{x:.2}"),
        _ => "-".into(),
    }
}

/// A small number with four significant digits (an error in mm).
fn fmt4(v: &Value) -> String {
    v.as_f64().filter(|x| x.is_finite()).map_or("-".into(), |x| format!("{x:.4}"))
}

/// The table of docs/benchmark.md.
pub fn table(bench: &Value) -> String {
    let m = &bench["machine"];
    let s = &bench["side_by_side"];
    let r = &bench["ratios"];
    let mut out = format!(
        "Machine: {} cores, {}, kernel {} ({}), hypervisor: {}, SCHED_FIFO in force: {}. Settings: {}.\n\n",
        m["cores"],
        m["cpu"].as_str().unwrap_or("?"),
        m["kernel"].as_str().unwrap_or("?"),
        m["preemption"].as_str().unwrap_or("?"),
        m["hypervisor"],
        m["sched_fifo_in_force"],
        bench["settings"]
    );
    out += "| figure (us unless said) | p50 | p99 | p99.9 | max | ratio p50 / p99 / p99.9 / max (median over pairs) |\n";
    out += "| --- | --- | --- | --- | --- | --- |\n";
    let row = |name: &str, block: &Value, ratio_prefix: Option<&str>| {
        let ratios = ratio_prefix.map_or("".to_string(), |pre| {
            PCTS.iter().map(|p| fmt(&r[format!("{pre}_{p}")]["median"])).collect::<Vec<_>>().join(" / ")
        });
        format!(
            "| {name} | {} | {} | {} | {} | {ratios} |\n",
            fmt(&block["p50"]),
            fmt(&block["p99"]),
            fmt(&block["p999"]),
            fmt(&block["max"])
        )
    };
    let w = &s["wake_latency_us"];
    out += &row("cyclictest wake-up, one thread", &w["cyclictest"], None);
    for (suffix, what) in PAIRINGS {
        if w[format!("controller{suffix}")]["p50"].is_null() {
            continue;
        }
        for (who, cpu, ratio) in [
            ("controller", "controller", "wake_latency_vs_pattern"),
            ("plant", "plant", "plant_tick_vs_pattern"),
        ] {
            out += &row(
                &format!("cyclictest wake-up, trio's pattern, {cpu}'s CPU ({what})"),
                &w[format!("cyclictest_pattern{suffix}_{cpu}_cpu")],
                None,
            );
            let timer = if who == "controller" { ", timer" } else { "" };
            out += &row(
                &format!("{who} wake-up{timer} ({what}; ratio: against the pattern)"),
                &w[format!("{who}{suffix}")],
                Some(&format!("{ratio}{suffix}")),
            );
        }
    }
    out += &row("raw iceoryx2 one-way, busy-polling", &s["one_way_latency_us"]["raw_busy"], None);
    out += &row(
        "state channel one-way, busy-polling",
        &s["one_way_latency_us"]["ours_busy"],
        Some("one_way_busy"),
    );
    out += &row("raw iceoryx2 one-way, event-woken", &s["one_way_latency_us"]["raw_event"], None);
    out += &row(
        "state channel one-way, event-woken",
        &s["one_way_latency_us"]["ours_event"],
        Some("one_way_event"),
    );
    out += &row("controller compute", &s["controller_compute_us"], None);
    out += &row("sensor to actuator (timer wake-ups)", &s["sensor_to_actuator_us"], None);
    let t = &s["trio_default"];
    out += &row(
        &format!(
            "sensor to actuator (as run.sh runs it: woken by the {})",
            t["wake"].as_str().unwrap_or("?")
        ),
        &t["sensor_to_actuator_us"],
        None,
    );
    let d = &s["deadline_misses_per_100k"];
    let ranges = |name: &str| {
        let v = &r[name];
        format!("median {}, range {} to {}", fmt(&v["median"]), fmt(&v["min"]), fmt(&v["max"]))
    };
    out += &format!(
        "\nDeadline misses per 100 000 cycles: controller {}, cyclictest wake-ups later than one period {} (one thread), {} (trio's pattern, controller's CPU, PM QoS held), {} (no PM QoS); controller minus pattern, pair by pair: {}.\n\nController wake-up p99 over the pattern's, pair by pair, PM QoS held: {}; neither holding it: {}. Plant's, PM QoS held: {}.\n\nThe trio as run.sh runs it (median of repetitions): last-2-s max error {} mm, late commands {} per 10 000 ticks (cyclictest's wake-ups 150 us late or more, which would miss the latch: {} per 10 000), brakes for lost commands {}.\n\n",
        fmt(&d["controller"]),
        fmt(&d["cyclictest_over_one_period"]),
        fmt(&d["cyclictest_pattern_over_one_period"]),
        fmt(&d["cyclictest_pattern_no_pm_qos_over_one_period"]),
        ranges("deadline_misses_minus_pattern_per_100k"),
        ranges("wake_latency_vs_pattern_p99"),
        ranges("wake_latency_vs_pattern_no_pm_qos_p99"),
        ranges("plant_tick_vs_pattern_p99"),
        fmt4(&t["last_2s_max_error_mm"]),
        fmt(&t["late_commands_per_10k"]),
        fmt(&t["cyclictest_over_150_us_per_10k"]),
        fmt(&t["brakes_for_lost_commands"]),
    );
    out += "| goal | measured | met |\n| --- | --- | --- |\n";
    for g in bench["goals"].as_array().into_iter().flatten() {
        out +=
            &format!("| {} | {} | {} |\n", g["goal"].as_str().unwrap_or(""), fmt(&g["measured"]), g["met"]);
    }
    out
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
