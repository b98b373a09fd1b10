//! The lines of a recorder's read that each late wake-up needs: from [`BEFORE_NS`] before it
//! was due to [`AFTER_NS`] after it woke. Only those are parsed (under loopback load a read holds
//! a million events a second), and a read's last stretch is kept for the wake-ups the next read
//! learns of ([`since`]).

use crate::classify::Late;

/// How far before a late wake-up's due time its window begins.
pub const BEFORE_NS: u64 = 5_000_000;
/// How far after its wake-up its window ends.
pub const AFTER_NS: u64 = 500_000;

/// A late wake-up's window (ns, both ends included).
pub fn of(l: &Late) -> (u64, u64) {
    (l.due_ns.saturating_sub(BEFORE_NS), l.woke_ns + AFTER_NS)
}

/// Each late wake-up's lines, the lines in time order (as tracefs prints them), the wake-ups in
/// any order.
pub fn windows<'a>(late: &[Late], lines: impl Iterator<Item = &'a str>) -> Vec<Vec<&'a str>> {
    let spans: Vec<(u64, u64)> = late.iter().map(of).collect();
    let (first, last) = (spans.iter().map(|s| s.0).min(), spans.iter().map(|s| s.1).max());
    let mut out: Vec<Vec<&str>> = vec![Vec::new(); late.len()];
    let (Some(first), Some(last)) = (first, last) else { return out };
    for line in lines {
        let Some(ts) = crate::event::timestamp_ns(line) else { continue };
        if ts < first || ts > last {
            continue;
        }
        for (k, (from, to)) in spans.iter().enumerate() {
            if (*from..=*to).contains(&ts) {
                out[k].push(line);
            }
        }
    }
    out
}

/// The lines of `text` from `from_ns` on.
pub fn since(text: &str, from_ns: u64) -> String {
    let start = text
        .lines()
        .position(|l| crate::event::timestamp_ns(l).is_some_and(|ts| ts >= from_ns))
        .unwrap_or(usize::MAX);
    text.lines().skip(start).map(|l| format!("{l}\n")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(us: u64) -> String {
        format!("  x-1 [001] d.... {}.{:06}: page_fault_user: a=1", us / 1_000_000, us % 1_000_000)
    }

    #[test]
    fn each_wake_up_gets_the_lines_of_its_window_and_no_other() {
        let late = |due_us: u64, woke_us: u64| Late {
            cpu: 1,
            pid: 7,
            due_ns: due_us * 1000,
            woke_ns: woke_us * 1000,
        };
        let ls: Vec<String> =
            [1_000_000, 1_004_000, 1_006_000, 1_006_400, 1_007_000, 1_020_000].map(line).into();
        let w =
            windows(&[late(1_006_000, 1_006_300), late(1_019_000, 1_019_100)], ls.iter().map(|s| s.as_str()));
        // 1.001 .. 1.0068 s, and 1.014 .. 1.0196 s.
        assert_eq!(w[0], [&ls[1], &ls[2], &ls[3]].map(|s| s.as_str()));
        assert!(w[1].is_empty());
        assert_eq!(since(&ls.join("\n"), 1_006_400_000).lines().count(), 3);
    }
}
