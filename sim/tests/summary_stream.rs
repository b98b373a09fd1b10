//! The summary computed as the rows stream equals the one the batch code (the metrics as they
//! were before the monitor streamed, kept here as the oracle; the instability reasons' wording
//! is the library's `instability`, fed the batch figures) computes from the whole trace, on
//! every shipped scenario and on a trace whose plant failed part-way.

use afc::{CirclePhase, Lyapunov, Reading, Reference};
use kinematics::Vector3;
use record::TraceRow;
use record::metrics::*;

/// RMS, maximum and maximum from `steady_from` on, of `(time, value)` pairs.
pub fn stats(values: impl Iterator<Item = (f64, f64)> + Clone, steady_from: f64) -> ErrorStats {
    let (mut sum, mut n, mut max, mut steady) = (0.0, 0usize, 0.0f64, 0.0f64);
    for (t, v) in values {
        sum += v * v;
        n += 1;
        max = max.max(v);
        if t >= steady_from {
            steady = steady.max(v);
        }
    }
    ErrorStats { rms: (sum / n.max(1) as f64).sqrt(), max, steady_max: steady }
}

fn per_joint(trace: &[TraceRow], steady_from: f64, f: impl Fn(&TraceRow) -> Vector3) -> JointErrorStats {
    let s: [ErrorStats; 3] =
        std::array::from_fn(|j| stats(trace.iter().map(|r| (r.t, f(r)[j].abs())), steady_from));
    JointErrorStats { rms: s.map(|x| x.rms), max: s.map(|x| x.max), steady_max: s.map(|x| x.steady_max) }
}

fn max_abs(trace: &[TraceRow], f: impl Fn(&TraceRow) -> Vector3) -> MaxAbs {
    let mut m = [0.0f64; 3];
    for r in trace {
        for (j, v) in f(r).iter().enumerate() {
            m[j] = m[j].max(v.abs());
        }
    }
    MaxAbs { max_abs: m }
}

/// Computes the summary of a finished run.
pub fn summarise(
    scenario: &sim::Scenario,
    trace: &[TraceRow],
    theta_final: [[f64; 9]; 3],
    failure: Option<&str>,
    duration_s: f64,
    wall_time_s: f64,
) -> Summary {
    let cfg = &scenario.controller;
    let task_space = cfg.law.is_task_space();
    let simulated_s = trace.last().map_or(0.0, |r| r.t + cfg.period_s);
    let steady_from = simulated_s - STEADY_WINDOW_S;
    let task = task_space.then(|| stats(trace.iter().map(|r| (r.t, r.task_error().norm())), steady_from));
    let task_model = (task_space && cfg.reading == Reading::Model)
        .then(|| stats(trace.iter().map(|r| (r.t, r.task_error_model().norm())), steady_from));
    let joint = per_joint(trace, steady_from, TraceRow::joint_error);
    let voltage = [scenario.plant.actuation == plant::EffortKind::Voltage; 3];
    let voltage_v = max_abs(trace, |r| Vector3::from_fn(|j, _| if voltage[j] { r.applied[j] } else { 0.0 }));
    let n = trace.len().max(1) as f64;
    let saturation_fraction =
        std::array::from_fn(|j| trace.iter().filter(|r| r.saturated[j]).count() as f64 / n);
    let steady: Vec<&TraceRow> = trace.iter().filter(|r| r.t >= steady_from).collect();

    let steady_error = task.map_or(joint.steady_max.iter().copied().fold(0.0, f64::max), |t| t.steady_max);
    // The reasons' wording is the library's; what goes into them is computed here, in batch.
    let steady_saturation = std::array::from_fn(|j| {
        steady.iter().filter(|r| r.saturated[j]).count() as f64 / steady.len().max(1) as f64
    });
    let reasons =
        instability(failure, simulated_s, steady_error, task_space, steady_saturation, &theta_final);
    let stable = reasons.is_empty();
    // The configuration was checked at load: the solve cannot fail here.
    let p_n = Lyapunov::solve(cfg.k1, cfg.k2, cfg.q).map_or([f64::NAN; 2], |l| l.p_n());
    Summary {
        scenario: scenario.name.clone(),
        source: scenario.source.clone(),
        reading: cfg.reading.name().into(),
        law: cfg.law.name().into(),
        phase: match scenario.reference {
            Reference::Circle { phase: CirclePhase::Paper, .. } => Some("paper".into()),
            Reference::Circle { phase: CirclePhase::Smoothed, .. } => Some("smoothed".into()),
            Reference::JointCosine { .. } => None,
        },
        overrides: scenario.overrides.clone(),
        duration_s,
        simulated_s,
        stable,
        stability: Stability { stable, reasons },
        task_error_m: task,
        task_error_model_m: task_model,
        joint_error_rad: joint,
        voltage_v,
        command: max_abs(trace, |r| r.command),
        torque_nm: max_abs(trace, |r| r.torque),
        saturation_fraction,
        theta_final,
        gamma: cfg.gamma,
        q: cfg.q,
        gamma_q: cfg.q.map(|row| row.map(|x| x * cfg.gamma)),
        p_n,
        dh_factors: cfg.dh_factors,
        wall_time_s,
        realtime_factor: simulated_s / wall_time_s.max(1e-9),
        plant_error: failure.map(str::to_owned),
        estimation: (cfg.estimator.kind != afc::EstimatorKind::Off && !trace.is_empty()).then(|| {
            let fit = |r: &TraceRow| {
                let model = kinematics::ArmGeometry::PUMA560
                    .scaled(kinematics::LengthFactors::from_array(r.factors))
                    .unwrap();
                (model.forward(&r.q).unwrap() - r.x_true).norm()
            };
            // From when on a condition held to the end: just after its last failure.
            let held = |ok: &dyn Fn(&TraceRow) -> bool| match trace.iter().rposition(|r| !ok(r)) {
                None => Some(0.0),
                Some(i) if i + 1 < trace.len() => Some(trace[i].t + cfg.period_s),
                Some(_) => None,
            };
            let last = trace.last().unwrap();
            record::metrics::Estimation {
                kind: cfg.estimator.kind.name().into(),
                factors_final: last.factors,
                factors_within_1pct_s: held(&|r| r.factors.iter().all(|f| (f - 1.0).abs() < 0.01)),
                fit_within_0p1mm_s: held(&|r| fit(r) < 1e-4),
                fit_error_final_m: fit(last),
            }
        }),
        pick_up: {
            let (kg, at) = (scenario.plant.payload_kg, scenario.plant.payload_at_s);
            let after: Vec<f64> = trace.iter().filter(|r| r.t >= at).map(|r| r.task_error().norm()).collect();
            let times: Vec<f64> = trace.iter().filter(|r| r.t >= at).map(|r| r.t).collect();
            (kg > 0.0 && task_space && !after.is_empty()).then(|| PickUpError {
                payload_kg: kg,
                at_s: at,
                peak_error_m: after.iter().fold(0.0, |m: f64, e| m.max(*e)),
                recovered_after_s: match after.iter().rposition(|e| e.is_nan() || *e >= 1e-4) {
                    None => Some(0.0),
                    Some(i) if i + 1 < after.len() => Some(times[i] + cfg.period_s - at),
                    Some(_) => None,
                },
            })
        },
        // The runs compared here schedule no live change.
        parameter_changes: Vec::new(),
    }
}

fn check(name: &str, overrides: &[&str], duration_s: f64) {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let scenario = sim::Scenario::load(name, &overrides).unwrap();
    let result = sim::run(&scenario, Some(duration_s), |_| {}).unwrap();
    let s = &result.summary;
    let failure = s.plant_error.as_deref();
    let batch = summarise(&scenario, &result.trace, s.theta_final, failure, s.duration_s, s.wall_time_s);
    assert_eq!(&batch, s, "scenario {name} {overrides:?}");
}

#[test]
fn streaming_summary_equals_the_batch_one_on_every_scenario() {
    for name in ["A", "B", "C", "D", "D-torque", "E"] {
        check(name, &[], 3.0);
    }
    check("D", &["controller.reading=model"], 3.0);
    // With the kinematic estimator: what it learned, and from when.
    check("D", &["controller.estimator.kind=rls"], 3.0);
    check("E", &["controller.estimator.kind=rls"], 3.0);
    // A payload picked up mid-run: the error it caused, and when it was back under 0.1 mm.
    check("D", &["plant.payload_kg=2.5", "plant.payload_at_s=1.5"], 3.0);
    check(
        "D",
        &[
            "controller.estimator.kind=rls",
            "plant.payload_kg=2",
            "plant.payload_at_s=1.5",
            "plant.friction_scale=1.3",
        ],
        3.0,
    );
}

#[test]
fn streaming_summary_equals_the_batch_one_when_the_run_is_shorter_than_the_window() {
    check("D", &[], 0.5);
}

#[test]
fn streaming_summary_equals_the_batch_one_on_an_unstable_run() {
    // Gains far too high: the drives saturate and the verdict lists the reasons.
    check("D", &["controller.gamma=1e6"], 3.0);
}
