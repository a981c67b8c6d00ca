//! Pictures and measurements of runs: frames replayed from a run log, the HTML player and SVG
//! figures, the live terminal view, SVG plots of batch results, Chrome trace export and latency
//! tables of cycle traces. It draws and formats what it is given; it never runs a run.

pub mod chrome_trace;
pub mod frames;
pub mod latency;
pub mod plot;
pub mod render;
pub mod stats;
pub mod watch;
