//! The scheduler's state and its handlers: asking the demon who acts next, firing the timers of
//! injected delays, one handler per message kind (the world's notes, the launcher's control),
//! and a tick for re-sends and landing timeouts; all through the `SchedulerLink` role trait so
//! that unit tests drive them over an in-memory link. It never touches positions.

use crate::setup::{SchedulerSetup, SchedulerSummary};
use grid::Move;
use messages::auth::{land_tag, Key, Verifier};
use messages::*;
use model::{Demon, RobotPhase, Step};
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::time::Duration;
use tracing::{debug, info};

/// An activation with no answer for this long is sent again (same cycle id).
pub const RESEND_NS: u64 = 500_000_000;
/// A landing with no answer for this long frees its robot (the world applies a cycle once).
pub const LANDING_TIMEOUT_NS: u64 = 1_000_000_000;
/// The re-sends and landing timeouts are looked at no more often than this: they look at every
/// robot, and at N = 4096 doing so at every turn of the loop was a tenth of the scheduler's CPU.
pub const TICK_EVERY_NS: u64 = 5_000_000;
/// The longest wait between two looks at the timers and the re-sends.
pub const MAX_WAIT: Duration = Duration::from_millis(50);
/// Timers due sooner than this are not waited for (a wake-up costs more).
pub const SPIN_BELOW: Duration = Duration::from_micros(20);

#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Timer {
    Activate {
        robot: u32,
        frame: u8,
        decided_ns: u64,
        delay_us: u64,
    },
    Land {
        robots: Vec<u32>,
        delay_us: u64,
    },
    Round {
        robots: Vec<(u32, u8)>,
        decided_ns: u64,
        delay_us: u64,
    },
    /// The adversary crashes this robot: the world is told at once.
    Crash {
        robot: u32,
    },
    /// This robot, which Looked, Computes (separate events): the world shows its light.
    Compute {
        robot: u32,
    },
}

/// Everything the scheduler keeps about the run (the robots keep nothing).
pub struct Scheduler {
    setup: SchedulerSetup,
    n: usize,
    demon: Demon,
    /// `script`: its steps, taken instead of the demon's choices (the demon still draws the
    /// delays).
    script: Option<model::Scripted>,
    phases: Vec<RobotPhase>,
    cycles_done: Vec<u64>,
    seq: Vec<u64>,
    /// When the world's "received" note of each robot's cycle was taken in.
    note_seen: Vec<u64>,
    /// The choice time and drawn delay of each robot's outstanding activation (for re-sends).
    chosen: Vec<(u64, u64)>,
    /// When each outstanding activation was sent (0: none), and its frame.
    outstanding: Vec<(u64, u8)>,
    /// When each robot's landing order was sent (0: none outstanding).
    landing_sent: Vec<u64>,
    timers: BinaryHeap<Reverse<(u64, u64, Timer)>>,
    timer_id: u64,
    /// FSYNC/SSYNC: the robots of the round in progress and how many have answered.
    round: Option<(Vec<u32>, usize)>,
    /// Fault injection: the next landing of these robots is dropped (a count) / sent twice.
    drop_next: Vec<u32>,
    duplicate_next: Vec<bool>,
    /// The cycle whose move the world holds for each robot: the one a landing names.
    received_seq: Vec<u64>,
    applied_seq: Vec<u64>,
    connected: bool,
    /// Control messages must verify; landing orders are signed with `land_key` and a counter.
    control: Verifier,
    land_key: Key,
    land_counter: u64,
    look_us: u64,
    land_us: u64,
    sent: u64,
    pid: u32,
    /// When `tick` last looked at every robot.
    last_tick_ns: u64,
}

/// A script's steps for this scheduler: all of them at the start; none for a scheduler restarted
/// mid-run, which cannot know how far its predecessor went (the run then ends as stuck, with
/// the steps taken so far in its log).
fn script_of(setup: &SchedulerSetup) -> model::Scripted {
    if setup.resume {
        tracing::error!("a restarted scheduler does not continue a script: no further steps");
        return model::Scripted::new(&[]);
    }
    model::Scripted::new(&setup.script)
}

impl Scheduler {
    pub fn new(setup: SchedulerSetup, key: &Key) -> Scheduler {
        let n = setup.robots;
        Scheduler {
            control: Verifier::new(key.control(), setup.control_floor),
            land_key: key.land(),
            land_counter: setup.seq_base,
            n,
            demon: Demon::new(
                setup.policy,
                setup.seed,
                setup.ssync_probability,
                setup.model.frames(),
            )
            .with_schedule(setup.k, setup.order.clone())
            .with_crashes(setup.crash),
            script: (setup.policy == model::Policy::Script).then(|| script_of(&setup)),
            phases: vec![RobotPhase::Idle; n],
            cycles_done: vec![0; n],
            seq: vec![setup.seq_base; n],
            note_seen: vec![0; n],
            chosen: vec![(0, 0); n],
            outstanding: vec![(0, 0); n],
            landing_sent: vec![0; n],
            timers: BinaryHeap::new(),
            timer_id: 0,
            round: None,
            drop_next: vec![0; n],
            duplicate_next: vec![false; n],
            received_seq: vec![0; n],
            applied_seq: vec![0; n],
            connected: setup.resume,
            look_us: 0,
            land_us: 0,
            sent: 0,
            pid: std::process::id(),
            last_tick_ns: 0,
            setup,
        }
    }

    /// Every agent is connected: scheduling may start.
    pub fn is_connected(&self) -> bool {
        self.connected
    }

    fn push(&mut self, due_ns: u64, timer: Timer) {
        self.timer_id += 1;
        self.timers.push(Reverse((due_ns, self.timer_id, timer)));
    }

    /// Asks the demon while someone can be chosen, and schedules each choice after its drawn
    /// delay.
    pub fn decide(&mut self, now: u64) {
        let round_pending = self.round.is_some()
            || self
                .timers
                .iter()
                .any(|t| matches!(t.0 .2, Timer::Round { .. }));
        if !self.connected || round_pending {
            return;
        }
        loop {
            let step = match &mut self.script {
                Some(script) => {
                    use model::StepSource;
                    script.next_step(&self.phases, &self.cycles_done)
                }
                None => self.demon.next(&self.phases, &self.cycles_done),
            };
            match step {
                Step::Idle => break,
                Step::Crash { robot } => {
                    info!(slot = robot, "the adversary crashes a robot");
                    self.phases[robot as usize] = RobotPhase::Gone;
                    self.push(now, Timer::Crash { robot });
                }
                Step::Compute { robot } => {
                    // The order travels ahead of any later landing on the same channel.
                    let r = robot as usize;
                    if let RobotPhase::Looked { step } = self.phases[r] {
                        self.phases[r] = RobotPhase::Pending { step };
                    }
                    self.push(now, Timer::Compute { robot });
                }
                Step::Look { robot, frame } => {
                    let d = self.setup.look_delay.sample_us(self.demon.unit());
                    self.look_us += d;
                    self.phases[robot as usize] = RobotPhase::Busy;
                    let t = Timer::Activate {
                        robot,
                        frame: frame.index(),
                        decided_ns: now,
                        delay_us: d,
                    };
                    self.push(now + d * 1000, t);
                }
                Step::Land { robot } => {
                    let d = self.setup.land_delay.sample_us(self.demon.unit());
                    self.land_us += d;
                    self.phases[robot as usize] = RobotPhase::Busy;
                    let t = Timer::Land {
                        robots: vec![robot],
                        delay_us: d,
                    };
                    self.push(now + d * 1000, t);
                }
                Step::Round { robots } => {
                    let d = self.setup.look_delay.sample_us(self.demon.unit());
                    self.look_us += d;
                    for (r, _) in &robots {
                        self.phases[*r as usize] = RobotPhase::Busy;
                    }
                    let robots = robots.into_iter().map(|(r, f)| (r, f.index())).collect();
                    let t = Timer::Round {
                        robots,
                        decided_ns: now,
                        delay_us: d,
                    };
                    self.push(now + d * 1000, t);
                    break;
                }
            }
        }
    }

    /// Fires every timer due by `now`.
    pub fn fire_due(&mut self, link: &mut dyn SchedulerLink, now: u64) -> anyhow::Result<()> {
        while self.timers.peek().is_some_and(|t| t.0 .0 <= now) {
            let Some(Reverse((due_ns, _, timer))) = self.timers.pop() else {
                break;
            };
            match timer {
                Timer::Activate {
                    robot,
                    frame,
                    decided_ns,
                    delay_us,
                } => {
                    self.chosen[robot as usize] = (decided_ns, delay_us);
                    self.activate(link, robot, frame, false)?;
                }
                Timer::Round {
                    robots,
                    decided_ns,
                    delay_us,
                } => {
                    for &(robot, frame) in &robots {
                        self.chosen[robot as usize] = (decided_ns, delay_us);
                        self.activate(link, robot, frame, false)?;
                    }
                    self.round = Some((robots.iter().map(|r| r.0).collect(), 0));
                }
                Timer::Land { robots, delay_us } => self.land(link, &robots, delay_us, due_ns)?,
                Timer::Crash { robot } => self.order(link, robot, LAND_CRASH)?,
                Timer::Compute { robot } => self.order(link, robot, LAND_COMPUTE)?,
            }
        }
        Ok(())
    }

    fn activate(
        &mut self,
        link: &mut dyn SchedulerLink,
        robot: u32,
        frame: u8,
        again: bool,
    ) -> anyhow::Result<()> {
        let r = robot as usize;
        if !again {
            self.seq[r] += 1;
            self.sent += 1;
        }
        let (decided_ns, delay_us) = self.chosen[r];
        let sent_ns = monotonic_ns();
        tracing::trace!(target: "robots::cycle", slot = robot, seq = self.seq[r], "activation sent");
        link.activate(
            robot,
            Activation {
                seq: self.seq[r],
                sent_ns,
                decided_ns,
                look_delay_us: delay_us.min(u32::MAX as u64) as u32,
                frame,
                _pad: [0; 3],
            },
        )?;
        self.outstanding[r] = (monotonic_ns(), frame);
        Ok(())
    }

    /// Tells the world that the adversary crashed `robot` (`LAND_CRASH`) or that it Computes
    /// (`LAND_COMPUTE`): a signed landing order of one entry with that flag.
    fn order(&mut self, link: &mut dyn SchedulerLink, robot: u32, flag: u32) -> anyhow::Result<()> {
        let entries = [LandEntry {
            slot: robot,
            flags: flag,
            seq: self.received_seq[robot as usize],
            note_seen_ns: 0,
        }];
        self.land_counter += 1;
        let mut header = LandHeader {
            sent_ns: monotonic_ns(),
            scheduler_pid: self.pid,
            counter: self.land_counter,
            ..LandHeader::default()
        };
        header.tag = land_tag(&self.land_key, &header, &entries);
        link.land(header, &entries)?;
        link.wake_world()?;
        Ok(())
    }

    fn land(
        &mut self,
        link: &mut dyn SchedulerLink,
        robots: &[u32],
        delay_us: u64,
        due_ns: u64,
    ) -> anyhow::Result<()> {
        let entries: Vec<LandEntry> = robots
            .iter()
            .map(|&r| {
                let r = r as usize;
                let drop = self.drop_next[r] > 0;
                if drop {
                    self.drop_next[r] -= 1;
                }
                LandEntry {
                    slot: r as u32,
                    flags: if drop { LAND_DROP } else { 0 },
                    seq: self.received_seq[r],
                    note_seen_ns: self.note_seen[r],
                }
            })
            .collect();
        self.land_counter += 1;
        let mut header = LandHeader {
            sent_ns: monotonic_ns(),
            injected_delay_us: delay_us,
            due_ns,
            scheduler_pid: self.pid,
            _pad: 0,
            counter: self.land_counter,
            tag: [0; 16],
        };
        header.tag = land_tag(&self.land_key, &header, &entries);
        link.land(header, &entries)?;
        // A duplicated delivery: a second order for the same cycles (its own counter, so that
        // it is not taken for a forged copy); the world must apply the cycle once.
        let twice = robots
            .iter()
            .any(|&r| std::mem::take(&mut self.duplicate_next[r as usize]));
        if twice {
            self.land_counter += 1;
            header.counter = self.land_counter;
            header.tag = land_tag(&self.land_key, &header, &entries);
            link.land(header, &entries)?;
        }
        for &r in robots {
            self.landing_sent[r as usize] = monotonic_ns();
        }
        link.wake_world()?;
        Ok(())
    }

    /// A fault injected by the launcher (refused unless it verifies).
    pub fn on_control(&mut self, c: ControlMsg) {
        let r = c.slot as usize;
        if !self.control.control(&c) {
            tracing::warn!(
                kind = c.kind,
                slot = r,
                "a control message that does not verify was refused"
            );
            return;
        }
        if r >= self.n {
            return;
        }
        match c.kind {
            CONTROL_CRASHED => {
                self.phases[r] = RobotPhase::Gone;
                self.outstanding[r].0 = 0;
            }
            CONTROL_RESTARTED => {
                if self.phases[r] != RobotPhase::Gone {
                    self.phases[r] = RobotPhase::Idle;
                }
                self.outstanding[r].0 = 0;
            }
            CONTROL_DROP_NEXT => self.drop_next[r] += 1,
            CONTROL_DUPLICATE_NEXT => self.duplicate_next[r] = true,
            _ => {}
        }
    }

    /// A note from the world. Returns `true` when the run is finished.
    pub fn on_note(&mut self, note: WorldNote, now: u64) -> bool {
        let r = note.slot as usize;
        match note.kind {
            NOTE_ALL_CONNECTED => {
                if !self.connected {
                    info!(robots = self.n, "all agents connected; scheduling starts");
                }
                self.connected = true;
            }
            NOTE_RECEIVED if r < self.n => self.on_received(r, note, now),
            NOTE_APPLIED if r < self.n => {
                debug_assert!(note.seq >= self.applied_seq[r], "cycle ids never go back");
                self.landing_sent[r] = 0;
                self.applied_seq[r] = note.seq;
                self.phases[r] = RobotPhase::Idle;
                self.cycles_done[r] += 1;
                let in_round = self
                    .round
                    .as_ref()
                    .is_some_and(|(robots, _)| robots.contains(&note.slot));
                if note.last_of_batch == 1 && in_round {
                    self.round = None;
                }
            }
            NOTE_DROPPED if r < self.n => {
                self.landing_sent[r] = 0;
                self.applied_seq[r] = note.seq;
                self.phases[r] = RobotPhase::Idle;
                self.cycles_done[r] += 1;
            }
            // A duplicate landing of a cycle already applied is refused too: nothing to do.
            NOTE_REFUSED if r < self.n && note.seq != self.applied_seq[r] => {
                if self.phases[r] != RobotPhase::Gone {
                    self.phases[r] = RobotPhase::Idle;
                }
                debug!(slot = r, "move refused by the world");
            }
            NOTE_FINISHED => {
                info!(activations = self.sent, "run finished");
                return true;
            }
            _ => {}
        }
        false
    }

    fn on_received(&mut self, r: usize, note: WorldNote, now: u64) {
        self.note_seen[r] = now;
        self.outstanding[r].0 = 0;
        self.received_seq[r] = note.seq;
        let mv = Move::from_code(note.dir).unwrap_or(Move::Stay);
        let Some((robots, answered)) = &mut self.round else {
            let step = !mv.is_stay();
            self.phases[r] = match self.setup.events {
                model::CycleEvents::Separate => RobotPhase::Looked { step },
                _ => RobotPhase::Pending { step },
            };
            return;
        };
        *answered += 1;
        if *answered == robots.len() {
            let robots = robots.clone();
            let d = self.setup.land_delay.sample_us(self.demon.unit());
            self.land_us += d;
            self.push(
                now + d * 1000,
                Timer::Land {
                    robots,
                    delay_us: d,
                },
            );
        }
    }

    /// Landing timeouts and re-sent activations: a lost message costs time, never the run.
    pub fn tick(&mut self, link: &mut dyn SchedulerLink, now: u64) -> anyhow::Result<()> {
        if now.saturating_sub(self.last_tick_ns) < TICK_EVERY_NS {
            return Ok(());
        }
        self.last_tick_ns = now;
        for r in 0..self.n {
            let sent = self.landing_sent[r];
            if sent != 0 && now.saturating_sub(sent) > LANDING_TIMEOUT_NS {
                self.landing_sent[r] = 0;
                if self.phases[r] == RobotPhase::Busy {
                    debug!(slot = r, "landing unanswered; the robot is free again");
                    self.phases[r] = RobotPhase::Idle;
                }
            }
        }
        for r in 0..self.n {
            let (at, frame) = self.outstanding[r];
            if at != 0 && now.saturating_sub(at) > RESEND_NS {
                debug!(
                    slot = r,
                    seq = self.seq[r],
                    "re-sending an unanswered activation"
                );
                self.activate(link, r as u32, frame, true)?;
            }
        }
        Ok(())
    }

    /// How long to wait for the world before the next timer is due.
    pub fn wait_for(&self, now: u64) -> Duration {
        let next = self.timers.peek().map(|t| t.0 .0.saturating_sub(now));
        next.map_or(MAX_WAIT, |ns| Duration::from_nanos(ns).min(MAX_WAIT))
    }

    pub fn summary(&self) -> SchedulerSummary {
        SchedulerSummary {
            activations_sent: self.sent,
            injected_look_delay_us: self.look_us,
            injected_land_delay_us: self.land_us,
            cpu_ms: messages::cpu_ms_self(),
        }
    }
}
