//! A host that embeds the controller in its own real-time loop, as an EtherCAT master's
//! cyclic task or an RTOS task would: it owns the thread and the clock, wakes at absolute
//! 1 kHz deadlines, reads the drives, steps the controller, writes the effort.
//!
//! The drives here are the PUMA 560 emulator, in-process, standing in for the robot: "read"
//! is its sample, "write" is its tick. With real drives, `dt` would be the difference of their
//! sample timestamps (EtherCAT's distributed-clock time); with the emulator it is the
//! difference of the plant's sample times.
//!
//! Run: `cargo run --release -p afc --example host_loop [-- --duration 10]`

use afc::{Config, Controller, Input, Reference};
use plant::{Plant, PlantConfig};

/// CLOCK_MONOTONIC now (ns).
fn now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid timespec to write.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until the absolute CLOCK_MONOTONIC time `deadline_ns`.
fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: `ts` is a valid timespec; EINTR just wakes us early, and the loop checks the time.
    unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
}

fn percentile(sorted: &[u64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize] as f64 / 1000.0
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let mut duration_s = 10.0;
    while let Some(a) = args.next() {
        match (a.as_str(), args.next().map(|v| v.parse::<f64>())) {
            ("--duration", Some(Ok(d))) if d > 0.0 && d <= 3600.0 => duration_s = d,
            _ => return Err(format!("usage: host_loop [--duration SECONDS (0 to 3600)], not `{a}`").into()),
        }
    }

    // Configure, off the real-time path: everything that can fail or allocate happens here.
    let scenario = scenario::Scenario::<PlantConfig>::load("D", &[])?;
    let mut drives = Plant::new(scenario.plant.clone())?;
    let mut controller = Controller::new(Config::paper_d())?;
    let reference = Reference::paper_circle();
    let period_ns = 1_000_000u64;
    let cycles = (duration_s * 1000.0).round() as usize;
    let mut wake_late_ns = Vec::with_capacity(cycles);
    let mut step_ns = Vec::with_capacity(cycles);
    let mut errors_m = Vec::with_capacity(cycles);
    let (mut misses, mut held) = (0u64, 0u64);
    eprintln!("host_loop: scenario D (afc::Config::paper_d), {duration_s} s at 1 kHz, in real time");

    // The cyclic task.
    let mut sample = drives.sample();
    let mut clock = afc::SampleClock::new();
    let epoch = now_ns() + 1_000_000;
    for k in 0..cycles as u64 {
        let deadline = epoch + k * period_ns;
        sleep_until(deadline);
        let woke = now_ns();
        wake_late_ns.push(woke.saturating_sub(deadline));
        // 1. read: the drives' sample (here, the emulator's last tick).
        let dt_s = clock.dt(sample.time_s, controller.config().period_s);
        let target = reference.at(sample.time_s);
        // 2. step: no allocation, no system call, no panic.
        let out = controller.step(&Input {
            dt_s,
            reference: target,
            q: sample.q_measured,
            qd: sample.qd,
            x: sample.x,
            xd: sample.xd,
            hold_adaptation: sample.braked,
        });
        step_ns.push(now_ns() - woke);
        held += u64::from(out.flags.held());
        errors_m.push((sample.time_s, (target.pos - sample.x).norm()));
        // 3. write: the effort to the drives (the emulator integrates one period with it).
        sample = drives.tick(&out.effort)?;
        if now_ns() > deadline + period_ns {
            misses += 1;
        }
    }

    // The run's figures.
    wake_late_ns.sort_unstable();
    step_ns.sort_unstable();
    let steady_from = cycles as f64 * 1e-3 - 2.0;
    let rms = (errors_m.iter().map(|(_, e)| e * e).sum::<f64>() / errors_m.len() as f64).sqrt();
    let max = errors_m.iter().map(|(_, e)| *e).fold(0.0, f64::max);
    let steady = errors_m.iter().filter(|(t, _)| *t >= steady_from).map(|(_, e)| *e).fold(0.0, f64::max);
    println!("cycles {cycles}, deadline misses {misses}, held outputs {held}");
    println!(
        "task error: rms {:.3} mm, max {:.3} mm, last 2 s max {:.4} mm",
        rms * 1e3,
        max * 1e3,
        steady * 1e3
    );
    println!(
        "wake-up latency (us): p50 {:.1}, p99 {:.1}, max {:.1}",
        percentile(&wake_late_ns, 0.5),
        percentile(&wake_late_ns, 0.99),
        percentile(&wake_late_ns, 1.0)
    );
    println!(
        "controller step (us): p50 {:.2}, p99 {:.2}, max {:.2}",
        percentile(&step_ns, 0.5),
        percentile(&step_ns, 0.99),
        percentile(&step_ns, 1.0)
    );
    Ok(())
}
