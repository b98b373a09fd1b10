//! The real loop bodies do not allocate: plant tick (physics, command drain, state loan and
//! send, the state_ready notification) and controller cycle (the wait for the state on its
//! notification, state drain, step, command and telemetry send), over iceoryx2 0.9.3, for
//! thousands of cycles after warm-up, counted by a global allocator.

use afc::Controller;
use controller::{Node, NodeSettings, WakeOn};
use emulator::{Emulator, EmulatorSettings};
use plant::PlantConfig;
use realtime::alloc_counter::{CountingAllocator, allocations};
use wire::payload::EffortKindWire;
use wire::{Channels, Role};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn plant_and_controller_loop_bodies_do_not_allocate() {
    let ns = system_tests::namespace("noalloc");
    // With the kinematic estimator on, the heaviest controller step there is.
    let scenario =
        scenario::Scenario::<PlantConfig>::load("D", &["controller.estimator.kind=rls".into()]).unwrap();
    let plant_channels = Channels::open(&ns, Role::Plant).unwrap();
    let controller_channels = Channels::open(&ns, Role::Controller).unwrap();
    let monitor_channels = Channels::open(&ns, Role::Monitor).unwrap();
    let watcher = monitor_channels.state_subscriber(16).unwrap();
    let settings = EmulatorSettings {
        period_ns: 1_000_000,
        command_timeout_ns: 50_000_000,
        lockstep: false,
        max_ticks: None,
        lockstep_timeout_ns: 1_000_000_000,
    };
    let mut emulator = Emulator::new(&plant_channels, scenario.plant.clone(), settings).unwrap();
    // The arm's checkpoint is written every tick, inside the counted loop.
    let checkpoint = std::env::temp_dir().join(format!("puma-noalloc-{}.checkpoint", std::process::id()));
    emulator.keep_checkpoint(emulator::checkpoint::CheckpointFile::create(&checkpoint).unwrap());
    let controller = Controller::new(scenario.controller).unwrap();
    let node_settings = NodeSettings {
        wake: WakeOn::State,
        offset_ns: 0,
        state_timeout_ns: 3_000_000,
        max_cycles: None,
        startup_timeout_ns: 1_000_000_000,
        kind: EffortKindWire::Voltage,
        extra_load_ns: 0,
    };
    let mut runner = Node::new(&controller_channels, controller, scenario.reference, node_settings).unwrap();
    emulator.set_epoch(realtime::monotonic_ns());
    let mut step = |n: usize| {
        for k in 0..n {
            let tick = realtime::monotonic_ns();
            if k % 10 == 0 {
                // No state of this tick yet: the wait polls the listener until its bound.
                assert!(!runner.wait_for_state(tick + 20_000));
            }
            emulator.tick(tick, tick).unwrap();
            // The state of the tick is published and notified: the wait returns at once.
            assert!(runner.wait_for_state(tick));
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
    assert!(runner.report().link.cycles >= 5200 && emulator.report().ticks >= 5200);
    assert_eq!(runner.report().link.stale_state_cycles, 0, "every cycle had a fresh state");
    let kept = emulator::checkpoint::CheckpointFile::read(&checkpoint).unwrap().expect("a checkpoint");
    assert!(kept.ticks >= 5200, "the checkpoint followed the ticks: {}", kept.ticks);
    let _ = std::fs::remove_file(&checkpoint);
}
