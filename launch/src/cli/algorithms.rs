//! `launch algorithms`: every registered algorithm with one line, its parameters, its robots'
//! keys, its generator axes, its labels and what it requires of the model.

use super::CliResult;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Print them as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> CliResult {
    let list = launch::output::AlgorithmInfo::all();
    if a.json {
        super::print_json(&list);
    } else {
        for info in &list {
            print!("{}", info.text());
        }
    }
    Ok(ExitCode::SUCCESS)
}
