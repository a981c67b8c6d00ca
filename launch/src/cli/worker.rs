//! `launch worker`: a worker host for runs across hosts (`launch run --hosts`). It listens on
//! its zenoh endpoint and serves the launchers that present its host secret until stopped.

use super::{bin_dir, CliResult, InputError};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// The zenoh endpoint to listen on, e.g. `tcp/worker1.lab:7447` (launchers connect to it).
    #[arg(long)]
    listen: String,
    /// The host secret's file (owner-only, 16 bytes at least); else `ROBOTS_HOST_SECRET`.
    /// Never on the command line.
    #[arg(long)]
    secret_file: Option<PathBuf>,
}

pub fn run(a: Args) -> CliResult {
    if launch::hosts::network::tcp_address(&a.listen).is_none() {
        return Err(InputError(anyhow::anyhow!(
            "--listen: {:?} is not tcp/HOST:PORT",
            a.listen
        )));
    }
    let secret = launch::hosts::secret_from(a.secret_file.as_deref())
        .map_err(|e| InputError(anyhow::anyhow!("--secret-file: {e}")))?;
    launch::signals::stop_flag();
    let mut worker = launch::hosts::worker::Worker::listen(&a.listen, &secret, bin_dir()?)
        .map_err(InputError)?;
    eprintln!("worker {} listening on {}", worker.id(), a.listen);
    match worker.serve() {
        Ok(()) => Ok(ExitCode::SUCCESS),
        Err(e) => super::failed(e),
    }
}
