//! `puma-estop`: engage or release the e-stop of a running trio's plant.

use clap::Parser;
use std::process::ExitCode;
use std::time::Duration;
use wire::{EstopAction, EstopSource};

/// Engage the e-stop of the plant on a namespace (drives off, brakes on, latched across
/// restarts), or release it. Exits 0 once the plant has acknowledged; non-zero, naming why,
/// when no plant answers or it refuses. The plant acts from its next latch: the state of the
/// tick after the acknowledged one is the first to show it.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    /// iceoryx2 namespace of the trio.
    #[arg(long, default_value = "puma")]
    ns: String,
    /// Release the e-stop instead of engaging it: the arm moves again with the controller's
    /// next fresh command, which re-enters bumplessly.
    #[arg(long)]
    release: bool,
    /// How long to wait for the plant's acknowledgement (ms).
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..=60_000))]
    timeout_ms: u64,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let action = if cli.release { EstopAction::Release } else { EstopAction::Engage };
    match wire::estop::request(&cli.ns, action, EstopSource::Tool, Duration::from_millis(cli.timeout_ms)) {
        Ok(ack) => {
            let taken_us = ack.received_ns.saturating_sub(ack.request_publish_ns) as f64 / 1e3;
            println!(
                "puma-estop: {} acknowledged by the plant on `{}` at tick {} (t = {:.3} s), {taken_us:.0} us after the request; e-stop {}",
                action.name(),
                cli.ns,
                ack.tick,
                ack.plant_time_s,
                if ack.engaged != 0 { "engaged" } else { "released" }
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("puma-estop: {e}");
            ExitCode::FAILURE
        }
    }
}
