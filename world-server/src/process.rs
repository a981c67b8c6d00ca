//! The world-server process: the only source of truth for positions in a multi-process run.
//! It receives moves, applies landings ordered by the scheduler with the shared `World` rules,
//! publishes snapshots, and decides when the run is over. No policy or algorithm lives here.

use crate::cycle_trace::{CycleRecord, TraceWriter, OUTCOME_DROPPED, OUTCOME_NULL, OUTCOME_STEP};
use crate::journal::{read_journal, rebuild, Cycle, JournalWriter, ScheduleEvent};
use crate::{Epochs, Goal, Slot, World};
use algorithm::{Stage, Team};
use grid::{Move, Point};
use messages::uds::UdsWorld;
use messages::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::time::Duration;
use tracing::{debug, info, warn};

/// What the world-server is started with (a JSON file written by the launcher).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct WorldSetup {
    pub run_id: String,
    pub positions: Vec<Point>,
    pub teams: Vec<Team>,
    pub pattern: Vec<Point>,
    pub max_activations: u64,
    /// Report the run as stuck after this long without any message.
    pub stall_ms: u64,
    /// End the run as a timeout after this long (wall clock, from the world-server's start).
    pub wall_limit_ms: u64,
    /// The journal file (append-only; the run log a replay follows).
    pub journal: std::path::PathBuf,
    /// Restarted after a crash: rebuild the state from the journal first.
    #[serde(default)]
    pub recover: bool,
    #[serde(default)]
    pub transport: Transport,
    /// Write one `CycleRecord` per cycle that reaches the world to this file.
    #[serde(default)]
    pub trace: Option<std::path::PathBuf>,
}

/// What the world-server reports at the end (a JSON file read by the launcher).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct WorldSummary {
    pub outcome: String,
    pub reason: String,
    pub collisions: u64,
    pub max_multiplicity_points: usize,
    pub moves: u64,
    pub activations: u64,
    pub epochs: u64,
    pub refused_moves: u64,
    /// Moves or hellos from a process that does not own the slot it names.
    pub forged_moves: u64,
    pub dropped_moves: u64,
    pub teleports: u64,
    pub moves_by_stage: BTreeMap<String, u64>,
    /// Moves whose robot saw a symmetric or undefined configuration (0 in valid runs).
    pub irregular_decisions: u64,
    /// Cycles (steps or null moves) that landed on a newer configuration than their Look saw.
    pub stale_landings: u64,
    pub positions: Vec<Point>,
    pub teams: Vec<Team>,
    pub gathering: Option<Point>,
    pub started_ns: u64,
    pub all_connected_ns: u64,
    pub finished_ns: u64,
    pub cpu_ms: f64,
}

pub fn cpu_ms_self() -> f64 {
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `ru` is a valid rusage to write into.
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) };
    let t = |tv: libc::timeval| tv.tv_sec as f64 * 1e3 + tv.tv_usec as f64 / 1e3;
    t(ru.ru_utime) + t(ru.ru_stime)
}

struct Received {
    seq: u64,
    mv: Move,
    /// Unknown for moves recovered from the journal.
    stage: Option<Stage>,
    seen_version: u64,
    /// The move message and when it arrived (for the cycle trace).
    msg: MoveMsg,
    received_ns: u64,
}

fn publish(
    link: &mut dyn WorldLink,
    world: &World,
    cells: &mut Vec<Cell>,
    finished: bool,
) -> anyhow::Result<u64> {
    cells.clear();
    let occ = world.occupied();
    cells.extend(occ.iter().map(|o| Cell {
        x: o.at.x,
        y: o.at.y,
        count: o.count,
        _pad: 0,
    }));
    cells.extend(world.positions().iter().map(|p| Cell {
        x: p.x,
        y: p.y,
        count: 0,
        _pad: 0,
    }));
    let published_ns = monotonic_ns();
    let header = SnapshotHeader {
        version: world.version(),
        published_ns,
        finished: finished as u32,
        occupied: occ.len() as u32,
        robots: world.len() as u32,
        _pad: 0,
    };
    link.publish_snapshot(header, cells)?;
    Ok(published_ns)
}

fn note(link: &mut dyn WorldLink, n: WorldNote) -> anyhow::Result<()> {
    link.note(WorldNote {
        at_ns: monotonic_ns(),
        ..n
    })?;
    Ok(())
}

/// Beside a journal that cannot be recovered, a copy to inspect (`journal.bin.damaged`); never
/// over an existing file.
fn keep_damaged_copy(journal: &std::path::Path) {
    let copy = journal.with_extension("bin.damaged");
    let copied = std::fs::read(journal).and_then(|bytes| {
        use std::io::Write;
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&copy)?
            .write_all(&bytes)
    });
    match copied {
        Ok(()) => warn!(copy = %copy.display(), "kept a copy of the damaged journal"),
        Err(e) => warn!(copy = %copy.display(), "could not copy the damaged journal: {e}"),
    }
}

/// Runs the world-server until the run is over; returns its summary.
pub fn serve(setup: &WorldSetup) -> anyhow::Result<WorldSummary> {
    let started_ns = monotonic_ns();
    let n = setup.positions.len();
    let domain = Domain::for_run(&setup.run_id);
    // The node must outlive its ports: it is declared first so that it is dropped last.
    let bus;
    let mut link: Box<dyn WorldLink> = match setup.transport {
        Transport::Iceoryx2 => {
            bus = Bus::new(&domain, Role::World, n)?;
            Box::new(bus.world_ports()?)
        }
        Transport::Uds => Box::new(UdsWorld::bind(domain.root())?),
    };
    let link = &mut *link;
    let mut trace = match &setup.trace {
        Some(p) => Some(
            TraceWriter::create(p)
                .map_err(|e| anyhow::anyhow!("opening the cycle trace {}: {e}", p.display()))?,
        ),
        None => None,
    };
    let pid = std::process::id();
    // A restarted world-server first re-applies its journal (a torn last record is dropped).
    let recovered = if setup.recover {
        let j = match read_journal(&setup.journal) {
            Ok(j) => j,
            Err(e) => {
                keep_damaged_copy(&setup.journal);
                return Err(e.into());
            }
        };
        let rec = rebuild(setup.positions.clone(), setup.teams.clone(), &j.events)
            .map_err(|e| anyhow::anyhow!("journal {}: {e}", setup.journal.display()))?;
        info!(
            records = j.events.len(),
            torn_tail = j.torn_tail,
            version = rec.world.version(),
            moves = rec.world.moves(),
            "recovered from the journal"
        );
        Some(rec)
    } else {
        None
    };
    let mut world = match &recovered {
        Some(r) => r.world.clone(),
        None => World::new(setup.positions.clone(), setup.teams.clone()),
    };
    let mut journal = JournalWriter::open(&setup.journal)?;
    let mut cells = Vec::with_capacity(2 * n);
    publish(link, &world, &mut cells, false)?;

    let mut connected = vec![false; n];
    let mut connected_count = 0;
    let mut all_connected_ns = 0;
    let mut received: Vec<Option<Received>> = (0..n).map(|_| None).collect();
    let mut last_applied = vec![0u64; n];
    let mut stayed_at: Vec<Option<u64>> = vec![None; n];
    let mut epochs = Epochs::new(n);
    let mut activations = 0u64;
    let mut refused = 0u64;
    let mut moves_by_stage: BTreeMap<String, u64> = BTreeMap::new();
    let mut irregular = 0u64;
    let mut stale_landings = 0u64;
    if let Some(rec) = recovered {
        // The agents are connected already; their ports are bound again by their next message.
        connected = vec![true; n];
        connected_count = n;
        all_connected_ns = started_ns;
        last_applied = rec.last_applied;
        activations = rec.looks;
        for (slot, p) in rec.pending.into_iter().enumerate() {
            received[slot] = p.map(|(seq, mv, seen_version)| Received {
                seq,
                mv,
                stage: None,
                seen_version,
                msg: MoveMsg::default(),
                received_ns: 0,
            });
        }
    }
    let mut last_activity = monotonic_ns();
    let mut land_entries: Vec<LandEntry> = Vec::new();
    // The cycles of the landing being applied, for the trace.
    let mut traced: Vec<CycleRecord> = Vec::new();
    let cycle_record = |r: &Received, e: &LandEntry, land: &LandHeader, land_received_ns: u64| {
        let m = &r.msg;
        CycleRecord {
            slot: m.slot,
            seq: m.seq,
            agent_pid: m.pid,
            scheduler_pid: land.scheduler_pid,
            world_pid: pid,
            stage: m.stage,
            dir: m.dir,
            outcome: OUTCOME_STEP,
            seen_version: m.seen_version,
            version_after: 0,
            look_delay_us: m.look_delay_us,
            land_delay_us: land.injected_delay_us,
            decided_ns: m.activation_decided_ns,
            // The due times, kept between their neighbours (a re-sent activation keeps the
            // choice of the first).
            activation_due_ns: (m.activation_decided_ns + m.look_delay_us * 1000).clamp(
                m.activation_decided_ns,
                m.activation_sent_ns.max(m.activation_decided_ns),
            ),
            activation_sent_ns: m.activation_sent_ns,
            activation_received_ns: m.activation_received_ns,
            snapshot_published_ns: m.snapshot_published_ns,
            compute_start_ns: m.compute_start_ns,
            compute_end_ns: m.compute_end_ns,
            move_sent_ns: m.sent_ns,
            world_received_ns: r.received_ns,
            note_seen_ns: e.note_seen_ns,
            land_due_ns: land
                .due_ns
                .clamp(e.note_seen_ns, land.sent_ns.max(e.note_seen_ns)),
            land_sent_ns: land.sent_ns,
            land_received_ns,
            applied_ns: 0,
            published_ns: 0,
        }
    };
    // Which publisher port speaks for each slot (bound at its hello), crash-stopped robots, and
    // fault counters.
    let mut owner: Vec<Option<u128>> = vec![None; n];
    let mut gone = vec![false; n];
    let mut forged = 0u64;
    let mut teleports = 0u64;
    let mut dropped = 0u64;
    let stall_ns = setup.stall_ms * 1_000_000;

    let (outcome, reason) = loop {
        link.wait(Duration::from_millis(20))?;
        let mut activity = false;
        // Faults injected by the launcher: crashes, restarts, transient displacements.
        while let Some(c) = link.next_control()? {
            activity = true;
            let slot = c.slot as usize;
            if slot >= n {
                continue;
            }
            match c.kind {
                CONTROL_CRASHED => {
                    info!(slot, "robot crash-stopped: it stays where it is for good");
                    gone[slot] = true;
                    received[slot] = None;
                }
                CONTROL_RESTARTED => {
                    info!(
                        slot,
                        "robot restarted: its next hello names its new publisher"
                    );
                    owner[slot] = None;
                    received[slot] = None;
                }
                CONTROL_TELEPORT | CONTROL_SWAP => {
                    let mut moved = vec![(c.slot, Point::new(c.x, c.y))];
                    if c.kind == CONTROL_SWAP && (c.other as usize) < n && c.other != c.slot {
                        let a = world.positions()[slot];
                        let b = world.positions()[c.other as usize];
                        moved = vec![(c.slot, b), (c.other, a)];
                    }
                    for &(s, to) in &moved {
                        world.teleport(s, to)?;
                    }
                    journal.append(&ScheduleEvent::Teleport {
                        robots: moved.clone(),
                        version_after: world.version(),
                        fingerprint: world.fingerprint(),
                    })?;
                    journal.flush()?;
                    info!(
                        ?moved,
                        version = world.version(),
                        "transient fault displaced robots"
                    );
                    publish(link, &world, &mut cells, false)?;
                    let last = moved.len() - 1;
                    for (i, (s, to)) in moved.into_iter().enumerate() {
                        note(
                            link,
                            WorldNote {
                                kind: NOTE_TELEPORTED,
                                slot: s,
                                version: world.version(),
                                fingerprint: world.fingerprint(),
                                last_of_batch: (i == last) as u8,
                                x: to.x,
                                y: to.y,
                                ..Default::default()
                            },
                        )?;
                    }
                    teleports += 1;
                }
                _ => {}
            }
        }
        while let Some((m, publisher)) = link.next_move()? {
            let received_ns = monotonic_ns();
            activity = true;
            let slot = m.slot as usize;
            if slot >= n {
                refused += 1;
                warn!(slot = m.slot, "move from an unknown robot slot refused");
                continue;
            }
            if m.kind == MOVE_KIND_HELLO {
                // The first hello for a slot (or the first after a restart) binds the slot to
                // the publishing port; any other port claiming that slot is refused.
                match owner[slot] {
                    None => {
                        owner[slot] = Some(publisher);
                        if connected[slot] {
                            // A restarted agent: give it the current snapshot now, or it
                            // would wait for a change that may hinge on its own move.
                            publish(link, &world, &mut cells, false)?;
                        }
                    }
                    Some(p) if p == publisher => {}
                    Some(_) => {
                        forged += 1;
                        warn!(
                            slot,
                            "hello for a slot already bound to another process refused"
                        );
                        continue;
                    }
                }
                if connected[slot] && connected_count == n {
                    // Agents repeat their hello until activated: while they do, the scheduler
                    // may have missed the news (it subscribed late), so repeat it.
                    note(
                        link,
                        WorldNote {
                            kind: NOTE_ALL_CONNECTED,
                            ..Default::default()
                        },
                    )?;
                }
                if !connected[slot] {
                    connected[slot] = true;
                    connected_count += 1;
                    debug!(slot, pid = m.pid, "agent connected");
                    if connected_count == n {
                        // Every agent's snapshot subscriber exists now: publish again so that
                        // each holds the current snapshot before its first activation.
                        publish(link, &world, &mut cells, false)?;
                        all_connected_ns = monotonic_ns();
                        info!(
                            robots = n,
                            ms = (all_connected_ns - started_ns) as f64 / 1e6,
                            "all agents connected"
                        );
                        note(
                            link,
                            WorldNote {
                                kind: NOTE_ALL_CONNECTED,
                                ..Default::default()
                            },
                        )?;
                    }
                }
                continue;
            }
            if setup.recover && owner[slot].is_none() {
                owner[slot] = Some(publisher);
            }
            if owner[slot] != Some(publisher) {
                forged += 1;
                refused += 1;
                warn!(
                    slot,
                    "move for a slot from a process that does not own it refused"
                );
                continue;
            }
            if gone[slot] {
                continue;
            }
            let Some(mv) = Move::from_code(m.dir) else {
                refused += 1;
                warn!(slot, dir = m.dir, "move that is not a single step refused");
                note(
                    link,
                    WorldNote {
                        kind: NOTE_REFUSED,
                        slot: m.slot,
                        seq: m.seq,
                        ..Default::default()
                    },
                )?;
                continue;
            };
            let duplicate = m.seq <= last_applied[slot]
                || received[slot].as_ref().is_some_and(|r| r.seq == m.seq);
            if duplicate {
                refused += 1;
                debug!(slot, seq = m.seq, "repeated move refused");
                // A re-sent activation: the scheduler may have lost our note, so say it again.
                if let Some(r) = received[slot].as_ref().filter(|r| r.seq == m.seq) {
                    note(
                        link,
                        WorldNote {
                            kind: NOTE_RECEIVED,
                            dir: r.mv.code(),
                            frame: m.frame,
                            slot: m.slot,
                            seq: m.seq,
                            seen_version: r.seen_version,
                            ..Default::default()
                        },
                    )?;
                }
                continue;
            }
            activations += 1;
            stayed_at[slot] = mv.is_stay().then_some(m.seen_version);
            let stage = Stage::from_code(m.stage).unwrap_or(Stage::Undefined);
            if !stage.is_regular() {
                irregular += 1;
            }
            received[slot] = Some(Received {
                seq: m.seq,
                mv,
                stage: Some(stage),
                seen_version: m.seen_version,
                msg: m,
                received_ns,
            });
            journal.append(&ScheduleEvent::Look {
                cycle: Cycle {
                    robot: m.slot,
                    seq: m.seq,
                },
                frame: m.frame,
                version: m.seen_version,
                world_move: mv,
            })?;
            note(
                link,
                WorldNote {
                    kind: NOTE_RECEIVED,
                    dir: m.dir,
                    frame: m.frame,
                    slot: m.slot,
                    seq: m.seq,
                    seen_version: m.seen_version,
                    ..Default::default()
                },
            )?;
        }
        let mut notified = false;
        while let Some(land) = link.next_land(&mut land_entries)? {
            let land_received_ns = monotonic_ns();
            activity = true;
            let mut batch: Vec<(Slot, Move)> = Vec::with_capacity(land_entries.len());
            let mut cycles = Vec::with_capacity(land_entries.len());
            traced.clear();
            for e in &land_entries {
                let slot = e.slot as usize;
                match received
                    .get_mut(slot)
                    .and_then(|r| r.take_if(|r| r.seq == e.seq))
                {
                    Some(r) if e.flags & LAND_DROP != 0 => {
                        // A lost move: the cycle ends as a null move.
                        dropped += 1;
                        journal.append(&ScheduleEvent::Drop {
                            cycle: Cycle {
                                robot: e.slot,
                                seq: e.seq,
                            },
                        })?;
                        last_applied[slot] = e.seq;
                        stayed_at[slot] = None;
                        epochs.completed(slot);
                        info!(slot, seq = e.seq, lost = %r.mv, "move dropped by fault injection");
                        if let Some(t) = trace.as_mut() {
                            let now = monotonic_ns();
                            t.append(&CycleRecord {
                                outcome: OUTCOME_DROPPED,
                                version_after: world.version(),
                                applied_ns: now,
                                published_ns: now,
                                ..cycle_record(&r, e, &land, land_received_ns)
                            })?;
                        }
                        note(
                            link,
                            WorldNote {
                                kind: NOTE_DROPPED,
                                slot: e.slot,
                                seq: e.seq,
                                version: world.version(),
                                ..Default::default()
                            },
                        )?;
                    }
                    Some(r) => {
                        if r.seen_version < world.version() {
                            stale_landings += 1;
                        }
                        if let (false, Some(stage)) = (r.mv.is_stay(), r.stage) {
                            *moves_by_stage.entry(stage.name().to_string()).or_default() += 1;
                        }
                        if trace.is_some() {
                            traced.push(CycleRecord {
                                outcome: if r.mv.is_stay() {
                                    OUTCOME_NULL
                                } else {
                                    OUTCOME_STEP
                                },
                                ..cycle_record(&r, e, &land, land_received_ns)
                            });
                        }
                        batch.push((e.slot, r.mv));
                        cycles.push((e.slot, e.seq, r.mv));
                        last_applied[slot] = e.seq;
                        epochs.completed(slot);
                    }
                    None => {
                        refused += 1;
                        debug!(
                            slot,
                            seq = e.seq,
                            "landing for a move never received (or already applied) refused"
                        );
                        // The scheduler must not wait for this cycle any longer.
                        if slot < n {
                            note(
                                link,
                                WorldNote {
                                    kind: NOTE_REFUSED,
                                    slot: e.slot,
                                    seq: e.seq,
                                    ..Default::default()
                                },
                            )?;
                        }
                    }
                }
            }
            if batch.is_empty() {
                continue;
            }
            let changed = world.apply(&batch)?;
            // Journal first, publish after: no published change is missing from the journal.
            journal.append(&ScheduleEvent::Land {
                cycles: cycles
                    .iter()
                    .map(|&(robot, seq, _)| Cycle { robot, seq })
                    .collect(),
                version_after: world.version(),
                fingerprint: world.fingerprint(),
            })?;
            journal.flush()?;
            debug!(
                version = world.version(),
                moves = world.moves(),
                "landed {} cycle(s)",
                batch.len()
            );
            let applied_ns = monotonic_ns();
            let published_ns = if changed {
                publish(link, &world, &mut cells, false)?
            } else {
                applied_ns
            };
            if let Some(t) = trace.as_mut() {
                for mut r in traced.drain(..) {
                    r.version_after = world.version();
                    r.applied_ns = applied_ns;
                    r.published_ns = if r.outcome == OUTCOME_STEP {
                        published_ns
                    } else {
                        applied_ns
                    };
                    tracing::trace!(target: "robots::cycle", slot = r.slot, seq = r.seq, total_ns = r.total_ns(), "cycle applied");
                    t.append(&r)?;
                }
            }
            let last = cycles.len() - 1;
            for (i, (slot, seq, mv)) in cycles.into_iter().enumerate() {
                note(
                    link,
                    WorldNote {
                        kind: NOTE_APPLIED,
                        dir: mv.code(),
                        slot,
                        seq,
                        version: world.version(),
                        fingerprint: world.fingerprint(),
                        last_of_batch: (i == last) as u8,
                        ..Default::default()
                    },
                )?;
            }
            notified = true;
        }
        journal.flush()?;
        if notified || activity {
            link.wake_scheduler()?;
        }
        let now = monotonic_ns();
        if activity {
            last_activity = now;
        }
        if connected_count < n {
            if now - started_ns > 120_000_000_000 {
                break (
                    "stuck".to_string(),
                    format!("only {connected_count} of {n} agents connected in 120 s"),
                );
            }
            continue;
        }
        // Crash-stopped robots never Look again: quiescence is judged on the others.
        let quiescent = !received.iter().flatten().any(|r| !r.mv.is_stay())
            && stayed_at
                .iter()
                .zip(&gone)
                .all(|(v, g)| *g || *v == Some(world.version()));
        if quiescent {
            let crashed: Vec<String> = (0..n)
                .filter(|&i| gone[i])
                .map(|i| format!("robot {i} at {}", world.positions()[i]))
                .collect();
            let because = if crashed.is_empty() {
                String::new()
            } else {
                format!("; crash-stopped: {}", crashed.join(", "))
            };
            break match world.goal(&setup.pattern) {
                Goal::Reached { .. } => (
                    "success".into(),
                    format!("goal reached and every robot activated since stays put{because}"),
                ),
                Goal::NotYet { reason } => (
                    "stuck".into(),
                    format!("every robot stays but the goal is not reached: {reason}{because}"),
                ),
            };
        }
        if now - started_ns > setup.wall_limit_ms * 1_000_000 {
            break (
                "timeout".into(),
                format!("wall-clock limit of {} ms reached", setup.wall_limit_ms),
            );
        }
        if activations >= setup.max_activations {
            break (
                "timeout".into(),
                format!("activation budget of {} spent", setup.max_activations),
            );
        }
        if now - last_activity > stall_ns {
            break (
                "stuck".into(),
                format!(
                    "no message for {} ms: no robot made progress",
                    setup.stall_ms
                ),
            );
        }
    };
    // The note first: whoever sees agents leave (on the final snapshot) has it already.
    note(
        link,
        WorldNote {
            kind: NOTE_FINISHED,
            version: world.version(),
            ..Default::default()
        },
    )?;
    publish(link, &world, &mut cells, true)?;
    link.wake_scheduler()?;
    if let Some(t) = trace.as_mut() {
        t.flush()?;
    }
    info!(%outcome, %reason, moves = world.moves(), "run finished");
    Ok(WorldSummary {
        outcome,
        reason,
        collisions: world.collisions(),
        max_multiplicity_points: world.max_multiplicity_points(),
        moves: world.moves(),
        activations,
        epochs: epochs.count(),
        refused_moves: refused,
        forged_moves: forged,
        dropped_moves: dropped,
        teleports,
        moves_by_stage,
        irregular_decisions: irregular,
        stale_landings,
        positions: world.positions().to_vec(),
        teams: world.teams().to_vec(),
        gathering: world.gathering(),
        started_ns,
        all_connected_ns,
        finished_ns: monotonic_ns(),
        cpu_ms: cpu_ms_self(),
    })
}
