//! The scheduler process: the adversary and the clock of a multi-process run. It asks the same
//! `Demon` as the in-process runtime who acts next, injects the configured delays, activates
//! agents and orders landings. What it decided is journaled by the world-server as it happens,
//! so a crash of the scheduler loses nothing of the run log.

use crate::delay::Delay;
use crate::demon::{Demon, Policy, RobotPhase, Step};
use grid::Move;
use messages::uds::UdsScheduler;
use messages::*;
use serde::{Deserialize, Serialize};
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::time::Duration;
use tracing::{debug, info};
use world_server::process::cpu_ms_self;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SchedulerSetup {
    pub run_id: String,
    pub robots: usize,
    pub policy: Policy,
    pub seed: u64,
    pub ssync_probability: f64,
    pub look_delay: Delay,
    pub land_delay: Delay,
    /// A restarted scheduler: the agents are connected already, and cycle ids start at
    /// `seq_base` so that none repeats one the world has applied.
    #[serde(default)]
    pub resume: bool,
    #[serde(default)]
    pub seq_base: u64,
    #[serde(default)]
    pub transport: Transport,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SchedulerSummary {
    pub activations_sent: u64,
    pub injected_look_delay_us: u64,
    pub injected_land_delay_us: u64,
    pub cpu_ms: f64,
}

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
}

pub fn serve(setup: &SchedulerSetup) -> anyhow::Result<SchedulerSummary> {
    let n = setup.robots;
    let domain = Domain::for_run(&setup.run_id);
    // The node must outlive its ports: declared first, dropped last.
    let bus;
    let mut link: Box<dyn SchedulerLink> = match setup.transport {
        Transport::Iceoryx2 => {
            bus = Bus::new(&domain, Role::Scheduler, n)?;
            Box::new(bus.scheduler_ports()?)
        }
        Transport::Uds => Box::new(UdsScheduler::connect(domain.root())?),
    };
    let link = &mut *link;
    let pid = std::process::id();
    // When the world's "received" note of each robot's cycle was taken in.
    let mut note_seen = vec![0u64; n];
    // The choice time and drawn delay of each robot's outstanding activation (for re-sends).
    let mut chosen = vec![(0u64, 0u64); n];
    let mut demon = Demon::new(setup.policy, setup.seed, setup.ssync_probability);
    let mut phases = vec![RobotPhase::Idle; n];
    let mut cycles_done = vec![0u64; n];
    let mut seq = vec![setup.seq_base; n];
    // When each robot's landing order was sent (0: none outstanding).
    let mut landing_sent = vec![0u64; n];
    const LANDING_TIMEOUT_NS: u64 = 1_000_000_000;
    let mut timers: BinaryHeap<Reverse<(u64, u64, Timer)>> = BinaryHeap::new();
    let mut timer_id = 0u64;
    // FSYNC/SSYNC: the robots of the round in progress and how many have answered.
    let mut round: Option<(Vec<u32>, usize)> = None;
    let (mut look_us, mut land_us, mut sent) = (0u64, 0u64, 0u64);
    // When each outstanding activation was sent (0: none): re-sent if unanswered for long.
    let mut outstanding = vec![(0u64, 0u8); n];
    const RESEND_NS: u64 = 500_000_000;
    // Fault injection: the next landing of these robots is dropped / delivered twice.
    // (A count: two drop faults before one landing lose that move and the next.)
    let mut drop_next = vec![0u32; n];
    // The cycle whose move the world holds for each robot: the one a landing names.
    let mut received_seq = vec![0u64; n];
    let mut applied_seq = vec![0u64; n];
    let mut duplicate_next = vec![false; n];

    // Wait until every agent has connected.
    let mut connected = setup.resume;
    let deadline = monotonic_ns() + 150_000_000_000;
    while !connected {
        link.wait(Duration::from_millis(50))?;
        while let Some(note) = link.next_note()? {
            match note.kind {
                NOTE_ALL_CONNECTED => connected = true,
                NOTE_FINISHED => {
                    anyhow::bail!("the world-server ended the run before all agents connected")
                }
                _ => {}
            }
        }
        if monotonic_ns() > deadline {
            anyhow::bail!("agents did not connect in 150 s");
        }
    }
    info!(robots = n, "all agents connected; scheduling starts");

    loop {
        // 1. Decide: ask the demon while someone can be chosen.
        if round.is_none()
            && timers
                .iter()
                .all(|t| !matches!(t.0 .2, Timer::Round { .. }))
        {
            loop {
                let step = demon.next(&phases, &cycles_done);
                let now = monotonic_ns();
                match step {
                    Step::Idle => break,
                    Step::Look { robot, frame } => {
                        let d = setup.look_delay.sample_us(demon.unit());
                        look_us += d;
                        phases[robot as usize] = RobotPhase::Busy;
                        timer_id += 1;
                        timers.push(Reverse((
                            now + d * 1000,
                            timer_id,
                            Timer::Activate {
                                robot,
                                frame: frame.index(),
                                decided_ns: now,
                                delay_us: d,
                            },
                        )));
                    }
                    Step::Land { robot } => {
                        let d = setup.land_delay.sample_us(demon.unit());
                        land_us += d;
                        phases[robot as usize] = RobotPhase::Busy;
                        timer_id += 1;
                        timers.push(Reverse((
                            now + d * 1000,
                            timer_id,
                            Timer::Land {
                                robots: vec![robot],
                                delay_us: d,
                            },
                        )));
                    }
                    Step::Round { robots } => {
                        let d = setup.look_delay.sample_us(demon.unit());
                        look_us += d;
                        for (r, _) in &robots {
                            phases[*r as usize] = RobotPhase::Busy;
                        }
                        timer_id += 1;
                        let robots = robots.into_iter().map(|(r, f)| (r, f.index())).collect();
                        timers.push(Reverse((
                            now + d * 1000,
                            timer_id,
                            Timer::Round {
                                robots,
                                decided_ns: now,
                                delay_us: d,
                            },
                        )));
                        break;
                    }
                }
            }
        }
        // 2. Fire due timers.
        let now = monotonic_ns();
        while timers.peek().is_some_and(|t| t.0 .0 <= now) {
            let Some(Reverse((due_ns, _, timer))) = timers.pop() else {
                break;
            };
            match timer {
                Timer::Activate {
                    robot,
                    frame,
                    decided_ns,
                    delay_us,
                } => {
                    chosen[robot as usize] = (decided_ns, delay_us);
                    activate(link, robot, frame, &mut seq, false, chosen[robot as usize])?;
                    outstanding[robot as usize] = (monotonic_ns(), frame);
                    sent += 1;
                }
                Timer::Round {
                    robots,
                    decided_ns,
                    delay_us,
                } => {
                    for &(robot, frame) in &robots {
                        chosen[robot as usize] = (decided_ns, delay_us);
                        activate(link, robot, frame, &mut seq, false, chosen[robot as usize])?;
                        outstanding[robot as usize] = (monotonic_ns(), frame);
                        sent += 1;
                    }
                    round = Some((robots.iter().map(|r| r.0).collect(), 0));
                }
                Timer::Land { robots, delay_us } => {
                    let entries: Vec<LandEntry> = robots
                        .iter()
                        .map(|&r| LandEntry {
                            slot: r,
                            flags: if drop_next[r as usize] > 0 {
                                drop_next[r as usize] -= 1;
                                LAND_DROP
                            } else {
                                0
                            },
                            seq: received_seq[r as usize],
                            note_seen_ns: note_seen[r as usize],
                        })
                        .collect();
                    let header = LandHeader {
                        sent_ns: monotonic_ns(),
                        injected_delay_us: delay_us,
                        due_ns,
                        scheduler_pid: pid,
                        _pad: 0,
                    };
                    link.land(header, &entries)?;
                    for &r in &robots {
                        landing_sent[r as usize] = monotonic_ns();
                    }
                    // A duplicated delivery: the world must apply the cycle once.
                    if robots
                        .iter()
                        .any(|&r| std::mem::take(&mut duplicate_next[r as usize]))
                    {
                        link.land(header, &entries)?;
                        for &r in &robots {
                            landing_sent[r as usize] = monotonic_ns();
                        }
                    }
                    link.wake_world()?;
                }
            }
        }
        // Faults injected by the launcher.
        while let Some(c) = link.next_control()? {
            let r = c.slot as usize;
            if r >= n {
                continue;
            }
            match c.kind {
                CONTROL_CRASHED => {
                    phases[r] = RobotPhase::Gone;
                    outstanding[r].0 = 0;
                }
                CONTROL_RESTARTED => {
                    if phases[r] != RobotPhase::Gone {
                        phases[r] = RobotPhase::Idle;
                    }
                    outstanding[r].0 = 0;
                }
                CONTROL_DROP_NEXT => drop_next[r] += 1,
                CONTROL_DUPLICATE_NEXT => duplicate_next[r] = true,
                _ => {}
            }
        }
        // A landing order lost with a restarting world-server, or a move the world lost: after a
        // second without an answer the robot is free again (the world applies a cycle once).
        for r in 0..n {
            if landing_sent[r] != 0 && now.saturating_sub(landing_sent[r]) > LANDING_TIMEOUT_NS {
                landing_sent[r] = 0;
                if phases[r] == RobotPhase::Busy {
                    debug!(slot = r, "landing unanswered; the robot is free again");
                    phases[r] = RobotPhase::Idle;
                }
            }
        }
        // Activations lost in transit (an agent restarting, a notification dropped) are re-sent
        // with the same cycle id; the world ignores a second move for the same cycle.
        let now = monotonic_ns();
        for r in 0..n {
            let (at, frame) = outstanding[r];
            if at != 0 && now - at > RESEND_NS {
                debug!(
                    slot = r,
                    seq = seq[r],
                    "re-sending an unanswered activation"
                );
                activate(link, r as u32, frame, &mut seq, true, chosen[r])?;
                outstanding[r].0 = now;
            }
        }
        // 3. Wait for the world (or the next timer) and take in its notes.
        let next_due = timers.peek().map(|t| t.0 .0.saturating_sub(monotonic_ns()));
        let timeout = next_due.map_or(Duration::from_millis(50), |ns| {
            Duration::from_nanos(ns.min(50_000_000))
        });
        if timeout > Duration::from_micros(20) {
            link.wait(timeout)?;
        } else {
            link.poll()?;
        }
        while let Some(note) = link.next_note()? {
            let r = note.slot as usize;
            match note.kind {
                NOTE_RECEIVED if r < n => {
                    note_seen[r] = monotonic_ns();
                    outstanding[r].0 = 0;
                    received_seq[r] = note.seq;
                    let mv = Move::from_code(note.dir).unwrap_or(Move::Stay);
                    if let Some((robots, answered)) = &mut round {
                        *answered += 1;
                        if *answered == robots.len() {
                            let d = setup.land_delay.sample_us(demon.unit());
                            land_us += d;
                            timer_id += 1;
                            timers.push(Reverse((
                                monotonic_ns() + d * 1000,
                                timer_id,
                                Timer::Land {
                                    robots: robots.clone(),
                                    delay_us: d,
                                },
                            )));
                        }
                    } else {
                        phases[r] = RobotPhase::Pending {
                            step: !mv.is_stay(),
                        };
                    }
                }
                NOTE_APPLIED if r < n => {
                    landing_sent[r] = 0;
                    applied_seq[r] = note.seq;
                    phases[r] = RobotPhase::Idle;
                    cycles_done[r] += 1;
                    if note.last_of_batch == 1
                        && round
                            .as_ref()
                            .is_some_and(|(robots, _)| robots.contains(&note.slot))
                    {
                        round = None;
                    }
                }
                NOTE_DROPPED if r < n => {
                    landing_sent[r] = 0;
                    applied_seq[r] = note.seq;
                    phases[r] = RobotPhase::Idle;
                    cycles_done[r] += 1;
                }
                // A duplicate landing of a cycle already applied is refused too: nothing to do.
                NOTE_REFUSED if r < n && note.seq != applied_seq[r] => {
                    if phases[r] != RobotPhase::Gone {
                        phases[r] = RobotPhase::Idle;
                    }
                    debug!(slot = r, "move refused by the world");
                }
                NOTE_FINISHED => {
                    info!(activations = sent, "run finished");
                    return Ok(SchedulerSummary {
                        activations_sent: sent,
                        injected_look_delay_us: look_us,
                        injected_land_delay_us: land_us,
                        cpu_ms: cpu_ms_self(),
                    });
                }
                _ => {}
            }
        }
    }
}

fn activate(
    link: &mut dyn SchedulerLink,
    robot: u32,
    frame: u8,
    seq: &mut [u64],
    again: bool,
    (decided_ns, delay_us): (u64, u64),
) -> anyhow::Result<()> {
    let r = robot as usize;
    if !again {
        seq[r] += 1;
    }
    let sent_ns = monotonic_ns();
    tracing::trace!(target: "robots::cycle", slot = robot, seq = seq[r], "activation sent");
    link.activate(
        robot,
        Activation {
            seq: seq[r],
            sent_ns,
            decided_ns,
            look_delay_us: delay_us.min(u32::MAX as u64) as u32,
            frame,
            _pad: [0; 3],
        },
    )?;
    Ok(())
}
