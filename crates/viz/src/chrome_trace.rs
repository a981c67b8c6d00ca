//! Chrome trace event JSON (opened by Perfetto and chrome://tracing) from cycle traces: one
//! track per process, one row per robot, a `cycle` span enclosing each cycle's stage spans.
//! It formats records; it never collects them.

use algorithm::LabelInfo;
use model::cycle_trace::{CycleRecord, Track, STAGES};
use serde_json::{json, Value};
use std::collections::BTreeMap;

/// What each process was, by pid, for the track names.
#[derive(Clone, Debug, Default)]
pub struct ProcessNames {
    pub names: BTreeMap<u32, String>,
}

impl ProcessNames {
    pub fn insert(&mut self, pid: u32, name: impl Into<String>) {
        if pid != 0 {
            self.names.entry(pid).or_insert_with(|| name.into());
        }
    }
}

const OUTCOMES: [&str; 3] = ["step", "null move", "dropped"];

/// The trace of every complete cycle; timestamps in µs from the earliest choice.
/// `labels`: the algorithm's labels, to name each cycle's decision.
pub fn chrome_trace(records: &[CycleRecord], names: &ProcessNames, labels: &[LabelInfo]) -> Value {
    let complete: Vec<&CycleRecord> = records.iter().filter(|r| r.is_complete()).collect();
    let origin = complete.iter().map(|r| r.decided_ns).min().unwrap_or(0);
    let us = |ns: u64| (ns - origin) as f64 / 1e3;
    let mut events = Vec::new();
    let mut tracks: BTreeMap<(u32, u32), String> = BTreeMap::new();
    let mut pids: BTreeMap<u32, String> = BTreeMap::new();
    for r in &complete {
        let pid_of = |t: Track| match t {
            Track::Scheduler => r.scheduler_pid,
            Track::Agent => r.agent_pid,
            Track::World => r.world_pid,
        };
        // Scheduler and world rows are per robot; an agent has one row.
        let tid_of = |t: Track| match t {
            Track::Agent => 0,
            _ => r.slot + 1,
        };
        pids.entry(r.scheduler_pid)
            .or_insert_with(|| "scheduler".into());
        pids.entry(r.world_pid)
            .or_insert_with(|| "world-server".into());
        pids.entry(r.agent_pid)
            .or_insert_with(|| format!("robot-agent {}", r.slot));
        for t in [Track::Scheduler, Track::World] {
            tracks
                .entry((pid_of(t), tid_of(t)))
                .or_insert_with(|| format!("robot {}", r.slot));
        }
        tracks
            .entry((r.agent_pid, 0))
            .or_insert_with(|| "cycles".into());
        let ids = json!({"slot": r.slot, "seq": r.seq});
        events.push(json!({
            "name": "cycle",
            "cat": "cycle",
            "ph": "X",
            "pid": r.agent_pid,
            "tid": 0,
            "ts": us(r.decided_ns),
            "dur": (r.published_ns - r.decided_ns) as f64 / 1e3,
            "args": {
                "slot": r.slot,
                "seq": r.seq,
                "label": labels.get(r.label as usize).map_or("unknown", |l| l.name),
                "move": grid::Move::from_code(r.dir).map_or("?".to_string(), |m| m.to_string()),
                "outcome": OUTCOMES.get(r.outcome as usize).copied().unwrap_or("?"),
                "seen_version": r.seen_version,
                "version_after": r.version_after,
                "look_age_us": r.look_age_ns() as f64 / 1e3,
                "latency_us": r.latency_ns() as f64 / 1e3,
                "injected_look_delay_us": r.look_delay_us,
                "injected_land_delay_us": r.land_delay_us,
            },
        }));
        if r.compute_event_ns != 0 {
            // Look, Compute and Move apart: the instant the world showed the decided light.
            events.push(json!({
                "name": "compute_event",
                "cat": "event",
                "ph": "i",
                "s": "t",
                "pid": r.world_pid,
                "tid": tid_of(Track::World),
                "ts": us(r.compute_event_ns),
                "args": ids,
            }));
        }
        for (def, (a, b)) in STAGES.iter().zip(r.spans()) {
            events.push(json!({
                "name": def.name,
                "cat": if def.injected { "injected" } else { "system" },
                "ph": "X",
                "pid": pid_of(def.track),
                "tid": tid_of(def.track),
                "ts": us(a),
                "dur": (b - a) as f64 / 1e3,
                "args": ids,
            }));
        }
    }
    for (pid, default) in &pids {
        let name = names.names.get(pid).unwrap_or(default);
        events.push(json!({"name": "process_name", "ph": "M", "pid": pid, "tid": 0, "args": {"name": name}}));
    }
    for ((pid, tid), name) in &tracks {
        events.push(json!({"name": "thread_name", "ph": "M", "pid": pid, "tid": tid, "args": {"name": name}}));
    }
    json!({
        "traceEvents": events,
        "displayTimeUnit": "ns",
        "otherData": {"clock": "CLOCK_MONOTONIC", "origin_ns": origin},
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_cycle_has_a_span_per_stage_that_sums_to_it() {
        let r = CycleRecord {
            slot: 2,
            seq: 9,
            agent_pid: 30,
            scheduler_pid: 20,
            world_pid: 10,
            decided_ns: 1000,
            activation_due_ns: 1500,
            activation_sent_ns: 2000,
            activation_received_ns: 3000,
            compute_start_ns: 3500,
            compute_end_ns: 4000,
            move_sent_ns: 4100,
            world_received_ns: 5000,
            note_seen_ns: 6000,
            land_due_ns: 6800,
            land_sent_ns: 7000,
            land_received_ns: 7500,
            applied_ns: 7600,
            published_ns: 8000,
            ..Default::default()
        };
        let v = chrome_trace(&[r, CycleRecord::default()], &ProcessNames::default(), &[]);
        let events = v["traceEvents"].as_array().unwrap();
        let spans: Vec<&Value> = events.iter().filter(|e| e["ph"] == "X").collect();
        assert_eq!(
            spans.len(),
            14,
            "one cycle span and 13 stages; the incomplete one is left out"
        );
        let cycle = spans.iter().find(|e| e["name"] == "cycle").unwrap();
        let sum: f64 = spans
            .iter()
            .filter(|e| e["name"] != "cycle")
            .map(|e| e["dur"].as_f64().unwrap())
            .sum();
        assert!((sum - cycle["dur"].as_f64().unwrap()).abs() < 1e-9);
        assert_eq!(cycle["dur"].as_f64().unwrap(), 7.0);
        assert!(events
            .iter()
            .any(|e| e["ph"] == "M" && e["args"]["name"] == "world-server"));
    }
}
