//! The in-process runtime and replay: the same model, scheduler policies and algorithms as the
//! multi-process system, in one thread, deterministic from a seed (tests, batches, pictures).
//! No process, transport or clock decides anything here.

pub mod frames;
mod inprocess;
mod replay;

pub use inprocess::{
    final_robots, label_name, landmarks, run_in_process, run_in_process_observed, run_steps,
    SimOptions, SimProgress, SimResult,
};
#[cfg(test)]
mod tests;

pub use replay::{log_scenario, replay, replay_observed, ReplayError, ReplayStep, ReplaySummary};
