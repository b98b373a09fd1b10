//! `puma-bench doctor`: each check's verdict on recorded facts, both ways (the project machine as
//! it is, and the same machine tuned as the checks ask), and the command on this machine.

use bench::doctor::{Check, Doctor, Facts, Loops, Verdict, facts::IdleState};

/// The project machine's facts (a 2-vCPU KVM guest, Linux 6.18 PREEMPT_DYNAMIC, no cpuidle
/// driver), read by `puma-bench doctor --out` on 2026-12-23; the kernel configuration trimmed
/// to the keys the checks read, the command line to the kernel's own words.
fn kvm_guest() -> Facts {
    serde_json::from_str(include_str!("data/kvm-guest.facts.json")).expect("the fixture reads as Facts")
}

fn verdicts(d: &Doctor) -> Vec<(&str, Verdict)> {
    d.checks.iter().map(|c| (c.id.as_str(), c.verdict)).collect()
}

fn by_id<'a>(d: &'a Doctor, id: &str) -> &'a Check {
    d.checks.iter().find(|c| c.id == id).unwrap_or_else(|| panic!("no check {id}"))
}

/// The guest as the doctor's changes would leave it, short of the hypervisor itself: a
/// PREEMPT_RT kernel on 4 CPUs, the loops on 2 and 3 isolated, haltpoll, the device interrupts
/// on 0 and 1, timer migration off, delay accounting on, timerlat measured.
fn tuned() -> (Facts, Loops) {
    let mut f = kvm_guest();
    f.kernel_version = "#1 SMP PREEMPT_RT".into();
    f.config += "\nCONFIG_PREEMPT_RT=y\nCONFIG_NO_HZ_FULL=y\nCONFIG_TIMERLAT_TRACER=y";
    f.online_cpus = vec![0, 1, 2, 3];
    f.cmdline += " isolcpus=managed_irq,domain,2,3 nohz_full=2-3 rcu_nocbs=2,3 irqaffinity=0-1";
    f.idle_driver = "haltpoll".into();
    let template = f.cpus[0].clone();
    f.cpus = (0..4)
        .map(|cpu| {
            let mut c = template.clone();
            c.cpu = cpu;
            c.siblings = cpu.to_string();
            c.idle_states = vec![
                IdleState { name: "POLL".into(), latency_us: 0, disabled: false },
                IdleState { name: "haltpoll".into(), latency_us: 1, disabled: false },
            ];
            c
        })
        .collect();
    for irq in &mut f.irqs {
        irq.per_cpu = vec![irq.per_cpu.iter().sum(), 0, 0, 0];
        irq.affinity = "0-1".into();
    }
    f.timer_migration = "0".into();
    f.task_delayacct = "1".into();
    f.hypervisor = false;
    f.tracers = Some("timerlat osnoise function nop".into());
    f.rtla = Some("Timer Latency\n  0 00:00:10   |          IRQ Timer Latency (us)\nCPU COUNT      |      cur       min       avg       max\n  3 #10000     |        2         1         2        14".into());
    (f, Loops { plant_cpu: 2, controller_cpu: 3 })
}

#[test]
fn the_project_machine_is_told_what_keeps_it_from_real_time_and_how_to_change_it() {
    let d = Doctor::of(kvm_guest(), Loops::trio());
    use Verdict::{Change, Ok, Unknown};
    assert_eq!(
        verdicts(&d),
        [
            ("preempt_rt", Change),
            ("preemption", Change),
            ("timers", Ok),
            ("isolation", Change),
            ("cpuidle", Change),
            ("pm_qos", Change),
            ("cpufreq", Unknown),
            ("smt", Ok),
            ("irq_affinity", Change),
            ("damon", Ok),
            ("rt_throttling", Ok),
            ("thp", Ok),
            ("swap", Ok),
            ("timer_migration", Change),
            ("hypervisor", Change),
            ("tracing", Ok),
            ("delay_accounting", Change),
            ("rtla", Unknown),
        ]
    );
    for c in &d.checks {
        assert_eq!(
            c.change.is_some(),
            c.verdict != Ok,
            "{}: a change exactly where the verdict is not ok",
            c.id
        );
    }
    let to = |id| by_id(&d, id).change.clone().unwrap_or_default();
    assert!(to("preempt_rt").contains("CONFIG_PREEMPT_RT=y"));
    assert!(to("preemption").contains("preempt=full"), "{}", to("preemption"));
    assert!(to("cpuidle").contains("cpuidle_haltpoll.force=1"), "{}", to("cpuidle"));
    assert!(by_id(&d, "pm_qos").found.contains("no governor reads"));
    assert!(
        to("isolation").starts_with("boot with isolcpus=1 nohz_full=1 rcu_nocbs=1"),
        "{}",
        to("isolation")
    );
    assert!(to("isolation").contains("CONFIG_NO_HZ_FULL"), "the kernel cannot do nohz_full: said");
    // The busiest device interrupt on the controller's CPU is named and moved to the plant's.
    assert!(by_id(&d, "irq_affinity").found.contains("36 virtio1-req.0"));
    assert!(to("irq_affinity").contains("echo 0 > /proc/irq/$i/smp_affinity_list"));
    assert!(by_id(&d, "hypervisor").found.contains("steal over 1 s"));
    // The fixture was read before the doctor knew DAMON: none listed, ok; this guest's own
    // kdamond.0 on both CPUs is a change.
    let mut with_damon = kvm_guest();
    with_damon.kdamonds = vec![("kdamond.0".into(), "0-1".into())];
    let damon = Doctor::of(with_damon, Loops::trio());
    assert_eq!(by_id(&damon, "damon").verdict, Change);
    assert!(by_id(&damon, "damon").change.as_deref().unwrap().contains("taskset -pc 0 $(pgrep kdamond)"));
    assert_eq!(d.count(Change), 9);
    assert!(d.text().ends_with("9 to change, 2 unknown, 7 ok\n"), "{}", d.text());
}

#[test]
fn each_check_passes_once_the_machine_is_changed_as_it_says() {
    let (facts, loops) = tuned();
    let d = Doctor::of(facts, loops);
    let not_ok: Vec<_> =
        d.checks.iter().filter(|c| c.verdict != Verdict::Ok).map(|c| (&c.id, &c.found)).collect();
    // The cpufreq of a machine without cpufreq in sysfs is the firmware's: ok on bare metal.
    assert!(not_ok.is_empty(), "{not_ok:#?}");
    assert!(by_id(&d, "preemption").found.starts_with("full (PREEMPT_RT)"));
    assert!(by_id(&d, "cpuidle").found.contains("driver haltpoll, states POLL 0 us, haltpoll 1 us"));
    assert!(by_id(&d, "isolation").found.starts_with("CPU 2,3: isolcpus yes, nohz_full yes, rcu_nocbs yes"));
    assert!(by_id(&d, "rtla").found.contains("3 #10000"), "rtla's figures are folded in");
}

#[test]
fn single_changes_flip_single_checks() {
    let (facts, loops) = tuned();
    let flipped = |edit: &dyn Fn(&mut Facts)| {
        let mut f = facts.clone();
        edit(&mut f);
        let d = Doctor::of(f, loops);
        d.checks.iter().filter(|c| c.verdict != Verdict::Ok).map(|c| c.id.clone()).collect::<Vec<_>>()
    };
    assert_eq!(flipped(&|f| f.cpus[3].siblings = "3,7".into()), ["smt"]);
    assert_eq!(flipped(&|f| f.cpus[2].governor = "powersave".into()), ["cpufreq"]);
    assert_eq!(flipped(&|f| f.irqs[0].per_cpu[3] = 5), ["irq_affinity"]);
    assert_eq!(flipped(&|f| f.irqbalance = true), ["irq_affinity"]);
    assert_eq!(flipped(&|f| f.kdamonds = vec![("kdamond.0".into(), "0-3".into())]), ["damon"]);
    assert!(flipped(&|f| f.kdamonds = vec![("kdamond.0".into(), "0-1".into())]).is_empty());
    assert_eq!(flipped(&|f| f.thp_enabled = "[always] madvise never".into()), ["thp"]);
    assert_eq!(flipped(&|f| f.swap_kb = Some(4 << 20)), ["swap"]);
    assert_eq!(flipped(&|f| f.rt_runtime_us = Some(500_000)), ["rt_throttling"]);
    assert_eq!(flipped(&|f| f.tracers = None), ["tracing"]);
    assert_eq!(flipped(&|f| f.pm_qos_us = None), ["pm_qos"]);
    // A dynamic kernel booted with preempt=full is ready in that respect, though not RT.
    let not_rt = |f: &mut Facts| {
        f.kernel_version = "#1 SMP PREEMPT_DYNAMIC".into();
        f.config = f.config.replace("CONFIG_PREEMPT_RT=y", "");
    };
    assert_eq!(flipped(&not_rt), ["preempt_rt", "preemption"]);
    assert_eq!(
        flipped(&|f| {
            not_rt(f);
            f.cmdline += " preempt=full";
        }),
        ["preempt_rt"]
    );
}

#[test]
fn the_command_reads_this_machine_and_checks_a_saved_report_again_alike() {
    let dir = std::env::temp_dir().join(format!("puma-bench-doctor-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("doctor.json");
    let run = |args: &[&str]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_puma-bench"))
            .arg("doctor")
            .args(args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    let text = run(&["--steal-seconds", "0", "--rtla-seconds", "0", "--out", out.to_str().unwrap()]);
    let saved: Doctor = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(saved.checks.len(), 18);
    assert!(text.starts_with("puma-bench doctor: Linux "), "{text}");
    assert_eq!(text, saved.text(), "the text is the saved report's");
    let again: Doctor = serde_json::from_str(&run(&["--json", "--facts", out.to_str().unwrap()])).unwrap();
    assert_eq!(again, saved);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn out_of_range_windows_are_refused_naming_the_option() {
    for (flag, value) in [("--steal-seconds", "61"), ("--rtla-seconds", "601"), ("--steal-seconds", "-1")] {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_puma-bench"))
            .args(["doctor", &format!("{flag}={value}")])
            .output()
            .unwrap();
        assert!(!o.status.success());
        assert!(String::from_utf8_lossy(&o.stderr).contains(flag), "{flag} {value}");
    }
}
