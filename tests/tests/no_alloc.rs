//! The real loop bodies do not allocate: plant tick (physics, e-stop and command drain, the
//! drive link, state loan and send, the state_ready notification) and controller cycle (the
//! wait for the state on its notification, state drain, scheduled live changes, step, command
//! and telemetry send), over iceoryx2 0.9.3, for thousands of cycles after warm-up, counted by a
//! global allocator on the loop's thread; e-stops are engaged and released by another process's
//! worth of ports on another thread meanwhile.

use afc::Controller;
use controller::{Node, NodeSettings, WakeOn};
use emulator::{Emulator, EmulatorSettings};
use plant::PlantConfig;
use realtime::alloc_counter::{CountingAllocator, allocations};
use std::sync::atomic::{AtomicU32, Ordering};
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
        // Live changes inside the counted ticks (from about 0.4 s to 5.4 s).
        events: (0..20)
            .map(|k| scenario::ScheduledChange {
                at_s: 0.5 + k as f64 * 0.2,
                change: afc::Change { gamma: Some(20.0 + k as f64), ..Default::default() },
            })
            .collect(),
    };
    let mut runner = Node::new(&controller_channels, controller, scenario.reference, node_settings).unwrap();
    emulator.set_epoch(realtime::monotonic_ns());
    // The e-stop thread acts when the loop asks it to, at a chosen tick, and the loop goes on
    // once the plant's e-stop thread has received the request (it waits for the next latch):
    // where in the count each engagement falls is fixed, whatever the clock does. (Going on
    // once it was sent let CI's loaded machine latch an engagement 5 ticks late.)
    let asked = std::sync::Arc::new(AtomicU32::new(0));
    let done = std::sync::Arc::new(AtomicU32::new(0));
    let ask = |action: u32| {
        asked.store(action, Ordering::Release);
        while done.load(Ordering::Acquire) != action {
            std::thread::yield_now();
        }
    };
    let step =
        |n: usize, emulator: &mut Emulator, runner: &mut Node, estop_at: (usize, usize), round: u32| {
            for k in 0..n {
                if k == estop_at.0 || k == estop_at.1 {
                    ask(2 * round + if k == estop_at.0 { 1 } else { 2 });
                    let asked_at = std::time::Instant::now();
                    while !emulator.estop_waiting() {
                        assert!(
                            asked_at.elapsed().as_secs() < 10,
                            "the plant never received e-stop request at tick {k}"
                        );
                        std::thread::yield_now();
                    }
                }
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
    // for 200 ticks, the first pair before the count (so the e-stop thread's connection to this
    // sender is made), the second within it. Odd requests engage, even ones release.
    let ns_sender = ns.clone();
    let (asked_by_loop, done_for_loop) = (asked.clone(), done.clone());
    let sender = std::thread::spawn(move || {
        let mut s = wire::estop::Sender::open(&ns_sender, wire::EstopSource::Other).unwrap();
        for request in 1..=4 {
            while asked_by_loop.load(Ordering::Acquire) != request {
                std::thread::yield_now();
            }
            let action =
                if request % 2 == 1 { wire::EstopAction::Engage } else { wire::EstopAction::Release };
            s.send(action).unwrap();
            done_for_loop.store(request, Ordering::Release);
        }
    });
    step(600, &mut emulator, &mut runner, (100, 300), 0);
    let engaged_before = emulator.report().estop_engagements;
    let before = allocations();
    step(5000, &mut emulator, &mut runner, (1000, 1200), 1);
    let after = allocations();
    sender.join().unwrap();
    let r = emulator.report();
    assert_eq!((engaged_before, r.estop_engagements, r.estop_releases), (1, 2, 2), "{r:?}");
    assert_eq!(r.estop_ticks, 400, "engaged for 200 ticks before the count and 200 within it");
    assert_eq!(after - before, 0, "{} allocations in 5000 plant ticks and controller cycles", after - before);
    assert!(runner.report().link.cycles >= 5400 && emulator.report().ticks >= 5400);
    assert_eq!(runner.report().link.stale_state_cycles, 0, "every cycle had a fresh state");
    assert_eq!(runner.controller().config().gamma, 39.0, "the last scheduled change was made");
    let kept = emulator::checkpoint::CheckpointFile::read(&checkpoint).unwrap().expect("a checkpoint");
    assert!(kept.ticks >= 5400, "the checkpoint followed the ticks: {}", kept.ticks);
    let _ = std::fs::remove_file(&checkpoint);
}
