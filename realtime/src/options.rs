//! Real-time options of a loop process. Each is applied, and reported as in force or refused
//! with the OS's reason; with `strict`, a refusal is an error instead.

use crate::pm_qos::{self, PmQos, PmQosHold};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// What the user asked for.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RtOptions {
    /// SCHED_FIFO at this priority (1 to 99).
    pub fifo: Option<i32>,
    /// Pin the process to this CPU.
    pub cpu: Option<usize>,
    /// mlockall(MCL_CURRENT | MCL_FUTURE).
    pub mlock: bool,
    /// Keep the CPU out of deep idle states while the process runs.
    pub pm_qos: PmQos,
    /// Fail instead of going on when an option is refused.
    pub strict: bool,
}

impl RtOptions {
    /// The plant's real-time defaults: SCHED_FIFO 80 on CPU 0, below the controller, with
    /// mlockall and the global PM QoS request. The one definition: `puma-plant`, the launcher
    /// (for the C bridge, which has flags but no defaults) and the tests read it.
    pub const PLANT: Self =
        Self { fifo: Some(80), cpu: Some(0), mlock: true, pm_qos: PmQos::Global, strict: false };

    /// The controller's: SCHED_FIFO 81 on CPU 1, above the plant (it must answer each state
    /// within the period), with mlockall and the global PM QoS request.
    pub const CONTROLLER: Self = Self { fifo: Some(81), cpu: Some(1), ..Self::PLANT };

    /// As the loops' command-line flags (`--fifo 80 --mlock --cpu 0 --pm-qos global`), for a
    /// program that takes the flags but has no defaults (the C drive bridge).
    pub fn as_args(&self) -> Vec<String> {
        let mut args = Vec::new();
        if let Some(p) = self.fifo {
            args.extend(["--fifo".to_owned(), p.to_string()]);
        }
        if self.mlock {
            args.push("--mlock".to_owned());
        }
        if let Some(c) = self.cpu {
            args.extend(["--cpu".to_owned(), c.to_string()]);
        }
        args.extend(["--pm-qos".to_owned(), self.pm_qos.name().to_owned()]);
        args
    }
}

/// Whether one option is in force. In JSON (`plant.json`, `summary.json`) it is the text
/// `off`, `on`, `on, <what>` or `refused: <why>`, as the C drive bridge writes it too.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum Granted {
    /// Not asked for.
    #[default]
    Off,
    /// In force; what exactly (`priority 80`, `cpu 1`), or nothing to add.
    On(String),
    /// Asked for and refused, with the OS's reason.
    Refused(String),
}

impl Granted {
    /// Whether it was asked for and refused.
    pub fn is_refused(&self) -> bool {
        matches!(self, Self::Refused(_))
    }

    /// Whether it is in force.
    pub fn is_on(&self) -> bool {
        matches!(self, Self::On(_))
    }

    fn of<E: std::fmt::Display>(result: Result<String, E>) -> Self {
        match result {
            Ok(what) => Self::On(what),
            Err(why) => Self::Refused(why.to_string()),
        }
    }
}

impl std::fmt::Display for Granted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Off => f.write_str("off"),
            Self::On(what) if what.is_empty() => f.write_str("on"),
            Self::On(what) => write!(f, "on, {what}"),
            Self::Refused(why) => write!(f, "refused: {why}"),
        }
    }
}

/// A text that is not a [`Granted`].
#[derive(Debug, thiserror::Error)]
#[error("`{0}`: expected off, on, `on, <what>` or `refused: <why>`")]
pub struct ParseGrantedError(String);

/// Why the real-time options were not applied.
#[derive(Debug, thiserror::Error)]
pub enum RtError {
    /// An option was refused, and `strict` asked to fail on that.
    #[error("a real-time option was refused and --strict was given: {0:?}")]
    Refused(Box<RtReport>),
}

impl std::str::FromStr for Granted {
    type Err = ParseGrantedError;

    fn from_str(s: &str) -> Result<Self, ParseGrantedError> {
        if s == "off" {
            Ok(Self::Off)
        } else if let Some(why) = s.strip_prefix("refused: ") {
            Ok(Self::Refused(why.to_owned()))
        } else if let Some(what) = s.strip_prefix("on") {
            Ok(Self::On(what.trim_start_matches([',', ' ']).to_owned()))
        } else {
            Err(ParseGrantedError(s.to_owned()))
        }
    }
}

#[cfg(feature = "schema")]
impl schemars::JsonSchema for Granted {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Granted".into()
    }

    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "type": "string",
            "description": "`off`, `on`, `on, <what>` or `refused: <why>`"
        })
    }
}

impl Serialize for Granted {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Granted {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

/// What is in force, option by option.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Eq, Default)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct RtReport {
    /// SCHED_FIFO.
    pub fifo: Granted,
    /// CPU pinning.
    pub cpu: Granted,
    /// mlockall.
    pub mlock: Granted,
    /// Timer slack (always attempted: 1 ns).
    pub timer_slack: Granted,
    /// The PM QoS request that keeps the CPU out of deep idle states ([`crate::pm_qos`]).
    #[serde(default)]
    pub pm_qos: Granted,
}

impl RtReport {
    /// Whether any requested option was refused.
    pub fn any_refused(&self) -> bool {
        [&self.fifo, &self.cpu, &self.mlock, &self.pm_qos].iter().any(|g| g.is_refused())
    }
}

/// What stays held while the process runs: today the PM QoS request. Keep it alive as long as
/// the loop runs; dropping it releases the request.
#[derive(Debug, Default)]
#[must_use = "dropping the hold releases the PM QoS request"]
pub struct RtHold {
    _pm_qos: PmQosHold,
}

fn os_error() -> String {
    std::io::Error::last_os_error().to_string()
}

impl RtOptions {
    /// Applies the options to the calling thread/process. Returns the report and what must
    /// stay held, or, with `strict`, an error naming the first refusal.
    pub fn apply(&self) -> Result<(RtReport, RtHold), RtError> {
        // SAFETY: a plain syscall with valid arguments.
        let slack_set = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong) } == 0;
        let mut report = RtReport {
            timer_slack: Granted::of(if slack_set { Ok("1 ns".to_owned()) } else { Err(os_error()) }),
            ..RtReport::default()
        };
        if self.mlock {
            // SAFETY: mlockall has no memory-safety preconditions.
            report.mlock =
                Granted::of(if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
                    Ok(String::new())
                } else {
                    Err(os_error())
                });
        }
        if let Some(cpu) = self.cpu {
            let ids = core_affinity::get_core_ids().unwrap_or_default();
            report.cpu = Granted::of(match ids.iter().find(|c| c.id == cpu) {
                Some(&id) if core_affinity::set_for_current(id) => Ok(format!("cpu {cpu}")),
                Some(_) => Err(format!("sched_setaffinity failed for cpu {cpu}")),
                None => Err(format!("no cpu {cpu} (this machine has {})", ids.len())),
            });
        }
        if let Some(prio) = self.fifo {
            report.fifo = Granted::of(if !(1..=99).contains(&prio) {
                Err(format!("priority {prio} is outside 1..99"))
            } else {
                let param = libc::sched_param { sched_priority: prio };
                // SAFETY: `param` is valid; pid 0 is the calling thread.
                if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
                    Ok(format!("priority {prio}"))
                } else {
                    Err(os_error())
                }
            });
        }
        let mut hold = RtHold::default();
        if self.pm_qos != PmQos::Off {
            let pinned = self.cpu.filter(|_| report.cpu.is_on());
            report.pm_qos = Granted::of(pm_qos::request(self.pm_qos, pinned).map(|(h, what)| {
                hold._pm_qos = h;
                what
            }));
        }
        if self.strict && report.any_refused() {
            return Err(RtError::Refused(Box::new(report)));
        }
        Ok((report, hold))
    }
}

/// What every loop process of the trio (`puma-controller run`, `puma-plant run`) is told: the
/// scenario, the namespace, lockstep or real time, and for how long.
#[cfg(feature = "cli")]
#[derive(Debug, Clone, clap::Args)]
pub struct LoopArgs {
    /// Scenario: A, B, C, D, E, D-torque, or a TOML file.
    #[arg(long, default_value = "D")]
    pub scenario: String,
    /// iceoryx2 namespace: the trio's services are <ns>/state, <ns>/command, ...
    #[arg(long, default_value = "puma")]
    pub ns: String,
    /// Lockstep with the peer (the plant, or the controller) instead of real time.
    #[arg(long)]
    pub lockstep: bool,
    /// Stop after this many seconds of the loop's own time, its periods run (default: until
    /// SIGINT/SIGTERM).
    #[arg(long, value_parser = crate::parse::positive)]
    pub duration: Option<f64>,
}

/// The real-time options as command-line arguments, shared by the loop processes.
///
/// Real-time scheduling is the default of a real-time loop, as `ros2_control_node` does: each
/// process asks for its SCHED_FIFO priority, its CPU, mlockall and a PM QoS request at start,
/// reports what was granted, and goes on without what the OS refuses (saying so). `--no-rt`
/// opts out; `--fifo`, `--cpu` and `--pm-qos` override the process's defaults.
#[cfg(feature = "cli")]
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
    /// Keep the CPUs out of deep idle states while the loop runs. global (the default in real
    /// time): /dev/cpu_dma_latency held at 0, every CPU polls when idle, released when the
    /// process ends however it ends. cpu: only the pinned CPU polls (its sysfs
    /// pm_qos_resume_latency_us set to n/a, restored at exit, but left set after a SIGKILL).
    /// off: the CPU may halt between periods; on a KVM guest the next timer then wakes it
    /// through the hypervisor, 100 to 300 us late at p99. The cost of polling: an idle CPU
    /// burns its core.
    #[arg(long, value_enum)]
    pub pm_qos: Option<PmQos>,
    /// No real-time options at all: the ordinary scheduler, any CPU, no memory locking, no PM QoS.
    #[arg(long, conflicts_with_all = ["fifo", "cpu", "mlock", "strict", "pm_qos"])]
    pub no_rt: bool,
    /// Fail if a real-time option is refused (default: say so and go on).
    #[arg(long)]
    pub strict: bool,
}

#[cfg(feature = "cli")]
impl RtArgs {
    /// Applies the options over `defaults` (the process's own, `None` where the loop needs no
    /// real-time scheduling, as in lockstep); every refusal is said on stderr, prefixed with
    /// `process`. Keep the returned hold alive while the loop runs.
    pub fn apply(&self, process: &str, defaults: Option<RtOptions>) -> Result<(RtReport, RtHold), RtError> {
        let d = match (self.no_rt, defaults) {
            (true, _) | (false, None) => RtOptions::default(),
            (false, Some(d)) => d,
        };
        let options = RtOptions {
            fifo: self.fifo.or(d.fifo),
            cpu: self.cpu.or(d.cpu),
            mlock: self.mlock || d.mlock,
            pm_qos: self.pm_qos.unwrap_or(d.pm_qos),
            strict: self.strict,
        };
        let (report, hold) = options.apply()?;
        for (what, state) in [
            ("SCHED_FIFO", &report.fifo),
            ("CPU pinning", &report.cpu),
            ("mlockall", &report.mlock),
            ("PM QoS", &report.pm_qos),
        ] {
            if state.is_refused() {
                eprintln!("{process}: {what} {state}; going on without it (use --strict to fail instead)");
            }
        }
        Ok((report, hold))
    }
}

/// Moves the calling thread to every online CPU but `cpu`, where there is another: a helper
/// thread (a reader of the kernel's trace, say) kept off a loop's CPU. Returns whether it moved.
pub fn keep_off(cpu: usize) -> bool {
    let others: Vec<usize> = core_affinity::get_core_ids()
        .unwrap_or_default()
        .into_iter()
        .map(|c| c.id)
        .filter(|c| *c != cpu)
        .collect();
    if others.is_empty() {
        return false;
    }
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET writes within it.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for c in others {
        // SAFETY: the set is valid, and the kernel's CPU numbers are below CPU_SETSIZE.
        unsafe { libc::CPU_SET(c, &mut set) };
    }
    // SAFETY: a valid set of the right size, for the calling thread (0).
    unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0 }
}

/// Sets the calling thread's nice value (root may go below 0): a thread that measures the loops
/// keeps up under a load at normal priority, without a real-time priority that would hold a
/// loop's CPU. Returns whether it took.
pub fn nice(value: i32) -> bool {
    // SAFETY: gettid has no preconditions; setpriority on one thread of this process.
    unsafe { libc::setpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t, value) == 0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn granted_reads_back_what_it_writes() {
        for g in [
            Granted::Off,
            Granted::On(String::new()),
            Granted::On("priority 80".into()),
            Granted::Refused("Operation not permitted (os error 1)".into()),
        ] {
            let json = serde_json::to_string(&g).unwrap();
            assert_eq!(serde_json::from_str::<Granted>(&json).unwrap(), g, "{json}");
        }
        assert_eq!("on, cpu 1".parse::<Granted>().unwrap(), Granted::On("cpu 1".into()));
        let err = serde_json::from_str::<Granted>("\"maybe\"").unwrap_err().to_string();
        assert!(err.contains("expected off, on"), "{err}");
    }

    #[test]
    fn the_per_cpu_form_without_a_pinned_cpu_is_refused_with_the_reason() {
        let options = RtOptions { pm_qos: PmQos::Cpu, ..RtOptions::default() };
        let (report, _hold) = options.apply().unwrap();
        let Granted::Refused(why) = &report.pm_qos else { panic!("{report:?}") };
        assert!(why.contains("pinned CPU"), "{why}");
        assert!(options.strict || report.any_refused());
        let strict = RtOptions { strict: true, ..options };
        assert!(strict.apply().unwrap_err().to_string().contains("--strict"));
    }
}
