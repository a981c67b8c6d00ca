//! The world-server's handlers driven through the in-memory link: binding, forgery, duplicates,
//! re-sends, restarts, landings, quiescence, stalls and recovery, without processes.

use crate::setup::WorldSetup;
use crate::state::WorldServer;
use algorithm::params::{points_value, Table};
use algorithm::{Input, ModelOptions};
use algorithms::Selection;
use grid::{Move, Point};
use messages::auth::{binding_tag, land_tag, sign_control, Key};
use messages::memory::MemoryHub;
use messages::*;

const AGENT_PORT: u128 = 1000;

/// The one run key of these tests.
fn key() -> Key {
    Key([9; 32])
}

/// A move or hello of `slot` with its proof for `port` (incarnation `inc`).
fn proven(mut m: MoveMsg, port: u128, inc: u32) -> MoveMsg {
    m.tag = binding_tag(&key().agent(m.slot, inc), m.slot, port);
    m
}

fn control(c: ControlMsg, counter: u64) -> ControlMsg {
    sign_control(&key().control(), c, counter)
}

fn setup(name: &str) -> WorldSetup {
    let mut params = Table::new();
    params.insert(
        "pattern".into(),
        points_value(&[Point::new(0, 0), Point::new(2, 0)]),
    );
    let journal = std::env::temp_dir().join(format!(
        "world-test-{}-{name}-{:x}.bin",
        std::process::id(),
        monotonic_ns()
    ));
    WorldSetup {
        light_shows: model::LightShows::AtLook,
        byzantine: Vec::new(),
        run_id: "test".into(),
        algorithm: Selection::new("two-teams", &params, ModelOptions::default()),
        positions: [(0, 0), (1, 0), (3, 1), (0, 5), (4, 4)]
            .map(Point::from)
            .to_vec(),
        inputs: [0, 0, 0, 1, 1].map(Input).to_vec(),
        max_activations: 1000,
        stall_ms: 3000,
        wall_limit_ms: 60_000,
        journal,
        recover: false,
        transport: Transport::Iceoryx2,
        trace: None,
        incarnations: Vec::new(),
        incarnation: 0,
        control_floor: 0,
    }
}

fn hello(slot: u32) -> MoveMsg {
    MoveMsg {
        slot,
        kind: MOVE_KIND_HELLO,
        ..Default::default()
    }
}

fn step(slot: u32, seq: u64, mv: Move, seen: u64) -> MoveMsg {
    MoveMsg {
        slot,
        kind: MOVE_KIND_MOVE,
        dir: mv.code(),
        seq,
        seen_version: seen,
        light: NO_LIGHT,
        ..Default::default()
    }
}

fn land(slot: u32, seq: u64, counter: u64) -> (LandHeader, Vec<LandEntry>) {
    let entries = vec![LandEntry {
        slot,
        flags: 0,
        seq,
        note_seen_ns: 0,
    }];
    let mut h = LandHeader {
        counter,
        ..Default::default()
    };
    h.tag = land_tag(&key().land(), &h, &entries);
    (h, entries)
}

/// A world with every agent connected (slot i on port AGENT_PORT + i).
fn connected(name: &str) -> Connected {
    connected_with(setup(name))
}

/// Removes a test's journal when the test ends.
struct Journal(std::path::PathBuf);
impl Drop for Journal {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

type Connected = (
    WorldServer,
    MemoryHub,
    messages::memory::MemoryWorld,
    Journal,
);

fn connected_with(setup: WorldSetup) -> Connected {
    let journal = Journal(setup.journal.clone());
    let hub = MemoryHub::new(5);
    let mut link = hub.world();
    let mut w = WorldServer::start(setup, key(), &mut link).unwrap();
    for s in 0..5 {
        let port = AGENT_PORT + s as u128;
        w.on_move(&mut link, proven(hello(s), port, 0), port)
            .unwrap();
    }
    assert!(w.all_connected());
    let notes = hub.take_notes();
    assert!(notes.iter().any(|n| n.kind == NOTE_ALL_CONNECTED));
    (w, hub, link, journal)
}

#[test]
fn a_slot_is_bound_to_its_first_hello_and_other_ports_are_refused() {
    let (mut w, hub, mut link, _j) = connected("bind");
    // Another port claims slot 2: its hello and its move are refused as forged.
    w.on_move(&mut link, hello(2), 666).unwrap();
    w.on_move(&mut link, step(2, 1, Move::UP, 0), 666).unwrap();
    assert!(
        hub.take_notes().is_empty(),
        "nothing is acknowledged to a forger"
    );
    let s = w.finish(&mut link, "x".into(), "y".into()).unwrap();
    assert_eq!((s.forged_moves, s.activations), (2, 0));
}

#[test]
fn a_move_lands_once_and_a_repeat_is_acknowledged_but_not_counted() {
    let (mut w, hub, mut link, _j) = connected("once");
    let m = step(1, 1, Move::LEFT, 0);
    w.on_move(&mut link, m, AGENT_PORT + 1).unwrap();
    // The re-sent activation's move: the note comes again, the activation is not counted twice.
    w.on_move(&mut link, m, AGENT_PORT + 1).unwrap();
    let notes = hub.take_notes();
    assert_eq!(notes.iter().filter(|n| n.kind == NOTE_RECEIVED).count(), 2);
    let (h, e) = land(1, 1, 1);
    w.on_land(&mut link, h, &e).unwrap();
    assert_eq!(w.world().positions()[1], Point::new(0, 0));
    // Landing it again (a new order, or a copy of the old one) is refused, and says so.
    let (h2, e2) = land(1, 1, 2);
    w.on_land(&mut link, h2, &e2).unwrap();
    w.on_land(&mut link, h, &e).unwrap();
    let notes = hub.take_notes();
    assert_eq!(notes[0].kind, NOTE_APPLIED);
    assert_eq!(notes[1].kind, NOTE_REFUSED);
    // A move of the cycle already landed is refused too.
    w.on_move(&mut link, m, AGENT_PORT + 1).unwrap();
    assert!(hub.take_notes().is_empty());
    let s = w.finish(&mut link, "x".into(), "y".into()).unwrap();
    assert_eq!((s.moves, s.activations, s.refused_moves), (1, 1, 3));
    assert_eq!(s.forged_landings, 1, "the copy of an old order");
}

#[test]
fn a_restart_lets_the_new_process_bind_the_slot() {
    let (mut w, hub, mut link, _j) = connected("restart");
    let restarted = ControlMsg {
        kind: CONTROL_RESTARTED,
        slot: 3,
        other: 1,
        ..Default::default()
    };
    // An unsigned control message changes nothing.
    w.on_control(&mut link, restarted).unwrap();
    w.on_control(&mut link, control(restarted, 1)).unwrap();
    let new_port = 77;
    // The new process proves incarnation 1; a proof of incarnation 0 no longer binds.
    w.on_move(&mut link, proven(hello(3), new_port, 0), new_port)
        .unwrap();
    w.on_move(&mut link, proven(hello(3), new_port, 1), new_port)
        .unwrap();
    w.on_move(&mut link, step(3, 1, Move::UP, 0), new_port)
        .unwrap();
    assert!(hub.take_notes().iter().any(|n| n.kind == NOTE_RECEIVED));
    // The old process's port no longer speaks for the slot.
    w.on_move(&mut link, step(3, 2, Move::UP, 0), AGENT_PORT + 3)
        .unwrap();
    let s = w.finish(&mut link, "x".into(), "y".into()).unwrap();
    assert_eq!((s.forged_moves, s.forged_control), (2, 1));
}

#[test]
fn quiescence_ends_the_run_and_refused_traffic_is_not_progress() {
    let (mut w, _hub, mut link, _j) = connected("quiet");
    let now = monotonic_ns();
    assert_eq!(w.verdict(now), None);
    // Every robot stays at version 0: the start is not the goal, so the run is stuck.
    for s in 0..5 {
        w.on_move(&mut link, step(s, 1, Move::Stay, 0), AGENT_PORT + s as u128)
            .unwrap();
    }
    let (outcome, reason) = w.verdict(monotonic_ns()).unwrap();
    assert_eq!(outcome, "stuck", "{reason}");
    // A world that only hears forged traffic stalls (it does not count as activity).
    let (mut w, _hub, mut link, _j) = connected("stall");
    for k in 0..50 {
        w.on_move(&mut link, step(0, k, Move::UP, 0), 999).unwrap();
    }
    let later = monotonic_ns() + 4_000_000_000;
    let (outcome, reason) = w.verdict(later).unwrap();
    assert_eq!(outcome, "stuck");
    assert!(reason.contains("no accepted message"), "{reason}");
}

#[test]
fn a_restarted_world_recovers_from_its_journal_and_refuses_a_damaged_one() {
    let first = setup("recover");
    let journal = first.journal.clone();
    let (mut w, _hub, mut link, _j) = connected_with(first.clone());
    w.on_move(&mut link, step(1, 1, Move::LEFT, 0), AGENT_PORT + 1)
        .unwrap();
    let (h, e) = land(1, 1, 1);
    w.on_land(&mut link, h, &e).unwrap();
    w.on_move(&mut link, step(2, 1, Move::UP, 1), AGENT_PORT + 2)
        .unwrap();
    w.drain(&mut link).unwrap();
    drop(w);
    // A restarted world-server reads the same journal back.
    let again = WorldSetup {
        recover: true,
        ..first
    };
    let hub = MemoryHub::new(5);
    let mut link = hub.world();
    let mut w2 = WorldServer::start(again.clone(), key(), &mut link).unwrap();
    assert_eq!(
        w2.world().positions()[1],
        Point::new(0, 0),
        "the landing is back"
    );
    assert_eq!(w2.world().moves(), 1, "and applied once");
    assert!(w2.all_connected());
    // Slots are bound again only by messages that prove them.
    w2.on_move(&mut link, step(3, 1, Move::UP, 1), 555).unwrap();
    let port = AGENT_PORT + 3;
    w2.on_move(&mut link, proven(step(3, 1, Move::UP, 1), port, 0), port)
        .unwrap();
    let s = w2.finish(&mut link, "x".into(), "y".into()).unwrap();
    assert_eq!((s.forged_moves, s.activations), (1, 3));
    // Damage a record in the middle: recovery stops with a message and the file stays as it was.
    let mut bytes = std::fs::read(&journal).unwrap();
    bytes[10] ^= 0x20;
    std::fs::write(&journal, &bytes).unwrap();
    let e = WorldServer::start(again, key(), &mut link).err().unwrap();
    assert!(e.to_string().contains("damaged in the middle"), "{e}");
    assert_eq!(std::fs::read(&journal).unwrap(), bytes);
    let copy = journal.with_extension("bin.damaged");
    assert_eq!(std::fs::read(&copy).unwrap(), bytes, "a copy is kept");
    let _ = std::fs::remove_file(&journal);
    let _ = std::fs::remove_file(copy);
}

#[test]
fn in_a_round_a_light_shows_when_the_round_lands_and_otherwise_at_the_compute() {
    for round_lights in [false, true] {
        let mut s = setup(&format!("lights-{round_lights}"));
        s.algorithm.model.colors = 2;
        s.light_shows = match round_lights {
            true => model::LightShows::AtLanding,
            false => model::LightShows::AtLook,
        };
        let (mut w, _hub, mut link, _j) = connected_with(s);
        let m = MoveMsg {
            light: 1,
            ..step(1, 1, Move::Stay, 0)
        };
        w.on_move(&mut link, proven(m, AGENT_PORT + 1, 0), AGENT_PORT + 1)
            .unwrap();
        // ASYNC: every later Look sees it; a round: its other robots still Look at colour 0.
        let shown_at_compute = w.world().lights()[1] == 1;
        assert_eq!(shown_at_compute, !round_lights);
        let (h, e) = land(1, 1, 1);
        w.on_land(&mut link, h, &e).unwrap();
        assert_eq!(
            w.world().lights()[1],
            1,
            "shown by the landing at the latest"
        );
    }
}
