//! What the doctor reads from the machine: files of `/proc` and `/sys` (and the kernel's build
//! configuration), kept as read so that the checks are a pure function of them and a report
//! from another machine can be checked again (`puma-bench doctor --facts FILE`).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One CPU's idle and frequency settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CpuFacts {
    /// The CPU's number.
    pub cpu: usize,
    /// Its cpuidle states, shallowest first.
    pub idle_states: Vec<IdleState>,
    /// `cpufreq/scaling_governor`; empty where the kernel exposes no cpufreq.
    pub governor: String,
    /// `topology/thread_siblings_list`: the CPUs sharing its core (itself included).
    pub siblings: String,
    /// `power/pm_qos_resume_latency_us`: the per-CPU PM QoS limit (0: none).
    pub resume_latency_us: Option<u64>,
}

/// A cpuidle state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct IdleState {
    /// Its name (`POLL`, `C1`, `haltpoll`, ...).
    pub name: String,
    /// Its exit latency (us).
    pub latency_us: u64,
    /// Whether it is disabled.
    pub disabled: bool,
}

/// A device interrupt.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Irq {
    /// Its number.
    pub irq: u32,
    /// Its name in `/proc/interrupts` (the last column).
    pub name: String,
    /// How many times it came on each CPU since boot.
    pub per_cpu: Vec<u64>,
    /// `smp_affinity_list`: the CPUs it may come on; empty where unreadable.
    pub affinity: String,
}

/// Steal time sampled over a window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct StealSample {
    /// The window (s).
    pub seconds: f64,
    /// Steal time per CPU in the window (ms, at the clock tick's resolution).
    pub per_cpu_ms: Vec<f64>,
}

/// Everything the checks look at, as read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Facts {
    /// `/proc/sys/kernel/osrelease`.
    pub kernel: String,
    /// `/proc/sys/kernel/version` (the build string: `PREEMPT_DYNAMIC`, `PREEMPT_RT`).
    pub kernel_version: String,
    /// `/proc/cmdline`.
    pub cmdline: String,
    /// The kernel's build configuration (`/proc/config.gz` or `/boot/config-RELEASE`); empty
    /// where neither is readable.
    pub config: String,
    /// debugfs' `sched/preempt` (the dynamic preemption model, the active one in parentheses);
    /// empty where debugfs is not mounted.
    pub preempt_debugfs: String,
    /// The online CPUs.
    pub online_cpus: Vec<usize>,
    /// `/sys/devices/system/cpu/isolated`.
    pub isolated: String,
    /// `/sys/devices/system/cpu/nohz_full`; empty where absent.
    pub nohz_full: String,
    /// `/sys/devices/system/cpu/cpuidle/current_driver` (`none`: no cpuidle driver).
    pub idle_driver: String,
    /// Each online CPU.
    pub cpus: Vec<CpuFacts>,
    /// The system-wide PM QoS limit now in force (`/dev/cpu_dma_latency`, us; 2 000 000 000: no
    /// limit); `None` where it could not be read (it needs root).
    pub pm_qos_us: Option<i64>,
    /// `/sys/devices/system/cpu/smt/active`; empty where absent.
    pub smt_active: String,
    /// The device interrupts.
    pub irqs: Vec<Irq>,
    /// Whether an irqbalance process runs.
    pub irqbalance: bool,
    /// The DAMON monitor threads running (`kdamond.N`): their number and the CPUs each may run
    /// on (`/proc/PID/status` `Cpus_allowed_list`).
    #[serde(default)]
    pub kdamonds: Vec<(String, String)>,
    /// `kernel.sched_rt_runtime_us` (-1: no throttling).
    pub rt_runtime_us: Option<i64>,
    /// `kernel.sched_rt_period_us`.
    pub rt_period_us: Option<i64>,
    /// `transparent_hugepage/enabled` (the chosen one in brackets).
    pub thp_enabled: String,
    /// `transparent_hugepage/defrag`.
    pub thp_defrag: String,
    /// `SwapTotal` of `/proc/meminfo` (kB).
    pub swap_kb: Option<u64>,
    /// `kernel.timer_migration`.
    pub timer_migration: String,
    /// `kernel.task_delayacct` (1: the kernel counts each task's delays).
    pub task_delayacct: String,
    /// Whether `/proc/cpuinfo` names a hypervisor.
    pub hypervisor: bool,
    /// Steal time over the doctor's window; `None` where not sampled.
    pub steal: Option<StealSample>,
    /// tracefs' `available_tracers`; `None` where tracefs is not mounted.
    pub tracers: Option<String>,
    /// The tracefs event groups (`sched`, `irq`, ...); empty where tracefs is not mounted.
    pub trace_events: Vec<String>,
    /// What `rtla timerlat top` printed, where the kernel has the tracer and rtla is installed.
    pub rtla: Option<String>,
}

fn read(path: impl AsRef<Path>) -> String {
    std::fs::read_to_string(path).map(|s| s.trim().to_owned()).unwrap_or_default()
}

fn number<T: std::str::FromStr>(path: impl AsRef<Path>) -> Option<T> {
    read(path).parse().ok()
}

/// A CPU list as the kernel writes it (`0-2,5`), in order; words it cannot read are passed over.
pub fn cpu_list(list: &str) -> Vec<usize> {
    let mut cpus = Vec::new();
    for part in list.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        match part.split_once('-') {
            Some((a, b)) => {
                if let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) {
                    cpus.extend(a..=b);
                }
            }
            None => cpus.extend(part.parse::<usize>().ok()),
        }
    }
    cpus
}

/// The device interrupts of `/proc/interrupts`' text (the numbered rows; the architecture's own,
/// `LOC`, `RES` and the like, are the kernel's and cannot be moved).
pub fn parse_interrupts(text: &str) -> Vec<Irq> {
    let mut lines = text.lines();
    let cpus = lines.next().map_or(0, |header| header.split_whitespace().count());
    lines
        .filter_map(|line| {
            let (number, rest) = line.trim_start().split_once(':')?;
            let irq = number.parse().ok()?;
            let words: Vec<&str> = rest.split_whitespace().collect();
            let per_cpu = words.iter().take(cpus).map(|w| w.parse().unwrap_or(0)).collect();
            let name = words.last().copied().unwrap_or("").to_owned();
            Some(Irq { irq, name, per_cpu, affinity: String::new() })
        })
        .collect()
}

fn kernel_config(release: &str) -> String {
    let gz = std::process::Command::new("zcat")
        .arg("/proc/config.gz")
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).into_owned());
    gz.unwrap_or_else(|| read(format!("/boot/config-{release}")))
}

fn pm_qos_now() -> Option<i64> {
    use std::io::Read;
    let mut value = [0u8; 4];
    std::fs::File::open(realtime::pm_qos::DMA_LATENCY).ok()?.read_exact(&mut value).ok()?;
    Some(i64::from(i32::from_ne_bytes(value)))
}

/// The processes whose name is one of `names` or starts with one of `prefixes`, in one scan of
/// `/proc`: their name and `Cpus_allowed_list`, sorted.
fn processes(names: &[&str], prefixes: &[&str]) -> Vec<(String, String)> {
    let Ok(entries) = std::fs::read_dir("/proc") else { return Vec::new() };
    let mut found: Vec<(String, String)> = entries
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().bytes().all(|b| b.is_ascii_digit()))
        .filter_map(|e| {
            let comm = read(e.path().join("comm"));
            let wanted = names.contains(&comm.as_str()) || prefixes.iter().any(|p| comm.starts_with(p));
            wanted.then(|| {
                let status = read(e.path().join("status"));
                let cpus = status.lines().find_map(|l| l.strip_prefix("Cpus_allowed_list:")).unwrap_or("");
                (comm, cpus.trim().to_owned())
            })
        })
        .collect();
    found.sort();
    found
}

fn cpu_facts(cpu: usize) -> CpuFacts {
    let dir = Path::new("/sys/devices/system/cpu").join(format!("cpu{cpu}"));
    let idle_states = (0..)
        .map(|k| dir.join(format!("cpuidle/state{k}")))
        .take_while(|s| s.exists())
        .map(|s| IdleState {
            name: read(s.join("name")),
            latency_us: number(s.join("latency")).unwrap_or(0),
            disabled: read(s.join("disable")) == "1",
        })
        .collect();
    CpuFacts {
        cpu,
        idle_states,
        governor: read(dir.join("cpufreq/scaling_governor")),
        siblings: read(dir.join("topology/thread_siblings_list")),
        resume_latency_us: number(dir.join("power/pm_qos_resume_latency_us")),
    }
}

impl Facts {
    /// Reads this machine, sampling steal time over `steal_s` seconds (0: not sampled) and
    /// running `rtla timerlat` on `rtla_cpu` for `rtla_s` seconds where the kernel has the tracer
    /// (0: not run).
    pub fn read(steal_s: f64, rtla_cpu: usize, rtla_s: u64) -> Self {
        let kernel = read("/proc/sys/kernel/osrelease");
        let online_cpus = cpu_list(&read("/sys/devices/system/cpu/online"));
        let mut irqs = parse_interrupts(&read("/proc/interrupts"));
        for irq in &mut irqs {
            irq.affinity = read(format!("/proc/irq/{}/smp_affinity_list", irq.irq));
        }
        let tracers =
            std::fs::read_to_string(Path::new(lateness::recorder::TRACEFS).join("available_tracers")).ok();
        let trace_events = std::fs::read_dir(Path::new(lateness::recorder::TRACEFS).join("events"))
            .map(|d| {
                let mut groups: Vec<String> = d
                    .flatten()
                    .filter(|e| e.path().is_dir())
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect();
                groups.sort();
                groups
            })
            .unwrap_or_default();
        let (irqbalance, kdamonds): (Vec<_>, Vec<_>) =
            processes(&["irqbalance"], &["kdamond"]).into_iter().partition(|(comm, _)| comm == "irqbalance");
        let has_timerlat = tracers.as_deref().is_some_and(|t| t.split_whitespace().any(|w| w == "timerlat"));
        let rtla = (has_timerlat && rtla_s > 0).then(|| run_rtla(rtla_cpu, rtla_s)).flatten();
        Facts {
            config: kernel_config(&kernel),
            kernel,
            kernel_version: read("/proc/sys/kernel/version"),
            cmdline: read("/proc/cmdline"),
            preempt_debugfs: read("/sys/kernel/debug/sched/preempt"),
            cpus: online_cpus.iter().map(|&c| cpu_facts(c)).collect(),
            online_cpus,
            isolated: read("/sys/devices/system/cpu/isolated"),
            nohz_full: read("/sys/devices/system/cpu/nohz_full"),
            idle_driver: read("/sys/devices/system/cpu/cpuidle/current_driver"),
            pm_qos_us: pm_qos_now(),
            smt_active: read("/sys/devices/system/cpu/smt/active"),
            irqs,
            irqbalance: !irqbalance.is_empty(),
            kdamonds,
            rt_runtime_us: number("/proc/sys/kernel/sched_rt_runtime_us"),
            rt_period_us: number("/proc/sys/kernel/sched_rt_period_us"),
            thp_enabled: read("/sys/kernel/mm/transparent_hugepage/enabled"),
            thp_defrag: read("/sys/kernel/mm/transparent_hugepage/defrag"),
            swap_kb: read("/proc/meminfo").lines().find_map(|l| {
                l.strip_prefix("SwapTotal:")?.trim().trim_end_matches("kB").trim().parse().ok()
            }),
            timer_migration: read("/proc/sys/kernel/timer_migration"),
            task_delayacct: read("/proc/sys/kernel/task_delayacct"),
            hypervisor: read("/proc/cpuinfo")
                .lines()
                .any(|l| l.starts_with("flags") && l.split_whitespace().any(|f| f == "hypervisor")),
            steal: sample_steal(steal_s),
            tracers: tracers.map(|t| t.trim().to_owned()),
            trace_events,
            rtla,
        }
    }
}

fn sample_steal(seconds: f64) -> Option<StealSample> {
    if seconds <= 0.0 {
        return None;
    }
    let clock = realtime::steal::StealClock::start()?;
    std::thread::sleep(std::time::Duration::from_secs_f64(seconds));
    Some(StealSample { seconds, per_cpu_ms: clock.per_cpu_ms()? })
}

fn run_rtla(cpu: usize, seconds: u64) -> Option<String> {
    let out = std::process::Command::new("rtla")
        .args(["timerlat", "top", "-q", "-c", &cpu.to_string(), "-d", &format!("{seconds}s")])
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    Some(text.trim().to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_lists_as_the_kernel_writes_them() {
        assert_eq!(cpu_list("0-2,5"), [0, 1, 2, 5]);
        assert_eq!(cpu_list(""), [] as [usize; 0]);
        assert_eq!(cpu_list("3"), [3]);
    }

    #[test]
    fn interrupts_keep_the_numbered_rows_with_one_count_per_cpu() {
        let text = "           CPU0       CPU1\n 36:          0      29270 PCI-MSIX-0000:00:02.0   1-edge      virtio1-req.0\nLOC:      18252      20410   Local timer interrupts\n";
        let irqs = parse_interrupts(text);
        assert_eq!(irqs.len(), 1);
        assert_eq!(
            (irqs[0].irq, irqs[0].name.as_str(), irqs[0].per_cpu.as_slice()),
            (36, "virtio1-req.0", &[0, 29270][..])
        );
    }
}
