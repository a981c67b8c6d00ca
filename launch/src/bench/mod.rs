//! Benchmarks that print figures (never timed tests): for every registered algorithm, compute
//! time per Look against N, the in-process runtime's speed and moves against the lower bound;
//! and the multi-process runtime sweep (`runtime`). Medians, on this machine.

pub mod decide;
pub mod explore;
pub mod runtime;

use algorithm::{observe, Occupied, Plugin};
use scenario::{generate, GenSpec, Scenario};
use sim::{run_in_process, SimOptions};
use std::fmt::Write;
use std::time::Instant;
use viz::stats::{median, percentile};

/// A generator request for `plugin` with `robots` robots: each required generator axis gets a
/// third of the robots (the two-team APF size, say).
pub fn spec_for(plugin: &dyn Plugin, robots: usize, seed: u64) -> GenSpec {
    let mut spec = GenSpec::new(plugin.name(), robots, seed);
    for a in plugin.gen_axes().iter().filter(|a| a.required) {
        spec = spec.axis(a.key, (robots as i64 / 3).max(1));
    }
    spec
}

/// Median microseconds of one Compute (Look construction excluded) on a random start of N
/// robots of `plugin`'s generator.
pub fn compute_per_look(plugin: &dyn Plugin, n: usize, samples: usize) -> f64 {
    let spec = spec_for(plugin, n, n as u64).spread((2.0 * (n as f64).sqrt()) as i64 * 3);
    let Ok(scn) = generate(&spec) else {
        return f64::NAN;
    };
    let Ok(prepared) = scn.prepare() else {
        return f64::NAN;
    };
    let robogram = &*prepared.configured.robogram;
    let Ok(world) = scn.world(&prepared) else {
        return f64::NAN;
    };
    let snap: Vec<Occupied> = world.occupied();
    let frames = scn.model.frames();
    let mut times = Vec::with_capacity(samples);
    for i in 0..samples {
        let me = scn.positions[i % n];
        let Some(look) = observe(&snap, me, 0, frames[i % frames.len()], &scn.model) else {
            continue;
        };
        let t = Instant::now();
        let d = robogram.decide(&look, scn.inputs[i % n]);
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

/// A random instance `i` of the campaign: 4..=20 robots (more where the generator needs it).
fn campaign_instance(plugin: &dyn Plugin, seed: u64) -> Option<Scenario> {
    let robots = 4 + (seed % 17) as usize;
    let mut spec = GenSpec::new(plugin.name(), robots, seed);
    for a in plugin.gen_axes().iter().filter(|a| a.required) {
        spec = spec.axis(a.key, 1 + (seed / 17) as i64 % (robots as i64 - 3));
    }
    generate(&spec).ok()
}

/// Runs `instances` random instances of `plugin` (ASYNC) one after another.
pub fn in_process_campaign(plugin: &dyn Plugin, instances: usize, seed: u64) -> SimFigures {
    let started = Instant::now();
    let mut activations = 0u64;
    let mut ratios = Vec::with_capacity(instances);
    let mut failures = 0;
    let mut busy = 0.0;
    for i in 0..instances {
        let Some(scn) = campaign_instance(plugin, seed.wrapping_add(i as u64)) else {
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
        if let Some(b) = r.move_lower_bound {
            ratios.push(r.moves as f64 / b.max(1) as f64);
        }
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

/// The algorithm benchmark table, for every registered algorithm.
pub fn algorithm_table(instances: usize) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "compute time per Look (median of 2000 Looks on a random start; Look construction excluded)"
    );
    let _ = writeln!(
        out,
        "{:<20} {:>10} {:>10} {:>10}",
        "algorithm", "N = 10", "N = 100", "N = 1000"
    );
    for plugin in algorithms::all() {
        let us: Vec<String> = [10, 100, 1000]
            .iter()
            .map(|&n| format!("{:.2} us", compute_per_look(*plugin, n, 2000)))
            .collect();
        let _ = writeln!(
            out,
            "{:<20} {:>10} {:>10} {:>10}",
            plugin.name(),
            us[0],
            us[1],
            us[2]
        );
    }
    for plugin in algorithms::all() {
        let f = in_process_campaign(*plugin, instances, 1);
        let _ = writeln!(
            out,
            "\n{}: in-process runtime, {} random instances (4..20 robots, ASYNC)",
            plugin.name(),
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
    }
    out
}
