//! Pictures and measurements of runs: the HTML player and SVG figures of a run's frames
//! (`sim::frames`), the live terminal view, SVG plots of batch results, Chrome trace export and
//! latency tables of cycle traces. It draws and formats what it is given; it never runs or
//! replays a run.

pub mod chrome_trace;
pub mod latency;
pub mod plot;
pub mod render;
pub mod stats;
pub mod watch;
