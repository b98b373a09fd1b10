//! The emulator's tick never touches the heap: a counting global allocator around thousands of
//! real ticks (voltage and torque drives, disturbances, end stops, the brake), under every
//! integrator (the split schemes' refined segments among them: the start from rest), after
//! one tick of warm-up.

use kinematics::Vector3;
use plant::{Disturbance, DisturbanceKind, Integrator, Plant, PlantConfig};
use realtime::alloc_counter::{CountingAllocator, allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn ticks_do_not_allocate() {
    let q0 = Vector3::new(0.0, -0.6, -0.5);
    let mut voltage = PlantConfig::puma560_voltage(q0);
    let pulse = Disturbance {
        kind: DisturbanceKind::MeasuredPosition,
        amplitude: [0.05, 0.0, 0.05],
        start_s: 0.5,
        end_s: 1.0,
    };
    voltage.add_disturbance(pulse).unwrap();
    voltage
        .add_disturbance(Disturbance { kind: DisturbanceKind::JointTorque, amplitude: [5.0; 3], ..pulse })
        .unwrap();
    let torque = PlantConfig::puma560_torque(q0);
    let mut plants: Vec<Plant> = [Integrator::Tsit5, Integrator::Rk4Dp5, Integrator::Rk4Rk6, Integrator::Rk4]
        .into_iter()
        .flat_map(|integrator| {
            [&voltage, &torque].map(|c| Plant::new(PlantConfig { integrator, ..c.clone() }).unwrap())
        })
        .collect();
    for plant in &mut plants {
        plant.tick(&Vector3::zeros()).unwrap();
    }
    let before = allocations();
    let mut checksum = 0.0;
    for k in 0..3000 {
        for plant in &mut plants {
            if k == 1500 {
                plant.set_brake([true, false, true]);
            }
            // Large commands hit saturation; gravity drives joint 2 onto its end stop.
            let effort = Vector3::new((k as f64 * 0.01).sin() * 60.0, 0.0, 3.0);
            checksum += plant.tick(&effort).unwrap().q.sum();
            let _ = plant.tick(&Vector3::new(f64::NAN, 0.0, 0.0));
        }
    }
    let after = allocations();
    assert!(checksum.is_finite());
    assert_eq!(after - before, 0, "{} allocations in 48 000 ticks", after - before);
}
