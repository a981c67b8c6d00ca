//! The decision-service benchmark (`launch bench --decide PYTHON`): Looks answered per second
//! by the Python compass gathering through `--decide` (one Look a round trip, batches, the
//! cache) against the Rust robogram on the same Looks, and the explorer's rate on every start of
//! two compass families with each. Figures only; runs no test.

use super::explore::{sweep_of, ExploreRow};
use algorithm::{observe, Input, Look, Robogram};
use decide::{DecisionService, ServiceRobogram};
use scenario::{generate, GenSpec, Scenario};
use serde::Serialize;
use std::fmt::Write;
use std::time::Instant;

/// Random configurations whose every robot's Look is asked (robots each).
const CONFIGURATIONS: u64 = 500;
const ROBOTS: usize = 6;
/// Looks of one batch in the batched measure.
const BATCH: usize = 64;
/// The explored families: (robots, box side).
const FAMILIES: [(usize, i64); 2] = [(4, 4), (5, 3)];

#[derive(Clone, Debug, Serialize)]
pub struct LookRate {
    pub how: String,
    pub looks: usize,
    pub seconds: f64,
    pub looks_per_s: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct DecideBench {
    pub python: String,
    pub looks: Vec<LookRate>,
    pub explore: Vec<(ExploreRow, ExploreRow)>,
}

fn compass(robots: usize, seed: u64) -> anyhow::Result<Scenario> {
    Ok(generate(&GenSpec::new("compass-gathering", robots, seed))?)
}

/// The same scenario with robots that are the Python compass gathering.
fn as_python(scn: &Scenario, python: &str) -> anyhow::Result<Scenario> {
    let mut text = scn.to_toml().replace(
        "name = \"compass-gathering\"",
        "name = \"external\"\nproblem = \"compass-gathering\"",
    );
    text.push_str(&format!(
        "\n[agents]\ncommand = [{python:?}, \"-m\", \"robots_agent.examples.compass_gathering\"]\n"
    ));
    Ok(Scenario::from_toml(&text, std::path::Path::new("<bench>"))?)
}

/// Every robot's Look in random compass configurations.
fn looks() -> anyhow::Result<Vec<(Look, Input)>> {
    let mut out = Vec::new();
    for seed in 0..CONFIGURATIONS {
        let scn = compass(ROBOTS, seed)?;
        let prepared = scn.prepare()?;
        let world = scn.world(&prepared)?;
        let snapshot = world.occupied();
        for &me in world.positions() {
            if let Some(l) = observe(&snapshot, me, 0, grid::Iso::IDENTITY, &scn.model) {
                out.push((l, Input(0)));
            }
        }
    }
    Ok(out)
}

fn rate(how: &str, looks: usize, began: Instant) -> LookRate {
    let seconds = began.elapsed().as_secs_f64();
    LookRate {
        how: how.into(),
        looks,
        seconds,
        looks_per_s: looks as f64 / seconds.max(1e-9),
    }
}

fn service(scn: &Scenario) -> anyhow::Result<ServiceRobogram> {
    let command = scn
        .agent_command(0)
        .ok_or_else(|| anyhow::anyhow!("no agent command"))?;
    Ok(ServiceRobogram::new(DecisionService::start(
        command,
        &scn.decide_setup(),
    )?))
}

fn look_rates(python: &str) -> anyhow::Result<Vec<LookRate>> {
    let all = looks()?;
    let rust_scn = compass(ROBOTS, 0)?;
    let rust = rust_scn.prepare()?.configured.robogram;
    let py_scn = as_python(&rust_scn, python)?;
    let mut rows = Vec::new();
    let began = Instant::now();
    for (l, i) in &all {
        std::hint::black_box(rust.decide(l, *i));
    }
    rows.push(rate("Rust robogram, in process", all.len(), began));
    let one = service(&py_scn)?;
    let began = Instant::now();
    for (l, i) in &all {
        std::hint::black_box(one.decide(l, *i));
    }
    rows.push(rate(
        "Python service, one Look a round trip",
        all.len(),
        began,
    ));
    let batched = service(&py_scn)?;
    let began = Instant::now();
    for chunk in all.chunks(BATCH) {
        let asks: Vec<(&Look, Input)> = chunk.iter().map(|(l, i)| (l, *i)).collect();
        std::hint::black_box(batched.decide_all(&asks));
    }
    rows.push(rate(
        &format!("Python service, batches of {BATCH}"),
        all.len(),
        began,
    ));
    let began = Instant::now();
    for (l, i) in &all {
        std::hint::black_box(batched.decide(l, *i));
    }
    rows.push(rate("Python service, every Look cached", all.len(), began));
    for s in [&one, &batched] {
        if let Some(e) = s.failure() {
            anyhow::bail!("{e}");
        }
    }
    Ok(rows)
}

pub fn decide_bench(python: &str, threads: usize) -> anyhow::Result<DecideBench> {
    let looks = look_rates(python)?;
    let mut explore = Vec::new();
    for (robots, side) in FAMILIES {
        let rust = compass(robots, 0)?;
        let py = as_python(&rust, python)?;
        let work = |who: &str| format!("every {robots}-robot start in a {side}x{side} box, {who}");
        let r = sweep_of(&rust, work("Rust"), side, true, threads)?;
        let p = sweep_of(&py, work("Python"), side, true, threads)?;
        if let Some(e) = decide::first_failure() {
            anyhow::bail!("{e}");
        }
        explore.push((r, p));
    }
    Ok(DecideBench {
        python: python.into(),
        looks,
        explore,
    })
}

pub fn decide_table(b: &DecideBench) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "decision service: compass gathering, Python ({}) against Rust",
        b.python
    );
    let _ = writeln!(
        out,
        "{:<44} {:>8} {:>9} {:>12}",
        "Looks", "looks", "seconds", "looks/s"
    );
    for r in &b.looks {
        let _ = writeln!(
            out,
            "{:<44} {:>8} {:>9.3} {:>12.0}",
            r.how, r.looks, r.seconds, r.looks_per_s
        );
    }
    let _ = writeln!(
        out,
        "{:<48} {:>7} {:>10} {:>8} {:>11} {:>8}",
        "explore (ASYNC, reduction on)", "starts", "states", "seconds", "states/s", "vs Rust"
    );
    for (r, p) in &b.explore {
        for row in [r, p] {
            let _ = writeln!(
                out,
                "{:<48} {:>7} {:>10} {:>8.2} {:>11.0} {:>8.2}",
                row.work,
                row.starts,
                row.states,
                row.seconds,
                row.states_per_s,
                row.states_per_s / r.states_per_s.max(1e-9)
            );
        }
    }
    out
}
