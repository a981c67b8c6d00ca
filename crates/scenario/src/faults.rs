//! Fault descriptions (the scenario's `[[faults]]` and `launch run --fault`), their validation,
//! and the seeded trigger logic that decides when each fires. Executing a fault (signals,
//! restarts, control messages) belongs to the multi-process supervisor.

use grid::Point;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A fault as written in a scenario file.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FaultEntry {
    /// "crash-stop" | "crash-restart" | "pause" | "teleport" | "swap" | "drop-move" |
    /// "duplicate-move".
    pub kind: String,
    /// A robot slot, or "random".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target: Option<TargetEntry>,
    /// Trigger: milliseconds after all agents connected.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at_ms: Option<u64>,
    /// Trigger: once this many moves have been applied.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub after_moves: Option<u64>,
    /// Trigger: with this probability at each activation of the target (seeded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub probability: Option<f64>,
    /// crash-restart: how long the robot stays down; pause: how long it is stopped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay_ms: Option<u64>,
    /// teleport: the destination vertex.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to: Option<[i64; 2]>,
    /// swap: the other robot (random when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub with: Option<u32>,
    /// How many times a probability trigger may fire (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub count: Option<u32>,
    /// Network faults (`--hosts` runs): the worker host hit, by its place in the hosts file
    /// (0 first; default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub host: Option<u32>,
    /// net-delay: the latency added each way; partition: how long the host is cut off.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ms: Option<u64>,
    /// net-delay: up to this much more, drawn per chunk of traffic (order kept).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub jitter_ms: Option<u64>,
    /// net-loss: the percentage of packets dropped each way.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub percent: Option<u32>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum TargetEntry {
    Slot(u32),
    Name(String),
}

#[derive(Copy, Clone, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum FaultKind {
    CrashStop,
    CrashRestart,
    Pause,
    Teleport,
    Swap,
    DropMove,
    DuplicateMove,
    /// SIGKILL the scheduler process, then start a new one that resumes the run.
    CrashScheduler,
    /// SIGKILL the world-server, then start a new one that recovers from the journal.
    CrashWorldServer,
    /// Added latency (with jitter) on one worker host's traffic.
    NetDelay,
    /// A percentage of one worker host's packets dropped.
    NetLoss,
    /// One worker host cut off from the others for a time, then healed.
    Partition,
}

impl FaultKind {
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::CrashStop => "crash-stop",
            FaultKind::CrashRestart => "crash-restart",
            FaultKind::Pause => "pause",
            FaultKind::Teleport => "teleport",
            FaultKind::Swap => "swap",
            FaultKind::DropMove => "drop-move",
            FaultKind::DuplicateMove => "duplicate-move",
            FaultKind::CrashScheduler => "crash-scheduler",
            FaultKind::CrashWorldServer => "crash-world-server",
            FaultKind::NetDelay => "net-delay",
            FaultKind::NetLoss => "net-loss",
            FaultKind::Partition => "partition",
        }
    }

    /// A fault of the network between hosts (it needs `--hosts`).
    pub fn is_network(self) -> bool {
        matches!(
            self,
            FaultKind::NetDelay | FaultKind::NetLoss | FaultKind::Partition
        )
    }

    /// A fault that hits no robot.
    fn has_no_robot(self) -> bool {
        self.is_network()
            || matches!(
                self,
                FaultKind::CrashScheduler | FaultKind::CrashWorldServer
            )
    }

    const ALL: [FaultKind; 12] = [
        FaultKind::CrashStop,
        FaultKind::CrashRestart,
        FaultKind::Pause,
        FaultKind::Teleport,
        FaultKind::Swap,
        FaultKind::DropMove,
        FaultKind::DuplicateMove,
        FaultKind::CrashScheduler,
        FaultKind::CrashWorldServer,
        FaultKind::NetDelay,
        FaultKind::NetLoss,
        FaultKind::Partition,
    ];
}

#[derive(Copy, Clone, Debug, Serialize, Deserialize, PartialEq)]
pub enum Trigger {
    AtMs(u64),
    AfterMoves(u64),
    Probability(f64),
}

#[derive(Copy, Clone, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum Target {
    Slot(u32),
    Random,
}

/// What a network fault does to its host's traffic.
#[derive(Copy, Clone, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum NetFault {
    Delay { ms: u64, jitter_ms: u64 },
    Loss { percent: u32 },
    Partition,
}

/// A validated fault.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct FaultSpec {
    pub kind: FaultKind,
    pub target: Target,
    pub trigger: Trigger,
    /// How long the fault lasts (restarts, pauses, network faults; 0 for a network fault: the
    /// rest of the run).
    pub delay_ms: u64,
    pub to: Option<Point>,
    pub with: Option<u32>,
    pub count: u32,
    /// Network faults: the worker host, and what is done to its traffic.
    #[serde(default)]
    pub host: u32,
    #[serde(default)]
    pub net: Option<NetFault>,
}

impl FaultSpec {
    /// Back to the file form (for generated scenarios and logs written as TOML).
    pub fn to_entry(&self) -> FaultEntry {
        let (at_ms, after_moves, probability) = match self.trigger {
            Trigger::AtMs(t) => (Some(t), None, None),
            Trigger::AfterMoves(k) => (None, Some(k), None),
            Trigger::Probability(p) => (None, None, Some(p)),
        };
        FaultEntry {
            kind: self.kind.name().to_string(),
            // A network fault hits a host, and says which with `host`.
            target: (!self.kind.is_network()).then(|| match self.target {
                Target::Slot(s) => TargetEntry::Slot(s),
                Target::Random => TargetEntry::Name("random".into()),
            }),
            at_ms,
            after_moves,
            probability,
            delay_ms: Some(self.delay_ms),
            to: self.to.map(|p| [p.x, p.y]),
            with: self.with,
            count: Some(self.count),
            host: self.net.map(|_| self.host),
            ms: match self.net {
                Some(NetFault::Delay { ms, .. }) => Some(ms),
                Some(NetFault::Partition) => Some(self.delay_ms),
                _ => None,
            },
            jitter_ms: match self.net {
                Some(NetFault::Delay { jitter_ms, .. }) => Some(jitter_ms),
                _ => None,
            },
            percent: match self.net {
                Some(NetFault::Loss { percent }) => Some(percent),
                _ => None,
            },
        }
    }
}

/// Validates one entry; `Err((field, message))`.
pub fn validate(entry: &FaultEntry, robots: usize) -> Result<FaultSpec, (String, String)> {
    let bad = |f: &str, m: String| Err((f.to_string(), m));
    let Some(kind) = FaultKind::ALL.into_iter().find(|k| k.name() == entry.kind) else {
        let known: Vec<&str> = FaultKind::ALL.iter().map(|k| k.name()).collect();
        return bad(
            "kind",
            format!(
                "{:?} is not a fault kind; expected one of {}",
                entry.kind,
                known.join(", ")
            ),
        );
    };
    let target = match &entry.target {
        // A role fault has no robot target.
        None if kind.has_no_robot() => Target::Slot(0),
        Some(_) if kind.is_network() => {
            return bad(
                "target",
                "a network fault hits a host (`host = 0`), not a robot".into(),
            )
        }
        None => return bad("target", "missing: a robot slot or \"random\"".into()),
        Some(TargetEntry::Slot(s)) if (*s as usize) < robots => Target::Slot(*s),
        Some(TargetEntry::Slot(s)) => {
            return bad(
                "target",
                format!("robot slot {s} does not exist (the scenario has {robots} robots)"),
            )
        }
        Some(TargetEntry::Name(n)) if n == "random" => Target::Random,
        Some(TargetEntry::Name(n)) => {
            return bad(
                "target",
                format!("{n:?}: expected a robot slot or \"random\""),
            )
        }
    };
    let triggers = [
        entry.at_ms.is_some(),
        entry.after_moves.is_some(),
        entry.probability.is_some(),
    ];
    if triggers.iter().filter(|t| **t).count() != 1 {
        return bad(
            "at_ms/after_moves/probability",
            "give exactly one trigger".into(),
        );
    }
    let trigger = if let Some(t) = entry.at_ms {
        Trigger::AtMs(t)
    } else if let Some(k) = entry.after_moves {
        Trigger::AfterMoves(k)
    } else {
        let p = entry.probability.unwrap_or(0.0);
        if !(p > 0.0 && p <= 1.0) {
            return bad("probability", format!("{p} is not in (0, 1]"));
        }
        Trigger::Probability(p)
    };
    let delay_ms = entry.delay_ms.unwrap_or(match kind {
        FaultKind::CrashRestart
        | FaultKind::Pause
        | FaultKind::CrashScheduler
        | FaultKind::CrashWorldServer => 200,
        _ => 0,
    });
    if delay_ms > 600_000 {
        return bad("delay_ms", format!("{delay_ms} is above 10 minutes"));
    }
    if let Some(why) = entry.to.and_then(crate::file::coordinate_problem) {
        return bad("to", why);
    }
    let to = entry.to.map(|[x, y]| Point::new(x, y));
    if kind == FaultKind::Teleport && to.is_none() {
        return bad(
            "to",
            "a teleport needs its destination, e.g. to = [3, 4]".into(),
        );
    }
    if let Some(w) = entry.with {
        if w as usize >= robots {
            return bad("with", format!("robot slot {w} does not exist"));
        }
        if target == Target::Slot(w) {
            return bad("with", "a robot cannot swap with itself".into());
        }
    }
    let count = entry.count.unwrap_or(1);
    if count == 0 {
        return bad("count", "must be at least 1".into());
    }
    let (net, delay_ms) = match network_fault(kind, entry, delay_ms)? {
        Some((net, lasts)) => (Some(net), lasts),
        None => (None, delay_ms),
    };
    Ok(FaultSpec {
        kind,
        target,
        trigger,
        delay_ms,
        to,
        with: entry.with,
        count,
        host: entry.host.unwrap_or(0),
        net,
    })
}

/// The longest added latency and the longest partition accepted (a minute).
pub const MAX_NET_FAULT_MS: u64 = 60_000;

/// A network fault's effect and how long it lasts; `None` for other kinds (which must not
/// name a host or a network field).
fn network_fault(
    kind: FaultKind,
    e: &FaultEntry,
    delay_ms: u64,
) -> Result<Option<(NetFault, u64)>, (String, String)> {
    let bad = |f: &str, m: String| Err((f.to_string(), m));
    if !kind.is_network() {
        for (field, given) in [
            ("host", e.host.is_some()),
            ("ms", e.ms.is_some()),
            ("jitter_ms", e.jitter_ms.is_some()),
            ("percent", e.percent.is_some()),
        ] {
            if given {
                return bad(
                    field,
                    format!("only network faults take it, not {}", kind.name()),
                );
            }
        }
        return Ok(None);
    }
    let ms = |f: &str| match e.ms {
        Some(ms) if ms > MAX_NET_FAULT_MS => {
            Err((f.to_string(), format!("{ms} is above a minute")))
        }
        Some(ms) => Ok(ms),
        None => Err((
            f.to_string(),
            format!("missing: {} needs `ms`", kind.name()),
        )),
    };
    Ok(Some(match kind {
        FaultKind::NetDelay => {
            let jitter_ms = e.jitter_ms.unwrap_or(0);
            if jitter_ms > MAX_NET_FAULT_MS {
                return bad("jitter_ms", format!("{jitter_ms} is above a minute"));
            }
            (
                NetFault::Delay {
                    ms: ms("ms")?,
                    jitter_ms,
                },
                delay_ms,
            )
        }
        FaultKind::NetLoss => match e.percent {
            Some(p @ 1..=100) => (NetFault::Loss { percent: p }, delay_ms),
            Some(p) => return bad("percent", format!("{p} is not in 1..=100")),
            None => return bad("percent", "missing: net-loss needs `percent`".into()),
        },
        _ => (NetFault::Partition, ms("ms")?),
    }))
}

/// Parses `--fault kind:key=value:...`, e.g. `crash-restart:target=3:at_ms=500:delay_ms=200`.
pub fn parse_cli(s: &str) -> Result<FaultEntry, String> {
    let mut parts = s.split(':');
    let kind = parts.next().unwrap_or_default().to_string();
    let mut e = FaultEntry {
        kind,
        target: None,
        at_ms: None,
        after_moves: None,
        probability: None,
        delay_ms: None,
        to: None,
        with: None,
        count: None,
        host: None,
        ms: None,
        jitter_ms: None,
        percent: None,
    };
    for kv in parts {
        let (k, v) = kv
            .split_once('=')
            .ok_or_else(|| format!("--fault {s}: {kv:?} is not key=value"))?;
        let num = |v: &str| {
            v.parse::<u64>()
                .map_err(|_| format!("--fault {s}: {k}={v} is not a number"))
        };
        let small =
            |n: u64| u32::try_from(n).map_err(|_| format!("--fault {s}: {k}={n} is too large"));
        match k {
            "target" => {
                e.target = Some(match v.parse::<u32>() {
                    Ok(n) => TargetEntry::Slot(n),
                    Err(_) => TargetEntry::Name(v.to_string()),
                })
            }
            "at_ms" => e.at_ms = Some(num(v)?),
            "after_moves" => e.after_moves = Some(num(v)?),
            "delay_ms" => e.delay_ms = Some(num(v)?),
            "count" => e.count = Some(small(num(v)?)?),
            "with" => e.with = Some(small(num(v)?)?),
            "host" => e.host = Some(small(num(v)?)?),
            "ms" => e.ms = Some(num(v)?),
            "jitter_ms" => e.jitter_ms = Some(num(v)?),
            "percent" => e.percent = Some(small(num(v)?)?),
            "probability" => {
                e.probability = Some(
                    v.parse()
                        .map_err(|_| format!("--fault {s}: probability={v} is not a number"))?,
                )
            }
            "to" => {
                let (x, y) = v
                    .split_once(',')
                    .ok_or_else(|| format!("--fault {s}: to={v} is not x,y"))?;
                let p = |t: &str| {
                    t.trim()
                        .parse::<i64>()
                        .map_err(|_| format!("--fault {s}: to={v} is not x,y"))
                };
                e.to = Some([p(x)?, p(y)?]);
            }
            other => return Err(format!("--fault {s}: unknown key {other:?}")),
        }
    }
    Ok(e)
}

/// When faults fire: follows time, applied moves and activations, with a seeded stream.
pub struct FaultPlan {
    specs: Vec<FaultSpec>,
    fired: Vec<u32>,
    rng: ChaCha8Rng,
}

/// A fault that is due now, with its concrete target(s).
#[derive(Clone, Debug, PartialEq)]
pub struct Firing {
    pub spec: FaultSpec,
    pub slot: u32,
    pub other: Option<u32>,
    pub trigger: String,
}

impl FaultPlan {
    pub fn new(specs: Vec<FaultSpec>, seed: u64) -> FaultPlan {
        let fired = vec![0; specs.len()];
        FaultPlan {
            specs,
            fired,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0xfa017),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.specs.is_empty()
    }

    fn pick(&mut self, alive: &[bool]) -> Option<u32> {
        let live: Vec<u32> = (0..alive.len() as u32)
            .filter(|&i| alive[i as usize])
            .collect();
        (!live.is_empty()).then(|| live[self.rng.gen_range(0..live.len())])
    }

    fn fire(
        &mut self,
        i: usize,
        slot: Option<u32>,
        alive: &[bool],
        trigger: String,
    ) -> Option<Firing> {
        let spec = self.specs[i].clone();
        let slot = match spec.target {
            Target::Slot(s) => s,
            Target::Random => slot.or_else(|| self.pick(alive))?,
        };
        if !alive.get(slot as usize).copied().unwrap_or(false) {
            return None;
        }
        let other = match spec.kind {
            FaultKind::Swap => {
                let mut others: Vec<bool> = alive.to_vec();
                others[slot as usize] = false;
                spec.with.or_else(|| self.pick(&others))
            }
            _ => None,
        };
        self.fired[i] += 1;
        Some(Firing {
            spec,
            slot,
            other,
            trigger,
        })
    }

    /// Faults due at `elapsed_ms` after all connected with `moves` applied.
    pub fn due(&mut self, elapsed_ms: u64, moves: u64, alive: &[bool]) -> Vec<Firing> {
        let mut out = Vec::new();
        for i in 0..self.specs.len() {
            if self.fired[i] > 0 {
                continue;
            }
            let t = match self.specs[i].trigger {
                Trigger::AtMs(t) if elapsed_ms >= t => format!("at {t} ms"),
                Trigger::AfterMoves(k) if moves >= k => format!("after {k} moves"),
                _ => continue,
            };
            out.extend(self.fire(i, None, alive, t));
        }
        out
    }

    /// Faults triggered by one activation of `slot` (probability triggers).
    pub fn on_activation(&mut self, slot: u32, alive: &[bool]) -> Vec<Firing> {
        let mut out = Vec::new();
        for i in 0..self.specs.len() {
            let Trigger::Probability(p) = self.specs[i].trigger else {
                continue;
            };
            if self.fired[i] >= self.specs[i].count {
                continue;
            }
            let applies = match self.specs[i].target {
                Target::Slot(s) => s == slot,
                Target::Random => true,
            };
            if applies && self.rng.gen_bool(p) {
                out.extend(self.fire(
                    i,
                    Some(slot),
                    alive,
                    format!("with probability {p} at an activation"),
                ));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(s: &str) -> FaultEntry {
        parse_cli(s).unwrap()
    }

    #[test]
    fn validates_and_names_the_problem() {
        assert!(validate(&entry("crash-restart:target=2:at_ms=100"), 5).is_ok());
        let e = validate(&entry("crash-restart:target=9:at_ms=100"), 5).unwrap_err();
        assert_eq!(e.0, "target");
        let e = validate(&entry("explode:target=1:at_ms=1"), 5).unwrap_err();
        assert!(e.1.contains("not a fault kind"), "{e:?}");
        assert!(validate(&entry("crash-scheduler:at_ms=1"), 5).is_ok());
        assert!(validate(&entry("crash-world-server:at_ms=1"), 5).is_ok());
        let e = validate(&entry("pause:target=1"), 5).unwrap_err();
        assert!(e.1.contains("exactly one trigger"));
        let e = validate(&entry("teleport:target=1:at_ms=5"), 5).unwrap_err();
        assert_eq!(e.0, "to");
        let e = validate(
            &entry("teleport:target=1:at_ms=5:to=-9223372036854775808,0"),
            5,
        )
        .unwrap_err();
        assert_eq!(e.0, "to");
        assert!(e.1.contains("out of range"), "{e:?}");
        assert!(parse_cli("pause:target=1:at_ms=1:count=99999999999").is_err());
        assert!(parse_cli("pause:target").is_err());
        assert!(parse_cli("pause:bogus=1").is_err());
    }

    #[test]
    fn every_kind_survives_its_file_form() {
        for cli in [
            "crash-restart:target=2:at_ms=100:delay_ms=50",
            "crash-scheduler:after_moves=4",
            "swap:target=1:with=3:probability=0.5:count=2",
            "net-delay:host=1:ms=5:jitter_ms=2:at_ms=0:delay_ms=300",
            "net-loss:percent=2:after_moves=9",
            "partition:host=1:ms=500:at_ms=10",
        ] {
            let spec = validate(&entry(cli), 5).unwrap();
            assert_eq!(validate(&spec.to_entry(), 5), Ok(spec), "{cli}");
        }
    }

    #[test]
    fn network_faults_name_their_missing_or_misplaced_field() {
        for (cli, field) in [
            ("net-delay:at_ms=0", "ms"),
            ("net-loss:percent=0:at_ms=0", "percent"),
            ("net-loss:target=3:percent=5:at_ms=0", "target"),
            ("partition:ms=70000:at_ms=0", "ms"),
            ("pause:target=1:at_ms=0:percent=5", "percent"),
        ] {
            assert_eq!(validate(&entry(cli), 5).unwrap_err().0, field, "{cli}");
        }
    }

    #[test]
    fn triggers_fire_once_and_are_seeded() {
        let specs = vec![
            validate(&entry("pause:target=1:at_ms=50"), 4).unwrap(),
            validate(&entry("drop-move:target=random:probability=0.5:count=3"), 4).unwrap(),
        ];
        let alive = vec![true; 4];
        let mut a = FaultPlan::new(specs.clone(), 7);
        assert!(a.due(10, 0, &alive).is_empty());
        assert_eq!(a.due(60, 0, &alive).len(), 1);
        assert!(a.due(70, 0, &alive).is_empty());
        let mut fired = 0;
        let mut b = FaultPlan::new(specs, 7);
        let mut fired_b = 0;
        for i in 0..100 {
            fired += a.on_activation(i % 4, &alive).len();
            fired_b += b.on_activation(i % 4, &alive).len();
        }
        assert_eq!(fired, 3);
        assert_eq!(fired_b, 3);
    }
}
