//! The world-server process: the only source of truth for positions in a multi-process run. It
//! receives moves, applies the landings the scheduler orders with the shared `model::World`
//! rules, publishes snapshots, journals everything and decides when the run is over.

pub mod process;
pub mod setup;
pub mod state;

#[cfg(test)]
mod tests;
