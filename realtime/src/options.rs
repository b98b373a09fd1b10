//! Real-time options of a loop process. Each is applied, and reported as in force or refused
//! with the OS's reason; with `strict`, a refusal is an error instead.

use serde::{Deserialize, Serialize};

/// What the user asked for.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RtOptions {
    /// SCHED_FIFO at this priority (1 to 99).
    pub fifo: Option<i32>,
    /// Pin the process to this CPU.
    pub cpu: Option<usize>,
    /// mlockall(MCL_CURRENT | MCL_FUTURE).
    pub mlock: bool,
    /// Fail instead of going on when an option is refused.
    pub strict: bool,
}

/// What is in force, option by option: `"off"`, `"on ..."` or `"refused: ..."`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Eq)]
pub struct RtReport {
    /// SCHED_FIFO.
    pub fifo: String,
    /// CPU pinning.
    pub cpu: String,
    /// mlockall.
    pub mlock: String,
    /// Timer slack (always attempted: 1 ns).
    pub timer_slack: String,
}

impl RtReport {
    /// Whether any requested option was refused.
    pub fn any_refused(&self) -> bool {
        [&self.fifo, &self.cpu, &self.mlock].iter().any(|s| s.starts_with("refused"))
    }
}

fn os_error() -> String {
    std::io::Error::last_os_error().to_string()
}

impl RtOptions {
    /// Applies the options to the calling thread/process. Returns the report, or, with
    /// `strict`, an error naming the first refusal.
    pub fn apply(&self) -> Result<RtReport, String> {
        let mut report = RtReport {
            fifo: "off".into(),
            cpu: "off".into(),
            mlock: "off".into(),
            timer_slack: String::new(),
        };
        // SAFETY: plain syscalls with valid arguments.
        report.timer_slack = if unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong) } == 0 {
            "1 ns".into()
        } else {
            format!("refused: {}", os_error())
        };
        if self.mlock {
            // SAFETY: mlockall has no memory-safety preconditions.
            report.mlock = if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
                "on".into()
            } else {
                format!("refused: {}", os_error())
            };
        }
        if let Some(cpu) = self.cpu {
            let ids = core_affinity::get_core_ids().unwrap_or_default();
            report.cpu = match ids.iter().find(|c| c.id == cpu) {
                Some(&id) if core_affinity::set_for_current(id) => format!("on cpu {cpu}"),
                Some(_) => format!("refused: sched_setaffinity failed for cpu {cpu}"),
                None => format!("refused: no cpu {cpu} (this machine has {})", ids.len()),
            };
        }
        if let Some(prio) = self.fifo {
            report.fifo = if !(1..=99).contains(&prio) {
                format!("refused: priority {prio} is outside 1..99")
            } else {
                let param = libc::sched_param { sched_priority: prio };
                // SAFETY: `param` is valid; pid 0 is the calling thread.
                if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
                    format!("on, priority {prio}")
                } else {
                    format!("refused: {}", os_error())
                }
            };
        }
        if self.strict && report.any_refused() {
            return Err(format!("a real-time option was refused and --strict was given: {report:?}"));
        }
        Ok(report)
    }
}

/// The real-time options as command-line arguments, shared by the loop processes.
///
/// Real-time scheduling is the default of a real-time loop, as `ros2_control_node` does: each
/// process asks for its SCHED_FIFO priority, its CPU and mlockall at start, reports what was
/// granted, and goes on without what the OS refuses (saying so). `--no-rt` opts out; `--fifo`
/// and `--cpu` override the process's defaults.
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct RtArgs {
    /// SCHED_FIFO priority (1-99), instead of the process's default.
    #[arg(long)]
    pub fifo: Option<i32>,
    /// Pin to this CPU, instead of the process's default.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Lock all memory (mlockall): on by default in real time; kept for scripts that say it.
    #[arg(long)]
    pub mlock: bool,
    /// No real-time options at all: the ordinary scheduler, any CPU, no memory locking.
    #[arg(long, conflicts_with_all = ["fifo", "cpu", "mlock", "strict"])]
    pub no_rt: bool,
    /// Fail if a real-time option is refused (default: say so and go on).
    #[arg(long)]
    pub strict: bool,
}

impl RtArgs {
    /// Applies the options over `defaults` (the process's own, `None` where the loop needs no
    /// real-time scheduling, as in lockstep); every refusal is said on stderr, prefixed with
    /// `process`.
    pub fn apply(&self, process: &str, defaults: Option<RtOptions>) -> Result<RtReport, String> {
        let d = match (self.no_rt, defaults) {
            (true, _) | (false, None) => RtOptions::default(),
            (false, Some(d)) => d,
        };
        let options = RtOptions {
            fifo: self.fifo.or(d.fifo),
            cpu: self.cpu.or(d.cpu),
            mlock: self.mlock || d.mlock,
            strict: self.strict,
        };
        let report = options.apply()?;
        for (what, state) in
            [("SCHED_FIFO", &report.fifo), ("CPU pinning", &report.cpu), ("mlockall", &report.mlock)]
        {
            if state.starts_with("refused") {
                eprintln!("{process}: {what} {state}; going on without it (use --strict to fail instead)");
            }
        }
        Ok(report)
    }
}
