//! Simulator speed: simulated seconds per wall second of `puma-sim run D` (one core), under
//! each integrator: the default `rk4_dp5`, `rk4_rk6`, and `rk4` at 4 sub-steps (every earlier
//! result's); and the plant's tick alone, replaying the commands of that run of D (the mean
//! over its 10 000 ticks: the split schemes refine the few ticks where a joint starts from
//! rest, so a tick's cost depends on the motion, and D's is the one that counts).
//!
//! Run: `cargo bench -p sim --bench speed`

use plant::Plant;
use sim::{Scenario, run};
use std::time::Instant;

fn main() {
    // `cargo test --benches` runs this too; one short round then.
    let quick = std::env::args().any(|a| a == "--test");
    let duration = if quick { 0.5 } else { 10.0 };
    for (label, integrator) in
        [("rk4_dp5 (the default)", "rk4_dp5"), ("rk4_rk6", "rk4_rk6"), ("rk4, 4 sub-steps", "rk4")]
    {
        let overrides = vec![format!("plant.integrator=\"{integrator}\"")];
        let scenario = Scenario::load("D", &overrides).expect("scenario D loads");
        let rounds = if quick { 1 } else { 5 };
        let mut best = f64::MAX;
        for _ in 0..rounds {
            let started = Instant::now();
            let result = run(&scenario, Some(duration), |_| {}).expect("run");
            best = best.min(started.elapsed().as_secs_f64());
            std::hint::black_box(result.summary.stable);
        }
        println!(
            "puma-sim run D, {label}: {duration} s simulated in {:.3} s wall (best of {rounds}): {:.0}x real time, {:.2} us per period",
            best,
            duration / best,
            best / (duration * 1000.0) * 1e6
        );
        let commands: Vec<_> =
            run(&scenario, Some(duration), |_| {}).expect("run").trace.iter().map(|r| r.command).collect();
        let mut best = f64::MAX;
        for _ in 0..rounds {
            let mut plant = Plant::new(scenario.plant.clone()).expect("plant");
            let started = Instant::now();
            for u in &commands {
                std::hint::black_box(plant.tick(u).expect("tick"));
            }
            best = best.min(started.elapsed().as_secs_f64());
        }
        println!(
            "plant tick on D's commands, {label}: {:.3} us (mean of {} ticks, best of {rounds})",
            best / commands.len() as f64 * 1e6,
            commands.len()
        );
    }
}
