//! The kernel's events as tracefs prints them (`trace` of an instance with `trace_clock` set to
//! `mono`, so that its times are the loops' CLOCK_MONOTONIC):
//!
//! ```text
//!       lto cgu.08-20766   [001] d.h..   732.714063: irq_handler_entry: irq=36 name=virtio1-req.0
//! ```
//!
//! the running task (its name may hold spaces and dashes) and pid, the CPU, the context flags,
//! the time (s, to the microsecond), the event and its fields.

use serde::{Deserialize, Serialize};

/// A task: its name (`comm`) and thread id.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct Task {
    /// Its name, as the kernel keeps it (at most 15 bytes).
    pub comm: String,
    /// Its thread id (0: the idle task).
    pub pid: u32,
}

impl Task {
    /// Whether this is the CPU's idle task.
    pub fn is_idle(&self) -> bool {
        self.pid == 0
    }
}

/// What happened.
#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    /// `sched_switch`: the CPU went from `prev` to `next`.
    Switch {
        /// The task that stopped running.
        prev: Task,
        /// Its kernel priority (0-99 real time, inverted: 99 - rt priority; 100-139 normal).
        prev_prio: i32,
        /// Its state (`R`: still runnable, so preempted; `S`, `D`: it slept).
        prev_state: String,
        /// The task that runs now.
        next: Task,
        /// Its kernel priority.
        next_prio: i32,
    },
    /// `sched_wakeup`: a task was made runnable.
    Wakeup {
        /// The task.
        task: Task,
        /// Its kernel priority.
        prio: i32,
        /// The CPU it will run on.
        target_cpu: u32,
    },
    /// `irq_handler_entry`.
    IrqEntry {
        /// The interrupt's number.
        irq: u32,
        /// Its handler's name.
        name: String,
    },
    /// `irq_handler_exit`.
    IrqExit {
        /// The interrupt's number.
        irq: u32,
    },
    /// `softirq_entry`.
    SoftirqEntry {
        /// The softirq (`TIMER`, `NET_RX`, `RCU`, ...).
        action: String,
    },
    /// `softirq_exit`.
    SoftirqExit {
        /// The softirq.
        action: String,
    },
    /// An x86 vector's handler began (`local_timer_entry`, `reschedule_entry`,
    /// `call_function_single_entry`, ...): the name without `_entry`.
    VectorEntry(String),
    /// Its end.
    VectorExit(String),
    /// `ipi_send_cpu`: this CPU asked another to act.
    IpiSend {
        /// The CPU asked.
        target_cpu: u32,
    },
    /// `page_fault_user`.
    PageFault,
    /// Any other event, by name.
    Other(String),
}

/// One event.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// When (CLOCK_MONOTONIC ns, to the microsecond).
    pub ts_ns: u64,
    /// On which CPU.
    pub cpu: u32,
    /// The task running when it happened.
    pub task: Task,
    /// What happened.
    pub kind: Kind,
}

/// The value of `key=` in an event's fields: up to the next ` word=`, ` ==>`, `]` or the end
/// (a task's name may hold spaces).
fn field<'a>(fields: &'a str, key: &str) -> Option<&'a str> {
    let mut from = 0;
    let start = loop {
        let at = from + fields[from..].find(key)?;
        let after = at + key.len();
        let bounded = at == 0 || matches!(fields.as_bytes()[at - 1], b' ' | b'[');
        if bounded && fields[after..].starts_with('=') {
            break after + 1;
        }
        from = after;
    };
    let rest = &fields[start..];
    let mut end = rest.len();
    for (i, _) in rest.match_indices(' ') {
        let next = &rest[i + 1..];
        let word = next.split([' ', '=']).next().unwrap_or("");
        let is_key = !word.is_empty()
            && word.bytes().all(|b| b.is_ascii_lowercase() || b == b'_')
            && next[word.len()..].starts_with('=');
        if is_key || next.starts_with("==>") || next.starts_with('[') {
            end = i;
            break;
        }
    }
    Some(rest[..end].trim_end_matches(']'))
}

fn number<T: std::str::FromStr>(fields: &str, key: &str) -> Option<T> {
    field(fields, key)?.trim().parse().ok()
}

fn task(fields: &str, comm: &str, pid: &str) -> Option<Task> {
    Some(Task { comm: field(fields, comm)?.to_owned(), pid: number(fields, pid)? })
}

fn kind(name: &str, fields: &str) -> Option<Kind> {
    Some(match name {
        "sched_switch" => Kind::Switch {
            prev: task(fields, "prev_comm", "prev_pid")?,
            prev_prio: number(fields, "prev_prio")?,
            prev_state: field(fields, "prev_state")?.to_owned(),
            next: task(fields, "next_comm", "next_pid")?,
            next_prio: number(fields, "next_prio")?,
        },
        "sched_wakeup" => Kind::Wakeup {
            task: task(fields, "comm", "pid")?,
            prio: number(fields, "prio")?,
            target_cpu: number(fields, "target_cpu")?,
        },
        "irq_handler_entry" => {
            Kind::IrqEntry { irq: number(fields, "irq")?, name: field(fields, "name")?.to_owned() }
        }
        "irq_handler_exit" => Kind::IrqExit { irq: number(fields, "irq")? },
        "softirq_entry" => Kind::SoftirqEntry { action: field(fields, "action")?.to_owned() },
        "softirq_exit" => Kind::SoftirqExit { action: field(fields, "action")?.to_owned() },
        "ipi_send_cpu" => Kind::IpiSend { target_cpu: number(fields, "cpu")? },
        "page_fault_user" => Kind::PageFault,
        _ => match (name.strip_suffix("_entry"), name.strip_suffix("_exit")) {
            (Some(v), _) if !v.starts_with("irq_handler") => Kind::VectorEntry(v.to_owned()),
            (_, Some(v)) => Kind::VectorExit(v.to_owned()),
            _ => Kind::Other(name.to_owned()),
        },
    })
}

/// One line of tracefs' `trace`; `None` for a comment, a blank line or a line of another shape.
pub fn parse_line(line: &str) -> Option<Event> {
    // The CPU field, `[001]`, is the first ` [digits] ` after a `-pid`: a task's name may hold
    // brackets, so each candidate is tried in turn.
    let mut search = 0;
    let (head, tail) = loop {
        let open = search + line[search..].find(" [")?;
        let close = open + 2 + line[open + 2..].find(']')?;
        let digits = &line[open + 2..close];
        let head = line[..open].trim_end();
        let pid_ok = head
            .rsplit_once('-')
            .is_some_and(|(_, p)| !p.is_empty() && p.bytes().all(|b| b.is_ascii_digit()));
        if !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) && pid_ok {
            break ((head.trim_start(), digits), &line[close + 1..]);
        }
        search = open + 2;
    };
    let ((who, cpu), rest) = (head, tail);
    let (comm, pid) = who.rsplit_once('-')?;
    let mut words = rest.split_whitespace();
    let _flags = words.next()?;
    let ts = words.next()?;
    let ts_ns = stamp_ns(ts)?;
    let ts = &ts[..ts.len() - 1];
    let after_ts = &rest[rest.find(ts)? + ts.len() + 1..];
    let (name, fields) = after_ts.trim_start().split_once(':')?;
    Some(Event {
        ts_ns,
        cpu: cpu.parse().ok()?,
        task: Task { comm: comm.to_owned(), pid: pid.parse().ok()? },
        kind: kind(name, fields.trim())?,
    })
}

/// A line's time (ns) without parsing the rest: the first word of the shape `732.714063:`. A
/// quick filter before [`parse_line`] (a task whose name holds such a word may mislead it; the
/// full parse then tells).
pub fn timestamp_ns(line: &str) -> Option<u64> {
    line.split_whitespace().find_map(stamp_ns)
}

/// One word of the shape `732.714063:` as ns; `None` for any other word.
fn stamp_ns(word: &str) -> Option<u64> {
    let (secs, micros) = word.strip_suffix(':')?.split_once('.')?;
    if secs.is_empty() || micros.is_empty() || micros.len() > 9 {
        return None;
    }
    let scale = 10u64.pow(9 - micros.len() as u32);
    Some(secs.parse::<u64>().ok()? * 1_000_000_000 + micros.parse::<u64>().ok()? * scale)
}

/// Every event of a `trace` file's text, in time order.
pub fn parse(text: &str) -> Vec<Event> {
    let mut events: Vec<Event> = text.lines().filter_map(parse_line).collect();
    events.sort_by_key(|e| (e.ts_ns, e.cpu));
    events
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_task_name_with_spaces_and_each_event_of_the_recorder() {
        let e = parse_line("      lto cgu.08-20766   [001] d..2.   732.716027: sched_switch: prev_comm=lto cgu.08 prev_pid=20766 prev_prio=120 prev_state=R ==> next_comm=puma-controller next_pid=20775 next_prio=18").unwrap();
        assert_eq!((e.ts_ns, e.cpu, e.task.pid), (732_716_027_000, 1, 20766));
        assert_eq!(e.task.comm, "lto cgu.08");
        let Kind::Switch { prev, prev_state, next, next_prio, .. } = e.kind else { panic!("{:?}", e.kind) };
        assert_eq!(
            (prev.comm.as_str(), prev_state.as_str(), next.comm.as_str(), next.pid, next_prio),
            ("lto cgu.08", "R", "puma-controller", 20775, 18)
        );

        let kinds: Vec<Kind> = [
            "  lto cgu.08-20766   [001] d.s4.   732.714097: sched_wakeup: comm=bash pid=20772 prio=120 target_cpu=000",
            "  lto cgu.08-20766   [001] d.h..   732.714063: irq_handler_entry: irq=36 name=virtio1-req.0",
            "  lto cgu.08-20766   [001] d.h..   732.714069: irq_handler_exit: irq=36 ret=handled",
            "  lto cgu.08-20766   [001] ..s..   732.714071: softirq_entry: vec=4 [action=BLOCK]",
            "  lto cgu.08-20766   [001] ..s..   732.714104: softirq_exit: vec=4 [action=BLOCK]",
            "  lto cgu.08-20766   [001] d.h..   732.716008: local_timer_entry: vector=236",
            "  lto cgu.02-20764   [001] dnh1.   732.888048: reschedule_exit: vector=253",
            "  lto cgu.08-20766   [001] d.s4.   732.714081: ipi_send_cpu: cpu=0 callsite=wakeup_preempt+0x90/0xa0 callback=0x0",
            "  lto cgu.08-20766   [001] d....   732.714565: page_fault_user: address=0x7fb4cec2a000 ip=0x7fb4f1d4c7cf error_code=0x6",
        ]
        .iter()
        .map(|l| parse_line(l).unwrap().kind)
        .collect();
        assert_eq!(
            kinds,
            [
                Kind::Wakeup { task: Task { comm: "bash".into(), pid: 20772 }, prio: 120, target_cpu: 0 },
                Kind::IrqEntry { irq: 36, name: "virtio1-req.0".into() },
                Kind::IrqExit { irq: 36 },
                Kind::SoftirqEntry { action: "BLOCK".into() },
                Kind::SoftirqExit { action: "BLOCK".into() },
                Kind::VectorEntry("local_timer".into()),
                Kind::VectorExit("reschedule".into()),
                Kind::IpiSend { target_cpu: 0 },
                Kind::PageFault,
            ]
        );
    }

    #[test]
    fn the_quick_timestamp_is_the_full_parse_s() {
        let line =
            "      lto cgu.08-20766   [001] d.h..   732.714063: irq_handler_entry: irq=36 name=virtio1-req.0";
        assert_eq!(timestamp_ns(line), Some(parse_line(line).unwrap().ts_ns));
        assert_eq!(timestamp_ns("# tracer: nop"), None);
    }

    #[test]
    fn comments_and_other_shapes_are_passed_over() {
        assert!(parse_line("# tracer: nop").is_none());
        assert!(parse_line("").is_none());
        assert!(parse_line("CPU:1 [LOST 120 EVENTS]").is_none());
        let odd = parse_line(
            "  a [b]-7   [000] d....  1.000002: sched_wakeup: comm=x pid=1 prio=98 target_cpu=000",
        )
        .unwrap();
        assert_eq!((odd.task.comm.as_str(), odd.cpu, odd.ts_ns), ("a [b]", 0, 1_000_002_000));
    }
}
