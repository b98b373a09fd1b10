//! The names of the files in a run's output folder, in one place: the processes that write
//! them and the tools that read them use these.

/// The trio's (and `puma-sim run`'s) summary.
pub const SUMMARY: &str = "summary.json";
/// One row per controller cycle.
pub const TRACE: &str = "trace.csv";
/// Every sample of the channels; later parts are [`mcap_part`].
pub const MCAP: &str = "run.mcap";
/// The plant's report at exit, merged into the summary.
pub const PLANT_REPORT: &str = "plant.json";
/// The controller's report at exit, merged into the summary.
pub const CONTROLLER_REPORT: &str = "controller.json";
/// The controller's learned state, kept by the monitor for `--restore`.
pub const SNAPSHOT: &str = crate::snapshot::FILE_NAME;
/// What the dashboard's `q` leaves for the launcher.
pub const STOP_REQUEST: &str = "stop.request";
/// The launcher's own log.
pub const LAUNCHER_LOG: &str = "run.sh.log";
/// Every late event of a `--why` run and its cause, one JSON object a line, in time order.
pub const LATE_EVENTS: &str = "late_events.jsonl";
/// The latency benchmark's figures.
pub const BENCH: &str = "bench.json";
/// The machine check the benchmark ran first (`puma-bench doctor`).
pub const DOCTOR: &str = "doctor.json";

/// Part `k` of the recording: `run.mcap`, then `run.1.mcap`, `run.2.mcap`...
pub fn mcap_part(k: usize) -> String {
    match k {
        0 => MCAP.to_owned(),
        k => format!("run.{k}.mcap"),
    }
}

/// A process's log (`plant.log`), or that of its `n`-th restart (`plant.restart1.log`).
pub fn log(process: &str, restart: u32) -> String {
    match restart {
        0 => format!("{process}.log"),
        n => format!("{process}.restart{n}.log"),
    }
}

/// A latency histogram, in HdrHistogram's percentile format (`sensor_to_actuator.hgrm`).
pub fn histogram(name: &str) -> String {
    format!("{name}.hgrm")
}

/// A latency histogram's samples per 1 us bin ([`crate::hgrm::counts_per_us`]).
pub fn counts(name: &str) -> String {
    format!("{name}.counts")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbered_names() {
        assert_eq!([mcap_part(0), mcap_part(2)], ["run.mcap", "run.2.mcap"]);
        assert_eq!([log("plant", 0), log("controller", 3)], ["plant.log", "controller.restart3.log"]);
        assert_eq!(histogram("controller_wake_latency"), "controller_wake_latency.hgrm");
    }
}
