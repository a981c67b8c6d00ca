//! What the scheduler process is started with (a JSON file the launcher writes) and what it
//! reports at the end. Plain data; the policies themselves are `model::Demon`.

use algorithm::ModelOptions;
use messages::Transport;
use model::{Delay, Policy};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SchedulerSetup {
    pub run_id: String,
    pub robots: usize,
    pub policy: Policy,
    pub seed: u64,
    pub ssync_probability: f64,
    /// The k of `bounded` and `k-async`.
    #[serde(default = "one")]
    pub k: u32,
    /// The order of `sequential`.
    #[serde(default)]
    pub order: model::SequentialOrder,
    /// The steps of `script`.
    #[serde(default)]
    pub script: Vec<model::Step>,
    /// How many robots the adversary crashes (`[scheduler] crash`).
    #[serde(default)]
    pub crash: u32,
    /// How an ASYNC cycle's Look, Compute and Move make up events.
    #[serde(default)]
    pub events: model::CycleEvents,
    pub look_delay: Delay,
    pub land_delay: Delay,
    /// The model: which private frames the scheduler may give an activation.
    pub model: ModelOptions,
    /// A restarted scheduler: the agents are connected already, and cycle ids start at
    /// `seq_base` so that none repeats one the world has applied.
    #[serde(default)]
    pub resume: bool,
    #[serde(default)]
    pub seq_base: u64,
    /// Control messages with counters up to this were sent before (a restarted scheduler
    /// refuses copies of them).
    #[serde(default)]
    pub control_floor: u64,
    #[serde(default)]
    pub transport: Transport,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SchedulerSummary {
    pub activations_sent: u64,
    pub injected_look_delay_us: u64,
    pub injected_land_delay_us: u64,
    pub cpu_ms: f64,
}

fn one() -> u32 {
    1
}
