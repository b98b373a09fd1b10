//! A late wake-up classified by what held its CPU between the moment the loop was due and the
//! moment it woke. The events on the CPU split that interval into pieces; each piece goes to
//! the innermost interrupt handler running, else to the task running (the one each event line
//! names; the loop's own time to its page faults, where it took some in the interval), except
//! that a stretch with no event longer than [`GAP_NS`] on an idle CPU, under the
//! loop itself, or under any task before the loop's wake-up came (its timer's interrupt did
//! not), goes to the vCPU not running. The cause is the largest share, when it
//! holds at least a third of the lateness; else the cycle is unexplained, with the shares as
//! evidence.

use crate::event::{Event, Kind, Task};
use serde::{Deserialize, Serialize};

/// A stretch with no event longer than this, on an idle CPU or under the loop, is time the vCPU
/// did not run (or, on bare metal, an idle state's exit): nothing on a running CPU is that quiet.
pub const GAP_NS: u64 = 50_000;

/// A loop's late wake-up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Late {
    /// The loop's CPU.
    pub cpu: u32,
    /// The loop's thread id.
    pub pid: u32,
    /// When it was due (CLOCK_MONOTONIC ns): its timer's expiry, or when the sample it waits for
    /// was published.
    pub due_ns: u64,
    /// When it woke.
    pub woke_ns: u64,
}

/// Why a cycle was late.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(tag = "cause", rename_all = "snake_case")]
pub enum Cause {
    /// Another task had the CPU.
    Preempted {
        /// Its name.
        comm: String,
        /// Its thread id.
        pid: u32,
        /// Its kernel priority (below 100: real time, 99 - its SCHED_FIFO priority), where an
        /// event of the window showed it.
        prio: Option<i32>,
        /// It ranks below the loop and still kept the CPU after the loop's wake-up: it was in
        /// kernel code that does not preempt (a kernel without full preemption).
        below_the_loop: bool,
    },
    /// A device interrupt's handler ran.
    Irq {
        /// Its number.
        irq: u32,
        /// Its name.
        name: String,
    },
    /// A softirq ran (network, block, timers, RCU).
    Softirq {
        /// Which.
        action: String,
    },
    /// An architecture vector's handler ran (the local timer, a reschedule or function-call IPI).
    Vector {
        /// Which (`local_timer`, `reschedule`, `call_function_single`).
        name: String,
    },
    /// The loop's own thread was stopped (SIGSTOP, a debugger) until `by` continued it.
    Stopped {
        /// The task that woke it again (the sender of SIGCONT), where the window showed it.
        by: Option<Task>,
    },
    /// The loop was still running its previous cycle when this one was due, or this cycle's
    /// own work took longer than its period: the loop's own compute overran (from the loop's
    /// telemetry, not its CPU's events).
    OwnCompute {
        /// The overrunning cycle's work, from its wake-up to its publication (us).
        compute_us: u64,
    },
    /// The sample the loop waited for came late, because its peer was late: `why` is the
    /// peer's own cause.
    Peer {
        /// The peer.
        peer: crate::trio::Loop,
        /// Why the peer was late.
        why: Box<Cause>,
    },
    /// The loop itself held its CPU in the interval and took page faults there (its memory is
    /// not locked, or it touched memory new to it): the faults' handling is the time it ran.
    PageFaults {
        /// The loop's page faults in the interval.
        count: usize,
    },
    /// Nothing ran and no event came: the vCPU was not running (the host took it, or woke a
    /// halted vCPU late), or on bare metal an idle state's exit.
    VcpuNotRunning,
    /// No event before the loop was due: the recording did not cover the moment (it had not
    /// started, or its ring buffer overwrote the events before they were read).
    NotRecorded,
    /// No single piece holds a third of the lateness.
    Unexplained,
}

impl Cause {
    /// Whether it names a cause (not unexplained, not unrecorded; a peer's, if the peer's does).
    pub fn is_named(&self) -> bool {
        match self {
            Cause::Unexplained | Cause::NotRecorded => false,
            Cause::Peer { why, .. } => why.is_named(),
            _ => true,
        }
    }

    /// The cause's kind, for counting (`preempted`, `irq`, ...).
    pub fn kind(&self) -> &'static str {
        match self {
            Cause::Preempted { .. } => "preempted",
            Cause::Irq { .. } => "irq",
            Cause::Softirq { .. } => "softirq",
            Cause::Vector { .. } => "vector",
            Cause::Stopped { .. } => "stopped",
            Cause::OwnCompute { .. } => "own_compute",
            Cause::Peer { .. } => "peer",
            Cause::PageFaults { .. } => "page_faults",
            Cause::VcpuNotRunning => "vcpu_not_running",
            Cause::NotRecorded => "not_recorded",
            Cause::Unexplained => "unexplained",
        }
    }
}

/// How long one thing held the CPU while the loop was due.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct Share {
    /// What.
    #[serde(flatten)]
    pub what: Cause,
    /// How long (us).
    pub us: f64,
}

/// A late wake-up, classified.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct Attribution {
    /// The cause (its `cause` key, and its fields beside it).
    #[serde(flatten)]
    pub cause: Cause,
    /// How late the loop woke (us).
    pub late_us: f64,
    /// The largest shares of the late interval, largest first (at most 4).
    pub evidence: Vec<Share>,
    /// The CPU's events in the late interval.
    pub events: usize,
    /// User page faults on the CPU in the interval.
    pub page_faults: usize,
}

#[derive(Debug, Clone, PartialEq)]
enum Holder {
    /// A hard interrupt's handler (interrupts off), or a softirq (interrupts on).
    Handler(Cause),
    Task(Cause),
    Idle,
    Loop,
}

/// Classifies `late` from the events (any CPUs, any order; those of other CPUs are passed over).
/// The events should begin some milliseconds before `late.due_ns`, so that the task running and
/// the handlers open at that moment are known; where none comes before `late.due_ns`, the
/// recording did not cover the moment and the cycle is [`Cause::NotRecorded`].
pub fn classify(late: &Late, events: &[Event]) -> Attribution {
    let late_ns = late.woke_ns.saturating_sub(late.due_ns);
    let unrecorded = !events.iter().any(|e| e.ts_ns <= late.due_ns);
    let mut on_cpu: Vec<&Event> = events.iter().filter(|e| e.cpu == late.cpu).collect();
    on_cpu.sort_by_key(|e| e.ts_ns);
    let in_interval = |e: &&&Event| e.ts_ns >= late.due_ns && e.ts_ns <= late.woke_ns;
    let loop_faults = on_cpu
        .iter()
        .filter(in_interval)
        .filter(|e| e.kind == Kind::PageFault && e.task.pid == late.pid)
        .count();
    let mut shares = if unrecorded { Vec::new() } else { shares(late, &on_cpu, events, loop_faults) };
    shares.sort_by_key(|s| std::cmp::Reverse(s.1));
    let cause = match shares.first() {
        _ if unrecorded => Cause::NotRecorded,
        Some((c, ns)) if *ns * 3 >= late_ns => c.clone(),
        _ => Cause::Unexplained,
    };
    Attribution {
        cause,
        late_us: late_ns as f64 / 1e3,
        evidence: shares
            .iter()
            .take(4)
            .map(|(c, ns)| Share { what: c.clone(), us: *ns as f64 / 1e3 })
            .collect(),
        events: on_cpu.iter().filter(in_interval).count(),
        page_faults: on_cpu.iter().filter(in_interval).filter(|e| e.kind == Kind::PageFault).count(),
    }
}

/// Each task's name and priority, as the latest scheduler event of the window showing it has
/// them: the name in an event's fields is the task's own at that moment, while the one a line
/// begins with comes from tracefs' cache of names and may be older (a thread renamed after its
/// start).
fn seen(on_cpu: &[&Event], pid: u32) -> Option<(String, i32)> {
    on_cpu.iter().rev().find_map(|e| match &e.kind {
        Kind::Switch { prev, prev_prio, .. } if prev.pid == pid => Some((prev.comm.clone(), *prev_prio)),
        Kind::Switch { next, next_prio, .. } if next.pid == pid => Some((next.comm.clone(), *next_prio)),
        Kind::Wakeup { task, prio, .. } if task.pid == pid => Some((task.comm.clone(), *prio)),
        _ => None,
    })
}

/// The late interval split among what held the CPU, summed per holder (ns).
fn shares(late: &Late, on_cpu: &[&Event], all: &[Event], loop_faults: usize) -> Vec<(Cause, u64)> {
    let mut shares: Vec<(Cause, u64)> = Vec::new();
    let mut add = |cause: Cause, ns: u64| match shares.iter_mut().find(|(c, _)| *c == cause) {
        _ if ns == 0 => {}
        Some((_, total)) => *total += ns,
        None => shares.push((cause, ns)),
    };
    let loop_prio = seen(on_cpu, late.pid).map(|(_, p)| p);
    // What holds the CPU: the open handlers (innermost last) over the running task, which every
    // event line names and a switch changes.
    let mut handlers: Vec<Cause> = Vec::new();
    let mut running: Option<Task> = None;
    let holder = |handlers: &[Cause], running: &Option<Task>| match (handlers.last(), running) {
        (Some(h), _) => Holder::Handler(h.clone()),
        (None, Some(t)) if t.pid == late.pid => Holder::Loop,
        (None, Some(t)) if t.is_idle() => Holder::Idle,
        (None, Some(t)) => {
            let (comm, prio) = seen(on_cpu, t.pid).map_or((t.comm.clone(), None), |(c, p)| (c, Some(p)));
            let below_the_loop = matches!((prio, loop_prio), (Some(p), Some(l)) if p > l);
            Holder::Task(Cause::Preempted { comm, pid: t.pid, prio, below_the_loop })
        }
        (None, None) => Holder::Idle,
    };
    // The loop's wake-up (its timer fired, or its sample's event came): until then a quiet
    // stretch means the interrupt that should have come did not, whoever was on the CPU; after
    // it, the CPU's holder kept the loop from running.
    let woken_ns = on_cpu
        .iter()
        .find(|e| {
            e.ts_ns + GAP_NS >= late.due_ns
                && matches!(&e.kind, Kind::Wakeup { task, .. } if task.pid == late.pid)
        })
        .map_or(late.due_ns, |e| e.ts_ns);
    let mut from = late.due_ns;
    // A loop stopped (switched out in state `T` or `t`) is not woken by its timer or its
    // sample: until something continues it, the time is the stop's, whoever has the CPU.
    // (The events before `from` still tell what runs and which handlers are open.)
    if let Some((stopped_ns, by)) = stopped(late, on_cpu, all) {
        let until = by.as_ref().map_or(late.woke_ns, |(ts, _)| (*ts).min(late.woke_ns));
        add(Cause::Stopped { by: by.map(|(_, t)| t) }, until.saturating_sub(stopped_ns.max(late.due_ns)));
        from = from.max(until);
    }
    for e in on_cpu.iter().filter(|e| e.ts_ns <= late.woke_ns) {
        if running.as_ref().is_none_or(|t| t.pid != e.task.pid) {
            running = Some(e.task.clone());
        }
        if e.ts_ns > from {
            charge(holder(&handlers, &running), e.ts_ns - from, e.ts_ns <= woken_ns, loop_faults, &mut add);
            from = e.ts_ns;
        }
        match &e.kind {
            Kind::IrqEntry { irq, name } => handlers.push(Cause::Irq { irq: *irq, name: name.clone() }),
            Kind::SoftirqEntry { action } => handlers.push(Cause::Softirq { action: action.clone() }),
            Kind::VectorEntry(name) => handlers.push(Cause::Vector { name: name.clone() }),
            Kind::IrqExit { .. } | Kind::SoftirqExit { .. } | Kind::VectorExit(_) => {
                handlers.pop();
            }
            Kind::Switch { next, .. } => {
                handlers.clear();
                running = Some(next.clone());
            }
            Kind::Wakeup { .. } | Kind::IpiSend { .. } | Kind::PageFault | Kind::Other(_) => {}
        }
    }
    if late.woke_ns > from {
        charge(
            holder(&handlers, &running),
            late.woke_ns - from,
            late.woke_ns <= woken_ns,
            loop_faults,
            &mut add,
        );
    }
    shares
}

/// When the loop was stopped, if its last switch-out before it woke left it in state `T`
/// (stopped) or `t` (traced), and who woke it again after (the waker runs the wake-up's event).
/// The waker may run on another CPU: it is looked for among `all` the events.
fn stopped(late: &Late, on_cpu: &[&Event], all: &[Event]) -> Option<(u64, Option<(u64, Task)>)> {
    let last_out = on_cpu.iter().rev().find(|e| {
        e.ts_ns <= late.woke_ns && matches!(&e.kind, Kind::Switch { prev, .. } if prev.pid == late.pid)
    })?;
    let Kind::Switch { prev_state, .. } = &last_out.kind else { return None };
    // (It may come after the loop was due: a signal taken on the way to its next cycle.)
    if !(prev_state.starts_with('T') || prev_state.starts_with('t')) {
        return None;
    }
    let by = all
        .iter()
        .filter(|e| {
            e.ts_ns > last_out.ts_ns
                && e.ts_ns <= late.woke_ns
                && matches!(&e.kind, Kind::Wakeup { task, .. } if task.pid == late.pid)
        })
        .min_by_key(|e| e.ts_ns)
        .map(|e| (e.ts_ns, e.task.clone()));
    Some((last_out.ts_ns, by))
}

/// Charges a stretch of `ns` with no event in it to what held the CPU; `before_wakeup`: the
/// loop's wake-up had not come yet; `loop_faults`: the loop's page faults in the interval.
fn charge(
    holder: Holder,
    ns: u64,
    before_wakeup: bool,
    loop_faults: usize,
    add: &mut impl FnMut(Cause, u64),
) {
    match holder {
        // The loop ran in the interval (its previous cycle, or its work before a publication
        // that came late) and faulted: its time is the faults'.
        Holder::Loop if loop_faults > 0 => add(Cause::PageFaults { count: loop_faults }, ns),
        // A running task or softirq takes the timer's interrupt at once: a quiet stretch under
        // either before the loop's wake-up is the vCPU not running (or interrupts off, which the
        // events cannot tell apart).
        Holder::Task(_) | Holder::Handler(Cause::Softirq { .. }) if before_wakeup && ns > GAP_NS => {
            add(Cause::VcpuNotRunning, ns)
        }
        Holder::Handler(cause) | Holder::Task(cause) => add(cause, ns),
        // An idle CPU, or the loop itself, quiet for longer than any wake-up path takes: the
        // vCPU was not running. Shorter stretches are the wake-up's own path.
        Holder::Idle | Holder::Loop if ns > GAP_NS => add(Cause::VcpuNotRunning, ns),
        Holder::Idle | Holder::Loop => {}
    }
}
