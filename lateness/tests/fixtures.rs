//! Each cause on traces recorded on the project machine (a 2-vCPU KVM guest, Linux 6.18
//! `preempt=none`) by `puma-bench why --keep-traces`: a 1 kHz SCHED_FIFO 81 loop on CPU 1, with
//! a SCHED_FIFO 90 hog (`--hog 3`), loopback TCP (`--loopback`), its own page faults
//! (`--page-faults 1`), a build beside it, or nothing (the local timer's handler). One
//! fixture, the device interrupt, is constructed (its second line says from what): no interrupt
//! long enough to make a cycle late came while recording.

use lateness::{Attribution, Cause, classify, fixture};

fn classified(name: &str) -> Attribution {
    let path = format!("{}/tests/data/{name}.trace", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let (late, events) = fixture(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
    classify(&late, &events)
}

fn share(a: &Attribution, cause: &Cause) -> f64 {
    a.evidence.iter().filter(|s| s.what == *cause).map(|s| s.us).sum()
}

#[test]
fn a_real_time_task_above_the_loop_is_named_with_its_pid_and_priority() {
    let a = classified("preempted-by-a-fifo-hog");
    // SCHED_FIFO 90 is kernel priority 99 - 90 = 9; it ran 3 ms.
    let hog =
        Cause::Preempted { comm: "puma-why-inject".into(), pid: 31695, prio: Some(9), below_the_loop: false };
    assert_eq!(a.cause, hog);
    assert!(share(&a, &hog) > 0.95 * a.late_us, "{a:?}");
}

#[test]
fn a_task_below_the_loop_that_kept_the_cpu_in_the_kernel_is_flagged() {
    // The timer fired 5 us after the loop was due and woke it; rustc, a normal task, kept the
    // CPU for 365 us more: a kernel without full preemption.
    let a = classified("preempted-below-the-loop");
    let rustc = Cause::Preempted { comm: "rustc".into(), pid: 31051, prio: Some(120), below_the_loop: true };
    assert_eq!(a.cause, rustc);
    assert!((a.late_us - 379.119).abs() < 1e-3);
    assert!(share(&a, &rustc) > 360.0, "{a:?}");
}

#[test]
fn a_timer_that_fires_a_millisecond_late_on_a_busy_cpu_is_the_vcpu_not_running() {
    // lto ran in user space; no event at all for 2.2 ms, then the timer's interrupt.
    let a = classified("vcpu-not-running");
    assert_eq!(a.cause, Cause::VcpuNotRunning);
    assert!(share(&a, &Cause::VcpuNotRunning) > 1200.0, "{a:?}");
}

#[test]
fn a_softirq_that_takes_no_timer_interrupt_for_6_ms_is_the_vcpu_not_running_too() {
    // The HRTIMER softirq runs with interrupts on: the loop's timer would have interrupted it.
    let a = classified("vcpu-not-running-in-a-softirq");
    assert_eq!(a.cause, Cause::VcpuNotRunning, "{a:?}");
}

#[test]
fn softirqs_that_hold_the_cpu_are_named() {
    let a = classified("softirq");
    assert_eq!(a.cause, Cause::Softirq { action: "HRTIMER".into() });
    assert!(
        share(&a, &Cause::Softirq { action: "NET_RX".into() }) > 0.0,
        "the loopback's NET_RX is in the evidence"
    );
}

#[test]
fn a_device_interrupt_handler_is_named() {
    let a = classified("irq-constructed");
    assert_eq!(a.cause, Cause::Irq { irq: 36, name: "virtio1-req.0".into() });
}

#[test]
fn a_late_cycle_with_no_events_before_it_is_not_recorded_not_guessed() {
    let a = classified("not-recorded");
    assert_eq!((a.cause, a.events, a.evidence.len()), (Cause::NotRecorded, 0, 0));
}

#[test]
fn a_piece_under_a_third_of_the_lateness_leaves_the_cycle_unexplained() {
    // Four interrupts of 75 us each over a 300 us late wake-up: none holds a third.
    let mut text = String::from("# late cpu=1 pid=7 due_ns=100000000000 woke_ns=100000300000\n");
    text += "  idle-0 [001] d.... 99.999000: sched_switch: prev_comm=loop prev_pid=7 prev_prio=18 prev_state=S ==> next_comm=swapper/1 next_pid=0 next_prio=120\n";
    for (k, irq) in [10, 11, 12, 13].into_iter().enumerate() {
        let from = 100_000_000 + 75 * k;
        text += &format!(
            "  x-0 [001] d.h.. {}.{:06}: irq_handler_entry: irq={irq} name=dev{irq}\n",
            from / 1_000_000,
            from % 1_000_000
        );
        text += &format!(
            "  x-0 [001] d.h.. {}.{:06}: irq_handler_exit: irq={irq} ret=handled\n",
            (from + 75) / 1_000_000,
            (from + 75) % 1_000_000
        );
    }
    let (late, events) = fixture(&text).unwrap();
    let a = classify(&late, &events);
    assert_eq!(a.cause, Cause::Unexplained, "{a:?}");
    assert_eq!(a.evidence.len(), 4);
    assert!(a.evidence.iter().all(|s| (s.us - 75.0).abs() < 1e-9), "{a:?}");
}

#[test]
fn a_loop_stopped_by_a_signal_is_stopped_and_names_who_continued_it() {
    // `kill -STOP` on the loop's process, `kill -CONT` 5 ms later from a shell (bash, pid 7337):
    // the loop switched out in state T and no timer woke it until the shell did.
    let a = classified("stopped-by-sigstop");
    let stopped = Cause::Stopped { by: Some(lateness::Task { comm: "bash".into(), pid: 7337 }) };
    assert_eq!(a.cause, stopped);
    assert!(share(&a, &stopped) > 0.95 * a.late_us, "{a:?}");
}

#[test]
fn a_loop_stopped_just_after_it_was_due_is_stopped_too() {
    // The trio's plant (puma-plant, SCHED_FIFO 80 on CPU 0) took SIGSTOP 17 us after its tick was
    // due, on its way to the tick; SIGCONT 5 ms later came through the idle CPU's interrupt.
    let a = classified("stopped-just-after-it-was-due");
    assert_eq!(a.cause.kind(), "stopped", "{a:?}");
    assert!(a.evidence[0].us > 0.95 * a.late_us, "{a:?}");
}

#[test]
fn a_timer_interrupt_that_held_the_cpu_is_named_as_its_vector() {
    // puma-bench why --duration 60, idle: the local timer's handler ran 74 us of the 100.
    let a = classified("vector-local-timer");
    assert_eq!(a.cause, Cause::Vector { name: "local_timer".into() });
    assert!(share(&a, &a.cause) / a.late_us > 0.5, "{a:?}");
}

#[test]
fn a_loop_held_past_its_deadline_by_its_own_page_faults_names_them() {
    // puma-bench why --page-faults 1: the loop touched 1 MB new to it after a wake-up.
    let a = classified("page-faults");
    assert_eq!(a.cause, Cause::PageFaults { count: 53 });
    assert_eq!(a.page_faults, 53);
}

#[test]
fn a_kept_trace_reads_back_as_it_was_written() {
    let late = lateness::Late { cpu: 1, pid: 7488, due_ns: 502_175_520_191, woke_ns: 502_182_002_972 };
    let line = "          <idle>-0       [001] dNh4.   502.170536: sched_wakeup: comm=puma-why-loop pid=7488 prio=18 target_cpu=001";
    let (back, events) = fixture(&lateness::fixture_text(&late, &[line])).unwrap();
    assert_eq!(back, late);
    assert_eq!(events.len(), 1);
}
