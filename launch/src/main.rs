//! `launch`: the command line over the launcher's libraries (one module per subcommand in
//! `cli/`). Exit codes: 0 success, 1 the run ended otherwise, 2 invalid input.

mod cli;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    // Like other Unix tools, end quietly when the reader of our output goes away (`| head`).
    // SAFETY: resetting a signal disposition at start-up, before any thread exists.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    let code = match cli::run(cli::Cli::parse()) {
        Ok(code) => code,
        Err(cli::InputError(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    };
    // A robot program that decided for an in-process tool and failed voids what the tool made
    // of its decisions; no program outlives the tool.
    let failure = decide::first_failure();
    decide::stop_shared();
    match failure {
        Some(why) => {
            eprintln!("error: {why}");
            ExitCode::from(1)
        }
        None => code,
    }
}
