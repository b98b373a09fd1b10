//! Simulator speed: simulated seconds per wall second of `puma-sim run D` (one core), under
//! each integrator: the default `tsit5`, `rk4_dp5` (the default before it), `rk4_rk6`, and
//! `rk4` at 4 sub-steps (every earlier result's); and the plant's tick alone, replaying the
//! commands of that run of D (the mean over its 10 000 ticks: the faster schemes split or
//! refine the ticks where a joint crosses the Coulomb smoothing, so a tick's cost depends on
//! the motion, and D's is the one that counts).
//!
//! Then where the default's simulated millisecond goes: each part of a period replayed alone
//! on that run's inputs (the plant's tick, the controller's step, the reference with its
//! inverse kinematics for the joint error, the metrics), beside `run` itself.
//!
//! Run: `cargo bench -p sim --bench speed`

use afc::{Controller, Input, SampleClock};
use kinematics::{ArmGeometry, Vector3};
use plant::Plant;
use record::Summariser;
use sim::{Scenario, run};
use std::time::Instant;

/// The best of `rounds` timings of each of `fs`, per item (us; `fs[i]` does `fs[i].0` items),
/// taken round by round, every function once a round, after one untimed round: this machine's
/// speed drifts within seconds, and the first runs in a process are slower, so timing one
/// function's rounds after another's favoured whichever came later (a scheme timed first
/// lost 14 to 31 % in 4 of 8 repetitions, and in 3 of 10 after one warm-up run, 2026-12-15).
fn best_us(rounds: usize, fs: &mut [(usize, &mut dyn FnMut())]) -> Vec<f64> {
    let mut best = vec![f64::MAX; fs.len()];
    for round in 0..=rounds {
        for ((_, f), best) in fs.iter_mut().zip(&mut best) {
            let started = Instant::now();
            f();
            if round > 0 {
                *best = best.min(started.elapsed().as_secs_f64());
            }
        }
    }
    best.iter().zip(fs.iter()).map(|(b, (items, _))| b / *items as f64 * 1e6).collect()
}

/// A run of D for `duration` under `scenario`, and the plant alone replaying its commands.
struct Scheme {
    label: &'static str,
    scenario: Scenario,
    commands: Vec<Vector3>,
    fresh: Plant,
}

fn main() {
    // `cargo test --benches` runs this too; one short round then.
    let quick = std::env::args().any(|a| a == "--test");
    let (duration, rounds): (f64, usize) = if quick { (0.5, 1) } else { (10.0, 5) };
    let periods = (duration * 1000.0).round() as usize;
    let schemes: Vec<Scheme> = [
        ("tsit5 (the default)", "tsit5"),
        ("rk4_dp5", "rk4_dp5"),
        ("rk4_rk6", "rk4_rk6"),
        ("rk4, 4 sub-steps", "rk4"),
    ]
    .into_iter()
    .map(|(label, integrator)| {
        let overrides = vec![format!("plant.integrator=\"{integrator}\"")];
        let scenario = Scenario::load("D", &overrides).expect("scenario D loads");
        let trace = run(&scenario, Some(duration), |_| {}).expect("run").trace;
        let fresh = Plant::new(scenario.plant.clone()).expect("plant");
        Scheme { label, commands: trace.iter().map(|r| r.command).collect(), scenario, fresh }
    })
    .collect();
    let mut runs: Vec<_> = schemes
        .iter()
        .map(|s| {
            move || {
                std::hint::black_box(run(&s.scenario, Some(duration), |_| {}).expect("run").summary.stable);
            }
        })
        .collect();
    let mut ticks: Vec<_> = schemes
        .iter()
        .map(|s| {
            move || {
                let mut plant = s.fresh.clone();
                for u in &s.commands {
                    std::hint::black_box(plant.tick(u).expect("tick"));
                }
            }
        })
        .collect();
    let mut timed: Vec<(usize, &mut dyn FnMut())> = Vec::new();
    for (run, (tick, s)) in runs.iter_mut().zip(ticks.iter_mut().zip(&schemes)) {
        timed.push((periods, run));
        timed.push((s.commands.len(), tick));
    }
    let us = best_us(rounds, &mut timed);
    for (s, us) in schemes.iter().zip(us.chunks(2)) {
        let (label, period_us, tick_us) = (s.label, us[0], us[1]);
        println!(
            "puma-sim run D, {label}: {duration} s simulated in {:.3} s wall (best of {rounds}): {:.0}x real time, {period_us:.2} us per period",
            period_us * periods as f64 * 1e-6,
            1000.0 / period_us,
        );
        println!(
            "plant tick on D's commands, {label}: {tick_us:.3} us (mean of {} ticks, best of {rounds})",
            s.commands.len()
        );
    }
    parts(quick);
}

/// The parts of the default's period, each alone on the inputs of a run of D.
fn parts(quick: bool) {
    let (duration, rounds) = if quick { (0.5, 1) } else { (10.0, 5) };
    let scenario = Scenario::load("D", &[]).expect("scenario D loads");
    let trace = run(&scenario, Some(duration), |_| {}).expect("run").trace;
    let n = trace.len();
    // The controller's inputs of that run, as the simulator makes them.
    let mut inputs = Vec::with_capacity(n);
    let mut plant = Plant::new(scenario.plant.clone()).expect("plant");
    let mut controller = Controller::new(scenario.controller).expect("controller");
    let (mut sample, mut clock) = (plant.sample(), SampleClock::new());
    for _ in 0..n {
        let input = Input {
            dt_s: clock.dt(sample.time_s, scenario.controller.period_s),
            reference: scenario.reference.at(sample.time_s),
            q: sample.q_measured,
            qd: sample.qd,
            x: sample.x_measured,
            xd: sample.xd,
            hold_adaptation: sample.braked,
        };
        sample = plant.tick(&controller.step(&input).effort).expect("tick");
        inputs.push(input);
    }
    let fresh = Plant::new(scenario.plant.clone()).expect("plant");
    let mut whole = || {
        std::hint::black_box(run(&scenario, Some(duration), |_| {}).expect("run").summary.stable);
    };
    let mut tick = || {
        let mut plant = fresh.clone();
        for r in &trace {
            std::hint::black_box(plant.tick(&r.command).expect("tick"));
        }
    };
    let mut step = || {
        let mut controller = Controller::new(scenario.controller).expect("controller");
        for input in &inputs {
            std::hint::black_box(controller.step(input));
        }
    };
    let mut reference = || {
        for r in &trace {
            let point = scenario.reference.at(std::hint::black_box(r.t));
            let q_ref = ArmGeometry::PUMA560.inverse(&point.pos, scenario.branch);
            std::hint::black_box(q_ref.unwrap_or(Vector3::repeat(f64::NAN)));
        }
    };
    let mut metrics = || {
        let mut summariser = Summariser::new(&scenario);
        for r in &trace {
            summariser.push(std::hint::black_box(r));
        }
        std::hint::black_box(summariser.rows());
    };
    let us = best_us(
        rounds,
        &mut [(n, &mut whole), (n, &mut tick), (n, &mut step), (n, &mut reference), (n, &mut metrics)],
    );
    let [whole, tick, step, reference, metrics]: [f64; 5] = us.try_into().expect("five timings");
    let rest = whole - tick - step - reference - metrics;
    println!(
        "a period of D (tsit5), us: run {whole:.3} = plant tick {tick:.3} + controller step {step:.3} + reference and its inverse kinematics {reference:.3} + metrics {metrics:.3} + the rest (trace row, loop) {rest:.3}"
    );
}
