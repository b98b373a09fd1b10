//! Classifies kept traces again: `cargo run -p lateness --example classify -- FILE...`, each
//! a `cycle-N.trace` of `puma-bench why --keep-traces` (the late wake-up in its first line).

fn main() {
    for path in std::env::args().skip(1) {
        match std::fs::read_to_string(&path).map_err(|e| e.to_string()).and_then(|t| lateness::fixture(&t)) {
            Ok((late, events)) => {
                let a = lateness::classify(&late, &events);
                let json = serde_json::to_string(&a).unwrap_or_default();
                println!("{path}: {} {:.0} us late; {json}", a.cause.kind(), a.late_us);
            }
            Err(e) => eprintln!("{path}: {e}"),
        }
    }
}
