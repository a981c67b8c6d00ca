//! The launcher's fault injector: follows the world's notes (moves, activations, positions,
//! the end), fires the fault plan's faults when their triggers say, and carries out what comes
//! later (restarts, resumes). One handler per note, and a tick; processes are reached through
//! the `Processes` trait so that unit tests drive it without any.

use grid::{Move, Point};
use messages::auth::{sign_control, Key};
use messages::{ControlMsg, InjectorLink, WorldNote};
use model::Epochs;
use scenario::faults::{FaultKind, FaultPlan, Firing};
use serde::Serialize;
use std::time::{Duration, Instant};
use tracing::{debug, info, warn};

/// How a process of the run ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ProcessEnd {
    /// In words (`exit status: 1`, `signal: 9`).
    pub status: String,
    /// It exited with status 0: an agent or a scheduler does so only once it has seen the end
    /// of the run (which the injector may not have seen yet).
    pub clean: bool,
}

impl std::fmt::Display for ProcessEnd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.status)
    }
}

/// What the injector may do to the run's processes.
pub trait Processes {
    fn agent_pid(&self, slot: usize) -> u32;
    /// How many times the agent of `slot` was restarted (its key depends on it).
    fn incarnation(&self, slot: usize) -> u32;
    /// SIGKILL, waited for; the pid it had.
    fn kill_agent(&mut self, slot: usize) -> u32;
    /// Starts the agent's next incarnation; its pid.
    fn restart_agent(&mut self, slot: usize) -> anyhow::Result<u32>;
    fn pause_agent(&mut self, slot: usize);
    fn resume_agent(&mut self, slot: usize);
    /// How the agent ended, if it has.
    fn agent_exited(&mut self, slot: usize) -> Option<ProcessEnd>;
    /// Whether some process may have ended since it was last asked (`agent_exited` is then
    /// asked of every agent): one system call instead of one per agent each tick.
    fn some_process_ended(&mut self) -> bool {
        true
    }
    fn kill_scheduler(&mut self) -> u32;
    /// `control_floor`: the highest control counter sent so far (copies are refused).
    fn restart_scheduler(&mut self, restart: u64, control_floor: u64) -> anyhow::Result<u32>;
    fn scheduler_exited(&mut self) -> Option<ProcessEnd>;
    fn kill_world(&mut self) -> u32;
    /// The world-server's next incarnation (`incarnation`, announced to the readers first).
    fn restart_world(&mut self, control_floor: u64, incarnation: u32) -> anyhow::Result<u32>;
    /// Does `net` to worker host `host`'s traffic for `lasts_ms` (0: the rest of the run); what
    /// was done, in words.
    fn network_fault(
        &mut self,
        _host: u32,
        _net: scenario::faults::NetFault,
        _lasts_ms: u64,
    ) -> anyhow::Result<String> {
        anyhow::bail!("network faults need a run across hosts (--hosts)")
    }
}

/// One injected fault, as the report lists it.
#[derive(Clone, Debug, Serialize)]
pub struct FaultRecord {
    pub kind: String,
    /// The robot hit, or none for a fault of a role (the scheduler, the world-server).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robot: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub other: Option<u32>,
    /// Milliseconds after all agents connected.
    pub at_ms: f64,
    pub trigger: String,
    pub effect: String,
    /// Transient faults: every robot's position (by slot) right after the fault, the
    /// configuration the swarm had to recover from.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub configuration_after: Option<Vec<[i64; 2]>>,
}

enum Later {
    Restart { slot: usize, record: usize },
    RestartScheduler { record: usize },
    RestartWorld { record: usize },
    Resume { slot: usize, record: usize },
}

pub struct Injector {
    plan: FaultPlan,
    alive: Vec<bool>,
    pub connected_at: Option<Instant>,
    /// Every agent has said hello (the world's snapshot says so), notes followed or not.
    pub all_connected: bool,
    /// Whether the link follows the world's notes (only when faults or views need them).
    follows_notes: bool,
    later: Vec<(Instant, Later)>,
    pub records: Vec<FaultRecord>,
    /// Every robot's position, followed from the world's notes.
    pub positions: Vec<Point>,
    pub moves: u64,
    pub activations: u64,
    pub epochs: Epochs,
    /// Agents that said hello so far (from the world's notes), for the start-up progress line.
    pub connected: usize,
    /// The world has ended the run: agents leaving now is expected.
    pub finished: bool,
    /// The world-server is down between a crash and its restart.
    pub world_down: bool,
    scheduler_restarts: u64,
    world_incarnation: u32,
    pending: Vec<Firing>,
    scratch: Vec<messages::Cell>,
    /// Every control message is signed with this key and a counter one above the last.
    control_key: Key,
    counter: u64,
}

impl Injector {
    pub fn new(
        plan: FaultPlan,
        positions: Vec<Point>,
        follows_notes: bool,
        run_key: &Key,
    ) -> Injector {
        let n = positions.len();
        Injector {
            plan,
            alive: vec![true; n],
            connected_at: None,
            all_connected: false,
            follows_notes,
            later: Vec::new(),
            records: Vec::new(),
            positions,
            moves: 0,
            activations: 0,
            epochs: Epochs::new(n),
            connected: 0,
            finished: false,
            world_down: false,
            scheduler_restarts: 0,
            world_incarnation: 0,
            pending: Vec::new(),
            scratch: Vec::new(),
            control_key: run_key.control(),
            counter: 0,
        }
    }

    /// Whether the world's notes are followed (only when faults need their triggers).
    pub fn follows_notes(&self) -> bool {
        self.follows_notes
    }

    /// Signs and sends one control message.
    fn send(&mut self, link: &mut dyn InjectorLink, c: ControlMsg) -> anyhow::Result<()> {
        self.counter += 1;
        link.control(sign_control(&self.control_key, c, self.counter))?;
        Ok(())
    }

    fn elapsed_ms(&self) -> f64 {
        self.connected_at
            .map_or(0.0, |t| t.elapsed().as_secs_f64() * 1e3)
    }

    fn record(&mut self, kind: &str, robot: Option<u32>, trigger: String, effect: String) -> usize {
        self.records.push(FaultRecord {
            kind: kind.to_string(),
            robot,
            other: None,
            at_ms: self.elapsed_ms(),
            trigger,
            effect,
            configuration_after: None,
        });
        self.records.len() - 1
    }

    /// One note from the world: counters, positions, the end, and probability triggers.
    pub fn on_note(&mut self, note: WorldNote) {
        use messages::*;
        // Cycles going on mean the agents are connected, even if that note was missed.
        if self.connected_at.is_none()
            && matches!(note.kind, NOTE_RECEIVED | NOTE_APPLIED | NOTE_ALL_CONNECTED)
        {
            self.connected_at = Some(Instant::now());
        }
        match note.kind {
            NOTE_FINISHED => self.finished = true,
            NOTE_CONNECTED => self.connected += 1,
            NOTE_APPLIED | NOTE_DROPPED => {
                self.epochs.completed(note.slot as usize);
                if let (true, Some(p), Some(mv)) = (
                    note.kind == NOTE_APPLIED && note.dir != 0,
                    self.positions.get_mut(note.slot as usize),
                    Move::from_code(note.dir),
                ) {
                    self.moves += 1;
                    *p = p.step(mv);
                }
            }
            NOTE_TELEPORTED => {
                if let Some(p) = self.positions.get_mut(note.slot as usize) {
                    *p = Point::new(note.x, note.y);
                }
                if note.last_of_batch == 1 {
                    let config: Vec<[i64; 2]> = self.positions.iter().map(|p| [p.x, p.y]).collect();
                    let open = self.records.iter_mut().rev().find(|r| {
                        (r.kind == "teleport" || r.kind == "swap")
                            && r.configuration_after.is_none()
                    });
                    if let Some(r) = open {
                        r.configuration_after = Some(config);
                    }
                }
            }
            NOTE_RECEIVED => {
                self.activations += 1;
                let f = self.plan.on_activation(note.slot, &self.alive);
                self.pending.extend(f);
            }
            _ => {}
        }
    }

    /// One tick: take the notes, notice processes that ended by themselves, fire the faults
    /// that are due, and carry out what was planned for now.
    pub fn step(
        &mut self,
        link: &mut dyn InjectorLink,
        procs: &mut dyn Processes,
    ) -> anyhow::Result<()> {
        if let Some(h) = link.snapshot_header(&mut self.scratch)? {
            if h.finished == 1 {
                self.finished = true;
            }
            self.all_connected |= h.connected == 1;
        }
        if !self.follows_notes && self.connected_at.is_none() {
            // No fault needs the notes: count time from the first step.
            self.connected_at = Some(Instant::now());
        }
        while let Some(note) = link.next_note()? {
            self.on_note(note);
        }
        if self.connected_at.is_none() || self.finished {
            self.pending.clear();
            return Ok(());
        }
        self.notice_exits(link, procs)?;
        if self.finished {
            self.pending.clear();
            return Ok(());
        }
        let mut firings = std::mem::take(&mut self.pending);
        firings.extend(
            self.plan
                .due(self.elapsed_ms() as u64, self.moves, &self.alive),
        );
        for f in firings {
            self.fire(f, link, procs)?;
        }
        self.run_later(link, procs)
    }

    /// Why a fault of `kind` on `slot` cannot fire now: the process it would hit is still in
    /// its last fault (a restart or resume pending), so firing would pile a second fault on it.
    fn not_over(&self, kind: FaultKind, slot: usize) -> Option<&'static str> {
        let pending =
            |want: fn(&Later, usize) -> bool| self.later.iter().any(|(_, l)| want(l, slot));
        match kind {
            FaultKind::CrashStop | FaultKind::CrashRestart | FaultKind::Pause => {
                if pending(|l, s| matches!(l, Later::Restart { slot, .. } if *slot == s)) {
                    Some("its restart is pending")
                } else if pending(|l, s| matches!(l, Later::Resume { slot, .. } if *slot == s)) {
                    Some("it is paused")
                } else {
                    None
                }
            }
            FaultKind::CrashWorldServer if self.world_down => Some("the world-server is down"),
            FaultKind::CrashScheduler
                if pending(|l, _| matches!(l, Later::RestartScheduler { .. })) =>
            {
                Some("the scheduler's restart is pending")
            }
            _ => None,
        }
    }

    /// The firing, unless its target's last fault is not over: then it is recorded as skipped.
    fn unless_not_over(&mut self, f: Firing) -> Option<Firing> {
        let Some(why) = self.not_over(f.spec.kind, f.slot as usize) else {
            return Some(f);
        };
        warn!(
            kind = f.spec.kind.name(),
            robot = f.slot,
            why,
            "fault skipped"
        );
        self.record(
            f.spec.kind.name(),
            Some(f.slot),
            f.trigger,
            format!("skipped: the last fault on it is not over ({why})"),
        );
        None
    }

    fn restarting(&self, slot: usize) -> bool {
        self.later
            .iter()
            .any(|(_, l)| matches!(l, Later::Restart { slot: s, .. } if *s == slot))
    }

    /// An agent that exits by itself is crash-stopped (the run ends stuck instead of waiting
    /// for it); a scheduler that dies on its own is restarted at once.
    fn notice_exits(
        &mut self,
        link: &mut dyn InjectorLink,
        procs: &mut dyn Processes,
    ) -> anyhow::Result<()> {
        if !procs.some_process_ended() {
            return Ok(());
        }
        for slot in 0..self.alive.len() {
            if !self.alive[slot] || self.restarting(slot) {
                continue;
            }
            if let Some(status) = procs.agent_exited(slot) {
                if status.clean {
                    // It saw the final snapshot before we did: the run is over, not faulty.
                    self.finished = true;
                    return Ok(());
                }
                warn!(slot, %status, "an agent exited by itself; treating it as crash-stopped");
                self.alive[slot] = false;
                self.send(
                    link,
                    ControlMsg {
                        kind: messages::CONTROL_CRASHED,
                        slot: slot as u32,
                        ..Default::default()
                    },
                )?;
                let effect = format!(
                    "pid {} ended ({status}); the robot stays as an obstacle",
                    procs.agent_pid(slot)
                );
                self.record(
                    "unexpected-exit",
                    Some(slot as u32),
                    "the agent process exited by itself".into(),
                    effect,
                );
            }
        }
        let scheduler_restart_pending = self
            .later
            .iter()
            .any(|(_, l)| matches!(l, Later::RestartScheduler { .. }));
        if !scheduler_restart_pending {
            if let Some(status) = procs.scheduler_exited() {
                if status.clean {
                    self.finished = true;
                    return Ok(());
                }
                warn!(%status, "the scheduler exited by itself; restarting it");
                link.remove_dead()?;
                self.scheduler_restarts += 1;
                let pid = procs.restart_scheduler(self.scheduler_restarts, self.counter)?;
                self.record(
                    "unexpected-exit",
                    None,
                    "the scheduler process exited by itself".into(),
                    format!("it ended ({status}); restarted as pid {pid}"),
                );
            }
        }
        Ok(())
    }

    fn control(
        &mut self,
        link: &mut dyn InjectorLink,
        kind: u8,
        c: ControlMsg,
    ) -> anyhow::Result<()> {
        self.send(link, ControlMsg { kind, ..c })
    }

    /// Executes one fault now.
    fn fire(
        &mut self,
        f: Firing,
        link: &mut dyn InjectorLink,
        procs: &mut dyn Processes,
    ) -> anyhow::Result<()> {
        let slot = f.slot as usize;
        let record = self.records.len();
        let after = Instant::now() + Duration::from_millis(f.spec.delay_ms);
        let on = ControlMsg {
            slot: f.slot,
            ..Default::default()
        };
        let mut robot = Some(f.slot);
        let Some(f) = self.unless_not_over(f) else {
            return Ok(());
        };
        let effect = match f.spec.kind {
            FaultKind::CrashWorldServer => {
                let pid = procs.kill_world();
                self.world_down = true;
                self.later.push((after, Later::RestartWorld { record }));
                robot = None;
                format!(
                    "SIGKILL to the world-server (pid {pid}); restart from its journal after {} ms",
                    f.spec.delay_ms
                )
            }
            FaultKind::CrashScheduler => {
                let pid = procs.kill_scheduler();
                self.later.push((after, Later::RestartScheduler { record }));
                robot = None;
                format!(
                    "SIGKILL to the scheduler (pid {pid}); restart after {} ms",
                    f.spec.delay_ms
                )
            }
            FaultKind::CrashStop => {
                let pid = procs.kill_agent(slot);
                self.alive[slot] = false;
                self.control(link, messages::CONTROL_CRASHED, on)?;
                format!("SIGKILL to pid {pid}; the robot stays on its vertex as an obstacle")
            }
            FaultKind::CrashRestart => {
                let pid = procs.kill_agent(slot);
                self.later.push((after, Later::Restart { slot, record }));
                format!("SIGKILL to pid {pid}; restart after {} ms", f.spec.delay_ms)
            }
            FaultKind::Pause => {
                procs.pause_agent(slot);
                self.later.push((after, Later::Resume { slot, record }));
                format!(
                    "SIGSTOP to pid {} for {} ms",
                    procs.agent_pid(slot),
                    f.spec.delay_ms
                )
            }
            FaultKind::Teleport => {
                let to = f.spec.to.unwrap_or_default();
                let c = ControlMsg {
                    x: to.x,
                    y: to.y,
                    ..on
                };
                self.control(link, messages::CONTROL_TELEPORT, c)?;
                format!("robot moved to {to} without a step")
            }
            FaultKind::Swap => {
                let Some(other) = f.other else {
                    return Ok(());
                };
                self.control(link, messages::CONTROL_SWAP, ControlMsg { other, ..on })?;
                format!("positions of robots {} and {other} swapped", f.slot)
            }
            FaultKind::DropMove => {
                self.control(link, messages::CONTROL_DROP_NEXT, on)?;
                "its next computed move is lost (a null move)".to_string()
            }
            FaultKind::DuplicateMove => {
                self.control(link, messages::CONTROL_DUPLICATE_NEXT, on)?;
                "its next move is delivered twice".to_string()
            }
            FaultKind::NetDelay | FaultKind::NetLoss | FaultKind::Partition => {
                robot = None;
                let Some(net) = f.spec.net else {
                    return Ok(());
                };
                procs.network_fault(f.spec.host, net, f.spec.delay_ms)?
            }
        };
        info!(kind = f.spec.kind.name(), robot = f.slot, %effect, "fault injected");
        let k = self.record(f.spec.kind.name(), robot, f.trigger, effect);
        self.records[k].other = f.other;
        Ok(())
    }

    /// Carries out the restarts and resumes that are due.
    fn run_later(
        &mut self,
        link: &mut dyn InjectorLink,
        procs: &mut dyn Processes,
    ) -> anyhow::Result<()> {
        let now = Instant::now();
        let (due, rest): (Vec<_>, Vec<_>) = std::mem::take(&mut self.later)
            .into_iter()
            .partition(|(t, _)| *t <= now);
        self.later = rest;
        for (_, l) in due {
            let (record, what) = match l {
                Later::Restart { slot, record } => {
                    // The killed agent's node still holds its ports: free them first.
                    let cleaned = link.remove_dead()?;
                    debug!(cleaned, "removed dead nodes before a restart");
                    // Tell the world and the scheduler to expect the slot's next incarnation
                    // (its key), then start it.
                    let restarted = ControlMsg {
                        kind: messages::CONTROL_RESTARTED,
                        slot: slot as u32,
                        other: procs.incarnation(slot) + 1,
                        ..Default::default()
                    };
                    self.send(link, restarted)?;
                    (
                        record,
                        format!("restarted as pid {}", procs.restart_agent(slot)?),
                    )
                }
                Later::RestartWorld { record } => {
                    link.remove_dead()?;
                    self.world_incarnation += 1;
                    link.announce_world_incarnation(self.world_incarnation)?;
                    let pid = procs.restart_world(self.counter, self.world_incarnation)?;
                    self.world_down = false;
                    (record, format!("restarted as pid {pid}"))
                }
                Later::RestartScheduler { record } => {
                    link.remove_dead()?;
                    self.scheduler_restarts += 1;
                    let pid = procs.restart_scheduler(self.scheduler_restarts, self.counter)?;
                    (record, format!("restarted as pid {pid}"))
                }
                Later::Resume { slot, record } => {
                    procs.resume_agent(slot);
                    (record, "resumed".to_string())
                }
            };
            let at = self.elapsed_ms();
            self.records[record]
                .effect
                .push_str(&format!("; {what} at {at:.0} ms"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use messages::memory::MemoryHub;
    use scenario::faults::{parse_cli, validate};

    /// Processes that only remember what was done to them.
    #[derive(Default)]
    struct Fake {
        log: Vec<String>,
        exited: Vec<usize>,
        /// The agents that exited with status 0 (after the final snapshot).
        finished: Vec<usize>,
    }

    impl Processes for Fake {
        fn agent_pid(&self, slot: usize) -> u32 {
            100 + slot as u32
        }
        fn incarnation(&self, _slot: usize) -> u32 {
            0
        }
        fn kill_agent(&mut self, slot: usize) -> u32 {
            self.log.push(format!("kill {slot}"));
            self.agent_pid(slot)
        }
        fn restart_agent(&mut self, slot: usize) -> anyhow::Result<u32> {
            self.log.push(format!("restart {slot}"));
            Ok(200 + slot as u32)
        }
        fn pause_agent(&mut self, slot: usize) {
            self.log.push(format!("pause {slot}"));
        }
        fn resume_agent(&mut self, slot: usize) {
            self.log.push(format!("resume {slot}"));
        }
        fn agent_exited(&mut self, slot: usize) -> Option<ProcessEnd> {
            let clean = self.finished.contains(&slot);
            (clean || self.exited.contains(&slot)).then(|| ProcessEnd {
                status: if clean {
                    "exit status: 0"
                } else {
                    "exit status: 3"
                }
                .into(),
                clean,
            })
        }
        fn kill_scheduler(&mut self) -> u32 {
            self.log.push("kill scheduler".into());
            7
        }
        fn restart_scheduler(&mut self, _: u64, _: u64) -> anyhow::Result<u32> {
            self.log.push("restart scheduler".into());
            Ok(8)
        }
        fn scheduler_exited(&mut self) -> Option<ProcessEnd> {
            None
        }
        fn kill_world(&mut self) -> u32 {
            self.log.push("kill world".into());
            5
        }
        fn restart_world(&mut self, _: u64, _: u32) -> anyhow::Result<u32> {
            self.log.push("restart world".into());
            Ok(6)
        }
    }

    fn plan(faults: &[&str], robots: usize) -> FaultPlan {
        let specs = faults
            .iter()
            .map(|f| validate(&parse_cli(f).unwrap(), robots).unwrap())
            .collect();
        FaultPlan::new(specs, 1)
    }

    fn note(kind: u8, slot: u32, dir: u8) -> WorldNote {
        WorldNote {
            kind,
            slot,
            dir,
            ..Default::default()
        }
    }

    #[test]
    fn faults_wait_for_the_agents_then_fire_on_their_trigger_and_restart_later() {
        let hub = MemoryHub::new(3);
        let mut link = hub.injector();
        let mut procs = Fake::default();
        let positions = vec![Point::new(0, 0); 3];
        let mut inj = Injector::new(
            plan(
                &[
                    "crash-restart:target=1:after_moves=2:delay_ms=0",
                    "drop-move:target=2:at_ms=0",
                ],
                3,
            ),
            positions,
            true,
            &Key([1; 32]),
        );
        inj.step(&mut link, &mut procs).unwrap();
        assert!(
            procs.log.is_empty(),
            "nothing fires before the agents are connected"
        );
        hub.0
            .borrow_mut()
            .notes_to_injector
            .push_back(note(messages::NOTE_ALL_CONNECTED, 0, 0));
        inj.step(&mut link, &mut procs).unwrap();
        // The drop fires at once (a control message), the crash waits for two moves.
        let c = hub.0.borrow_mut().controls_to_world.pop_front().unwrap();
        assert_eq!((c.kind, c.slot), (messages::CONTROL_DROP_NEXT, 2));
        for _ in 0..2 {
            hub.0.borrow_mut().notes_to_injector.push_back(note(
                messages::NOTE_APPLIED,
                0,
                Move::UP.code(),
            ));
        }
        inj.step(&mut link, &mut procs).unwrap();
        assert_eq!(
            inj.positions[0],
            Point::new(0, 2),
            "positions follow the notes"
        );
        std::thread::sleep(Duration::from_millis(2));
        inj.step(&mut link, &mut procs).unwrap();
        assert_eq!(procs.log, ["kill 1", "restart 1"]);
        let c = hub.0.borrow_mut().controls_to_world.pop_front().unwrap();
        assert_eq!(
            (c.kind, c.slot, c.other),
            (messages::CONTROL_RESTARTED, 1, 1)
        );
        // Every control message is signed, with increasing counters.
        let mut v = messages::auth::Verifier::new(Key([1; 32]).control(), 1);
        assert!(v.control(&c));
        assert!(
            inj.records[1].effect.contains("restarted as pid 201"),
            "{:?}",
            inj.records
        );
    }

    #[test]
    fn an_agent_that_exits_by_itself_is_reported_and_crash_stopped() {
        let hub = MemoryHub::new(2);
        let mut link = hub.injector();
        let mut procs = Fake {
            exited: vec![1],
            ..Default::default()
        };
        let mut inj = Injector::new(
            plan(&[], 2),
            vec![Point::new(0, 0); 2],
            false,
            &Key([1; 32]),
        );
        inj.step(&mut link, &mut procs).unwrap();
        inj.step(&mut link, &mut procs).unwrap();
        assert_eq!(inj.records.len(), 1, "reported once");
        assert_eq!(inj.records[0].kind, "unexpected-exit");
        let c = hub.0.borrow_mut().controls_to_world.pop_front().unwrap();
        assert_eq!((c.kind, c.slot), (messages::CONTROL_CRASHED, 1));
    }

    #[test]
    fn an_agent_that_exits_after_the_final_snapshot_ends_the_injection_not_the_robot() {
        let hub = MemoryHub::new(2);
        let mut link = hub.injector();
        let mut procs = Fake {
            finished: vec![0],
            ..Default::default()
        };
        let mut inj = Injector::new(
            plan(&["crash-stop:target=1:at_ms=0"], 2),
            vec![Point::new(0, 0); 2],
            false,
            &Key([1; 32]),
        );
        inj.step(&mut link, &mut procs).unwrap();
        inj.step(&mut link, &mut procs).unwrap();
        assert!(inj.records.is_empty(), "{:?}", inj.records);
        assert!(
            procs.log.is_empty(),
            "no fault fired after the end: {:?}",
            procs.log
        );
        assert!(hub.0.borrow().controls_to_world.is_empty());
    }

    #[test]
    fn a_fault_on_a_robot_whose_last_fault_is_not_over_is_skipped_and_reported() {
        let hub = MemoryHub::new(2);
        let mut link = hub.injector();
        let mut procs = Fake::default();
        let mut inj = Injector::new(
            plan(
                &[
                    "crash-restart:target=1:at_ms=0:delay_ms=60000",
                    "crash-restart:target=1:at_ms=0:delay_ms=0",
                    "pause:target=1:at_ms=0:delay_ms=0",
                    "crash-stop:target=1:at_ms=0",
                ],
                2,
            ),
            vec![Point::new(0, 0); 2],
            false,
            &Key([1; 32]),
        );
        inj.step(&mut link, &mut procs).unwrap();
        inj.step(&mut link, &mut procs).unwrap();
        assert_eq!(procs.log, ["kill 1"], "one fault hit the robot");
        assert_eq!(inj.records.len(), 4, "{:?}", inj.records);
        let skipped = inj
            .records
            .iter()
            .filter(|r| r.effect.starts_with("skipped") && r.effect.contains("restart is pending"))
            .count();
        assert_eq!(skipped, 3, "{:?}", inj.records);
    }
}
