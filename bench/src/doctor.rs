//! `puma-bench doctor`: the machine's real-time readiness, and what to change. Each check is a
//! pure function of the [`Facts`] read from `/proc` and `/sys` and of the CPUs the loops run on
//! (`realtime::RtOptions`' defaults); it gives a verdict, what it found, and the exact change
//! where one is due. `bench.sh` runs it first and keeps its report in `bench.json`.

pub mod facts;

pub use facts::Facts;
use facts::cpu_list;
use realtime::RtOptions;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A check's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    /// Ready as it is.
    Ok,
    /// Costs the loops latency or safety: the check says what to change.
    Change,
    /// Could not be told here (not readable, not exposed): the check says what would tell.
    Unknown,
}

impl Verdict {
    /// As the report prints it.
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Ok => "ok",
            Verdict::Change => "change",
            Verdict::Unknown => "unknown",
        }
    }
}

/// One check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Check {
    /// Its key (`preempt_rt`, `cpuidle`, ...).
    pub id: String,
    /// The verdict.
    pub verdict: Verdict,
    /// What it found, and why that matters to a 1 kHz loop.
    pub found: String,
    /// What to change (a command, a boot parameter), for a verdict other than ok.
    pub change: Option<String>,
}

/// The CPUs the loops run on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Loops {
    /// The plant's (drive's) loop.
    pub plant_cpu: usize,
    /// The controller's loop: the one that must answer each state within the period.
    pub controller_cpu: usize,
}

impl Loops {
    /// The trio's defaults (`RtOptions::PLANT`, `RtOptions::CONTROLLER`).
    pub fn trio() -> Self {
        Loops {
            plant_cpu: RtOptions::PLANT.cpu.unwrap_or(0),
            controller_cpu: RtOptions::CONTROLLER.cpu.unwrap_or(1),
        }
    }

    /// The CPUs to keep quiet: both loops' where the machine has a CPU besides them, else the
    /// controller's alone (the plant's then carries the housekeeping).
    fn quiet(&self, online: &[usize]) -> Vec<usize> {
        let both = [self.plant_cpu, self.controller_cpu];
        if online.iter().any(|c| !both.contains(c)) { both.to_vec() } else { vec![self.controller_cpu] }
    }
}

/// The doctor's report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Doctor {
    /// The CPUs it checked for.
    pub loops: Loops,
    /// Every check, in a fixed order.
    pub checks: Vec<Check>,
    /// What it read.
    pub facts: Facts,
}

impl Doctor {
    /// Checks the facts for the loops.
    pub fn of(facts: Facts, loops: Loops) -> Self {
        Doctor { loops, checks: checks(&facts, &loops), facts }
    }

    /// How many checks have this verdict.
    pub fn count(&self, verdict: Verdict) -> usize {
        self.checks.iter().filter(|c| c.verdict == verdict).count()
    }

    /// The report as text: one block a check, the change beneath, then the counts.
    pub fn text(&self) -> String {
        let mut out = format!(
            "puma-bench doctor: Linux {} on {} CPUs; the plant's loop on CPU {}, the controller's on CPU {}\n",
            self.facts.kernel,
            self.facts.online_cpus.len(),
            self.loops.plant_cpu,
            self.loops.controller_cpu
        );
        for c in &self.checks {
            out += &format!("{:<8}{:<17}{}\n", c.verdict.name(), c.id, c.found);
            if let Some(change) = &c.change {
                out += &format!("{:25}-> {change}\n", "");
            }
        }
        out += &format!(
            "{} to change, {} unknown, {} ok\n",
            self.count(Verdict::Change),
            self.count(Verdict::Unknown),
            self.count(Verdict::Ok)
        );
        out
    }
}

fn check(id: &str, verdict: Verdict, found: impl Into<String>, change: Option<String>) -> Check {
    Check { id: id.into(), verdict, found: found.into(), change }
}

fn ok(id: &str, found: impl Into<String>) -> Check {
    check(id, Verdict::Ok, found, None)
}

fn change(id: &str, found: impl Into<String>, change: impl Into<String>) -> Check {
    check(id, Verdict::Change, found, Some(change.into()))
}

fn unknown(id: &str, found: impl Into<String>, how: impl Into<String>) -> Check {
    check(id, Verdict::Unknown, found, Some(how.into()))
}

/// Every check, in the report's order.
pub fn checks(f: &Facts, loops: &Loops) -> Vec<Check> {
    vec![
        preempt_rt(f),
        preemption(f),
        timers(f),
        isolation(f, loops),
        cpuidle(f),
        pm_qos(f),
        cpufreq(f, loops),
        smt(f, loops),
        irq_affinity(f, loops),
        damon(f, loops),
        rt_throttling(f),
        transparent_hugepages(f),
        swap(f),
        timer_migration(f),
        hypervisor(f),
        tracing(f),
        delay_accounting(f),
        rtla(f, loops),
    ]
}

/// Whether the kernel's build configuration sets `key` (`CONFIG_...=y`).
fn config_set(f: &Facts, key: &str) -> bool {
    f.config.lines().any(|l| l.strip_prefix(key) == Some("=y"))
}

fn config_value<'a>(f: &'a Facts, key: &str) -> Option<&'a str> {
    f.config.lines().find_map(|l| l.strip_prefix(key)?.strip_prefix('='))
}

fn is_rt(f: &Facts) -> bool {
    f.kernel_version.contains("PREEMPT_RT") || config_set(f, "CONFIG_PREEMPT_RT")
}

fn is_dynamic(f: &Facts) -> bool {
    f.kernel_version.contains("PREEMPT_DYNAMIC") || config_set(f, "CONFIG_PREEMPT_DYNAMIC")
}

/// The preemption model in force and how it was found: debugfs' active one (in parentheses),
/// else `preempt=` on the command line, else the build's default.
pub fn preemption_model(f: &Facts) -> Option<(String, &'static str)> {
    if is_rt(f) {
        return Some(("full (PREEMPT_RT)".into(), "the kernel's build"));
    }
    if let Some(active) = f.preempt_debugfs.split_whitespace().find(|w| w.starts_with('(')) {
        return Some((active.trim_matches(['(', ')']).into(), "debugfs sched/preempt"));
    }
    if let Some(p) = f.cmdline.split_whitespace().find_map(|w| w.strip_prefix("preempt=")) {
        return Some((p.into(), "preempt= on the kernel's command line"));
    }
    [
        ("CONFIG_PREEMPT_NONE", "none"),
        ("CONFIG_PREEMPT_VOLUNTARY", "voluntary"),
        ("CONFIG_PREEMPT_LAZY", "lazy"),
        ("CONFIG_PREEMPT", "full"),
    ]
    .into_iter()
    .find(|(key, _)| config_set(f, key))
    .map(|(_, model)| (model.into(), "the build's default, no preempt= on the command line"))
}

/// One line for bench.json's machine: the model, how it was found, HZ.
pub fn preemption_line(f: &Facts) -> String {
    let hz = config_value(f, "CONFIG_HZ").unwrap_or("?");
    let dynamic = if is_dynamic(f) && !is_rt(f) { "PREEMPT_DYNAMIC, " } else { "" };
    match preemption_model(f) {
        Some((model, how)) => {
            let rt = if is_rt(f) { "" } else { ", not PREEMPT_RT" };
            format!("{dynamic}{model} ({how}), HZ {hz}{rt}")
        }
        None => "unknown (no kernel configuration, no debugfs), not PREEMPT_RT".into(),
    }
}

fn preempt_rt(f: &Facts) -> Check {
    if is_rt(f) {
        return ok("preempt_rt", "PREEMPT_RT: interrupt handlers and most of the kernel's locks preempt");
    }
    change(
        "preempt_rt",
        "not PREEMPT_RT: a SCHED_FIFO loop can wait for kernel code that does not preempt (spinlocks, softirqs, interrupt handlers); no bound on its latency can be claimed",
        "a PREEMPT_RT kernel: mainline since 6.12 with CONFIG_PREEMPT_RT=y; Debian: apt install linux-image-rt-amd64",
    )
}

fn preemption(f: &Facts) -> Check {
    let Some((model, how)) = preemption_model(f) else {
        return unknown(
            "preemption",
            "the preemption model is unknown: no kernel configuration and no debugfs",
            "mount -t debugfs none /sys/kernel/debug (sched/preempt), or modprobe configs (/proc/config.gz)",
        );
    };
    let found = format!("{model}, from {how}");
    match model.split_whitespace().next().unwrap_or("") {
        "full" | "lazy" => ok("preemption", found + ": a woken real-time task preempts kernel code at once"),
        _ if is_dynamic(f) => change(
            "preemption",
            found + ": a woken loop waits for the running kernel code to reach a preemption point",
            "boot with preempt=full (this kernel is PREEMPT_DYNAMIC)",
        ),
        _ => change(
            "preemption",
            found + ": a woken loop waits for the running kernel code to reach a preemption point",
            "a kernel built with CONFIG_PREEMPT=y (or CONFIG_PREEMPT_DYNAMIC=y and preempt=full)",
        ),
    }
}

fn timers(f: &Facts) -> Check {
    if f.config.is_empty() {
        return unknown(
            "timers",
            "no kernel configuration readable (/proc/config.gz, /boot/config-RELEASE)",
            "modprobe configs, then run the doctor again",
        );
    }
    let hz = config_value(f, "CONFIG_HZ").unwrap_or("?");
    if config_set(f, "CONFIG_HIGH_RES_TIMERS") {
        ok(
            "timers",
            format!(
                "high-resolution timers: a loop's clock_nanosleep wakes at its deadline, not at the next tick; HZ {hz} is only the tick's rate"
            ),
        )
    } else {
        change(
            "timers",
            format!("no high-resolution timers: every wake-up waits for the next tick (HZ {hz})"),
            "a kernel built with CONFIG_HIGH_RES_TIMERS=y",
        )
    }
}

/// Whether the command line's `key=LIST` names `cpu` (the list may lead with flags, as
/// `isolcpus=managed_irq,domain,1`).
fn boot_list_has(f: &Facts, key: &str, cpu: usize) -> bool {
    f.cmdline
        .split_whitespace()
        .filter_map(|w| w.strip_prefix(key)?.strip_prefix('='))
        .any(|list| cpu_list(list).contains(&cpu))
}

fn isolation(f: &Facts, loops: &Loops) -> Check {
    let quiet = loops.quiet(&f.online_cpus);
    let listed = |key: &str, sysfs: &str| {
        quiet.iter().all(|c| boot_list_has(f, key, *c) || cpu_list(sysfs).contains(c))
    };
    let (isolcpus, nohz, rcu) =
        (listed("isolcpus", &f.isolated), listed("nohz_full", &f.nohz_full), listed("rcu_nocbs", ""));
    let cpus = quiet.iter().map(usize::to_string).collect::<Vec<_>>().join(",");
    let mut found = format!(
        "CPU {cpus}: isolcpus {}, nohz_full {}, rcu_nocbs {}",
        yes_no(isolcpus),
        yes_no(nohz),
        yes_no(rcu)
    );
    if isolcpus && nohz && rcu {
        return ok("isolation", found + ": nothing else is scheduled there, no tick, no RCU callbacks");
    }
    found += ": other tasks, the scheduler's tick and RCU callbacks share the loop's CPU";
    let mut to = format!("boot with isolcpus={cpus} nohz_full={cpus} rcu_nocbs={cpus}");
    if !f.config.is_empty() && !config_set(f, "CONFIG_NO_HZ_FULL") {
        to += " (nohz_full needs a kernel built with CONFIG_NO_HZ_FULL=y; this one is not)";
    }
    if quiet.len() == 1 && quiet[0] == loops.controller_cpu {
        to += &format!(
            "; with {} CPUs the plant's CPU {} then carries the housekeeping",
            f.online_cpus.len(),
            loops.plant_cpu
        );
    }
    change("isolation", found, to)
}

fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

fn cpuidle(f: &Facts) -> Check {
    match f.idle_driver.as_str() {
        "" => unknown(
            "cpuidle",
            "no cpuidle in sysfs",
            "a kernel built with CONFIG_CPU_IDLE=y, to see and limit the idle states",
        ),
        "none" => change(
            "cpuidle",
            "no cpuidle driver: an idle CPU takes the default idle (HLT; in a guest, an exit to the hypervisor that the next timer must undo), and no governor reads PM QoS, so the loops' --pm-qos and cyclictest's /dev/cpu_dma_latency change nothing",
            if config_set(f, "CONFIG_HALTPOLL_CPUIDLE") {
                "boot with cpuidle_haltpoll.force=1 (built in here): the idle vCPU polls before it halts, and PM QoS then keeps it polling; or idle=poll (never halt; the CPUs burn while idle)"
            } else {
                "boot with idle=poll (never halt; the CPUs burn while idle), or a kernel with a cpuidle driver for this machine (CONFIG_HALTPOLL_CPUIDLE in a KVM guest)"
            },
        ),
        driver => {
            let states: Vec<String> = f
                .cpus
                .first()
                .map(|c| {
                    c.idle_states
                        .iter()
                        .map(|s| {
                            format!(
                                "{} {} us{}",
                                s.name,
                                s.latency_us,
                                if s.disabled { " (disabled)" } else { "" }
                            )
                        })
                        .collect()
                })
                .unwrap_or_default();
            ok(
                "cpuidle",
                format!(
                    "driver {driver}, states {}: the loops' PM QoS request (--pm-qos global, their default) keeps the CPUs out of the deeper ones while they run",
                    states.join(", ")
                ),
            )
        }
    }
}

fn pm_qos(f: &Facts) -> Check {
    let per_cpu: Vec<String> = f
        .cpus
        .iter()
        .filter_map(|c| c.resume_latency_us.filter(|&l| l > 0).map(|l| format!("CPU {} {l} us", c.cpu)))
        .collect();
    let per_cpu = if per_cpu.is_empty() { "no per-CPU limit".to_owned() } else { per_cpu.join(", ") };
    if f.idle_driver == "none" {
        return change(
            "pm_qos",
            format!(
                "{}; {per_cpu}; with no cpuidle driver no governor reads a PM QoS limit, so the loops' request (--pm-qos global) cannot keep the CPUs from halting",
                held(f.pm_qos_us)
            ),
            "a cpuidle driver (see cpuidle), after which the loops' request applies",
        );
    }
    match f.pm_qos_us {
        None => unknown(
            "pm_qos",
            format!("{} unreadable; {per_cpu}", realtime::pm_qos::DMA_LATENCY),
            "run the doctor as root (the loops need root to hold it, too)",
        ),
        us => ok(
            "pm_qos",
            format!(
                "{}; {per_cpu}; the loops hold 0 us while they run (--pm-qos global, their default)",
                held(us)
            ),
        ),
    }
}

/// What holds the system-wide PM QoS limit now.
fn held(us: Option<i64>) -> String {
    const NO_LIMIT: i64 = 2_000_000_000;
    match us {
        None => format!("{} unreadable", realtime::pm_qos::DMA_LATENCY),
        Some(NO_LIMIT) => "no system-wide limit held now".into(),
        Some(us) => format!("a process holds the system-wide limit at {us} us now"),
    }
}

fn cpufreq(f: &Facts, loops: &Loops) -> Check {
    let loop_cpus = [loops.plant_cpu, loops.controller_cpu];
    let governors: Vec<(usize, &str)> =
        f.cpus.iter().filter(|c| loop_cpus.contains(&c.cpu)).map(|c| (c.cpu, c.governor.as_str())).collect();
    if governors.iter().all(|(_, g)| g.is_empty()) {
        return if f.hypervisor {
            unknown(
                "cpufreq",
                "no cpufreq in the guest: the host sets the frequency",
                "on the host: the performance governor for the cores that run these vCPUs",
            )
        } else {
            ok("cpufreq", "no cpufreq: the firmware sets the frequency")
        };
    }
    let slow: Vec<usize> = governors.iter().filter(|(_, g)| *g != "performance").map(|(c, _)| *c).collect();
    let found = governors.iter().map(|(c, g)| format!("CPU {c} {g}")).collect::<Vec<_>>().join(", ");
    if slow.is_empty() {
        return ok("cpufreq", found + ": the loops run at full speed from their first cycle");
    }
    let cpus = slow.iter().map(usize::to_string).collect::<Vec<_>>().join(",");
    change(
        "cpufreq",
        found + ": a loop that wakes on a slowed CPU computes slower until the governor reacts",
        format!("echo performance | tee /sys/devices/system/cpu/cpu{{{cpus}}}/cpufreq/scaling_governor"),
    )
}

fn smt(f: &Facts, loops: &Loops) -> Check {
    let shared: Vec<String> = f
        .cpus
        .iter()
        .filter(|c| [loops.plant_cpu, loops.controller_cpu].contains(&c.cpu))
        .filter_map(|c| {
            let others: Vec<String> =
                cpu_list(&c.siblings).into_iter().filter(|&s| s != c.cpu).map(|s| s.to_string()).collect();
            (!others.is_empty())
                .then(|| format!("CPU {} shares its core with CPU {}", c.cpu, others.join(",")))
        })
        .collect();
    let guest =
        if f.hypervisor { " (as the guest sees its vCPUs; the host's placement may differ)" } else { "" };
    if shared.is_empty() {
        return ok("smt", format!("each loop's CPU has its core to itself{guest}"));
    }
    change(
        "smt",
        shared.join("; ") + ": the sibling's work slows the loop's" + guest,
        "keep the siblings idle (add them to isolcpus), or turn SMT off: echo off > /sys/devices/system/cpu/smt/control",
    )
}

fn irq_affinity(f: &Facts, loops: &Loops) -> Check {
    let quiet = loops.quiet(&f.online_cpus);
    let housekeeping: Vec<String> =
        f.online_cpus.iter().filter(|c| !quiet.contains(c)).map(usize::to_string).collect();
    let housekeeping = housekeeping.join(",");
    let mut on_loops: Vec<(u64, &facts::Irq)> = f
        .irqs
        .iter()
        .filter_map(|irq| {
            let count: u64 = quiet.iter().filter_map(|&c| irq.per_cpu.get(c)).sum();
            let allowed = cpu_list(&irq.affinity).iter().any(|c| quiet.contains(c));
            (count > 0 || allowed).then_some((count, irq))
        })
        .collect();
    on_loops.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.irq.cmp(&b.1.irq)));
    let cpus = quiet.iter().map(usize::to_string).collect::<Vec<_>>().join(",");
    let balance = if f.irqbalance { "; irqbalance runs and moves them about" } else { "" };
    if on_loops.is_empty() && !f.irqbalance {
        return ok("irq_affinity", format!("no device interrupt may come on CPU {cpus}"));
    }
    let busiest: Vec<String> = on_loops
        .iter()
        .take(4)
        .map(|(n, irq)| format!("{} {} ({n} since boot)", irq.irq, irq.name))
        .collect();
    let found = format!(
        "{} device interrupts may come on CPU {cpus}, the busiest {}{balance}",
        on_loops.len(),
        busiest.join(", ")
    );
    let mut to = String::new();
    if f.irqbalance {
        to += "systemctl disable --now irqbalance; ";
    }
    let numbers: Vec<String> = on_loops.iter().map(|(_, irq)| irq.irq.to_string()).collect();
    to += &format!(
        "for i in {}; do echo {housekeeping} > /proc/irq/$i/smp_affinity_list; done (or boot with irqaffinity={housekeeping})",
        numbers.join(" ")
    );
    change("irq_affinity", found, to)
}

fn damon(f: &Facts, loops: &Loops) -> Check {
    let quiet = loops.quiet(&f.online_cpus);
    let on_loops: Vec<&(String, String)> =
        f.kdamonds.iter().filter(|(_, cpus)| cpu_list(cpus).iter().any(|c| quiet.contains(c))).collect();
    if on_loops.is_empty() {
        return ok(
            "damon",
            if f.kdamonds.is_empty() {
                "no DAMON monitor runs"
            } else {
                "DAMON's monitors keep off the loops' CPUs"
            },
        );
    }
    let names: Vec<String> = on_loops.iter().map(|(n, cpus)| format!("{n} (CPUs {cpus})")).collect();
    let housekeeping: Vec<String> =
        f.online_cpus.iter().filter(|c| !quiet.contains(c)).map(usize::to_string).collect();
    change(
        "damon",
        format!(
            "{} may run on a loop's CPU: DAMON, the kernel's memory-access monitor, works in kernel code that does not preempt (puma-bench why found it holding the controller's CPU)",
            names.join(", ")
        ),
        format!(
            "echo off > /sys/kernel/mm/damon/admin/kdamonds/N/state for each, or keep them off the loops' CPUs: taskset -pc {} $(pgrep kdamond)",
            housekeeping.join(",")
        ),
    )
}

fn rt_throttling(f: &Facts) -> Check {
    match (f.rt_runtime_us, f.rt_period_us) {
        (Some(-1), _) => ok(
            "rt_throttling",
            "off (sched_rt_runtime_us -1): a runaway SCHED_FIFO task would hold its CPU for good; the loops sleep every period and do not need it off",
        ),
        (Some(runtime), Some(period)) if period > 0 && runtime * 100 >= period * 95 => ok(
            "rt_throttling",
            format!(
                "{runtime} of {period} us: a SCHED_FIFO task that never sleeps gives its CPU up for the rest of each period; the loops sleep every cycle and never meet it"
            ),
        ),
        (Some(runtime), Some(period)) => change(
            "rt_throttling",
            format!(
                "{runtime} of {period} us: real-time tasks are cut after {:.0} % of each period",
                100.0 * runtime as f64 / period as f64
            ),
            "sysctl -w kernel.sched_rt_runtime_us=950000",
        ),
        _ => unknown(
            "rt_throttling",
            "sched_rt_runtime_us unreadable",
            "read /proc/sys/kernel/sched_rt_runtime_us as root",
        ),
    }
}

/// The chosen word of a sysfs choice list (`always [madvise] never`).
fn chosen(list: &str) -> &str {
    list.split_whitespace().find(|w| w.starts_with('[')).map_or("", |w| w.trim_matches(['[', ']']))
}

fn transparent_hugepages(f: &Facts) -> Check {
    let (enabled, defrag) = (chosen(&f.thp_enabled), chosen(&f.thp_defrag));
    if enabled.is_empty() {
        return ok("thp", "no transparent huge pages");
    }
    let found = format!("enabled {enabled}, defrag {defrag}");
    let mut to = Vec::new();
    if enabled == "always" {
        to.push("echo madvise > /sys/kernel/mm/transparent_hugepage/enabled");
    }
    if defrag == "always" {
        to.push("echo defer+madvise > /sys/kernel/mm/transparent_hugepage/defrag");
    }
    if to.is_empty() {
        ok("thp", found + ": huge pages only where asked for; no compaction in a page fault")
    } else {
        change(
            "thp",
            found + ": a page fault may stall on compaction, and khugepaged works behind every process",
            to.join("; "),
        )
    }
}

fn swap(f: &Facts) -> Check {
    match f.swap_kb {
        None => unknown("swap", "SwapTotal unreadable", "read /proc/meminfo"),
        Some(0) => ok("swap", "no swap"),
        Some(kb) => change(
            "swap",
            format!(
                "{} MiB of swap: the loops lock their memory (--mlock, their default), the monitor and the launcher do not",
                kb / 1024
            ),
            "swapoff -a (and remove the swap lines of /etc/fstab)",
        ),
    }
}

fn timer_migration(f: &Facts) -> Check {
    match f.timer_migration.as_str() {
        "0" => ok("timer_migration", "off: timers fire on the CPU that armed them"),
        "1" => change(
            "timer_migration",
            "on: other tasks' timers may be moved onto a loop's CPU and fire there",
            "sysctl -w kernel.timer_migration=0",
        ),
        _ => unknown(
            "timer_migration",
            "kernel.timer_migration unreadable",
            "read /proc/sys/kernel/timer_migration",
        ),
    }
}

fn hypervisor(f: &Facts) -> Check {
    if !f.hypervisor {
        return ok("hypervisor", "bare metal: no steal time");
    }
    let steal = match &f.steal {
        Some(s) => format!(
            "; steal over {} s: {}",
            s.seconds,
            s.per_cpu_ms
                .iter()
                .enumerate()
                .map(|(c, ms)| format!("CPU {c} {ms} ms"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        None => String::new(),
    };
    change(
        "hypervisor",
        format!(
            "a guest: the host may take a vCPU for milliseconds (steal time), and timers and idle go through it{steal}"
        ),
        "dedicated host cores for the vCPUs (pinned, not shared: KVM vcpupin, a dedicated-CPU instance), or bare metal for a real arm",
    )
}

fn tracing(f: &Facts) -> Check {
    let Some(_) = &f.tracers else {
        return change(
            "tracing",
            "tracefs is not mounted: the kernel's sched, irq and ipi events, which explain a late cycle, cannot be read",
            "mount -t tracefs nodev /sys/kernel/tracing",
        );
    };
    let missing: Vec<&str> =
        ["sched", "irq", "ipi"].into_iter().filter(|g| !f.trace_events.iter().any(|e| e == g)).collect();
    if missing.is_empty() {
        let kvm = if f.trace_events.iter().any(|e| e == "kvm") { ", kvm" } else { "" };
        ok("tracing", format!("tracefs with the sched, irq, ipi{kvm} events"))
    } else {
        change(
            "tracing",
            format!("tracefs lacks the {} events", missing.join(", ")),
            "a kernel built with CONFIG_TRACEPOINTS=y and CONFIG_FTRACE=y",
        )
    }
}

fn delay_accounting(f: &Facts) -> Check {
    match f.task_delayacct.as_str() {
        "1" => ok(
            "delay_accounting",
            "on: each task's time waiting for a CPU, for I/O and for memory is counted",
        ),
        "0" => change(
            "delay_accounting",
            "off: a task's time waiting for a CPU, for I/O and for memory reclaim is not counted",
            "sysctl -w kernel.task_delayacct=1 (or boot with delayacct)",
        ),
        _ if !config_set(f, "CONFIG_TASK_DELAY_ACCT") && !f.config.is_empty() => change(
            "delay_accounting",
            "the kernel is built without task delay accounting",
            "a kernel built with CONFIG_TASK_DELAY_ACCT=y",
        ),
        _ => unknown(
            "delay_accounting",
            "kernel.task_delayacct unreadable",
            "read /proc/sys/kernel/task_delayacct",
        ),
    }
}

fn rtla(f: &Facts, loops: &Loops) -> Check {
    let cpu = loops.controller_cpu;
    let has = |tracer: &str| f.tracers.as_deref().is_some_and(|t| t.split_whitespace().any(|w| w == tracer));
    if let Some(out) = &f.rtla {
        let tail: Vec<&str> = out.lines().rev().take(4).collect::<Vec<_>>().into_iter().rev().collect();
        return ok("rtla", format!("rtla timerlat top on CPU {cpu}: {}", tail.join(" | ")));
    }
    if has("timerlat") {
        return change(
            "rtla",
            "the kernel has the timerlat tracer, and rtla did not run",
            format!(
                "apt install rtla, then puma-bench doctor --rtla-seconds 30 (it runs rtla timerlat top -c {cpu})"
            ),
        );
    }
    let built = config_set(f, "CONFIG_TIMERLAT_TRACER") || config_set(f, "CONFIG_OSNOISE_TRACER");
    if built && f.tracers.is_none() {
        return change(
            "rtla",
            "the kernel has the timerlat tracer, and tracefs is not mounted",
            "mount -t tracefs nodev /sys/kernel/tracing, then puma-bench doctor --rtla-seconds 30",
        );
    }
    unknown(
        "rtla",
        "the kernel is built without the timerlat and osnoise tracers: rtla cannot measure this machine's timer and noise latency",
        format!(
            "on a kernel with CONFIG_TIMERLAT_TRACER=y: rtla timerlat top -c {cpu} -d 60s (the doctor runs it with --rtla-seconds)"
        ),
    )
}
