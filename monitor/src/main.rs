//! `puma-monitor`: watches a running trio; prints a status line each second; at the end writes
//! summary.json, trace.csv and the latency histograms (.hgrm).

use anyhow::{Context, Result};
use clap::Parser;
use monitor::{Recorder, hgrm, snapshot};
use realtime::signals;
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};
use wire::{Channels, Role};

/// Watch the trio on namespace --ns without writing into its loop.
///
/// About once a second it also keeps the controller's learned state in
/// <out>/theta_snapshot.json (atomically), for `puma-controller run --restore`.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    /// Scenario the trio runs (for the joint references and the summary).
    #[arg(long, default_value = "D")]
    scenario: String,
    /// iceoryx2 namespace.
    #[arg(long, default_value = "puma")]
    ns: String,
    /// Output folder: summary.json, trace.csv, *.hgrm (plant.json and controller.json, if the
    /// plant and the controller write there, are merged into the summary).
    #[arg(long)]
    out: PathBuf,
    /// Mode recorded in the summary: realtime or lockstep.
    #[arg(long, default_value = "realtime")]
    mode: String,
    /// Override a scenario key (repeatable), as given to the controller.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Where X comes from, as given to the controller.
    #[arg(long)]
    reading: Option<String>,
    /// No status lines.
    #[arg(long)]
    quiet: bool,
    /// Keep the reports already in --out (plant.json, controller.json, theta_snapshot.json): a
    /// monitor restarted by a supervisor. Its summary then covers its own span.
    #[arg(long)]
    keep_reports: bool,
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("puma-monitor: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Reads a report the plant or the controller wrote at exit; waits up to 3 s for it.
fn read_report(path: &std::path::Path) -> serde_json::Value {
    let until = Instant::now() + Duration::from_secs(3);
    loop {
        if let Ok(text) = std::fs::read_to_string(path)
            && let Ok(v) = serde_json::from_str::<serde_json::Value>(&text)
        {
            return v;
        }
        if Instant::now() > until {
            return serde_json::Value::Null;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Keeps the controller's newest learned state on disk; a failure is said, not fatal.
fn save_snapshot(cli: &Cli, law: afc::Law, rec: &Recorder) {
    if let Some(t) = rec.last_telemetry() {
        let path = cli.out.join(snapshot::FILE_NAME);
        if let Err(e) = snapshot::write_atomically(&path, &snapshot::of_telemetry(law, t)) {
            eprintln!("puma-monitor: writing {}: {e}", path.display());
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    signals::install();
    let mut overrides = cli.set.clone();
    if let Some(r) = &cli.reading {
        overrides.push(format!("controller.reading={r}"));
    }
    let scenario = sim::Scenario::load(&cli.scenario, &overrides)?;
    std::fs::create_dir_all(&cli.out).with_context(|| format!("creating {}", cli.out.display()))?;
    // Reports of an earlier run in the same folder must not be mistaken for this run's.
    if !cli.keep_reports {
        for name in ["plant.json", "controller.json", "summary.json", snapshot::FILE_NAME] {
            let _ = std::fs::remove_file(cli.out.join(name));
        }
    }
    let channels = Channels::open(&cli.ns, Role::Monitor)?;
    let buffer = wire::channels::MAX_BUFFER;
    let states = channels.state_subscriber(buffer)?;
    let commands = channels.command_subscriber(buffer)?;
    let telemetry = channels.telemetry_subscriber(buffer)?;
    realtime::ready("puma-monitor");
    let period_ns = (scenario.controller.period_s * 1e9).round() as u64;
    let mut rec = Recorder::new(scenario.branch, period_ns);
    let started = Instant::now();
    let mut next_status = started + Duration::from_secs(1);
    let mut rss_start_kb = None;
    loop {
        let stop = signals::termination_requested();
        while let Ok(Some(s)) = states.receive() {
            rec.state(&s);
        }
        while let Ok(Some(c)) = commands.receive() {
            rec.command(&c);
        }
        while let Ok(Some(t)) = telemetry.receive() {
            rec.telemetry(&t);
        }
        if stop {
            break;
        }
        if rss_start_kb.is_none() && rec.samples() > 0 {
            rss_start_kb = realtime::memory::resident_kb();
        }
        if Instant::now() >= next_status {
            next_status += Duration::from_secs(1);
            save_snapshot(&cli, scenario.controller.law, &rec);
            if !cli.quiet {
                let w = hgrm::percentiles(&rec.wake);
                let misses = rec.last_telemetry().map_or(0, |t| t.late_cycles);
                let faults: Vec<String> =
                    rec.faults().iter().map(|f| format!("{}x{}", f.kind, f.count)).collect();
                eprintln!(
                    "puma-monitor: t={:6.1}s  task error {:8.3} mm  wake p50/p99/max {:.0}/{:.0}/{:.0} us  misses {}  lost {}  faults [{}]",
                    started.elapsed().as_secs_f64(),
                    rec.latest_task_error_m().unwrap_or(f64::NAN) * 1e3,
                    w.p50,
                    w.p99,
                    w.max,
                    misses,
                    rec.lost(),
                    faults.join(" ")
                );
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let rss_end_kb = realtime::memory::resident_kb();
    save_snapshot(&cli, scenario.controller.law, &rec);

    let task_space = scenario.controller.law.is_task_space();
    let rows = rec.rows(task_space);
    sim::output::write_trace(&cli.out.join("trace.csv"), &rows, task_space)?;
    let theta_final = rec.last_telemetry().map_or([[0.0; 9]; 3], |t| t.theta);
    let duration_s = rows.last().map_or(0.0, |r| r.t + scenario.controller.period_s);
    let tracking = sim::metrics::summarise(
        &scenario,
        &rows,
        theta_final,
        None,
        duration_s,
        started.elapsed().as_secs_f64(),
    );
    for (name, h) in [
        ("controller_wake_latency", &rec.wake),
        ("controller_drain", &rec.drain),
        ("controller_compute", &rec.compute),
        ("controller_publish", &rec.publish),
        ("controller_state_age", &rec.state_age),
        ("plant_tick_latency", &rec.tick),
        ("sensor_to_actuator", &rec.sensor_to_actuator),
    ] {
        let path = cli.out.join(format!("{name}.hgrm"));
        std::fs::write(&path, hgrm::percentile_distribution(h))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    let plant = read_report(&cli.out.join("plant.json"));
    let ctrl = read_report(&cli.out.join("controller.json"));
    let last = rec.last_telemetry().copied();
    let summary = json!({
        "scenario": scenario.name,
        "mode": cli.mode,
        "namespace": cli.ns,
        "duration_s": duration_s,
        "rt_options": { "plant": plant["rt_options"], "controller": ctrl["rt_options"] },
        "controller": {
            "cycles": ctrl["report"]["cycles"].as_u64().unwrap_or(rec.telemetry_gaps.received),
            "deadline_misses": ctrl["report"]["deadline_misses"].as_u64().or(last.map(|t| t.late_cycles)),
            "skipped_periods": ctrl["report"]["skipped_periods"].as_u64().or(last.map(|t| t.skipped_periods)),
            "stale_state_cycles": ctrl["report"]["stale_state_cycles"],
            "rejected_states": ctrl["report"]["rejected_states"],
            "offset_us": ctrl["offset_us"],
            "wake_latency_us": hgrm::percentiles(&rec.wake),
            "drain_us": hgrm::percentiles(&rec.drain),
            "compute_us": hgrm::percentiles(&rec.compute),
            "publish_us": hgrm::percentiles(&rec.publish),
            "state_age_us": hgrm::percentiles(&rec.state_age),
        },
        "plant": {
            "ticks": plant["report"]["ticks"].as_u64().unwrap_or(rec.state_gaps.received),
            "stale_command_ticks": plant["report"]["stale_command_ticks"],
            "rejected_commands": plant["report"]["rejected_commands"],
            "skipped_periods": plant["report"]["skipped_periods"],
            "tick_latency_us": hgrm::percentiles(&rec.tick),
        },
        "latency": { "sensor_to_actuator_us": hgrm::percentiles(&rec.sensor_to_actuator) },
        "monitor": {
            "samples": rec.samples(),
            "lost_samples": rec.lost(),
            "channels": { "state": rec.state_gaps, "command": rec.command_gaps, "telemetry": rec.telemetry_gaps },
            "plant_restarts": rec.plant_restarts(),
            "resident_kb": { "start": rss_start_kb, "end": rss_end_kb },
        },
        // Resident memory at the start of the loop and at its end: flat for the loop processes.
        // The monitor's grows by design: it keeps every sample for trace.csv.
        "memory_kb": {
            "plant": plant["resident_kb"],
            "controller": ctrl["resident_kb"],
            "monitor": { "start": rss_start_kb, "end": rss_end_kb },
        },
        "tracking": tracking,
        "faults": rec.faults(),
    });
    let path = cli.out.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    if !cli.quiet {
        eprintln!(
            "puma-monitor: {} samples, {} lost; wrote {}",
            rec.samples(),
            rec.lost(),
            cli.out.display()
        );
    }
    Ok(())
}
