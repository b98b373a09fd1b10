//! The drive link's transitions, without a clock: acceptance, lateness, the grace window, the
//! brake, the e-stop's latch and re-arming, and the joint limits.

use plant::EffortKind;
use plant::drive::{
    ABSURD_FACTOR, CommandMode, Drive, DriveCommand, DriveFlags, DriveLink, DriveSettings, EstopRequest,
    JointLimits, LimitTrips,
};

const LIMIT: f64 = 40.0;

fn link(grace_periods: u64) -> DriveLink {
    DriveLink::new(DriveSettings {
        kind: EffortKind::Voltage,
        limits: [LIMIT; 3],
        joint_limits: None,
        grace_periods,
    })
}

fn run(seq: u64, state_seq: u64, effort: f64) -> DriveCommand {
    DriveCommand {
        seq,
        state_seq,
        state_sampled_ns: 0,
        effort: [effort; 3],
        kind: Some(EffortKind::Voltage),
        mode: Some(CommandMode::Run),
    }
}

const BRAKED: Drive = Drive { effort: [0.0; 3], brake: true };

fn running(e: f64) -> Drive {
    Drive { effort: [e; 3], brake: false }
}

/// The host's loop in lockstep terms: state `k` published, its command offered, the latch.
fn tick(l: &mut DriveLink, k: u64, effort: f64) -> Drive {
    l.offer_command(&run(k, k, effort), Some(k));
    l.latch(k + 1)
}

#[test]
fn braked_until_the_first_command_then_its_effort() {
    let mut l = link(3);
    assert_eq!(l.latch(1), BRAKED, "no command yet");
    assert_eq!(l.take_flags(), 0, "waiting is not a fault");
    assert_eq!(tick(&mut l, 1, 2.0), running(2.0));
    let c = l.counters();
    assert_eq!((c.stale_command_ticks, c.command_lost_events), (0, 0), "the first latch is not stale");
}

#[test]
fn lockstep_advances_on_the_command_answering_the_last_state() {
    let mut l = link(3);
    assert!(!l.answers(0), "no command yet");
    assert!(l.offer_command(&run(0, 0, 1.0), None));
    assert!(l.answers(0) && !l.answers(1));
    // A stale command (of an older state) does not answer the newer one; a rejected one
    // does not replace the one in force.
    assert!(!l.offer_command(&run(1, 1, f64::NAN), None));
    assert!(!l.answers(1) && l.answers(0));
    assert!(l.offer_command(&run(1, 1, 1.0), None));
    assert!(l.answers(1));
}

#[test]
fn a_hold_command_brakes() {
    let mut l = link(3);
    let hold = DriveCommand { mode: Some(CommandMode::Hold), ..run(0, 0, 5.0) };
    assert!(l.offer_command(&hold, Some(0)));
    assert_eq!(l.latch(1), BRAKED);
}

#[test]
fn broken_commands_are_rejected_and_the_one_in_force_stays() {
    let mut l = link(3);
    assert_eq!(tick(&mut l, 0, 1.0), running(1.0));
    let bad = [
        run(1, 1, f64::NAN),
        run(1, 1, ABSURD_FACTOR * LIMIT * 1.01),
        DriveCommand { kind: Some(EffortKind::Torque), ..run(1, 1, 1.0) },
        DriveCommand { kind: None, ..run(1, 1, 1.0) },
        DriveCommand { mode: None, ..run(1, 1, 1.0) },
    ];
    for c in &bad {
        assert!(!l.offer_command(c, Some(1)), "{c:?}");
    }
    assert_eq!(l.counters().rejected_commands, bad.len() as u64);
    // Within the limit's absurd bound: saturated by the drive, not rejected.
    assert!(l.acceptable(&run(2, 2, ABSURD_FACTOR * LIMIT)));
    // Nothing fresh: the last good command is held within the grace window.
    assert_eq!(l.latch(2), running(1.0));
    assert_eq!(l.take_flags(), DriveFlags::COMMAND_REJECTED, "reported once");
    assert_eq!(l.take_flags(), 0);
}

#[test]
fn a_command_answering_an_older_state_is_counted_late_and_still_applied() {
    let mut l = link(3);
    l.offer_command(&run(0, 4, 3.0), Some(5));
    assert_eq!(l.latch(6), running(3.0));
    assert_eq!(l.counters().late_commands, 1);
    assert_eq!(l.take_flags(), DriveFlags::LATE_COMMAND);
}

#[test]
fn the_grace_window_holds_the_command_then_brakes_once() {
    let mut l = link(3);
    assert_eq!(tick(&mut l, 0, 1.5), running(1.5));
    // Two latches without a command: still the command in force.
    for k in 1..3 {
        assert_eq!(l.latch(k + 1), running(1.5), "latch {k}");
        assert_eq!(l.take_flags(), 0);
    }
    // The third: the window has run out.
    assert_eq!(l.latch(4), BRAKED);
    assert_eq!(l.take_flags(), DriveFlags::COMMAND_LOST);
    assert_eq!(l.latch(5), BRAKED);
    let c = l.counters();
    assert_eq!((c.command_lost_events, c.command_lost_ticks, c.stale_command_ticks), (1, 2, 4));
    assert_eq!(c.longest_command_gap, 4);
    // A fresh command ends it.
    assert_eq!(tick(&mut l, 5, -2.0), running(-2.0));
    assert_eq!(l.take_flags(), 0);
}

#[test]
fn the_estop_brakes_at_the_latch_that_takes_it_whatever_the_commands_say() {
    let mut l = link(3);
    assert_eq!(tick(&mut l, 0, 1.0), running(1.0));
    let o = l.offer_estop(EstopRequest::Engage, 2);
    assert!(o.changed && o.engaged);
    assert_eq!(tick(&mut l, 1, 1.0), BRAKED, "the command of the same latch does not move it");
    assert_eq!(l.take_flags(), DriveFlags::ESTOP);
    for k in 2..50 {
        assert_eq!(tick(&mut l, k, 1.0), BRAKED, "latch {k}");
        assert_ne!(l.take_flags() & DriveFlags::ESTOP, 0);
    }
    // A second engage changes nothing and is not counted twice.
    assert!(!l.offer_estop(EstopRequest::Engage, 50).changed);
    let c = l.counters();
    assert_eq!((c.estop_engagements, c.estop_ticks), (1, 49));
}

#[test]
fn a_release_rearms_only_on_a_command_answering_a_state_after_it() {
    let mut l = link(3);
    assert_eq!(tick(&mut l, 0, 1.0), running(1.0));
    l.offer_estop(EstopRequest::Engage, 1);
    assert_eq!(tick(&mut l, 1, 1.0), BRAKED);
    // Released at the latch of tick 2, before states 3 and on are published.
    let o = l.offer_estop(EstopRequest::Release, 3);
    assert!(o.changed && !o.engaged);
    // The command of that latch answers state 2, computed while the arm was stopped.
    assert_eq!(tick(&mut l, 2, 1.0), BRAKED, "a command from before the release");
    assert_eq!(l.take_flags(), 0, "released: no longer flagged");
    // Without any command the brakes stay on (not the stale one from before).
    assert_eq!(l.latch(4), BRAKED);
    // One answering state 3, the first published after the release, re-arms.
    l.offer_command(&run(3, 3, 2.5), Some(4));
    assert_eq!(l.latch(5), running(2.5));
    assert_eq!(l.counters().estop_releases, 1);
    // A release of a released e-stop changes nothing and does not brake a running arm.
    assert!(!l.offer_estop(EstopRequest::Release, 6).changed);
    assert_eq!(tick(&mut l, 5, 2.5), running(2.5));
}

#[test]
fn an_estop_restored_from_a_checkpoint_holds_until_released() {
    let mut l = link(3);
    l.restore_estop(true);
    assert!(l.estop_engaged());
    for k in 0..10 {
        assert_eq!(tick(&mut l, k, 1.0), BRAKED, "latch {k}");
    }
    assert_eq!(l.take_flags(), DriveFlags::ESTOP);
    l.offer_estop(EstopRequest::Release, 11);
    assert_eq!(tick(&mut l, 10, 1.0), BRAKED);
    assert_eq!(tick(&mut l, 11, 1.0), running(1.0));
}

const LIMITS: JointLimits =
    JointLimits { q_rad: [[-1.0, 1.0], [-2.0, 0.5], [-0.5, 3.0]], qd_rad_s: [5.0, 3.0, 6.0] };

fn limited() -> DriveLink {
    DriveLink::new(DriveSettings {
        kind: EffortKind::Voltage,
        limits: [LIMIT; 3],
        joint_limits: Some(LIMITS),
        grace_periods: 3,
    })
}

/// One lockstep tick with the state the host measured: observed, its command offered, the
/// latch.
fn tick_at(l: &mut DriveLink, k: u64, q: [f64; 3], qd: [f64; 3], effort: f64) -> Drive {
    l.observe(q, qd);
    tick(l, k, effort)
}

#[test]
fn inside_the_limits_nothing_trips() {
    let mut l = limited();
    for (k, (q, qd)) in
        [([0.9, 0.4, 2.9], [4.9, -2.9, 5.9]), ([-1.0, -2.0, -0.5], [-5.0, 3.0, -6.0])].into_iter().enumerate()
    {
        assert_eq!(tick_at(&mut l, k as u64, q, qd, 1.0), running(1.0), "on the limit is inside");
    }
    assert_eq!(l.take_flags(), 0);
    assert_eq!(l.counters().limit_trips, 0);
}

#[test]
fn a_joint_beyond_its_soft_limit_moving_out_brakes_at_the_next_latch_naming_it() {
    let mut l = limited();
    assert_eq!(tick_at(&mut l, 0, [0.0; 3], [0.0; 3], 1.0), running(1.0));
    // Joint 2 passes 0.5 rad, moving up.
    let trips = l.observe([0.0, 0.51, 0.0], [0.0, 0.2, 0.0]);
    assert_eq!(trips, LimitTrips { position: 0b010, speed: 0 });
    assert_eq!(tick(&mut l, 1, 1.0), BRAKED, "the latch after the state that tripped it");
    let f = l.take_flags();
    assert_eq!(f & DriveFlags::LIMIT, DriveFlags::LIMIT);
    assert_eq!(LimitTrips::from_flags(f), trips, "the flags name joint 2");
    assert_eq!(trips.to_string(), "joint 2 position");
    // Latched: braked and standing still beyond the limit, it stays braked.
    for k in 2..20 {
        assert_eq!(tick_at(&mut l, k, [0.0, 0.51, 0.0], [0.0; 3], 1.0), BRAKED, "latch {k}");
    }
    assert_eq!(l.take_flags() & DriveFlags::LIMIT, DriveFlags::LIMIT);
    let c = l.counters();
    assert_eq!((c.limit_trips, c.limit_ticks), (1, 19));
}

#[test]
fn a_joint_too_fast_trips_its_speed_limit_in_either_sense() {
    for qd in [3.01, -3.01, f64::NAN] {
        let mut l = limited();
        assert_eq!(tick_at(&mut l, 0, [0.0; 3], [0.0; 3], 1.0), running(1.0));
        assert_eq!(tick_at(&mut l, 1, [0.0; 3], [0.0, qd, 0.0], 1.0), BRAKED, "qd2 = {qd}");
        assert_eq!(l.limit_trips(), LimitTrips { position: 0, speed: 0b010 });
    }
    // A position that is not finite trips the position limit: the drive cannot tell where
    // the arm is.
    let mut l = limited();
    assert_eq!(tick_at(&mut l, 0, [f64::NAN, 0.0, 0.0], [0.0; 3], 1.0), BRAKED);
    assert_eq!(l.limit_trips(), LimitTrips { position: 0b001, speed: 0 });
}

#[test]
fn after_a_release_a_joint_beyond_its_limit_may_move_back_in_but_not_further_out() {
    let mut l = limited();
    assert_eq!(tick_at(&mut l, 0, [0.0, 0.6, 0.0], [0.0, 0.1, 0.0], 1.0), BRAKED);
    // The operator's reset, at the latch of tick 1: commands must answer state 2 or later.
    let o = l.offer_estop(EstopRequest::Release, 2);
    assert!(o.changed && !o.engaged, "a release resets a tripped limit");
    assert_eq!(tick_at(&mut l, 1, [0.0, 0.6, 0.0], [0.0; 3], 1.0), BRAKED, "not on a command from before it");
    assert_eq!(l.take_flags() & DriveFlags::LIMIT, 0, "reset");
    // Standing beyond the limit and then moving back in: allowed.
    assert_eq!(tick_at(&mut l, 2, [0.0, 0.6, 0.0], [0.0; 3], -1.0), running(-1.0));
    assert_eq!(tick_at(&mut l, 3, [0.0, 0.59, 0.0], [0.0, -0.1, 0.0], -1.0), running(-1.0));
    // Moving out again: tripped again at once.
    assert_eq!(tick_at(&mut l, 4, [0.0, 0.59, 0.0], [0.0, 0.05, 0.0], 1.0), BRAKED);
    assert_eq!(l.counters().limit_trips, 2);
    assert_eq!(l.counters().estop_releases, 0, "no e-stop was released");
}

#[test]
fn limits_restored_from_a_checkpoint_hold_until_released() {
    let mut l = limited();
    let trips = LimitTrips { position: 0b100, speed: 0b001 };
    l.restore_limit_trips(trips);
    assert_eq!(tick_at(&mut l, 0, [0.0; 3], [0.0; 3], 1.0), BRAKED);
    assert_eq!(LimitTrips::from_flags(l.take_flags()), trips);
    assert_eq!(trips.to_string(), "joint 3 position, joint 1 speed");
    l.offer_estop(EstopRequest::Release, 2);
    assert_eq!(tick_at(&mut l, 1, [0.0; 3], [0.0; 3], 1.0), BRAKED);
    assert_eq!(tick_at(&mut l, 2, [0.0; 3], [0.0; 3], 1.0), running(1.0));
}

#[test]
fn without_joint_limits_nothing_is_checked() {
    let mut l = link(3);
    assert_eq!(l.observe([9.0; 3], [99.0; 3]), LimitTrips::default());
    assert_eq!(tick(&mut l, 0, 1.0), running(1.0));
}
