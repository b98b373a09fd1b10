//! `puma-launch` (and `./run.sh`): parses the command line and runs the trio (the library,
//! [`launcher`], does the rest).

use clap::{CommandFactory, FromArgMatches};
use launcher::{Args, Exit, messages};

fn main() {
    // Under run.sh, the usage names run.sh.
    let wrapped = std::env::args().collect::<Vec<_>>().windows(2).any(|w| w[0] == "--as" && w[1] == "run.sh");
    let command = Args::command().bin_name(if wrapped { "run.sh" } else { "puma-launch" });
    let args = match command.try_get_matches().and_then(|m| Args::from_arg_matches(&m)) {
        Ok(args) => args,
        Err(e) => {
            let code = if e.use_stderr() { Exit::BadOption.code() } else { 0 };
            let _ = e.print();
            std::process::exit(code);
        }
    };
    messages::set_name(&args.name);
    let exit = launcher::run(&args).unwrap_or_else(|e| {
        messages::say(format!("{e:#}"));
        Exit::Failed
    });
    std::process::exit(exit.code());
}
