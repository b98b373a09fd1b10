//! Plant model timings: inverse dynamics, mass matrix, forward dynamics by both models (the
//! generated closed form and the Newton-Euler recursion), one whole 1 ms tick (RK4 at 4
//! sub-steps = 16 forward-dynamics calls, motors, end stops) by each, and the tick under each
//! integrator with the closed form. The ticks' commands alternate every tick near rest, so
//! that the split schemes refine every segment (a joint crossing the Coulomb smoothing fast):
//! their worst case. Their cost on a scenario's motion is in `cargo bench -p sim --bench speed`.
//!
//! Run: `cargo bench -p plant --bench dynamics`

use criterion::{Criterion, criterion_group, criterion_main};
use kinematics::Vector3;
use plant::dynamics::Method;
use plant::{Dynamics, Integrator, Plant, PlantConfig};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let dynamics = Dynamics::puma560();
    let q = Vector3::new(0.3, 1.1, -2.0);
    let qd = Vector3::new(0.5, -0.4, 0.9);
    let qdd = Vector3::new(1.0, 2.0, -1.5);
    let tau = Vector3::new(5.0, 40.0, 3.0);

    c.bench_function("inverse_dynamics_rne_rigid", |b| {
        b.iter(|| dynamics.inverse_rigid(black_box(&q), black_box(&qd), black_box(&qdd)))
    });
    c.bench_function("inverse_dynamics_full", |b| {
        b.iter(|| dynamics.inverse(black_box(&q), black_box(&qd), black_box(&qdd)))
    });
    c.bench_function("mass_matrix", |b| b.iter(|| dynamics.mass_matrix(black_box(&q))));
    c.bench_function("closed_form_terms", |b| {
        b.iter(|| dynamics.closed_form_unchecked(black_box(&q), black_box(&qd)))
    });
    c.bench_function("friction_torque", |b| b.iter(|| dynamics.friction().torque(black_box(&qd))));
    for (name, method) in [("closed_form", Method::ClosedForm), ("rne", Method::Rne)] {
        let dynamics = dynamics.with_method(method).unwrap();
        c.bench_function(&format!("forward_dynamics_{name}"), |b| {
            b.iter(|| dynamics.forward_unchecked(black_box(&q), black_box(&qd), black_box(&tau), [false; 3]))
        });
    }
    let ticks = [
        ("4_substeps_closed_form", Method::ClosedForm, Integrator::Rk4),
        ("4_substeps_rne", Method::Rne, Integrator::Rk4),
        ("tsit5_closed_form", Method::ClosedForm, Integrator::Tsit5),
        ("rk4_dp5_closed_form", Method::ClosedForm, Integrator::Rk4Dp5),
        ("rk4_rk6_closed_form", Method::ClosedForm, Integrator::Rk4Rk6),
    ];
    for (name, method, integrator) in ticks {
        let mut config = PlantConfig::puma560_voltage(Vector3::new(0.0, 1.0, -1.0));
        config.dynamics = method;
        config.integrator = integrator;
        let mut plant = Plant::new(config).unwrap();
        c.bench_function(&format!("plant_tick_1ms_{name}"), |b| {
            b.iter(|| {
                // Small alternating voltages keep the arm near its start over millions of ticks.
                let v = if plant.ticks().is_multiple_of(2) { 1.0 } else { -1.0 };
                plant.tick(black_box(&Vector3::new(v, 20.0 * v, v)))
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
