//! The schedule's early wake-up: a sleeper that reports its event ends the wait before the
//! deadline, and the next wait is for the next deadline, on the same grid.

use realtime::{Schedule, monotonic_ns};

const PERIOD_NS: u64 = 2_000_000;

#[test]
fn an_event_before_the_deadline_wakes_the_cycle_early_and_the_grid_is_kept() {
    let epoch = monotonic_ns() + PERIOD_NS;
    let mut schedule = Schedule::new(epoch, PERIOD_NS);
    // The event comes half a period before the deadline.
    let first = schedule
        .wait_with(|deadline| {
            realtime::clock::sleep_until(deadline - PERIOD_NS / 2);
            true
        })
        .unwrap();
    assert!(first.early && first.latency_ns() == 0, "{first:?}");
    assert!(first.wake_ns < first.deadline_ns);
    // No event: the timer ends the wait at the next deadline of the grid.
    let second = schedule.wait_with(|deadline| {
        realtime::clock::sleep_until(deadline);
        false
    });
    let second = second.unwrap();
    assert!(!second.early && second.wake_ns >= second.deadline_ns, "{second:?}");
    assert_eq!(second.deadline_ns, first.deadline_ns + PERIOD_NS);
    assert_eq!(second.index, first.index + 1);
}

#[test]
fn a_wake_up_a_period_late_is_counted() {
    let epoch = monotonic_ns();
    let mut schedule = Schedule::new(epoch, PERIOD_NS);
    let w = schedule.wait().unwrap();
    // The thread is held for three and a half periods, as a vCPU taken by the hypervisor: it
    // wakes 2.5 periods after its deadline.
    let held_until = w.deadline_ns + PERIOD_NS * 7 / 2;
    let late = schedule
        .wait_with(|_| {
            realtime::clock::sleep_until(held_until);
            false
        })
        .unwrap();
    assert!(late.late_by_a_period(PERIOD_NS), "{late:?}");
    assert_eq!(schedule.late_wakeups(), 1);
    // The next deadline passed a whole period ago: the next wait skips it, and counts it as
    // skipped, but it is the same stall: still one late wake-up.
    let next = schedule.wait().unwrap();
    assert!(next.skipped >= 1, "{next:?}");
    assert_eq!((schedule.skipped_total(), schedule.late_wakeups()), (next.skipped, 1));
    // A stall while the loop works (after its wake-up, before its next wait): the skip is the
    // only sign of it, and it counts.
    realtime::clock::sleep_until(monotonic_ns() + 3 * PERIOD_NS);
    let after_work_stall = schedule.wait().unwrap();
    assert!(after_work_stall.skipped >= 2, "{after_work_stall:?}");
    assert_eq!(schedule.late_wakeups(), 2);
}

#[test]
fn a_readable_descriptor_ends_the_sleep_at_once_and_a_silent_one_at_the_deadline() {
    let mut fds = [0; 2];
    // SAFETY: a pipe into a valid two-element array.
    assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
    let deadline = monotonic_ns() + 3 * PERIOD_NS;
    assert!(!realtime::clock::sleep_until_readable(fds[0], deadline));
    assert!(monotonic_ns() >= deadline, "returned at the deadline, not before");
    // SAFETY: writing one byte from a valid buffer to the pipe's write end.
    assert_eq!(unsafe { libc::write(fds[1], [1u8].as_ptr().cast(), 1) }, 1);
    let far = monotonic_ns() + 1_000_000_000;
    assert!(realtime::clock::sleep_until_readable(fds[0], far));
    assert!(monotonic_ns() < far);
    // SAFETY: closing the pipe's two ends, which nothing else uses.
    unsafe {
        libc::close(fds[0]);
        libc::close(fds[1]);
    }
}
