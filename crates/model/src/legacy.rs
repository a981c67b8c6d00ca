//! The first run-log format (`ROBOLOG1`, written before algorithms were plug-ins): its scenario
//! was a bincode struct of the two-team algorithm. Read only, and upgraded to today's `RunLog`
//! by writing that scenario back as the TOML text of a two-team scenario file.

use crate::delay::Delay;
use crate::journal::ScheduleEvent;
use crate::runlog::RunLog;
use crate::schedule::Policy;
use grid::Point;
use serde::Deserialize;
use toml::{Table, Value};

/// Field order and variant order are the bincode layout: they must never change.
#[derive(Deserialize)]
#[cfg_attr(test, derive(serde::Serialize))]
pub(crate) struct RunLogV1 {
    scenario: ScenarioV1,
    runtime: String,
    events: Vec<ScheduleEvent>,
}

#[derive(Deserialize)]
#[cfg_attr(test, derive(serde::Serialize))]
struct ScenarioV1 {
    seed: u64,
    policy: Policy,
    ssync_probability: f64,
    max_activations: Option<u64>,
    pattern: Vec<Point>,
    positions: Vec<Point>,
    teams: Vec<TeamV1>,
    look_delay: Delay,
    land_delay: Delay,
    faults: Vec<FaultSpecV1>,
}

#[derive(Deserialize)]
#[cfg_attr(test, derive(serde::Serialize))]
enum TeamV1 {
    Gather,
    Apf,
}

#[derive(Deserialize)]
#[cfg_attr(test, derive(serde::Serialize))]
struct FaultSpecV1 {
    kind: FaultKindV1,
    target: TargetV1,
    trigger: TriggerV1,
    delay_ms: u64,
    to: Option<Point>,
    with: Option<u32>,
    count: u32,
}

#[derive(Deserialize)]
#[cfg_attr(test, derive(serde::Serialize))]
enum FaultKindV1 {
    CrashStop,
    CrashRestart,
    Pause,
    Teleport,
    Swap,
    DropMove,
    DuplicateMove,
    CrashScheduler,
    CrashWorldServer,
}

#[derive(Deserialize)]
#[cfg_attr(test, derive(serde::Serialize))]
enum TargetV1 {
    Slot(u32),
    Random,
}

#[derive(Deserialize)]
#[cfg_attr(test, derive(serde::Serialize))]
enum TriggerV1 {
    AtMs(u64),
    AfterMoves(u64),
    Probability(f64),
}

fn point(p: Point) -> Value {
    Value::Array(vec![p.x.into(), p.y.into()])
}

fn int(v: u64) -> Value {
    Value::Integer(v.min(i64::MAX as u64) as i64)
}

impl FaultKindV1 {
    fn name(&self) -> &'static str {
        match self {
            FaultKindV1::CrashStop => "crash-stop",
            FaultKindV1::CrashRestart => "crash-restart",
            FaultKindV1::Pause => "pause",
            FaultKindV1::Teleport => "teleport",
            FaultKindV1::Swap => "swap",
            FaultKindV1::DropMove => "drop-move",
            FaultKindV1::DuplicateMove => "duplicate-move",
            FaultKindV1::CrashScheduler => "crash-scheduler",
            FaultKindV1::CrashWorldServer => "crash-world-server",
        }
    }
}

impl FaultSpecV1 {
    fn table(&self) -> Table {
        let mut t = Table::new();
        t.insert("kind".into(), self.kind.name().into());
        let role = matches!(
            self.kind,
            FaultKindV1::CrashScheduler | FaultKindV1::CrashWorldServer
        );
        match self.target {
            TargetV1::Slot(s) if !role => {
                t.insert("target".into(), int(s as u64));
            }
            TargetV1::Random => {
                t.insert("target".into(), "random".into());
            }
            TargetV1::Slot(_) => {}
        }
        match self.trigger {
            TriggerV1::AtMs(ms) => t.insert("at_ms".into(), int(ms)),
            TriggerV1::AfterMoves(k) => t.insert("after_moves".into(), int(k)),
            TriggerV1::Probability(p) => t.insert("probability".into(), p.into()),
        };
        t.insert("delay_ms".into(), int(self.delay_ms));
        if let Some(to) = self.to {
            t.insert("to".into(), point(to));
        }
        if let Some(w) = self.with {
            t.insert("with".into(), int(w as u64));
        }
        t.insert("count".into(), int(self.count as u64));
        t
    }
}

impl ScenarioV1 {
    /// The two-team scenario file this was.
    fn to_toml(&self) -> String {
        let mut file = Table::new();
        file.insert("seed".into(), int(self.seed));
        if let Some(m) = self.max_activations {
            file.insert("max_activations".into(), int(m));
        }
        let mut sched = Table::new();
        sched.insert("kind".into(), self.policy.name().into());
        if self.policy == Policy::Ssync {
            sched.insert("ssync_probability".into(), self.ssync_probability.into());
        }
        sched.insert(
            "look_delay".into(),
            Value::Table(self.look_delay.to_table()),
        );
        sched.insert(
            "land_delay".into(),
            Value::Table(self.land_delay.to_table()),
        );
        file.insert("scheduler".into(), Value::Table(sched));
        let mut algorithm = Table::new();
        algorithm.insert("name".into(), "two-teams".into());
        algorithm.insert(
            "pattern".into(),
            Value::Array(self.pattern.iter().map(|p| point(*p)).collect()),
        );
        file.insert("algorithm".into(), Value::Table(algorithm));
        let robots = self
            .positions
            .iter()
            .zip(&self.teams)
            .map(|(p, t)| {
                let mut r = Table::new();
                r.insert("at".into(), point(*p));
                let team = match t {
                    TeamV1::Gather => "gather",
                    TeamV1::Apf => "apf",
                };
                r.insert("team".into(), team.into());
                Value::Table(r)
            })
            .collect();
        file.insert("robots".into(), Value::Array(robots));
        if !self.faults.is_empty() {
            let faults = self
                .faults
                .iter()
                .map(|f| Value::Table(f.table()))
                .collect();
            file.insert("faults".into(), Value::Array(faults));
        }
        toml::to_string(&file).unwrap_or_default()
    }
}

impl RunLogV1 {
    /// Today's run log; `Err` for a scenario no v1 launcher wrote (a team entry per robot).
    pub(crate) fn upgrade(self) -> Result<RunLog, String> {
        let (robots, teams) = (self.scenario.positions.len(), self.scenario.teams.len());
        if robots != teams {
            return Err(format!(
                "its v1 scenario has {robots} robots but {teams} team entries (one per robot)"
            ));
        }
        Ok(RunLog {
            scenario: self.scenario.to_toml(),
            runtime: self.runtime,
            events: self.events,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v1(teams: Vec<TeamV1>) -> RunLogV1 {
        RunLogV1 {
            scenario: ScenarioV1 {
                seed: 3,
                policy: Policy::Async,
                ssync_probability: 0.5,
                max_activations: None,
                pattern: vec![Point::new(0, 0), Point::new(1, 0)],
                positions: vec![Point::new(0, 0), Point::new(4, 1), Point::new(2, 5)],
                teams,
                look_delay: Delay::Zero,
                land_delay: Delay::Zero,
                faults: Vec::new(),
            },
            runtime: "in-process".into(),
            events: Vec::new(),
        }
    }

    #[test]
    fn a_v1_log_upgrades_only_with_one_team_entry_per_robot() {
        use TeamV1::{Apf, Gather};
        let ok = v1(vec![Gather, Apf, Apf]).upgrade().unwrap();
        assert_eq!(ok.scenario.matches("team = ").count(), 3, "{}", ok.scenario);
        for teams in [vec![Gather, Apf, Apf, Gather], vec![Gather, Apf]] {
            let e = v1(teams).upgrade().unwrap_err();
            assert!(e.contains("3 robots") && e.contains("team entries"), "{e}");
        }
        // Through the file format too: refused as damaged, naming the file.
        let path = std::env::temp_dir().join(format!("legacy-test-{}", std::process::id()));
        let body = bincode::serde::encode_to_vec(
            v1(vec![Gather, Gather, Apf, Apf]),
            bincode::config::standard(),
        )
        .unwrap();
        std::fs::write(&path, [b"ROBOLOG1".as_slice(), &body].concat()).unwrap();
        let e = crate::runlog::read_run_log(&path).unwrap_err().to_string();
        assert!(e.contains("team entries"), "{e}");
        std::fs::remove_file(&path).unwrap();
    }
}
