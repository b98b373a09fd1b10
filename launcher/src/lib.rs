//! `puma-launch`: runs the trio (plant emulator, 1 kHz controller, monitor) over iceoryx2 and
//! leaves the summary, the histograms, the recordings and the processes' logs in an output
//! folder. `./run.sh` is this program under the name users type.
//!
//! It builds (unless `--no-build`), starts the monitor, then the plant, then the controller,
//! each once the previous one has said `<name>: ready` on its stdout; then it blocks in one
//! `poll(2)` on the children's pidfds, SIGINT/SIGTERM and the dashboard's stop request until
//! the run's end, a death, or a restart falls due.
//!
//! The pieces, each testable on its own: [`args`] (the command line), [`plan`] (each process's
//! arguments, pure), [`supervise`] (what to do about a death, a pure state machine),
//! [`trio`] (the processes and the wait), [`finish`] (the exit status and the summary's
//! additions, pure).

pub mod args;
mod child;
pub mod finish;
pub mod messages;
pub mod plan;
pub mod supervise;
pub mod trio;
mod wait;

pub use args::{Args, PlantKind};
pub use finish::{End, Exit};
pub use plan::{Plan, PlanError};

use anyhow::{Context, Result};
use messages::{print_tail, say};
use record::files;
use record::summary::TrioSummary;
use std::path::{Path, PathBuf};
use std::process::Command;
use supervise::Process;
use trio::{Running, Trio};

/// Runs the trio as `args` say; the run's exit status.
pub fn run(args: &Args) -> Result<Exit> {
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from(format!("out/run-{}", local_timestamp())));
    let bin = std::env::current_exe()
        .context("the launcher's own path")?
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let plan = match Plan::new(args, out, bin) {
        Ok(plan) => plan,
        Err(e) => {
            say(e);
            return Ok(Exit::BadOption);
        }
    };
    if let Err(e) = safefile::out_dir(&plan.out) {
        say(format!("the output folder: {e}"));
        return Ok(Exit::BadOption);
    }
    if !args.no_build {
        build(args, &plan.bin)?;
    }
    for b in ["puma-plant", "puma-controller", "puma-monitor"] {
        if !plan.bin.join(b).is_file() {
            say(format!("missing binary {}", plan.bin.join(b).display()));
            return Ok(Exit::Failed);
        }
    }
    launch(&plan)
}

/// The arguments of `cargo` that build the trio's binaries, as `run.sh` does before it starts
/// them (with `monitor/zenoh` when the telemetry goes out over Zenoh).
pub fn trio_build(zenoh: bool) -> Vec<&'static str> {
    let mut args = vec!["build", "--release", "-q", "-p", "emulator", "-p", "controller", "-p", "monitor"];
    if zenoh {
        args.extend(["--features", "monitor/zenoh"]);
    }
    args
}

/// `cargo build` of the trio, and the C plant bridge with `cc` for `--plant c`.
fn build(args: &Args, bin: &Path) -> Result<()> {
    let cargo = |a: &[&str]| Command::new("cargo").args(a).status();
    say("building (release)");
    match cargo(&trio_build(args.zenoh())) {
        Err(_) => anyhow::bail!("cargo not found on PATH; install the Rust toolchain (rustup) first"),
        Ok(s) if !s.success() => anyhow::bail!("the build failed"),
        Ok(_) => {}
    }
    if args.plant == PlantKind::C {
        let built = cargo(&["build", "--release", "-q", "-p", "afc-capi", "--features", "full"])
            .is_ok_and(|s| s.success())
            && Command::new("cc")
                .args(["-O2", "examples/c/plant_bridge.c", "-Icapi/include"])
                .args(["-DAFC_FEATURE_SCENARIO", "-DAFC_FEATURE_EMULATOR", "-DAFC_FEATURE_WIRE"])
                .arg(bin.join("libafc_capi.a"))
                .args(["-lm", "-lpthread", "-ldl", "-o"])
                .arg(bin.join("plant_bridge"))
                .status()
                .context("--plant c needs a C compiler (cc)")?
                .success();
        anyhow::ensure!(built, "building the C plant bridge failed");
    }
    Ok(())
}

/// Starts the trio, waits for the run's end, stops it and finishes the summary.
pub fn launch(plan: &Plan) -> Result<Exit> {
    // Before any thread: the copying threads inherit the blocked mask.
    let signals = wait::Signals::block().context("blocking SIGINT and SIGTERM")?;
    pin_off_the_loop_cpus(plan.rt);
    let _ = std::fs::remove_file(&plan.stop_file);
    let stop_watch = if plan.tui {
        Some(wait::Created::watch(&plan.out).context("watching the output folder")?)
    } else {
        None
    };
    let mut trio = Trio::new(plan);
    if !start(&mut trio, plan, &signals)? {
        trio.stop_all();
        if plan.tui {
            messages::redirect(None);
            print_tail(&plan.out.join(files::LAUNCHER_LOG), 20);
        }
        return Ok(Exit::Failed);
    }
    say(format!(
        "scenario {}, {}, {} s, namespace {}, plant: {}; monitor log: {}",
        plan.scenario,
        plan.mode.name(),
        plan.duration_s,
        plan.ns,
        plan.plant_name(),
        plan.out.join(files::log("monitor", 0)).display()
    ));
    let mut running = Running::new(&mut trio, &signals, stop_watch);
    let end = running.wait()?;
    let gave_up = running.gave_up(end);
    let outages = std::mem::take(&mut running.outages);
    if end == End::Interrupted {
        say("interrupted; stopping the trio");
    }
    trio.stop_all();
    messages::redirect(None);
    finish(&trio, plan, end, gave_up, outages)
}

/// The monitor, the plant and the controller, each once the previous one is ready; whether
/// all three became so (and no signal came meanwhile).
fn start(trio: &mut Trio, plan: &Plan, signals: &wait::Signals) -> Result<bool> {
    if !trio.start(Process::Monitor, &[])? || signals.take() {
        return Ok(false);
    }
    if plan.tui {
        // The dashboard owns the terminal: the launcher's messages go to its log until the end.
        messages::redirect(Some(safefile::append(&plan.out.join(files::LAUNCHER_LOG))?));
    }
    for p in [Process::Plant, Process::Controller] {
        if !trio.start(p, &[])? || signals.take() {
            return Ok(false);
        }
    }
    Ok(true)
}

/// The exit status, the failures named, and the launcher's additions to the summary.
fn finish(
    trio: &Trio,
    plan: &Plan,
    end: End,
    gave_up: bool,
    outages: Vec<supervise::Outage>,
) -> Result<Exit> {
    let (exit, failed) = finish::exit_of(end, &trio.exit_statuses(), gave_up);
    for p in failed {
        let log = trio.log_of(p);
        let rc = trio.exit_status(p).unwrap_or(0);
        say(format!("{p} failed (exit status {rc}); its log: {}", log.display()));
        print_tail(&log, 5);
    }
    if let (End::Died(p, _), true) = (end, gave_up) {
        say(format!("{p}: restarts ran out; its last log: {}", trio.log_of(p).display()));
    }
    let path = plan.out.join(files::SUMMARY);
    if !path.exists() {
        say(format!("no summary was written (see {})", plan.out.join(files::log("monitor", 0)).display()));
        return Ok(if exit == Exit::Succeeded { Exit::Failed } else { exit });
    }
    let mut summary = TrioSummary::read(&path).with_context(|| format!("reading {}", path.display()))?;
    let added = !plan.supervised.is_empty() || matches!(end, End::Died(..));
    if !plan.supervised.is_empty() {
        let lines: String =
            outages.iter().map(|o| serde_json::to_string(o).expect("serialisable") + "\n").collect();
        safefile::write(&plan.out.join("outages.jsonl"), lines)?;
        finish::add_supervision(&mut summary, plan, outages);
    }
    if let End::Died(p, died_ms) = end {
        finish::add_death(&mut summary, p, trio.exit_status(p).unwrap_or(0), died_ms);
    }
    if added {
        summary.write(&path).with_context(|| format!("writing {}", path.display()))?;
    }
    say(format!("wrote {}", plan.out.display()));
    for line in finish::final_lines(&summary) {
        say(line);
    }
    Ok(exit)
}

/// The launcher sleeps in poll(2) nearly all the time; it still keeps off the loops' CPUs
/// (plant 0, controller 1) when the machine has others. On two CPUs there are none.
fn pin_off_the_loop_cpus(rt: bool) {
    if !rt {
        return;
    }
    let Some(cores) = core_affinity::get_core_ids() else { return };
    let others: Vec<_> = cores.into_iter().filter(|c| c.id > 1).collect();
    if let Some(first) = others.first() {
        // One CPU off the loops (the children set their own affinity: the loops pin
        // themselves; the monitor inherits this one, also off the loops).
        core_affinity::set_for_current(*first);
    }
}

/// `YYYYmmdd-HHMMSS` in local time.
fn local_timestamp() -> String {
    // SAFETY: time and localtime_r into a local struct.
    unsafe {
        let t = libc::time(std::ptr::null_mut());
        let mut tm: libc::tm = std::mem::zeroed();
        if libc::localtime_r(&t, &mut tm).is_null() {
            return t.to_string();
        }
        format!(
            "{:04}{:02}{:02}-{:02}{:02}{:02}",
            tm.tm_year + 1900,
            tm.tm_mon + 1,
            tm.tm_mday,
            tm.tm_hour,
            tm.tm_min,
            tm.tm_sec
        )
    }
}
