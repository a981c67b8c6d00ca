//! The launcher's library: the multi-process supervisor (processes, faults, clean-up), batch
//! sweeps, benchmarks and the command line's output types. The binary is a thin CLI over it;
//! rules, formats, runtimes and pictures live in the crates below.

pub mod batch;
pub mod bench;
pub mod explore;
pub mod hosts;
pub mod output;
pub mod resumable;
pub mod signals;
pub mod supervisor;
