//! `puma-controller`: the adaptive fuzzy controller as a 1 kHz process. This file parses the
//! command line; [`controller::process`] runs it.

use clap::Parser;
use controller::process::{self, RunArgs};
use std::process::ExitCode;

/// The paper's adaptive fuzzy controller of the PUMA 560, at 1 kHz over iceoryx2.
#[derive(Parser)]
#[command(version, about, long_about = None)]
enum Command {
    /// Run the control loop: read <ns>/state, publish <ns>/command and <ns>/telemetry.
    ///
    /// Real time by default: absolute deadlines phase-locked to the plant's tick epoch plus
    /// --offset-us; every missed period counted and skipped. With --lockstep it answers each
    /// state as it arrives. SIGINT/SIGTERM end the run cleanly; --out DIR receives
    /// controller.json.
    Run(RunArgs),
}

fn main() -> ExitCode {
    let Command::Run(args) = Command::parse();
    match process::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("puma-controller: {e:#}");
            ExitCode::FAILURE
        }
    }
}
