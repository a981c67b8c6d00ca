//! `launch sim`: one scenario in-process, deterministic from its seed, with the report, an
//! optional run log, the unique-mover check and a live view.

use super::{exit_for, stderr_is_terminal, CliResult};
use scenario::Scenario;
use sim::{run_in_process_observed, SimOptions};
use std::path::PathBuf;
use std::time::Duration;

#[derive(clap::Args)]
pub struct Args {
    scenario: PathBuf,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
    /// Ask every robot after every move and report the most enabled at once.
    #[arg(long)]
    check_unique_mover: bool,
    /// Write the run log (scenario + schedule) to this file.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Draw the grid live in the terminal while the run goes (slowed to be watched).
    #[arg(long)]
    watch: bool,
    /// With --watch: milliseconds to show each change.
    #[arg(long, default_value_t = 40)]
    watch_delay_ms: u64,
}

pub fn run(a: Args) -> CliResult {
    let scn = Scenario::from_path(&a.scenario)?;
    let opts = SimOptions {
        check_unique_mover: a.check_unique_mover,
        record_log: a.log.is_some(),
    };
    let prepared = scn.prepare()?;
    let styles: Vec<algorithm::Style> = scn
        .inputs
        .iter()
        .map(|i| prepared.configured.problem.style(*i))
        .collect();
    let mut view = a.watch.then(|| viz::watch::TerminalView::new(60));
    let bar = if !a.watch && stderr_is_terminal() {
        let b = indicatif::ProgressBar::new_spinner();
        b.enable_steady_tick(Duration::from_millis(200));
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let title = format!(
        "{}: {} robots of {}, in-process",
        a.scenario.display(),
        scn.robots(),
        scn.algorithm
    );
    let mut changes = 0u64;
    let result = run_in_process_observed(&scn, &opts, &mut |p| {
        changes += 1;
        if let Some(v) = view.as_mut() {
            v.draw(
                &viz::watch::ViewState {
                    positions: p.world.positions(),
                    styles: &styles,
                    moves: p.world.moves(),
                    activations: p.activations,
                    epochs: p.epochs,
                    label: p.label,
                    collisions: Some(p.world.collisions()),
                    title: &title,
                },
                true,
            );
            std::thread::sleep(Duration::from_millis(a.watch_delay_ms));
        } else if changes & 63 == 0 {
            bar.set_message(format!(
                "{} moves, {} activations, {} epochs",
                p.world.moves(),
                p.activations,
                p.epochs
            ));
        }
    });
    bar.finish_and_clear();
    let result = result?;
    if let (Some(path), Some(run_log)) = (&a.log, &result.log) {
        model::runlog::write_run_log(path, run_log)?;
    }
    if a.json {
        super::print_json(&result.report);
    } else {
        println!("{}", result.report.summary());
    }
    Ok(exit_for(result.report.success))
}
