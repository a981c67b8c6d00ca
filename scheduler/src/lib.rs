//! The scheduler process: the adversary and the clock of a multi-process run. It asks the same
//! `model::Demon` as the in-process runtime who acts next and in which frame, injects the
//! configured delays, activates agents and orders landings. It never touches positions.

pub mod process;
pub mod setup;
pub mod state;

#[cfg(test)]
mod tests;
