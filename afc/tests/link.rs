//! The link's state machine, cycle by cycle, with no shared memory and no clock: every
//! transition of `afc::link` (waiting, acquire, tracking, stale, lost, re-acquire, restart,
//! rejected samples, shutdown, held adaptation, late cycles and deadline misses).

use afc::link::{Event, Link, LinkFlags, LinkSettings, LinkState, Mode, Offer, PlantSample, Timing};
use afc::{Config, Controller, Input, Reference};
use kinematics::{ArmGeometry, IkBranch, Vector3};

const PERIOD_NS: u64 = 1_000_000;
const EPOCH: u64 = 5_000_000_000;
const CIRCLE: Reference = Reference::paper_circle();

fn setup() -> (Link, Controller) {
    setup_with(3 * PERIOD_NS)
}

fn setup_with(lost_after_ns: u64) -> (Link, Controller) {
    let link = Link::new(LinkSettings { period_ns: PERIOD_NS, lost_after_ns });
    (link, Controller::new(Config::paper_d()).unwrap())
}

/// Tick `seq` of a plant started at `epoch`, the wrist a little off the circle.
fn sample(seq: u64, epoch: u64) -> PlantSample {
    let time_s = seq as f64 * 1e-3;
    let q = ArmGeometry::PUMA560.inverse(&CIRCLE.at(time_s).pos, IkBranch::default()).unwrap()
        + Vector3::new(0.002, -0.001, 0.003);
    let x = ArmGeometry::PUMA560.forward(&q).unwrap();
    PlantSample {
        seq,
        tick_epoch_ns: epoch,
        period_ns: PERIOD_NS,
        sampled_ns: epoch + seq * PERIOD_NS,
        publish_ns: epoch + seq * PERIOD_NS + 20_000,
        time_s,
        q: q.into(),
        x: x.into(),
        ..Default::default()
    }
}

/// On time: woken at the deadline of cycle `k`.
fn on_time(k: u64) -> Timing {
    let deadline_ns = EPOCH + k * PERIOD_NS + 200_000;
    Timing { deadline_ns, wake_ns: deadline_ns + 30_000, skipped: 0 }
}

/// The input the link must have given the controller for `s` with `dt_s`.
fn input(s: &PlantSample, dt_s: f64) -> Input {
    Input {
        dt_s,
        reference: CIRCLE.at(s.time_s),
        q: s.q.into(),
        qd: s.qd.into(),
        x: s.x.into(),
        xd: s.xd.into(),
        hold_adaptation: [s.not_following; 3],
    }
}

#[test]
fn waiting_holds_and_is_never_lost() {
    let (mut link, mut c) = setup();
    for k in 0..10 {
        let cycle = link.cycle(&mut c, &CIRCLE, on_time(k));
        assert_eq!((cycle.mode, cycle.effort, cycle.answered), (Mode::Hold, [0.0; 3], None));
        assert_eq!(cycle.flags & LinkFlags::PLANT_LOST, 0, "lost means it was there");
        assert_eq!(cycle.event, None);
    }
    assert_eq!(link.state(), LinkState::Waiting);
    assert_eq!((link.counters().stale_state_cycles, link.counters().plant_lost_events), (10, 0));
    assert_eq!(c.cycles(), 0, "the controller never stepped");
}

#[test]
fn acquiring_steps_with_the_nominal_period_then_the_measured_dt() {
    let (mut link, mut c) = setup();
    let mut twin = c.clone();
    let s0 = sample(0, EPOCH);
    assert_eq!(link.offer(&s0), Offer::Accepted);
    assert_eq!(link.pending_plant(), Some((EPOCH, PERIOD_NS)));
    let cycle = link.cycle(&mut c, &CIRCLE, on_time(0));
    assert_eq!(
        cycle.event,
        Some(Event::Acquired { tick_epoch_ns: EPOCH, period_ns: PERIOD_NS, reacquired: false })
    );
    assert_eq!(cycle.mode, Mode::Run);
    let answered = cycle.answered.unwrap();
    assert_eq!((answered.seq, answered.sampled_ns, answered.publish_ns), (0, s0.sampled_ns, s0.publish_ns));
    let out = twin.step(&input(&s0, 1e-3));
    assert_eq!(cycle.output, Some(out));
    assert_eq!(cycle.effort, <[f64; 3]>::from(out.effort));
    assert_eq!(cycle.reference, CIRCLE.at(0.0));
    // A skipped period: the next sample is two ticks on, and the step integrates 2 ms.
    let s2 = sample(2, EPOCH);
    link.offer(&s2);
    let cycle = link.cycle(&mut c, &CIRCLE, Timing { skipped: 1, ..on_time(2) });
    assert_eq!(cycle.output, Some(twin.step(&input(&s2, s2.time_s - s0.time_s))));
    assert_eq!(c.theta(), twin.theta());
    assert_eq!(link.state(), LinkState::Tracking);
    assert_eq!((link.counters().acquisitions, link.counters().skipped_periods), (1, 1));
}

#[test]
fn the_newest_sample_wins_and_old_ones_are_ignored() {
    let (mut link, mut c) = setup();
    for seq in [5, 6, 7] {
        assert_eq!(link.offer(&sample(seq, EPOCH)), Offer::Accepted);
    }
    assert_eq!(link.cycle(&mut c, &CIRCLE, on_time(0)).answered.unwrap().seq, 7);
    assert_eq!(link.offer(&sample(7, EPOCH)), Offer::Old);
    assert_eq!(link.offer(&sample(3, EPOCH)), Offer::Old);
    let cycle = link.cycle(&mut c, &CIRCLE, on_time(1));
    assert_eq!(cycle.answered, None, "nothing fresh");
}

#[test]
fn stale_repeats_the_last_effort_then_lost_holds_and_flags_once() {
    let (mut link, mut c) = setup();
    link.offer(&sample(0, EPOCH));
    let fresh = link.cycle(&mut c, &CIRCLE, on_time(0));
    let theta = *c.theta();
    for k in 1..3 {
        let cycle = link.cycle(&mut c, &CIRCLE, on_time(k));
        assert_eq!((cycle.mode, cycle.effort, cycle.answered), (Mode::Run, fresh.effort, None), "cycle {k}");
        assert_eq!(cycle.time_s, fresh.time_s, "a held cycle reports the last state's time");
        assert_eq!(link.state(), LinkState::Stale);
    }
    let lost = link.cycle(&mut c, &CIRCLE, on_time(3));
    assert_eq!((lost.mode, lost.effort, lost.event), (Mode::Hold, [0.0; 3], Some(Event::Lost)));
    assert_ne!(lost.flags & LinkFlags::PLANT_LOST, 0);
    let still = link.cycle(&mut c, &CIRCLE, on_time(4));
    assert_eq!(still.event, None, "lost is an event once");
    assert_ne!(still.flags & LinkFlags::PLANT_LOST, 0);
    assert_eq!(link.state(), LinkState::Lost);
    assert_eq!((link.counters().plant_lost_events, link.counters().stale_state_cycles), (1, 4));
    assert_eq!(c.theta(), &theta, "no adaptation while lost");
    // The same plant comes back: tracking again, not a new acquisition.
    link.offer(&sample(9, EPOCH));
    let back = link.cycle(&mut c, &CIRCLE, on_time(9));
    assert_eq!((back.mode, back.event, back.flags & LinkFlags::PLANT_LOST), (Mode::Run, None, 0));
    assert_eq!(link.counters().acquisitions, 1);
}

#[test]
fn a_restarted_plant_is_reacquired_with_the_rule_centres_kept() {
    let (mut link, mut c) = setup();
    for k in 0..20 {
        link.offer(&sample(k, EPOCH));
        link.cycle(&mut c, &CIRCLE, on_time(k));
    }
    for k in 20..25 {
        link.cycle(&mut c, &CIRCLE, on_time(k));
    }
    assert_eq!(link.state(), LinkState::Lost);
    let learned = *c.theta();
    let mut twin = c.clone();
    // The new plant counts from 0 again on a new epoch: accepted although its seq is lower.
    let restarted = sample(0, EPOCH + 7_000_000_000);
    assert_eq!(link.offer(&restarted), Offer::Accepted);
    assert_eq!(link.pending_plant(), Some((restarted.tick_epoch_ns, PERIOD_NS)));
    let cycle = link.cycle(&mut c, &CIRCLE, on_time(30));
    assert_eq!(
        cycle.event,
        Some(Event::Acquired {
            tick_epoch_ns: restarted.tick_epoch_ns,
            period_ns: PERIOD_NS,
            reacquired: true
        })
    );
    // It steps from the learned centres, with the nominal period (the new stream's first dt).
    assert_eq!(cycle.output, Some(twin.step(&input(&restarted, 1e-3))));
    assert_ne!(learned, [afc::fuzzy::theta0(); 3]);
    assert_eq!(link.epoch_ns(), Some(restarted.tick_epoch_ns));
    assert_eq!((link.counters().acquisitions, link.state()), (2, LinkState::Tracking));
}

#[test]
fn implausible_and_foreign_samples_are_rejected_counted_and_flagged_once() {
    let (mut link, mut c) = setup();
    let mut bad = sample(0, EPOCH);
    bad.q[1] = f64::NAN;
    assert_eq!(link.offer(&bad), Offer::Implausible);
    let mut fast = sample(0, EPOCH);
    fast.qd[0] = 1e9;
    assert_eq!(link.offer(&fast), Offer::Implausible);
    let mut far = sample(0, EPOCH);
    far.x[2] = 11.0;
    assert_eq!(link.offer(&far), Offer::Implausible);
    let mut other = sample(0, EPOCH);
    other.period_ns = 2 * PERIOD_NS;
    assert_eq!(link.offer(&other), Offer::WrongPeriod);
    assert_eq!(link.pending_plant(), None);
    let cycle = link.cycle(&mut c, &CIRCLE, on_time(0));
    assert_ne!(cycle.flags & LinkFlags::STATE_REJECTED, 0);
    assert_eq!(cycle.answered, None);
    assert_eq!(link.counters().rejected_states, 4);
    let next = link.cycle(&mut c, &CIRCLE, on_time(1));
    assert_eq!(next.flags & LinkFlags::STATE_REJECTED, 0, "flagged on the cycle after the rejection only");
    // A joint turned a thousand times round is still plausible (joint 1 turns without end).
    let mut turned = sample(1, EPOCH);
    turned.q[0] += 2000.0 * std::f64::consts::PI;
    assert_eq!(link.offer(&turned), Offer::Accepted);
}

#[test]
fn a_plant_that_shuts_down_is_held_not_lost() {
    let (mut link, mut c) = setup();
    link.offer(&sample(0, EPOCH));
    link.cycle(&mut c, &CIRCLE, on_time(0));
    let last = PlantSample { shutting_down: true, ..sample(1, EPOCH) };
    assert_eq!(link.offer(&last), Offer::Accepted);
    assert_eq!(link.pending_plant(), None, "a real-time host does not lock onto a plant that stops");
    let cycle = link.cycle(&mut c, &CIRCLE, on_time(1));
    assert_eq!((cycle.mode, cycle.event), (Mode::Hold, Some(Event::ShutDown)));
    for k in 2..10 {
        let cycle = link.cycle(&mut c, &CIRCLE, on_time(k));
        assert_eq!((cycle.mode, cycle.flags & LinkFlags::PLANT_LOST), (Mode::Hold, 0));
    }
    assert_eq!((link.state(), link.counters().plant_lost_events), (LinkState::ShutDown, 0));
}

#[test]
fn a_braked_plant_holds_the_adaptation_but_gets_commands() {
    let (mut link, mut c) = setup();
    link.offer(&sample(0, EPOCH));
    link.cycle(&mut c, &CIRCLE, on_time(0));
    let theta = *c.theta();
    let braked = PlantSample { not_following: true, ..sample(1, EPOCH) };
    link.offer(&braked);
    let cycle = link.cycle(&mut c, &CIRCLE, on_time(1));
    assert_eq!(cycle.mode, Mode::Run);
    assert!(cycle.output.unwrap().flags.contains(afc::Flags::ADAPTATION_HELD));
    assert_eq!(c.theta(), &theta);
}

#[test]
fn late_cycles_and_deadline_misses_are_counted() {
    let (mut link, mut c) = setup();
    let t = on_time(0);
    let just = link.cycle(&mut c, &CIRCLE, Timing { wake_ns: t.deadline_ns + PERIOD_NS - 1, ..t });
    assert_eq!(just.flags & LinkFlags::LATE, 0);
    let late = link.cycle(&mut c, &CIRCLE, Timing { wake_ns: t.deadline_ns + PERIOD_NS, ..t });
    assert_ne!(late.flags & LinkFlags::LATE, 0);
    link.published(t.deadline_ns, t.deadline_ns + PERIOD_NS);
    assert_eq!(link.counters().deadline_misses, 0, "published within the period");
    link.published(t.deadline_ns, t.deadline_ns + PERIOD_NS + 1);
    assert_eq!(link.counters().deadline_misses, 1);
    assert_eq!((link.counters().cycles, link.counters().late_wakeups), (2, 1));
}

#[test]
fn a_silence_shorter_than_the_timeout_rides_on_the_last_effort_without_learning() {
    let (mut link, mut c) = setup_with(20 * PERIOD_NS);
    link.offer(&sample(0, EPOCH));
    let fresh = link.cycle(&mut c, &CIRCLE, on_time(0));
    let theta = *c.theta();
    // The plant's vCPU is taken for 19 ms: 19 cycles without a fresh sample.
    for k in 1..20 {
        let cycle = link.cycle(&mut c, &CIRCLE, on_time(k));
        assert_eq!((cycle.mode, cycle.effort, cycle.event), (Mode::Run, fresh.effort, None), "cycle {k}");
        assert_eq!(cycle.flags & LinkFlags::PLANT_LOST, 0);
    }
    assert_eq!((link.state(), link.counters().plant_lost_events), (LinkState::Stale, 0));
    assert_eq!(link.counters().longest_silence_ns, 19 * PERIOD_NS, "the gap ridden out");
    assert_eq!(c.theta(), &theta, "no adaptation without a fresh sample");
    // It comes back: tracking, and the step integrates the whole gap (clamped to max_dt_s).
    link.offer(&sample(20, EPOCH));
    let back = link.cycle(&mut c, &CIRCLE, on_time(20));
    assert_eq!((back.mode, back.event, link.state()), (Mode::Run, None, LinkState::Tracking));
    assert!(back.output.unwrap().flags.contains(afc::Flags::DT_CLAMPED));
}

#[test]
fn loss_is_measured_in_time_not_in_cycles() {
    let (mut link, mut c) = setup_with(20 * PERIOD_NS);
    link.offer(&sample(0, EPOCH));
    link.cycle(&mut c, &CIRCLE, on_time(0));
    // The host itself stalls for 25 ms and finds a fresh sample waiting: its own stall is not
    // the plant's loss.
    link.offer(&sample(25, EPOCH));
    let own_stall = link.cycle(&mut c, &CIRCLE, Timing { skipped: 24, ..on_time(25) });
    assert_eq!((own_stall.mode, own_stall.event, link.state()), (Mode::Run, None, LinkState::Tracking));
    // Then the plant is silent, and the host's next wake-up comes 21 ms later: one cycle
    // without a fresh sample, but longer than the timeout. Lost at once.
    let lost = link.cycle(&mut c, &CIRCLE, Timing { skipped: 20, ..on_time(46) });
    assert_eq!((lost.mode, lost.event), (Mode::Hold, Some(Event::Lost)));
    assert_eq!(link.counters().stale_state_cycles, 1);
}

#[test]
fn a_host_that_gives_no_times_loses_the_plant_after_the_timeout_in_periods() {
    let (mut link, mut c) = setup_with(5 * PERIOD_NS);
    link.offer(&sample(0, EPOCH));
    link.cycle(&mut c, &CIRCLE, Timing::default());
    for _ in 1..5 {
        assert_eq!(link.cycle(&mut c, &CIRCLE, Timing::default()).mode, Mode::Run);
    }
    assert_eq!(link.cycle(&mut c, &CIRCLE, Timing::default()).event, Some(Event::Lost));
}

/// Runs cycles on samples `from..to` of one plant, `braked` deciding each one's flag; the
/// references the controller got.
fn run_cycles(
    link: &mut Link,
    c: &mut Controller,
    range: std::ops::Range<u64>,
    braked: impl Fn(u64) -> bool,
) -> Vec<(f64, afc::RefPoint)> {
    range
        .map(|k| {
            let s = PlantSample { not_following: braked(k), ..sample(k, EPOCH) };
            link.offer(&s);
            let cycle = link.cycle(c, &CIRCLE, on_time(k));
            (s.time_s, cycle.reference)
        })
        .collect()
}

#[test]
fn an_undisturbed_run_gets_the_reference_at_plant_time_to_the_bit() {
    let (mut link, mut c) = setup();
    // Braked until the first command, as every plant starts: before the arm has followed, no
    // pause counts.
    for (t, r) in run_cycles(&mut link, &mut c, 0..3000, |k| k < 2) {
        assert_eq!(r, CIRCLE.at(t), "t = {t}");
    }
}

/// Tick `seq`, the arm standing braked at the circle's point of `at_s` (plant time runs on).
fn standing(seq: u64, at_s: f64) -> PlantSample {
    let here = CIRCLE.at(at_s).pos;
    let q = ArmGeometry::PUMA560.inverse(&here, IkBranch::default()).unwrap();
    PlantSample { q: q.into(), x: here.into(), not_following: true, ..sample(seq, EPOCH) }
}

#[test]
fn the_reference_starts_where_the_arm_stands_not_when_the_plant_started_ticking() {
    let (mut link, mut c) = setup();
    // A real-time plant ticked 126 ms, its arm standing at the circle's start, before the
    // controller's first cycle; its first command reaches the plant two ticks later.
    let mut refs = Vec::new();
    for k in 126..3000 {
        let s = if k < 128 { standing(k, 0.0) } else { sample(k, EPOCH) };
        link.offer(&s);
        refs.push((s.time_s, link.cycle(&mut c, &CIRCLE, on_time(k)).reference));
    }
    let t0 = refs[0].0;
    for (t, r) in refs {
        assert_eq!(r, CIRCLE.at(t - t0), "t = {t}");
    }
    assert!((CIRCLE.at(t0).pos - CIRCLE.at(0.0).pos).norm() > 0.05, "the head start would matter");
}

#[test]
fn a_controller_started_on_an_arm_another_drove_takes_up_the_reference_where_it_stands() {
    let (mut link, mut c) = setup();
    // The first controller was lost at 1.0 s; the arm stands braked there, at plant time 2.0 s.
    let s = standing(2000, 1.0);
    link.offer(&s);
    let r = link.cycle(&mut c, &CIRCLE, on_time(0)).reference;
    let gap = (r.pos - CIRCLE.at(1.0).pos).norm();
    assert!(gap < 1e-5, "the reference starts {gap} m from the arm");
    // Taken up at full speed once the arm follows: the circle's point a second later.
    let s = PlantSample { not_following: false, ..standing(3000, 1.0) };
    link.offer(&s);
    let r = link.cycle(&mut c, &CIRCLE, on_time(1000)).reference;
    assert!((r.pos - CIRCLE.at(2.0).pos).norm() < 1e-5);
}

#[test]
fn after_a_brake_the_reference_waits_where_the_arm_stopped_and_comes_back_to_speed() {
    let (mut link, mut c) = setup();
    let braked = |k: u64| (1500..1800).contains(&k);
    let refs = run_cycles(&mut link, &mut c, 0..4000, braked);
    let at = |k: usize| refs[k].1;
    // While braked: the point of the first braked sample, standing.
    let stopped = CIRCLE.at(1.5).pos;
    for k in 1500..1800 {
        assert_eq!(at(k).pos, stopped, "k = {k}");
        assert_eq!((at(k).vel.norm(), at(k).acc.norm()), (0.0, 0.0));
    }
    // Back: from standing, the speed rises smoothly to the circle's over the ramp.
    assert!(at(1800).vel.norm() < 1e-3, "{}", at(1800).vel.norm());
    let full = CIRCLE.at(1.0).vel.norm();
    let speeds: Vec<f64> = (1800..2300).map(|k| at(k).vel.norm()).collect();
    assert!(speeds.windows(2).all(|w| w[1] >= w[0] - 1e-9), "the speed only rises");
    assert!((at(2300).vel.norm() - full).abs() < 1e-6 * full, "full speed after the ramp");
    // The point moves continuously: no step larger than a period at full speed.
    for k in 1500..2400 {
        let step = (at(k + 1).pos - at(k).pos).norm();
        assert!(step <= full * 1e-3 * 1.001, "a jump of {step} m at k = {k}");
    }
    // After it: the reference at plant time minus the pause and half the ramp.
    let offset = 0.3 + 0.5 * afc::link::REENTRY_RAMP_S;
    for k in [2400_usize, 3000, 3999] {
        let expected = CIRCLE.at(refs[k].0 - offset);
        assert!((at(k).pos - expected.pos).norm() < 1e-9, "k = {k}");
        assert!((at(k).vel - expected.vel).norm() < 1e-9, "k = {k}");
    }
}

#[test]
fn a_restarted_controller_re_phases_the_reference_from_where_the_arm_stands() {
    let (mut link, mut c) = setup();
    link.rephase_at_entry();
    // The arm stands braked at the circle's point of 3.3 s; the plant's time is 3.6 s.
    let here = CIRCLE.at(3.3).pos;
    let q = ArmGeometry::PUMA560.inverse(&here, IkBranch::default()).unwrap();
    let s =
        PlantSample { time_s: 3.6, q: q.into(), x: here.into(), not_following: true, ..sample(3600, EPOCH) };
    link.offer(&s);
    let r = link.cycle(&mut c, &CIRCLE, on_time(0)).reference;
    assert!((r.pos - here).norm() < 1e-5, "the reference starts {} m from the arm", (r.pos - here).norm());
    assert_eq!(r.vel.norm(), 0.0, "standing while braked");
    // Without the re-phase, it would have been 0.3 s of the circle away.
    assert!((CIRCLE.at(3.6).pos - here).norm() > 0.15);
}
