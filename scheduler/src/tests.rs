//! The scheduler's handlers driven through the in-memory link: it waits for the agents, sends
//! activations, re-sends an unanswered one with the same cycle id, orders landings after the
//! world's notes, and carries out drop, duplicate and crash faults.

use crate::setup::SchedulerSetup;
use crate::state::{Scheduler, RESEND_NS};
use algorithm::ModelOptions;
use messages::auth::{sign_control, Key};
use messages::memory::MemoryHub;
use messages::*;
use model::{Delay, Policy};

fn setup(robots: usize, policy: Policy) -> SchedulerSetup {
    SchedulerSetup {
        run_id: "test".into(),
        robots,
        policy,
        seed: 5,
        ssync_probability: 0.5,
        k: 2,
        order: model::SequentialOrder::default(),
        script: Vec::new(),
        crash: 0,
        events: model::CycleEvents::default(),
        look_delay: Delay::Zero,
        land_delay: Delay::Zero,
        model: ModelOptions::default(),
        resume: false,
        seq_base: 0,
        control_floor: 0,
        transport: Transport::Iceoryx2,
    }
}

fn key() -> Key {
    Key([3; 32])
}

/// A control message signed with the run's key.
fn control(kind: u8, slot: u32, counter: u64) -> ControlMsg {
    let c = ControlMsg {
        kind,
        slot,
        ..Default::default()
    };
    sign_control(&key().control(), c, counter)
}

fn all_connected() -> WorldNote {
    WorldNote {
        kind: NOTE_ALL_CONNECTED,
        ..Default::default()
    }
}

fn received(slot: u32, seq: u64, dir: u8) -> WorldNote {
    WorldNote {
        kind: NOTE_RECEIVED,
        slot,
        seq,
        dir,
        ..Default::default()
    }
}

fn applied(slot: u32, seq: u64) -> WorldNote {
    WorldNote {
        kind: NOTE_APPLIED,
        slot,
        seq,
        last_of_batch: 1,
        ..Default::default()
    }
}

#[test]
fn nothing_is_scheduled_before_every_agent_connected() {
    let hub = MemoryHub::new(3);
    let mut link = hub.scheduler();
    let mut s = Scheduler::new(setup(3, Policy::Async), &key());
    s.decide(monotonic_ns());
    s.fire_due(&mut link, monotonic_ns()).unwrap();
    assert!(hub.0.borrow().activation_log.is_empty());
    s.on_note(all_connected(), monotonic_ns());
    s.decide(monotonic_ns());
    s.fire_due(&mut link, monotonic_ns()).unwrap();
    // ASYNC: every idle robot is activated, one cycle each, with cycle ids from 1.
    let log = hub.0.borrow().activation_log.clone();
    assert_eq!(log.len(), 3);
    assert!(log.iter().all(|(_, a)| a.seq == 1));
}

#[test]
fn an_unanswered_activation_is_sent_again_with_the_same_cycle_id() {
    let hub = MemoryHub::new(1);
    let mut link = hub.scheduler();
    let mut s = Scheduler::new(setup(1, Policy::Async), &key());
    s.on_note(all_connected(), monotonic_ns());
    s.decide(monotonic_ns());
    s.fire_due(&mut link, monotonic_ns()).unwrap();
    s.tick(&mut link, monotonic_ns()).unwrap();
    assert_eq!(hub.0.borrow().activation_log.len(), 1, "not yet");
    s.tick(&mut link, monotonic_ns() + RESEND_NS + 1).unwrap();
    let log = hub.0.borrow().activation_log.clone();
    assert_eq!(log.len(), 2);
    assert_eq!(log[0].1.seq, log[1].1.seq);
    // Once the world has the move, no more re-sends.
    s.on_note(received(0, 1, 1), monotonic_ns());
    s.tick(&mut link, monotonic_ns() + 3 * RESEND_NS).unwrap();
    assert_eq!(hub.0.borrow().activation_log.len(), 2);
    assert_eq!(
        s.summary().activations_sent,
        1,
        "a re-send is not a new activation"
    );
}

#[test]
fn a_received_step_lands_and_drop_and_duplicate_faults_are_carried_out() {
    let hub = MemoryHub::new(1);
    let mut link = hub.scheduler();
    let mut s = Scheduler::new(setup(1, Policy::Async), &key());
    s.on_note(all_connected(), monotonic_ns());
    let cycle = |s: &mut Scheduler, link: &mut messages::memory::MemoryScheduler, seq: u64| {
        s.decide(monotonic_ns());
        s.fire_due(link, monotonic_ns()).unwrap();
        s.on_note(received(0, seq, 1), monotonic_ns());
        s.decide(monotonic_ns());
        s.fire_due(link, monotonic_ns()).unwrap();
    };
    cycle(&mut s, &mut link, 1);
    let lands: Vec<_> = hub.0.borrow_mut().lands.drain(..).collect();
    assert_eq!(lands.len(), 1);
    assert_eq!((lands[0].1[0].seq, lands[0].1[0].flags), (1, 0));
    s.on_note(applied(0, 1), monotonic_ns());
    // The next landing is lost, the one after is delivered twice.
    // An unsigned fault changes nothing; the signed one is carried out.
    s.on_control(ControlMsg {
        kind: CONTROL_DUPLICATE_NEXT,
        slot: 0,
        ..Default::default()
    });
    s.on_control(control(CONTROL_DROP_NEXT, 0, 1));
    cycle(&mut s, &mut link, 2);
    let lands: Vec<_> = hub.0.borrow_mut().lands.drain(..).collect();
    assert_eq!(lands[0].1[0].flags, LAND_DROP);
    s.on_note(
        WorldNote {
            kind: NOTE_DROPPED,
            slot: 0,
            seq: 2,
            ..Default::default()
        },
        monotonic_ns(),
    );
    s.on_control(control(CONTROL_DUPLICATE_NEXT, 0, 2));
    cycle(&mut s, &mut link, 3);
    let lands: Vec<_> = hub.0.borrow_mut().lands.drain(..).collect();
    assert_eq!(lands.len(), 2, "delivered twice");
    assert_eq!(lands[0].1[0].seq, lands[1].1[0].seq);
}

#[test]
fn a_crashed_robot_is_never_activated_again_and_the_finish_note_ends_the_loop() {
    let hub = MemoryHub::new(2);
    let mut link = hub.scheduler();
    let mut s = Scheduler::new(setup(2, Policy::Fsync), &key());
    s.on_note(all_connected(), monotonic_ns());
    s.on_control(control(CONTROL_CRASHED, 1, 1));
    s.decide(monotonic_ns());
    s.fire_due(&mut link, monotonic_ns()).unwrap();
    let log = hub.0.borrow().activation_log.clone();
    assert_eq!(log.len(), 1, "the FSYNC round has the live robot only");
    assert_eq!(log[0].0, 0);
    assert!(s.on_note(
        WorldNote {
            kind: NOTE_FINISHED,
            ..Default::default()
        },
        monotonic_ns()
    ));
}
