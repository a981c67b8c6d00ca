//! Latency figures from cycle traces: per-stage HDR histograms and their percentiles, with the
//! scheduler's injected delay kept apart from transport, compute and world time.
//! It reads `CycleRecord`s; it never runs or times anything itself.

use hdrhistogram::Histogram;
use model::cycle_trace::{CycleRecord, STAGES};
use serde::{Deserialize, Serialize};

/// Percentiles of one stage (or of a whole cycle), in microseconds.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    pub name: String,
    /// Delay the scheduler chose (the experiment's), not the system's.
    pub injected: bool,
    pub count: u64,
    pub mean_us: f64,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

/// What `--latency` prints and the JSON report carries.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LatencyReport {
    /// Cycles traced, and those with every stamp present and in order (the ones measured).
    pub cycles: u64,
    pub complete_cycles: u64,
    /// One entry per stage, in cycle order.
    pub stages: Vec<Percentiles>,
    /// From the scheduler's choice to the snapshot showing the move, injected delay included.
    pub total: Percentiles,
    /// The same without the injected stages: the system's end-to-end cycle latency.
    pub cycle_latency: Percentiles,
    /// Age of the snapshot an agent Looked at, when it was activated.
    pub look_age: Percentiles,
}

/// A histogram of nanoseconds (1 ns to 1 hour, 3 significant digits). The bounds are
/// constants `hdrhistogram` accepts; were it ever to refuse them, the histogram stays empty
/// rather than panicking.
pub struct NsHistogram(Option<Histogram<u64>>);

impl Default for NsHistogram {
    fn default() -> NsHistogram {
        NsHistogram::new()
    }
}

impl NsHistogram {
    pub fn new() -> NsHistogram {
        NsHistogram(Histogram::new_with_bounds(1, 3_600_000_000_000, 3).ok())
    }

    pub fn record(&mut self, ns: u64) {
        if let Some(h) = &mut self.0 {
            // Clamped into the histogram's range, so recording cannot fail.
            let _ = h.record(ns.clamp(1, h.high()));
        }
    }

    pub fn len(&self) -> u64 {
        self.0.as_ref().map_or(0, |h| h.len())
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn percentiles(&self, name: &str, injected: bool) -> Percentiles {
        let empty = Percentiles {
            name: name.into(),
            injected,
            ..Default::default()
        };
        let Some(h) = self.0.as_ref().filter(|h| !h.is_empty()) else {
            return empty;
        };
        let us = |v: u64| v as f64 / 1e3;
        let q = |p: f64| us(h.value_at_quantile(p));
        Percentiles {
            count: h.len(),
            mean_us: h.mean() / 1e3,
            p50_us: q(0.5),
            p90_us: q(0.9),
            p99_us: q(0.99),
            p999_us: q(0.999),
            max_us: us(h.max()),
            ..empty
        }
    }
}

/// Histograms of every stage, the total, the system latency and the Look age.
#[derive(Default)]
pub struct LatencyHistograms {
    pub cycles: u64,
    pub stages: Vec<NsHistogram>,
    pub total: NsHistogram,
    pub cycle_latency: NsHistogram,
    pub look_age: NsHistogram,
}

impl LatencyHistograms {
    pub fn new() -> LatencyHistograms {
        LatencyHistograms {
            stages: STAGES.iter().map(|_| NsHistogram::new()).collect(),
            ..Default::default()
        }
    }

    /// Records every complete cycle; returns how many were complete.
    pub fn record_all(&mut self, records: &[CycleRecord]) -> u64 {
        let mut complete = 0;
        for r in records {
            self.cycles += 1;
            if !r.is_complete() {
                continue;
            }
            complete += 1;
            for (h, (a, b)) in self.stages.iter_mut().zip(r.spans()) {
                h.record(b - a);
            }
            self.total.record(r.total_ns());
            self.cycle_latency.record(r.latency_ns());
            self.look_age.record(r.look_age_ns());
        }
        complete
    }

    pub fn report(&self) -> LatencyReport {
        LatencyReport {
            cycles: self.cycles,
            complete_cycles: self.total.len(),
            stages: self
                .stages
                .iter()
                .zip(STAGES.iter())
                .map(|(h, d)| h.percentiles(d.name, d.injected))
                .collect(),
            total: self.total.percentiles("total", false),
            cycle_latency: self.cycle_latency.percentiles("cycle_latency", false),
            look_age: self.look_age.percentiles("look_age", false),
        }
    }
}

pub fn latency_report(records: &[CycleRecord]) -> LatencyReport {
    let mut h = LatencyHistograms::new();
    h.record_all(records);
    h.report()
}

/// The table `--latency` prints.
pub fn latency_table(r: &LatencyReport) -> String {
    let mut out = format!(
        "cycle latency, µs ({} cycles traced, {} complete; * = delay injected by the scheduler)\n",
        r.cycles, r.complete_cycles
    );
    out.push_str(&format!(
        "{:<24} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}\n",
        "stage", "p50", "p90", "p99", "p99.9", "max", "mean"
    ));
    let row = |p: &Percentiles| {
        format!(
            "{:<24} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>10.1}\n",
            format!("{}{}", p.name, if p.injected { " *" } else { "" }),
            p.p50_us,
            p.p90_us,
            p.p99_us,
            p.p999_us,
            p.max_us,
            p.mean_us
        )
    };
    for s in &r.stages {
        out.push_str(&row(s));
    }
    out.push_str(&row(&r.total));
    out.push_str(&row(&r.cycle_latency));
    out.push_str(&row(&r.look_age));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(base: u64, step: u64) -> CycleRecord {
        let t = |i: u64| base + i * step;
        CycleRecord {
            decided_ns: t(0),
            activation_due_ns: t(1),
            activation_sent_ns: t(2),
            activation_received_ns: t(3),
            compute_start_ns: t(4),
            compute_end_ns: t(5),
            move_sent_ns: t(6),
            world_received_ns: t(7),
            note_seen_ns: t(8),
            land_due_ns: t(9),
            land_sent_ns: t(10),
            land_received_ns: t(11),
            applied_ns: t(12),
            published_ns: t(13),
            snapshot_published_ns: base,
            ..Default::default()
        }
    }

    #[test]
    fn percentiles_follow_the_records_and_skip_incomplete_ones() {
        let mut records: Vec<CycleRecord> = (1..=100).map(|i| rec(1_000_000, i * 1000)).collect();
        records.push(CycleRecord::default());
        let r = latency_report(&records);
        assert_eq!(r.cycles, 101);
        assert_eq!(r.complete_cycles, 100);
        assert_eq!(r.stages.len(), 13);
        // Each stage of record i lasts i µs: the median is about 50 µs, the max 100 µs.
        let compute = &r.stages[4];
        assert_eq!(compute.name, "compute");
        assert!((compute.p50_us - 50.0).abs() < 0.1, "{compute:?}");
        assert!((compute.max_us - 100.0).abs() < 0.1);
        // 13 stages in the total, 11 of them the system's.
        assert!((r.total.max_us - 1300.0).abs() < 1.0);
        assert!((r.cycle_latency.max_us - 1100.0).abs() < 1.0);
        assert!(r.stages[0].injected && r.stages[8].injected && !r.stages[1].injected);
        assert!(latency_table(&r).contains("land_hold *"));
    }
}
