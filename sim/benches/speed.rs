//! Simulator speed: simulated seconds per wall second of `puma-sim run D` (one core), with the
//! scenario's 4 RK4 sub-steps per tick and with 1 for comparison.
//!
//! Run: `cargo bench -p sim --bench speed`

use sim::{Scenario, run};
use std::time::Instant;

fn main() {
    // `cargo test --benches` runs this too; one short round then.
    let quick = std::env::args().any(|a| a == "--test");
    let duration = if quick { 0.5 } else { 10.0 };
    for (label, overrides) in
        [("4 sub-steps (scenario D)", vec![]), ("1 sub-step", vec!["plant.substeps=1".to_string()])]
    {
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
    }
}
