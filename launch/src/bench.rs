//! Benchmarks that print figures (never timed tests): compute time per Look against N, the
//! in-process runtime's speed, and moves against the lower bound. Medians, on this machine.

use crate::generate::{generate, GenSpec};
use crate::inprocess::{run_in_process, SimOptions};
use algorithm::{Look, LookCell, PatternPlan, Robogram, TwoTeams};
use std::fmt::Write;
use std::time::Instant;

/// The median (NaN when empty); sorts `v`.
pub(crate) fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// The `q` quantile by nearest rank (NaN when empty); sorts `v`.
pub(crate) fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Median microseconds of one Compute (Look construction excluded) on random starts of N robots.
pub fn compute_per_look(n: usize, samples: usize) -> f64 {
    let spec = GenSpec {
        spread: (2.0 * (n as f64).sqrt()) as i64 * 3,
        ..GenSpec::new(n, (n / 3).max(1), n as u64)
    };
    let Ok(scn) = generate(&spec) else {
        return f64::NAN;
    };
    let Ok(plan) = PatternPlan::new(&scn.pattern) else {
        return f64::NAN;
    };
    let robogram = TwoTeams::new(plan);
    let mut times = Vec::with_capacity(samples);
    for i in 0..samples {
        let me = scn.positions[i % n];
        let cells: Vec<LookCell> = scn
            .positions
            .iter()
            .map(|p| LookCell {
                at: p.minus(me),
                multiple: false,
            })
            .collect();
        let Ok(look) = Look::new(cells) else { continue };
        let t = Instant::now();
        let d = robogram.decide(&look, scn.teams[i % n]);
        times.push(t.elapsed().as_secs_f64() * 1e6);
        std::hint::black_box(d);
    }
    median(&mut times)
}

pub struct SimFigures {
    pub instances: usize,
    pub wall_s: f64,
    pub activations_per_s: f64,
    pub ratio_median: f64,
    pub ratio_p90: f64,
    pub failures: usize,
}

/// Runs `instances` random instances (4..=20 robots, random splits, async) one after another.
pub fn in_process_campaign(instances: usize, seed: u64) -> SimFigures {
    let started = Instant::now();
    let mut activations = 0u64;
    let mut ratios = Vec::with_capacity(instances);
    let mut failures = 0;
    let mut busy = 0.0;
    for i in 0..instances {
        let s = seed.wrapping_add(i as u64);
        let robots = 4 + (s % 17) as usize;
        let apf = 1 + (s / 17) as usize % (robots - 3);
        let Ok(scn) = generate(&GenSpec::new(robots, apf, s)) else {
            continue;
        };
        let Ok(r) = run_in_process(&scn, &SimOptions::default()) else {
            continue;
        };
        let r = r.report;
        busy += r.wall_ms / 1e3;
        activations += r.activations;
        if !r.success {
            failures += 1;
        }
        ratios.push(r.moves as f64 / r.move_lower_bound.max(1) as f64);
    }
    SimFigures {
        instances,
        wall_s: started.elapsed().as_secs_f64(),
        activations_per_s: activations as f64 / busy.max(1e-9),
        ratio_median: median(&mut ratios.clone()),
        ratio_p90: percentile(&mut ratios, 0.9),
        failures,
    }
}

/// The algorithm benchmark table.
pub fn algorithm_table(instances: usize) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "compute time per Look (release build, median of 2000 Looks on a random start)"
    );
    let _ = writeln!(out, "{:>6}  {:>12}", "N", "median us");
    for n in [10, 100, 1000] {
        let _ = writeln!(out, "{:>6}  {:>12.2}", n, compute_per_look(n, 2000));
    }
    let f = in_process_campaign(instances, 1);
    let _ = writeln!(
        out,
        "\nin-process runtime: {} random instances (4..20 robots, ASYNC)",
        f.instances
    );
    let _ = writeln!(out, "  wall time            {:.2} s", f.wall_s);
    let _ = writeln!(out, "  activations / s      {:.0}", f.activations_per_s);
    let _ = writeln!(
        out,
        "  moves / lower bound  median {:.2}, p90 {:.2}",
        f.ratio_median, f.ratio_p90
    );
    let _ = writeln!(out, "  failed runs          {}", f.failures);
    out
}
