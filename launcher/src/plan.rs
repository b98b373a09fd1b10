//! The launcher's plan: the command line of each process, from the launcher's own. Pure: no
//! process is started and no file touched here, so that a test can read what each process
//! would be given.

use crate::args::{Args, PlantKind};
use crate::supervise::{Policy, Process};
use record::files;
use record::summary::RunMode;
use std::path::{Path, PathBuf};

/// What the launcher will run.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The scenario, as given.
    pub scenario: String,
    /// Seconds to run (simulated under lockstep).
    pub duration_s: f64,
    /// Real time or lockstep.
    pub mode: RunMode,
    /// The output folder.
    pub out: PathBuf,
    /// Where the trio's binaries are.
    pub bin: PathBuf,
    /// The iceoryx2 namespace.
    pub ns: String,
    /// Who plays the plant.
    pub plant_kind: PlantKind,
    /// Whether the real-time options are on.
    pub rt: bool,
    /// Whether the monitor shows the dashboard (and so owns the terminal).
    pub tui: bool,
    /// The monitor's arguments.
    pub monitor: Vec<String>,
    /// The plant's program and its first arguments (`puma-plant run`, or the C bridge).
    pub plant_cmd: Vec<String>,
    /// The plant's arguments after those.
    pub plant: Vec<String>,
    /// The controller's arguments.
    pub controller: Vec<String>,
    /// The processes restarted when they die, and how.
    pub supervised: Vec<Process>,
    /// How many restarts, how soon.
    pub policy: Policy,
    /// Where the dashboard's stop request appears.
    pub stop_file: PathBuf,
}

/// An option that cannot be honoured.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    /// A lockstep run is not supervised.
    #[error("--respawn is for real-time runs (a lockstep run is a deterministic replay)")]
    RespawnInLockstep,
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|a| a.to_string()).collect()
}

impl Plan {
    /// The plan for `args`, writing into `out`, with the trio's binaries in `bin`.
    pub fn new(args: &Args, out: PathBuf, bin: PathBuf) -> Result<Plan, PlanError> {
        let supervised = args.supervised();
        if args.lockstep && !supervised.is_empty() {
            return Err(PlanError::RespawnInLockstep);
        }
        let mode = if args.lockstep { RunMode::Lockstep } else { RunMode::Realtime };
        let ns = args.ns.clone().unwrap_or_else(|| format!("puma-{}", std::process::id()));
        let common = strings(&["--scenario", &args.scenario, "--ns", &ns]);
        let reading = args.reading.map(|r| strings(&["--reading", r.name()])).unwrap_or_default();
        let out_arg = strings(&["--out", &out.to_string_lossy()]);
        let loop_args = match mode {
            RunMode::Lockstep => strings(&["--lockstep", "--duration", &args.duration.to_string()]),
            RunMode::Realtime => Vec::new(),
        };
        let stop_file = out.join(files::STOP_REQUEST);
        let monitor = [
            common.clone(),
            reading.clone(),
            monitor_args(args, &stop_file),
            out_arg.clone(),
            strings(&["--mode", mode.name()]),
        ]
        .concat();
        let plant_cmd = match args.plant {
            PlantKind::C => vec![bin.join("plant_bridge").to_string_lossy().into_owned()],
            PlantKind::Rust => vec![bin.join("puma-plant").to_string_lossy().into_owned(), "run".into()],
        };
        let (plant_rt, controller_rt) = rt_args(args);
        // The emulator keeps the arm's state and the e-stop latch for a restarted one in its
        // namespace's checkpoint, in the trio's private runtime directory (the C bridge keeps none).
        let plant = [common.clone(), plant_rt, loop_args.clone(), out_arg.clone()].concat();
        let controller = [strings(&["run"]), common, reading, controller_rt, loop_args, out_arg].concat();
        Ok(Plan {
            scenario: args.scenario.clone(),
            duration_s: args.duration,
            mode,
            out,
            bin,
            ns,
            plant_kind: args.plant,
            rt: !args.no_rt,
            tui: args.tui,
            monitor,
            plant_cmd,
            plant,
            controller,
            supervised,
            policy: Policy::new(args.max_restarts, args.restart_window),
            stop_file,
        })
    }

    /// Whether the run is a lockstep replay.
    pub fn lockstep(&self) -> bool {
        self.mode == RunMode::Lockstep
    }

    /// The plant program's file name (`puma-plant`, `plant_bridge`).
    pub fn plant_name(&self) -> String {
        Path::new(&self.plant_cmd[0])
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    }

    /// What a restarted `process` is given besides its plan: the controller resumes from
    /// `snapshot` (a copy of the monitor's, when there is one), the monitor keeps the reports
    /// it has, the emulator resumes the arm where the dead one left it.
    pub fn restart_args(&self, process: Process, snapshot: Option<&Path>) -> Vec<String> {
        match process {
            Process::Controller => snapshot
                .map(|s| vec!["--restore".to_owned(), s.to_string_lossy().into_owned()])
                .unwrap_or_default(),
            Process::Monitor => strings(&["--keep-reports"]),
            Process::Plant if self.plant_kind == PlantKind::Rust => strings(&["--resume"]),
            Process::Plant => Vec::new(),
        }
    }
}

/// The monitor's own options: telemetry, dashboard, recording.
fn monitor_args(args: &Args, stop_file: &Path) -> Vec<String> {
    let mut monitor = Vec::new();
    for e in &args.zenoh_listen {
        monitor.extend(strings(&["--zenoh-listen", e]));
    }
    for e in &args.zenoh_connect {
        monitor.extend(strings(&["--zenoh-connect", e]));
    }
    if let Some(f) = &args.zenoh_config {
        monitor.extend(strings(&["--zenoh-config", &f.to_string_lossy()]));
    }
    if args.tui {
        monitor.extend(strings(&["--tui", "--stop-file", &stop_file.to_string_lossy()]));
    }
    if let Some(n) = args.record_every {
        monitor.extend(strings(&["--record-every", &n.to_string()]));
    }
    if let Some(mb) = args.mcap_split_mb {
        monitor.extend(strings(&["--mcap-split-mb", &mb.to_string()]));
    }
    if args.why && !args.lockstep {
        monitor.push("--why".into());
        if let Some(us) = args.why_threshold_us {
            monitor.extend(strings(&["--why-threshold-us", &us.to_string()]));
        }
    }
    monitor
}

/// The loops' real-time arguments (plant, controller). The loop binaries apply their
/// real-time defaults themselves ([`realtime::RtOptions::PLANT`], `CONTROLLER`); the C bridge
/// has the flags but no defaults, so it is given puma-plant's. Lockstep ignores the PM QoS
/// and the wake.
fn rt_args(args: &Args) -> (Vec<String>, Vec<String>) {
    let c_plant = args.plant == PlantKind::C;
    if args.no_rt {
        let plant = if c_plant { Vec::new() } else { strings(&["--no-rt"]) };
        return (plant, strings(&["--no-rt"]));
    }
    if args.lockstep {
        return (Vec::new(), Vec::new());
    }
    let pm_qos = args.pm_qos.map(|p| strings(&["--pm-qos", p.name()])).unwrap_or_default();
    let plant = if c_plant {
        let pm_qos = args.pm_qos.unwrap_or(realtime::RtOptions::PLANT.pm_qos);
        realtime::RtOptions { pm_qos, ..realtime::RtOptions::PLANT }.as_args()
    } else {
        pm_qos.clone()
    };
    let wake = args.wake.map(|w| strings(&["--wake", w.name()])).unwrap_or_default();
    (plant, [pm_qos, wake].concat())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn plan(cli: &[&str]) -> Result<Plan, PlanError> {
        let args = Args::try_parse_from([&["run.sh"], cli].concat()).expect("valid options");
        Plan::new(&args, PathBuf::from("out/x"), PathBuf::from("bin"))
    }

    fn has(args: &[String], flag: &str, value: &str) -> bool {
        args.windows(2).any(|w| w[0] == flag && w[1] == value)
    }

    #[test]
    fn the_default_run_leaves_the_loops_their_own_real_time_defaults() {
        let p = plan(&["--ns", "n1"]).unwrap();
        assert_eq!(p.mode, RunMode::Realtime);
        assert_eq!(p.plant_cmd, ["bin/puma-plant", "run"]);
        assert_eq!(p.plant, strings(&["--scenario", "D", "--ns", "n1", "--out", "out/x"]));
        assert_eq!(p.controller, strings(&["run", "--scenario", "D", "--ns", "n1", "--out", "out/x"]));
        assert!(has(&p.monitor, "--mode", "realtime") && has(&p.monitor, "--out", "out/x"));
        assert_eq!(p.stop_file, Path::new("out/x/stop.request"));
    }

    #[test]
    fn why_asks_the_monitor_for_the_causes_in_real_time_only() {
        assert!(plan(&["--why"]).unwrap().monitor.contains(&"--why".to_owned()));
        assert!(!plan(&["--why", "--lockstep"]).unwrap().monitor.contains(&"--why".to_owned()));
        assert!(!plan(&[]).unwrap().monitor.contains(&"--why".to_owned()));
        let m = plan(&["--why", "--why-threshold-us", "250"]).unwrap().monitor;
        assert!(has(&m, "--why-threshold-us", "250"), "{m:?}");
        assert!(Args::try_parse_from(["run.sh", "--why-threshold-us", "250"]).is_err(), "only with --why");
    }

    #[test]
    fn lockstep_passes_the_duration_to_both_loops_and_tells_the_monitor() {
        let p = plan(&["--lockstep", "--duration", "2.5", "--pm-qos", "cpu", "--wake", "state"]).unwrap();
        for args in [&p.plant, &p.controller] {
            assert!(args.windows(3).any(|w| w == ["--lockstep", "--duration", "2.5"]), "{args:?}");
            assert!(!args.contains(&"--pm-qos".to_owned()) && !args.contains(&"--wake".to_owned()));
        }
        assert!(has(&p.monitor, "--mode", "lockstep"));
        assert_eq!(plan(&["--lockstep", "--respawn", "plant"]), Err(PlanError::RespawnInLockstep));
    }

    #[test]
    fn the_c_bridge_gets_the_plants_defaults_with_one_pm_qos() {
        let p = plan(&["--plant", "c", "--pm-qos", "cpu"]).unwrap();
        assert_eq!(p.plant_cmd, ["bin/plant_bridge"]);
        assert_eq!(p.plant.iter().filter(|a| *a == "--pm-qos").count(), 1, "{:?}", p.plant);
        assert!(
            has(&p.plant, "--pm-qos", "cpu") && has(&p.plant, "--fifo", "80") && has(&p.plant, "--cpu", "0")
        );
        assert!(has(&p.controller, "--pm-qos", "cpu"));
        let default = plan(&["--plant", "c"]).unwrap();
        assert_eq!(default.plant[4..8], realtime::RtOptions::PLANT.as_args()[..4]);
        assert!(has(&default.plant, "--pm-qos", "global"));
        // Without real time the bridge gets nothing (it has no --no-rt); the controller does.
        let off = plan(&["--plant", "c", "--no-rt"]).unwrap();
        assert!(!off.plant.iter().any(|a| a.starts_with("--fifo") || a == "--no-rt"));
        assert!(off.controller.contains(&"--no-rt".to_owned()));
    }

    #[test]
    fn typed_options_reach_the_processes_as_their_words() {
        let p = plan(&["--reading", "model", "--wake", "timer", "--record-every", "3", "--tui"]).unwrap();
        assert!(has(&p.controller, "--reading", "model") && has(&p.monitor, "--reading", "model"));
        assert!(!p.plant.contains(&"--reading".to_owned()));
        assert!(has(&p.controller, "--wake", "timer"));
        assert!(
            has(&p.monitor, "--record-every", "3") && has(&p.monitor, "--stop-file", "out/x/stop.request")
        );
    }

    #[test]
    fn bad_values_are_refused_by_the_parser_naming_the_option() {
        for bad in [
            &["--duration", "-1"][..],
            &["--duration", "NaN"],
            &["--reading", "camera"],
            &["--record-every", "0"],
            &["--restart-window", "0"],
            &["--wake", "later"],
        ] {
            let e = Args::try_parse_from([&["run.sh"], bad].concat()).expect_err("refused");
            assert!(e.to_string().contains(bad[0]), "{bad:?}: {e}");
        }
    }

    #[test]
    fn restarts_resume_where_the_dead_process_left_off() {
        let p = plan(&["--respawn", "all", "--respawn", "plant"]).unwrap();
        assert_eq!(p.supervised, Process::ALL);
        let snap = Path::new("out/x/restore.1.json");
        assert_eq!(p.restart_args(Process::Controller, Some(snap)), ["--restore", "out/x/restore.1.json"]);
        assert!(p.restart_args(Process::Controller, None).is_empty());
        assert_eq!(p.restart_args(Process::Monitor, None), ["--keep-reports"]);
        assert_eq!(p.restart_args(Process::Plant, None), ["--resume"]);
        let c = plan(&["--plant", "c", "--respawn", "plant"]).unwrap();
        assert!(c.restart_args(Process::Plant, None).is_empty());
    }
}
