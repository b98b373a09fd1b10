//! The real loop bodies do not allocate: plant tick (physics, command drain, state loan and
//! send) and controller cycle (state drain, step, command and telemetry send), over iceoryx2
//! 0.9.3, for thousands of cycles after warm-up, counted by a global allocator.

use controller::runner::{Runner, RunnerSettings};
use controller::{Controller, ControllerConfig};
use plant::PlantConfig;
use plant::emulator::{Emulator, EmulatorSettings};
use realtime::alloc_counter::{CountingAllocator, allocations};
use wire::payload::EffortKindWire;
use wire::{Channels, Role};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn plant_and_controller_loop_bodies_do_not_allocate() {
    let ns = system_tests::namespace("noalloc");
    let scenario = scenario::Scenario::load("D", &[]).unwrap();
    let plant_channels = Channels::open(&ns, Role::Plant).unwrap();
    let controller_channels = Channels::open(&ns, Role::Controller).unwrap();
    let monitor_channels = Channels::open(&ns, Role::Monitor).unwrap();
    let watcher = monitor_channels.state_subscriber(16).unwrap();
    let settings = EmulatorSettings {
        period_ns: 1_000_000,
        command_timeout_ns: 5_000_000_000,
        lockstep: false,
        max_ticks: None,
        lockstep_timeout_ns: 1_000_000_000,
    };
    let mut emulator =
        Emulator::new(&plant_channels, PlantConfig::from_scenario(&scenario).unwrap(), settings).unwrap();
    let controller = Controller::new(ControllerConfig::from_scenario(&scenario).unwrap()).unwrap();
    let runner_settings = RunnerSettings {
        offset_ns: 0,
        state_timeout_periods: 3,
        lockstep: false,
        max_cycles: None,
        startup_timeout_ns: 1_000_000_000,
        kind: EffortKindWire::Voltage,
        extra_load_ns: 0,
    };
    let mut runner = Runner::new(&controller_channels, controller, runner_settings).unwrap();
    emulator.set_epoch(realtime::monotonic_ns());
    let mut step = |n: usize| {
        for _ in 0..n {
            let now = realtime::monotonic_ns();
            emulator.tick(now, now).unwrap();
            let now = realtime::monotonic_ns();
            runner.cycle(now, now, 0).unwrap();
            while let Ok(Some(s)) = watcher.receive() {
                std::hint::black_box(s.seq);
            }
        }
    };
    step(200);
    let before = allocations();
    step(5000);
    let after = allocations();
    assert_eq!(after - before, 0, "{} allocations in 5000 plant ticks and controller cycles", after - before);
    assert!(runner.report().cycles >= 5200 && emulator.report().ticks >= 5200);
    assert_eq!(runner.report().stale_state_cycles, 0, "every cycle had a fresh state");
}
