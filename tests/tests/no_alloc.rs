//! The real loop bodies do not allocate: plant tick (physics, e-stop and command drain, the
//! drive link, state loan and send, the state_ready notification) and controller cycle (the
//! wait for the state on its notification, state drain, step, command and telemetry send), over
//! iceoryx2 0.9.3, for thousands of cycles after warm-up, counted by a global allocator on the
//! loop's thread; e-stops are engaged and released by another process's worth of ports on
//! another thread meanwhile.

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
    let step = |n: usize, emulator: &mut Emulator, runner: &mut Node| {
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
    // E-stops from another thread while the loop runs: engaged and released twice, each held
    // for a while, the first pair before the count (so the e-stop thread's connection to this
    // sender is made), the second within it.
    let ns_sender = ns.clone();
    let go = std::sync::Arc::new(std::sync::Barrier::new(2));
    let go_sender = go.clone();
    let sender = std::thread::spawn(move || {
        let mut s = wire::estop::Sender::open(&ns_sender, wire::EstopSource::Other).unwrap();
        for round in 0..2 {
            go_sender.wait();
            std::thread::sleep(std::time::Duration::from_millis(if round == 0 { 20 } else { 300 }));
            s.send(wire::EstopAction::Engage).unwrap();
            std::thread::sleep(std::time::Duration::from_millis(200));
            s.send(wire::EstopAction::Release).unwrap();
        }
    });
    go.wait();
    step(600, &mut emulator, &mut runner);
    let engaged_before = emulator.report().estop_engagements;
    go.wait();
    let before = allocations();
    step(5000, &mut emulator, &mut runner);
    let after = allocations();
    sender.join().unwrap();
    let r = emulator.report();
    assert_eq!((engaged_before, r.estop_engagements, r.estop_releases), (1, 2, 2), "{r:?}");
    assert!(r.estop_ticks > 100, "engaged within the count: {} ticks", r.estop_ticks);
    assert_eq!(after - before, 0, "{} allocations in 5000 plant ticks and controller cycles", after - before);
    assert!(runner.report().link.cycles >= 5400 && emulator.report().ticks >= 5400);
    assert_eq!(runner.report().link.stale_state_cycles, 0, "every cycle had a fresh state");
    let kept = emulator::checkpoint::CheckpointFile::read(&checkpoint).unwrap().expect("a checkpoint");
    assert!(kept.ticks >= 5400, "the checkpoint followed the ticks: {}", kept.ticks);
    let _ = std::fs::remove_file(&checkpoint);
}
