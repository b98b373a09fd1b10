//! `Controller::step`, `Controller::change` and `Link::cycle` never touch the heap, for every
//! law and both readings, the kinematic estimator on and off, bad inputs and live changes (taken
//! and refused) included: counted by a global allocator over 30 000 steps.

use afc::link::{Link, LinkSettings, PlantSample, Timing};
use afc::{Change, Config, Controller, Input, Law, Reading, Reference};
use kinematics::{ArmGeometry, IkBranch, Vector3};
use realtime::alloc_counter::{CountingAllocator, allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn step_and_link_cycle_do_not_allocate() {
    let circle = Reference::Circle {
        center_m: [0.0, 0.0, 0.4013],
        radius_m: 0.203,
        rate_rad_s: std::f64::consts::PI,
        phase: afc::CirclePhase::Smoothed,
        smoothing_tau_s: 1.0,
    };
    let options = |c: Config| c.with_options(Some(40.0), 0.1, 1e-6);
    let mut controllers =
        vec![(Controller::new(options(Config::paper_a())).unwrap(), Reference::paper_joint())];
    for law in [Law::InverseJacobian, Law::Improved] {
        for reading in [Reading::Sensor, Reading::Model] {
            let config = options(Config::paper_d().with_law(law).with_reading(reading));
            controllers.push((Controller::new(config).unwrap(), circle));
        }
    }
    let estimating = options(Config::paper_d()).with_estimator(afc::EstimatorConfig::RLS);
    controllers.push((Controller::new(estimating).unwrap(), circle));
    let mut link = Link::new(LinkSettings { period_ns: 1_000_000, lost_after_ns: 3_000_000 });
    let mut linked = Controller::new(Config::paper_d()).unwrap();
    let q0 = ArmGeometry::PUMA560.inverse(&circle.at(0.0).pos, IkBranch::default()).unwrap();
    let before = allocations();
    let mut checksum = 0.0;
    for k in 0..5000u64 {
        let t = k as f64 * 1e-3;
        let q = q0 + Vector3::new(0.01 * t.sin(), 0.02 * t.cos(), -0.01);
        let x = ArmGeometry::PUMA560.forward(&q).unwrap();
        for (c, reference) in controllers.iter_mut() {
            let input = Input {
                dt_s: 1e-3,
                reference: reference.at(t),
                q,
                qd: Vector3::new(0.1, 0.0, -0.1),
                x,
                xd: Vector3::zeros(),
                hold_adaptation: [k % 7 == 0, false, k % 5 == 0],
            };
            checksum += c.step(&input).effort.sum();
            if k % 100 == 0 {
                c.step(&Input { q: Vector3::repeat(f64::NAN), ..input });
                c.step(&Input { dt_s: 0.0, ..input });
                // A live change between steps, and a refused one (Q not positive definite).
                let gamma = if k % 200 == 0 { 30.0 } else { 20.0 };
                let _ = c.change(&Change {
                    gamma: Some(gamma),
                    adapt: Some([true, k % 300 != 0, true]),
                    ..Change::default()
                });
                let _ = c.change(&Change { q: Some([[1.0, 2.0], [2.0, 1.0]]), ..Change::default() });
            }
        }
        // The link: a fresh sample most cycles, none every 10th, a bad one every 13th.
        let mut s = PlantSample {
            seq: k,
            tick_epoch_ns: 1,
            period_ns: 1_000_000,
            time_s: t,
            q: q.into(),
            x: x.into(),
            ..Default::default()
        };
        if k % 13 == 0 {
            s.q[0] = f64::NAN;
        }
        if !k.is_multiple_of(10) {
            link.offer(&s);
        }
        let deadline_ns = 1 + k * 1_000_000;
        let cycle =
            link.cycle(&mut linked, &circle, Timing { deadline_ns, wake_ns: deadline_ns, skipped: 0 });
        link.published(deadline_ns, deadline_ns + 1000);
        checksum += cycle.effort[0];
    }
    let after = allocations();
    assert!(checksum.is_finite());
    assert!(link.counters().rejected_states > 300 && linked.cycles() > 4000);
    assert_eq!(after - before, 0, "{} allocations in 25 000 steps and 5000 link cycles", after - before);
}
