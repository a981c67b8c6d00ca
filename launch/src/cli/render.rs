//! `launch render`: a run log as a self-contained HTML player and/or one frame as SVG.

use super::{write_output, CliResult, InputError};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    run_log: PathBuf,
    /// The HTML player to write.
    #[arg(long)]
    out: Option<PathBuf>,
    /// An SVG figure of one frame.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Which frame the SVG shows (0 = the start; default: the final configuration).
    #[arg(long)]
    frame: Option<usize>,
}

pub fn run(a: Args) -> CliResult {
    if a.out.is_none() && a.svg.is_none() {
        return Err(InputError(anyhow::anyhow!(
            "nothing to write: give --out run.html and/or --svg frame.svg"
        )));
    }
    let log = model::runlog::read_run_log(&a.run_log)?;
    let frames = sim::frames::run_frames(&log).map_err(|e| {
        anyhow::anyhow!("{}: the run log does not replay: {e}", a.run_log.display())
    })?;
    if let Some(k) = a.frame {
        if k >= frames.len() {
            return Err(InputError(anyhow::anyhow!(
                "--frame {k}: the run has frames 0..={}",
                frames.len() - 1
            )));
        }
    }
    let title = format!(
        "{}: {} robots of {}, {} moves, {} ({}), seed {}",
        a.run_log
            .file_name()
            .map_or("run".into(), |n| n.to_string_lossy()),
        frames.robots.len(),
        frames.algorithm,
        frames.steps.len(),
        frames.scheduler,
        frames.runtime,
        frames.seed
    );
    if let Some(path) = &a.out {
        let html = viz::render::render_html(&frames, &title)?;
        write_output(path, html.as_bytes())?;
        println!("wrote {} ({} frames)", path.display(), frames.len());
    }
    if let Some(path) = &a.svg {
        let k = a.frame.unwrap_or(frames.len() - 1);
        write_output(path, viz::render::render_svg(&frames, k).as_bytes())?;
        println!("wrote {} (frame {k})", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
