//! The report of one run, the same for both runtimes and every algorithm: outcome, counters,
//! the final positions. Plain data with serde (JSON on the command line); it computes nothing.

use crate::outcome::Outcome;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FinalRobot {
    pub at: [i64; 2],
    /// The robot's role as the algorithm names it (its input's style, e.g. "gather").
    pub role: String,
    /// Its light at the end (models with lights only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub light: Option<u8>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Report {
    pub success: bool,
    pub outcome: Outcome,
    /// Why the run ended as it did, in words.
    pub reason: String,
    /// The registered algorithm that ran.
    pub algorithm: String,
    pub runtime: String,
    pub scheduler: String,
    pub seed: u64,
    pub robots: usize,
    pub collisions: u64,
    pub max_multiplicity_points: usize,
    pub moves: u64,
    pub activations: u64,
    pub epochs: u64,
    /// A lower bound on the moves any algorithm needs from this start, if the problem knows one.
    pub move_lower_bound: Option<u64>,
    /// Looks whose decision carried an irregular label (0 in every valid run).
    pub irregular_decisions: u64,
    /// Cycles (steps or null moves) that landed on a newer configuration than their Look saw.
    pub stale_landings: u64,
    /// Most robots enabled at once, when the unique-mover check ran.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_enabled: Option<usize>,
    /// Moves by the label (stage) their decision carried.
    pub moves_by_label: BTreeMap<String, u64>,
    /// Vertices the problem names (the two-team gathering vertex).
    pub landmarks: BTreeMap<String, [i64; 2]>,
    /// The robots the adversary crashed (`[scheduler] crash`), in the order it did.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub crashed: Vec<crate::Slot>,
    /// The Byzantine robots (`[scheduler] byzantine`); the goal and collisions were judged on
    /// the others.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub byzantine: Vec<crate::Slot>,
    pub wall_ms: f64,
    #[serde(rename = "final")]
    pub final_positions: Vec<FinalRobot>,
}

impl Report {
    /// A few human lines for the terminal.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "outcome: {} ({})\nalgorithm: {}  robots: {}  scheduler: {}  seed: {}  runtime: {}\n\
             moves: {} (lower bound {})  activations: {}  epochs: {}\n\
             collisions: {}  max multiplicity points: {}  irregular decisions: {}  stale landings: {}\n",
            self.outcome,
            self.reason,
            self.algorithm,
            self.robots,
            self.scheduler,
            self.seed,
            self.runtime,
            self.moves,
            self.move_lower_bound
                .map_or("unknown".to_string(), |b| b.to_string()),
            self.activations,
            self.epochs,
            self.collisions,
            self.max_multiplicity_points,
            self.irregular_decisions,
            self.stale_landings,
        );
        if let Some(m) = self.max_enabled {
            s.push_str(&format!("most robots enabled at once: {m}\n"));
        }
        if !self.byzantine.is_empty() {
            let names: Vec<String> = self.byzantine.iter().map(|r| r.to_string()).collect();
            s.push_str(&format!(
                "Byzantine robots: {} (the goal and collisions count the others)\n",
                names.join(", ")
            ));
        }
        if !self.crashed.is_empty() {
            let names: Vec<String> = self.crashed.iter().map(|r| r.to_string()).collect();
            s.push_str(&format!(
                "crashed by the adversary: robots {}\n",
                names.join(", ")
            ));
        }
        for (name, at) in &self.landmarks {
            s.push_str(&format!("{name} vertex: ({}, {})\n", at[0], at[1]));
        }
        let stages: Vec<String> = self
            .moves_by_label
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        s.push_str(&format!("moves by label: {}\n", stages.join(", ")));
        s.push_str(&format!("wall time: {:.1} ms", self.wall_ms));
        s
    }
}
