//! The world-server's state and its handlers, one per message kind (control, move or hello,
//! landing) plus the end-of-run verdict, all driven through the `WorldLink` role trait so that
//! unit tests run them over an in-memory link. The rules themselves are `model::World`'s.

use crate::setup::{WorldSetup, WorldSummary};
use algorithm::LabelInfo;
use grid::{Move, Point};
use messages::auth::{verify_binding, Key, Verifier};
use messages::*;
use model::cycle_trace::{CycleRecord, TraceWriter, OUTCOME_DROPPED, OUTCOME_NULL, OUTCOME_STEP};
use model::journal::{read_journal, rebuild, JournalWriter};
use model::{CorrectVersions, Cycle, Epochs, LightShows, Quiescence, ScheduleEvent, Slot, World};
use std::collections::BTreeMap;
use tracing::{debug, info, warn};

/// Give up when not every agent has connected after this long.
pub const CONNECT_TIMEOUT_NS: u64 = 120_000_000_000;
/// Moves taken per drain before the landings and the verdict get their turn. Over iceoryx2
/// each take walks every agent's connection (at N = 6500, 6,500 hellos a second kept a drain
/// that took all it found from ever ending).
pub const MAX_MOVES_PER_DRAIN: usize = 4096;
/// How often the all-connected note is repeated until the first move arrives.
pub const ALL_CONNECTED_REPEAT_NS: u64 = 100_000_000;

/// A received move not yet landed.
struct Received {
    seq: u64,
    mv: Move,
    /// Unknown for moves recovered from the journal.
    label: Option<u8>,
    seen_version: u64,
    /// The move message and when it arrived (for the cycle trace).
    msg: MoveMsg,
    received_ns: u64,
    /// When its Compute event was applied (separate events; 0 before, or without them).
    compute_event_ns: u64,
}

/// Everything the world-server knows about the run.
pub struct WorldServer {
    setup: WorldSetup,
    n: usize,
    world: World,
    labels: &'static [LabelInfo],
    journal: JournalWriter,
    trace: Option<TraceWriter>,
    cells: Vec<Cell>,
    started_ns: u64,
    connected: Vec<bool>,
    connected_count: usize,
    all_connected_ns: u64,
    /// A move (not a hello) has arrived: the scheduler has heard that everyone connected.
    scheduling_seen: bool,
    /// When the all-connected note is repeated next, until scheduling is seen.
    next_connected_note_ns: u64,
    received: Vec<Option<Received>>,
    last_applied: Vec<u64>,
    quiescence: Quiescence,
    /// The clock quiescence is judged by (the world's version, or with Byzantine robots the
    /// correct robots' changes): told every published version.
    versions: CorrectVersions,
    epochs: Epochs,
    /// Which publisher port speaks for each slot (bound at its hello).
    owner: Vec<Option<u128>>,
    /// The run key (each agent's key derives from it), each slot's incarnation, and the
    /// verifiers of control messages and landings.
    key: Key,
    incarnation: Vec<u32>,
    control: Verifier,
    landings: Verifier,
    activations: u64,
    refused: u64,
    forged: u64,
    teleports: u64,
    dropped: u64,
    irregular: u64,
    stale_landings: u64,
    moves_by_label: BTreeMap<String, u64>,
    /// When an accepted message last arrived (refused traffic is not progress).
    last_activity_ns: u64,
    /// Something was accepted since the scheduler was last woken.
    activity: bool,
    land_entries: Vec<LandEntry>,
    pid: u32,
}

fn note(link: &mut dyn WorldLink, n: WorldNote) -> anyhow::Result<()> {
    link.note(WorldNote {
        at_ns: monotonic_ns(),
        ..n
    })?;
    Ok(())
}

/// A landing order's entries taken in: the batch to apply, its cycles, their trace records and
/// the lights that show with it.
#[derive(Default)]
struct Landing {
    batch: Vec<(Slot, Move)>,
    cycles: Vec<(Slot, u64, Move)>,
    traced: Vec<CycleRecord>,
    lit: Vec<(Cycle, u8)>,
}

impl WorldServer {
    /// A fresh world, or (after a crash) the world rebuilt from the journal; publishes the
    /// first snapshot. A journal damaged in the middle is an error (and is never cut).
    pub fn start(
        setup: WorldSetup,
        key: Key,
        link: &mut dyn WorldLink,
    ) -> anyhow::Result<WorldServer> {
        let started_ns = monotonic_ns();
        let (plugin, configured) = setup
            .algorithm
            .configure()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let fresh = World::new(
            setup.positions.clone(),
            setup.inputs.clone(),
            algorithm::referee_for(&*configured.problem, &setup.inputs, &setup.byzantine),
            setup.algorithm.model.colors > 0,
        )
        .lit(
            &setup
                .inputs
                .iter()
                .map(|&i| plugin.starting_light(i))
                .collect::<Vec<u8>>(),
        )
        .within(setup.algorithm.model.space)?;
        let n = fresh.len();
        let trace = match &setup.trace {
            Some(p) => Some(
                TraceWriter::create(p)
                    .map_err(|e| anyhow::anyhow!("opening the cycle trace {}: {e}", p.display()))?,
            ),
            None => None,
        };
        let mut s = WorldServer {
            n,
            world: fresh.clone(),
            labels: plugin.labels(),
            journal: JournalWriter::open(&setup.journal)
                .inspect_err(|_| keep_damaged_copy(&setup.journal))?,
            trace,
            cells: Vec::with_capacity(2 * n),
            started_ns,
            connected: vec![false; n],
            connected_count: 0,
            all_connected_ns: 0,
            scheduling_seen: false,
            next_connected_note_ns: 0,
            received: (0..n).map(|_| None).collect(),
            last_applied: vec![0; n],
            quiescence: Quiescence::new(n),
            versions: CorrectVersions::new(n, &setup.byzantine),
            epochs: Epochs::new(n),
            owner: vec![None; n],
            incarnation: (0..n)
                .map(|s| setup.incarnations.get(s).copied().unwrap_or(0))
                .collect(),
            control: Verifier::new(key.control(), setup.control_floor),
            landings: Verifier::new(key.land(), 0),
            key,
            activations: 0,
            refused: 0,
            forged: 0,
            teleports: 0,
            dropped: 0,
            irregular: 0,
            stale_landings: 0,
            moves_by_label: BTreeMap::new(),
            last_activity_ns: started_ns,
            activity: false,
            land_entries: Vec::new(),
            pid: std::process::id(),
            setup,
        };
        for b in s.setup.byzantine.clone() {
            s.quiescence.byzantine(b);
        }
        if s.setup.recover {
            s.recover(fresh)?;
        }
        s.publish(link, false)?;
        Ok(s)
    }

    /// Re-applies the journal (a torn last record is dropped); the agents are connected
    /// already and their ports are bound again by their next message.
    fn recover(&mut self, fresh: World) -> anyhow::Result<()> {
        let path = self.setup.journal.clone();
        let j = read_journal(&path).inspect_err(|_| keep_damaged_copy(&path))?;
        let rec = rebuild(fresh, &j.events)
            .map_err(|e| anyhow::anyhow!("journal {}: {e}", path.display()))?;
        info!(
            records = j.events.len(),
            torn_tail = j.torn_tail,
            version = rec.world.version(),
            moves = rec.world.moves(),
            "recovered from the journal"
        );
        self.world = rec.world;
        self.connected = vec![true; self.n];
        self.connected_count = self.n;
        self.all_connected_ns = self.started_ns;
        self.last_applied = rec.last_applied;
        self.activations = rec.looks;
        for &slot in &rec.crashed {
            self.quiescence.crashed(slot);
            self.epochs.crashed(slot as usize);
        }
        for (slot, p) in rec.pending.into_iter().enumerate() {
            if let Some((seq, mv, seen_version)) = p {
                self.quiescence
                    .looked(slot as Slot, seen_version, !mv.is_stay());
                self.received[slot] = Some(Received {
                    seq,
                    mv,
                    label: None,
                    seen_version,
                    msg: MoveMsg::default(),
                    received_ns: 0,
                    compute_event_ns: 0,
                });
            }
        }
        Ok(())
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn all_connected(&self) -> bool {
        self.connected_count == self.n
    }

    fn publish(&mut self, link: &mut dyn WorldLink, finished: bool) -> anyhow::Result<u64> {
        self.versions.observe(&self.world);
        self.cells.clear();
        let occ = self.world.occupied();
        self.cells.extend(occ.iter().map(|o| Cell {
            x: o.at.x,
            y: o.at.y,
            count: o.count,
            lights: o.lights,
        }));
        let lights = self.world.lights();
        self.cells.extend(
            self.world
                .positions()
                .iter()
                .zip(lights)
                .map(|(p, l)| Cell {
                    x: p.x,
                    y: p.y,
                    count: 0,
                    lights: u32::from(*l),
                }),
        );
        let published_ns = monotonic_ns();
        let header = SnapshotHeader {
            version: self.world.version(),
            published_ns,
            finished: finished as u32,
            occupied: occ.len() as u32,
            robots: self.n as u32,
            connected: self.all_connected() as u32,
        };
        link.publish_snapshot(header, &self.cells)?;
        Ok(published_ns)
    }

    fn accepted(&mut self) {
        self.activity = true;
        self.last_activity_ns = monotonic_ns();
    }

    /// A fault injected by the launcher: a crash, a restart, a transient displacement.
    pub fn on_control(&mut self, link: &mut dyn WorldLink, c: ControlMsg) -> anyhow::Result<()> {
        let slot = c.slot as usize;
        if !self.control.control(&c) {
            warn!(
                kind = c.kind,
                slot, "a control message that does not verify was refused"
            );
            return Ok(());
        }
        if slot >= self.n {
            return Ok(());
        }
        self.accepted();
        match c.kind {
            CONTROL_CRASHED => {
                info!(slot, "robot crash-stopped: it stays where it is for good");
                self.quiescence.crashed(c.slot);
                self.received[slot] = None;
            }
            CONTROL_RESTARTED => {
                info!(
                    slot,
                    "robot restarted: its next hello names its new publisher"
                );
                self.owner[slot] = None;
                self.incarnation[slot] = c.other;
                self.received[slot] = None;
                self.quiescence.forget(c.slot);
            }
            CONTROL_TELEPORT | CONTROL_SWAP => self.displace(link, c)?,
            _ => {}
        }
        Ok(())
    }

    /// A light decided by `cycle`, shown now if it changes anything: journalled, then
    /// published.
    fn show_light(
        &mut self,
        link: &mut dyn WorldLink,
        cycle: Cycle,
        color: u8,
    ) -> anyhow::Result<()> {
        if self.set_light(cycle, color)? {
            self.journal.flush()?;
            self.publish(link, false)?;
        }
        Ok(())
    }

    /// Sets the light `cycle` decided, journalled if it changed anything (not yet flushed nor
    /// published); whether it did.
    fn set_light(&mut self, cycle: Cycle, color: u8) -> anyhow::Result<bool> {
        if color == NO_LIGHT || !self.world.set_light(cycle.robot, color)? {
            return Ok(false);
        }
        self.journal.append(&ScheduleEvent::Light {
            cycle,
            color,
            version_after: self.world.version(),
            fingerprint: self.world.fingerprint(),
        })?;
        Ok(true)
    }

    /// The scheduler's Compute order for the cycle the world holds (separate events): the
    /// Compute is journalled, then the light it decided shows; the move still waits to land.
    /// An order for a cycle the world does not hold (lost, or landed) changes nothing.
    fn compute(&mut self, link: &mut dyn WorldLink, e: &LandEntry) -> anyhow::Result<()> {
        let Some(r) = self
            .received
            .get_mut(e.slot as usize)
            .and_then(Option::as_mut)
            .filter(|r| r.seq == e.seq)
        else {
            debug!(
                slot = e.slot,
                seq = e.seq,
                "a Compute order for no held cycle"
            );
            return Ok(());
        };
        r.compute_event_ns = monotonic_ns();
        let cycle = Cycle {
            robot: e.slot,
            seq: r.seq,
        };
        let light = r.msg.light;
        self.accepted();
        self.journal.append(&ScheduleEvent::Compute { cycle })?;
        if self.setup.light_shows == LightShows::AtCompute {
            self.show_light(link, cycle, light)?;
        }
        self.journal.flush()?;
        Ok(())
    }

    /// The adversary crashed `slot` (a signed order of the scheduler): it stays where it is
    /// for good, a move held for it never lands; journalled before anything else happens.
    fn crash_robot(&mut self, slot: Slot) -> anyhow::Result<()> {
        let r = slot as usize;
        if r >= self.n || self.quiescence.is_gone(slot) {
            warn!(
                slot,
                "a crash order for no robot, or one gone already, was ignored"
            );
            return Ok(());
        }
        self.accepted();
        self.quiescence.crashed(slot);
        self.epochs.crashed(r);
        self.received[r] = None;
        self.journal.append(&ScheduleEvent::Crash {
            robot: slot,
            version: self.world.version(),
        })?;
        self.journal.flush()?;
        info!(slot, "the adversary crashed a robot: it never acts again");
        Ok(())
    }

    fn displace(&mut self, link: &mut dyn WorldLink, c: ControlMsg) -> anyhow::Result<()> {
        let mut moved = vec![(c.slot, Point::new(c.x, c.y))];
        if c.kind == CONTROL_SWAP && (c.other as usize) < self.n && c.other != c.slot {
            let a = self.world.positions()[c.slot as usize];
            let b = self.world.positions()[c.other as usize];
            moved = vec![(c.slot, b), (c.other, a)];
        }
        if let Err(e) = self.world.teleport(&moved) {
            warn!("transient fault refused: {e}");
            return Ok(());
        }
        self.journal.append(&ScheduleEvent::Teleport {
            robots: moved.clone(),
            version_after: self.world.version(),
            fingerprint: self.world.fingerprint(),
        })?;
        self.journal.flush()?;
        info!(
            ?moved,
            version = self.world.version(),
            "transient fault displaced robots"
        );
        self.publish(link, false)?;
        let last = moved.len() - 1;
        for (i, (s, to)) in moved.into_iter().enumerate() {
            note(
                link,
                WorldNote {
                    kind: NOTE_TELEPORTED,
                    slot: s,
                    version: self.world.version(),
                    fingerprint: self.world.fingerprint(),
                    last_of_batch: (i == last) as u8,
                    x: to.x,
                    y: to.y,
                    ..Default::default()
                },
            )?;
        }
        self.teleports += 1;
        Ok(())
    }

    /// Whether `m` proves it comes from the agent the launcher started for its slot (in the
    /// slot's current incarnation), sending from `publisher`.
    fn proves_slot(&self, link: &dyn WorldLink, m: &MoveMsg, publisher: u128) -> bool {
        let slot = m.slot as usize;
        let key = self.key.agent(m.slot, self.incarnation[slot]);
        verify_binding(&key, m.slot, link.binding_of(publisher), &m.tag)
    }

    /// A move or a hello from an agent, with the identity of the port that sent it.
    pub fn on_move(
        &mut self,
        link: &mut dyn WorldLink,
        m: MoveMsg,
        publisher: u128,
    ) -> anyhow::Result<()> {
        self.scheduling_seen |= m.kind == MOVE_KIND_MOVE;
        let received_ns = monotonic_ns();
        let slot = m.slot as usize;
        if slot >= self.n {
            self.refused += 1;
            warn!(slot = m.slot, "move from an unknown robot slot refused");
            return Ok(());
        }
        if m.kind == MOVE_KIND_HELLO {
            return self.on_hello(link, m, publisher);
        }
        // After a restart of the world-server, a slot is bound again by the first message that
        // proves it (agents keep sending moves, not hellos).
        if self.setup.recover && self.owner[slot].is_none() && self.proves_slot(link, &m, publisher)
        {
            self.owner[slot] = Some(publisher);
        }
        let unproven = !link.identifies_senders() && !self.proves_slot(link, &m, publisher);
        if self.owner[slot] != Some(publisher) || unproven {
            self.forged += 1;
            self.refused += 1;
            warn!(
                slot,
                "move for a slot from a process that does not own it refused"
            );
            return Ok(());
        }
        if self.quiescence.is_gone(m.slot) {
            return Ok(());
        }
        let Some(mv) = Move::from_code(m.dir) else {
            self.refused += 1;
            warn!(slot, dir = m.dir, "move that is not a single step refused");
            return note(
                link,
                WorldNote {
                    kind: NOTE_REFUSED,
                    slot: m.slot,
                    seq: m.seq,
                    ..Default::default()
                },
            );
        };
        if let Some(r) = self.received[slot].as_ref().filter(|r| r.seq == m.seq) {
            // A re-sent activation: the scheduler may have lost our note, so say it again.
            self.refused += 1;
            debug!(slot, seq = m.seq, "repeated move refused");
            let again = WorldNote {
                kind: NOTE_RECEIVED,
                dir: r.mv.code(),
                frame: m.frame,
                slot: m.slot,
                seq: m.seq,
                seen_version: r.seen_version,
                ..Default::default()
            };
            return note(link, again);
        }
        if m.seq <= self.last_applied[slot] {
            self.refused += 1;
            debug!(slot, seq = m.seq, "move of a cycle already landed refused");
            return Ok(());
        }
        self.accepted();
        self.activations += 1;
        debug_assert!(m.seq > self.last_applied[slot], "cycle ids never go back");
        // A light shown only later (at the Compute or the landing) is a change still to come.
        let light_to_come = self.setup.light_shows != LightShows::AtLook
            && m.light != NO_LIGHT
            && self.world.lights().get(slot) != Some(&m.light);
        let seen = self.versions.at(m.seen_version);
        self.quiescence
            .looked(m.slot, seen, !mv.is_stay() || light_to_come);
        let byzantine = self.setup.byzantine.contains(&m.slot);
        if !byzantine && !self.labels.get(m.label as usize).is_some_and(|l| l.regular) {
            self.irregular += 1;
        }
        self.received[slot] = Some(Received {
            seq: m.seq,
            mv,
            label: Some(m.label),
            seen_version: m.seen_version,
            msg: m,
            received_ns,
            compute_event_ns: 0,
        });
        let cycle = Cycle {
            robot: m.slot,
            seq: m.seq,
        };
        self.journal.append(&ScheduleEvent::Look {
            cycle,
            frame: m.frame,
            version: m.seen_version,
            world_move: mv,
        })?;
        // The light changes at the end of the Compute, visible to every later Look; with
        // separate events at the Compute order, in a round when it lands (`on_land`).
        if self.setup.light_shows == LightShows::AtLook {
            self.show_light(link, cycle, m.light)?;
        }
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
        )
    }

    /// The first hello for a slot (or the first after a restart) binds the slot to the
    /// publishing port; any other port claiming that slot is refused.
    fn on_hello(
        &mut self,
        link: &mut dyn WorldLink,
        m: MoveMsg,
        publisher: u128,
    ) -> anyhow::Result<()> {
        let slot = m.slot as usize;
        match self.owner[slot] {
            None if !self.proves_slot(link, &m, publisher) => {
                self.forged += 1;
                warn!(
                    slot,
                    "a hello without a valid proof of its slot was refused"
                );
                return Ok(());
            }
            None => {
                self.owner[slot] = Some(publisher);
                note(
                    link,
                    WorldNote {
                        kind: NOTE_CONNECTED,
                        slot: m.slot,
                        ..Default::default()
                    },
                )?;
                if self.connected[slot] {
                    // A restarted agent: give it the current snapshot now, or it would wait
                    // for a change that may hinge on its own move.
                    self.publish(link, false)?;
                }
            }
            Some(p) if p == publisher => {}
            Some(_) => {
                self.forged += 1;
                warn!(
                    slot,
                    "hello for a slot already bound to another process refused"
                );
                return Ok(());
            }
        }
        if self.connected[slot] && self.all_connected() {
            // Agents repeat their hello until activated: while they do, the scheduler may
            // have missed the news (it subscribed late), so repeat it.
            return note(
                link,
                WorldNote {
                    kind: NOTE_ALL_CONNECTED,
                    ..Default::default()
                },
            );
        }
        link.acknowledge_hello(slot as u32);
        if !self.connected[slot] {
            self.accepted();
            self.connected[slot] = true;
            self.connected_count += 1;
            debug!(slot, pid = m.pid, "agent connected");
            if self.all_connected() {
                // Every agent's snapshot subscriber exists now: publish again so that each
                // holds the current snapshot before its first activation.
                self.publish(link, false)?;
                self.all_connected_ns = monotonic_ns();
                info!(
                    robots = self.n,
                    ms = (self.all_connected_ns - self.started_ns) as f64 / 1e6,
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
        Ok(())
    }

    fn cycle_record(
        &self,
        r: &Received,
        e: &LandEntry,
        land: &LandHeader,
        land_received_ns: u64,
    ) -> CycleRecord {
        let m = &r.msg;
        CycleRecord {
            slot: m.slot,
            seq: m.seq,
            agent_pid: m.pid,
            scheduler_pid: land.scheduler_pid,
            world_pid: self.pid,
            label: m.label,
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
            compute_event_ns: r.compute_event_ns,
        }
    }

    /// A lost move (fault injection): the cycle ends as a null move.
    fn drop_cycle(
        &mut self,
        link: &mut dyn WorldLink,
        r: Received,
        e: &LandEntry,
        land: &LandHeader,
        land_received_ns: u64,
    ) -> anyhow::Result<()> {
        let slot = e.slot as usize;
        self.dropped += 1;
        self.journal.append(&ScheduleEvent::Drop {
            cycle: Cycle {
                robot: e.slot,
                seq: e.seq,
            },
        })?;
        self.last_applied[slot] = e.seq;
        self.quiescence.dropped(e.slot);
        self.epochs.completed(slot);
        info!(slot, seq = e.seq, lost = %r.mv, "move dropped by fault injection");
        if self.trace.is_some() {
            let now = monotonic_ns();
            let rec = CycleRecord {
                outcome: OUTCOME_DROPPED,
                version_after: self.world.version(),
                applied_ns: now,
                published_ns: now,
                ..self.cycle_record(&r, e, land, land_received_ns)
            };
            if let Some(t) = self.trace.as_mut() {
                t.append(&rec)?;
            }
        }
        note(
            link,
            WorldNote {
                kind: NOTE_DROPPED,
                slot: e.slot,
                seq: e.seq,
                version: self.world.version(),
                ..Default::default()
            },
        )
    }

    /// A landing order from the scheduler: the named cycles' moves, applied as one batch.
    pub fn on_land(
        &mut self,
        link: &mut dyn WorldLink,
        land: LandHeader,
        entries: &[LandEntry],
    ) -> anyhow::Result<()> {
        let received_ns = monotonic_ns();
        if !self.landings.land(&land, entries) {
            warn!("a landing order that does not verify was refused");
            return Ok(());
        }
        for e in entries.iter().filter(|e| e.flags & LAND_CRASH != 0) {
            self.crash_robot(e.slot)?;
        }
        for e in entries.iter().filter(|e| e.flags & LAND_COMPUTE != 0) {
            self.compute(link, e)?;
        }
        let mut landing = Landing::default();
        for e in entries
            .iter()
            .filter(|e| e.flags & (LAND_CRASH | LAND_COMPUTE) == 0)
        {
            debug_assert!(
                !landing.cycles.iter().any(|c| c.0 == e.slot),
                "a batch has no repeated slot"
            );
            self.take_entry(link, e, &land, received_ns, &mut landing)?;
        }
        self.show_round_lights(link, &landing.lit)?;
        if landing.batch.is_empty() {
            return Ok(());
        }
        self.apply_landing(link, landing)
    }

    /// One entry of a landing order: the held move of its cycle joins the batch (or is
    /// dropped, as a fault asks), or the order is refused if the world holds no such move.
    fn take_entry(
        &mut self,
        link: &mut dyn WorldLink,
        e: &LandEntry,
        land: &LandHeader,
        received_ns: u64,
        landing: &mut Landing,
    ) -> anyhow::Result<()> {
        let slot = e.slot as usize;
        let held = self
            .received
            .get_mut(slot)
            .and_then(|r| r.take_if(|r| r.seq == e.seq));
        let Some(r) = held else {
            return self.refuse_landing(link, e);
        };
        if self.setup.light_shows == LightShows::AtLanding && r.msg.light != NO_LIGHT {
            let cycle = Cycle {
                robot: e.slot,
                seq: r.seq,
            };
            landing.lit.push((cycle, r.msg.light));
        }
        self.accepted();
        if e.flags & LAND_DROP != 0 {
            return self.drop_cycle(link, r, e, land, received_ns);
        }
        if r.seen_version < self.world.version() {
            self.stale_landings += 1;
        }
        if let (false, Some(label)) = (r.mv.is_stay(), r.label) {
            let name = match self.setup.byzantine.contains(&e.slot) {
                true => "byzantine",
                false => self
                    .labels
                    .get(label as usize)
                    .map_or("unlabelled", |l| l.name),
            };
            *self.moves_by_label.entry(name.to_string()).or_default() += 1;
        }
        if self.trace.is_some() {
            let outcome = if r.mv.is_stay() {
                OUTCOME_NULL
            } else {
                OUTCOME_STEP
            };
            landing.traced.push(CycleRecord {
                outcome,
                ..self.cycle_record(&r, e, land, received_ns)
            });
        }
        landing.batch.push((e.slot, r.mv));
        landing.cycles.push((e.slot, e.seq, r.mv));
        self.last_applied[slot] = e.seq;
        self.quiescence.landed(e.slot);
        self.epochs.completed(slot);
        Ok(())
    }

    /// A landing for a move never received (or already applied): refused, and the scheduler
    /// told, so that it does not wait for the cycle any longer.
    fn refuse_landing(&mut self, link: &mut dyn WorldLink, e: &LandEntry) -> anyhow::Result<()> {
        self.refused += 1;
        debug!(
            slot = e.slot,
            seq = e.seq,
            "landing for a move never received (or already applied) refused"
        );
        if (e.slot as usize) < self.n {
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
        Ok(())
    }

    /// Applies a landing's batch: journalled first, then published, traced, and each cycle
    /// noted as applied.
    fn apply_landing(&mut self, link: &mut dyn WorldLink, landing: Landing) -> anyhow::Result<()> {
        let Landing {
            batch,
            cycles,
            traced,
            ..
        } = landing;
        let version_before = self.world.version();
        let changed = self.world.apply(&batch)?;
        debug_assert!(
            self.world.version() >= version_before,
            "versions never go back"
        );
        // Journal first, publish after: no published change is missing from the journal.
        self.journal.append(&ScheduleEvent::Land {
            cycles: cycles
                .iter()
                .map(|&(robot, seq, _)| Cycle { robot, seq })
                .collect(),
            version_after: self.world.version(),
            fingerprint: self.world.fingerprint(),
        })?;
        self.journal.flush()?;
        debug!(
            version = self.world.version(),
            moves = self.world.moves(),
            "landed {} cycle(s)",
            batch.len()
        );
        let applied_ns = monotonic_ns();
        let published_ns = if changed {
            self.publish(link, false)?
        } else {
            applied_ns
        };
        self.trace_applied(traced, applied_ns, published_ns)?;
        let last = cycles.len() - 1;
        for (i, (slot, seq, mv)) in cycles.into_iter().enumerate() {
            note(
                link,
                WorldNote {
                    kind: NOTE_APPLIED,
                    dir: mv.code(),
                    slot,
                    seq,
                    version: self.world.version(),
                    fingerprint: self.world.fingerprint(),
                    last_of_batch: (i == last) as u8,
                    ..Default::default()
                },
            )?;
        }
        Ok(())
    }

    /// The cycle records of an applied landing, with when it was applied and published.
    fn trace_applied(
        &mut self,
        traced: Vec<CycleRecord>,
        applied_ns: u64,
        published_ns: u64,
    ) -> anyhow::Result<()> {
        let version = self.world.version();
        let Some(t) = self.trace.as_mut() else {
            return Ok(());
        };
        for mut r in traced {
            r.version_after = version;
            r.applied_ns = applied_ns;
            r.published_ns = if r.outcome == OUTCOME_STEP {
                published_ns
            } else {
                applied_ns
            };
            tracing::trace!(target: "robots::cycle", slot = r.slot, seq = r.seq, total_ns = r.total_ns(), "cycle applied");
            t.append(&r)?;
        }
        Ok(())
    }

    /// Rounds: the lights the round's robots decided, shown now that the round lands (before
    /// its moves, as the in-process runtime does), journalled first and published once.
    fn show_round_lights(
        &mut self,
        link: &mut dyn WorldLink,
        lit: &[(Cycle, u8)],
    ) -> anyhow::Result<()> {
        let mut changed = false;
        for &(cycle, color) in lit {
            changed |= self.set_light(cycle, color)?;
        }
        if changed {
            self.journal.flush()?;
            self.publish(link, false)?;
        }
        Ok(())
    }

    /// Takes in everything waiting on the link, one handler per message kind, then flushes the
    /// journal and wakes the scheduler if anything was accepted.
    pub fn drain(&mut self, link: &mut dyn WorldLink) -> anyhow::Result<()> {
        while let Some(c) = link.next_control()? {
            self.on_control(link, c)?;
        }
        // Bounded: moves arriving as fast as they are taken (thousands of agents' hellos) must
        // not keep the verdict, the landings and the wall limit from their turn.
        for _ in 0..MAX_MOVES_PER_DRAIN {
            let Some((m, publisher)) = link.next_move()? else {
                break;
            };
            self.on_move(link, m, publisher)?;
        }
        let mut entries = std::mem::take(&mut self.land_entries);
        while let Some(land) = link.next_land(&mut entries)? {
            self.on_land(link, land, &entries)?;
        }
        self.land_entries = entries;
        self.repeat_all_connected(link)?;
        self.journal.flush()?;
        if std::mem::take(&mut self.activity) {
            link.wake_scheduler()?;
        }
        Ok(())
    }

    /// Until the first move arrives, repeats the all-connected note now and then: a scheduler
    /// that subscribed after it went out would otherwise wait for ever (agents no longer repeat
    /// hellos that the world acknowledged, which used to bring the news again).
    fn repeat_all_connected(&mut self, link: &mut dyn WorldLink) -> anyhow::Result<()> {
        let now = monotonic_ns();
        if self.scheduling_seen || !self.all_connected() || now < self.next_connected_note_ns {
            return Ok(());
        }
        self.next_connected_note_ns = now + ALL_CONNECTED_REPEAT_NS;
        note(
            link,
            WorldNote {
                kind: NOTE_ALL_CONNECTED,
                ..Default::default()
            },
        )?;
        self.activity = true;
        Ok(())
    }

    /// Whether the run is over now, and how: quiescent (success or stuck), out of time or
    /// activations (timeout), no accepted message for too long (stuck).
    pub fn verdict(&self, now: u64) -> Option<(String, String)> {
        let n = self.n;
        if !self.all_connected() {
            return (now - self.started_ns > CONNECT_TIMEOUT_NS).then(|| {
                (
                    "stuck".to_string(),
                    format!(
                        "only {} of {n} agents connected in {} s",
                        self.connected_count,
                        CONNECT_TIMEOUT_NS / 1_000_000_000
                    ),
                )
            });
        }
        if self
            .quiescence
            .is_quiescent(self.versions.now(self.world.version()))
        {
            let (outcome, reason) = self.quiescence.ending(&self.world);
            return Some((outcome.name().to_string(), reason));
        }
        if now - self.started_ns > self.setup.wall_limit_ms * 1_000_000 {
            return Some((
                "timeout".into(),
                format!(
                    "wall-clock limit of {} ms reached",
                    self.setup.wall_limit_ms
                ),
            ));
        }
        if self.activations >= self.setup.max_activations {
            return Some((
                "timeout".into(),
                format!("activation budget of {} spent", self.setup.max_activations),
            ));
        }
        if now - self.last_activity_ns > self.setup.stall_ms * 1_000_000 {
            return Some((
                "stuck".into(),
                format!(
                    "no accepted message for {} ms: no robot made progress",
                    self.setup.stall_ms
                ),
            ));
        }
        None
    }

    /// Ends the run: the final note and snapshot (agents exit on it), and the summary.
    pub fn finish(
        mut self,
        link: &mut dyn WorldLink,
        outcome: String,
        reason: String,
    ) -> anyhow::Result<WorldSummary> {
        // The note first: whoever sees agents leave (on the final snapshot) has it already.
        note(
            link,
            WorldNote {
                kind: NOTE_FINISHED,
                version: self.world.version(),
                ..Default::default()
            },
        )?;
        self.publish(link, true)?;
        link.wake_scheduler()?;
        if let Some(t) = self.trace.as_mut() {
            t.flush()?;
        }
        self.journal.flush()?;
        info!(%outcome, %reason, moves = self.world.moves(), "run finished");
        let w = &self.world;
        Ok(WorldSummary {
            outcome,
            reason,
            collisions: w.collisions(),
            max_multiplicity_points: w.max_multiplicity_points(),
            moves: w.moves(),
            activations: self.activations,
            epochs: self.epochs.count(),
            refused_moves: self.refused,
            forged_moves: self.forged,
            forged_control: self.control.refused,
            forged_landings: self.landings.refused,
            dropped_moves: self.dropped,
            teleports: self.teleports,
            moves_by_label: self.moves_by_label,
            // A move along no edge of the space is refused by the world, and irregular.
            irregular_decisions: self.irregular + w.refused_moves(),
            stale_landings: self.stale_landings,
            positions: w.positions().to_vec(),
            lights: w.lights().to_vec(),
            landmarks: w
                .landmarks()
                .into_iter()
                .map(|l| (l.name, [l.at.x, l.at.y]))
                .collect(),
            started_ns: self.started_ns,
            all_connected_ns: self.all_connected_ns,
            finished_ns: monotonic_ns(),
            cpu_ms: messages::cpu_ms_self(),
        })
    }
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
