//! `puma-plant`: the PUMA 560 emulator's command line. This file parses it; `model` answers
//! queries through [`emulator::model_tool`], `run` is [`emulator::process`].

use anyhow::Context;
use clap::Parser;
use emulator::process::{self, RunArgs};
use std::io::{self, BufWriter};
use std::process::ExitCode;

/// PUMA 560 plant: arm dynamics (first three joints, wrist locked), gears, friction and motors.
#[derive(Parser)]
#[command(version, about, long_about = None)]
enum Command {
    /// Query the model: one JSON object per line on stdin, one answer per line on stdout.
    ///
    /// Input:  {"q":[q1,q2,q3], "qd":[..], "qdd":[..]}  with an optional "tau":[..]   (SI units)
    ///
    /// Output: tau_rigid (rigid-body inverse dynamics), tau (full model: M qdd + coriolis +
    /// gravity - friction), mass_matrix (with diag(Jm G^2)), mass_matrix_rigid, gravity (torque
    /// that holds the arm), coriolis (C(q,qd) qd), friction (torque acting on each joint,
    /// opposing the motion), wrist_position (shoulder frame), jacobian (row-major), and qdd
    /// (forward dynamics) when tau is given.
    ///
    /// A bad line is reported on stderr with its line number; the other lines are still
    /// answered, and the exit status is 1 once input ends.
    ///
    /// Example: echo '{"q":[0,0,0],"qd":[0,0,0],"qdd":[0,0,0]}' | puma-plant model
    Model,
    /// Run the emulator: publish state at a fixed rate on <ns>/state, apply <ns>/command.
    ///
    /// Real time by default: absolute 1 kHz deadlines, the newest command applied at each tick
    /// (zero-order hold), the brake on when no fresh command arrives within the timeout.
    /// With --lockstep the plant advances only when the command for its last state arrives.
    /// SIGINT/SIGTERM end the run cleanly; --out DIR receives plant.json.
    Run(RunArgs),
}

fn main() -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("puma-plant: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> anyhow::Result<ExitCode> {
    match Command::parse() {
        Command::Model => {
            let rejected = emulator::model_tool::run(
                io::stdin().lock(),
                BufWriter::new(io::stdout().lock()),
                io::stderr(),
            )
            .context("reading queries from stdin or writing answers to stdout")?;
            if rejected > 0 {
                eprintln!("puma-plant model: {rejected} line(s) rejected");
                return Ok(ExitCode::FAILURE);
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Run(args) => {
            process::run(args)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}
