//! One robot's state between activations (its ports' view: the newest snapshot, whether it has
//! been activated yet) and its one handler, a wake-up: take the newest snapshot and activation,
//! Look-Compute with the algorithm API's `activate`, send the move. Keeps no algorithm state.

use algorithm::{activate, Input, ModelOptions, Occupied, Robogram};
use algorithms::Selection;
use grid::{Iso, Point};
use messages::*;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use tracing::{debug, info};

/// What every agent of a run is started with (one JSON file the launcher writes); each agent's
/// slot and private input come on its command line.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AgentSetup {
    pub run_id: String,
    pub robots: usize,
    pub algorithm: Selection,
    #[serde(default)]
    pub transport: Transport,
    /// zenoh: the router to connect to, when not the one in the run's folder (agents on a
    /// worker host connect to their worker's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zenoh_router: Option<String>,
    /// zenoh: the run's message key (hex, `auth::Key::bus`), which tags every zenoh message
    /// of the run. Only in the setup file, which only the run's user can read.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bus_key: Option<String>,
    /// The Byzantine robots: an agent of one of these slots moves as the adversary's strategy
    /// says (`model::byzantine_move`, from the run's seed), not as the algorithm does.
    #[serde(default)]
    pub byzantine: Vec<u32>,
    #[serde(default)]
    pub byzantine_strategy: model::ByzantineStrategy,
    #[serde(default)]
    pub seed: u64,
}

impl AgentSetup {
    /// The run's algorithm, configured: the same for every agent, so the hatchery makes it once
    /// and its children inherit it (0.13 ms of CPU per agent otherwise, 0.5 s at N = 4096).
    pub fn robogram(&self) -> anyhow::Result<Arc<dyn Robogram>> {
        let (_, configured) = self
            .algorithm
            .configure()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(configured.robogram)
    }
}

/// The first repeat of a hello (one sent before the world-server subscribed is lost) ...
pub const HELLO_REPEAT_FIRST_NS: u64 = 100_000_000;
/// ... and the longest gap between repeats: the gap doubles up to it, so that thousands of
/// agents waiting for their first activation do not flood the world-server with hellos (at
/// N = 4096 a repeat every 100 ms was 41,000 hellos a second, both cores' worth).
pub const HELLO_REPEAT_MAX_NS: u64 = 1_000_000_000;

/// What a wake-up led to.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Wake {
    Idle,
    /// A move was computed and sent.
    Moved,
    /// An activation came again (the scheduler had no word of our answer yet): the answer
    /// already computed for that cycle was sent again, not a second Look.
    Repeated,
    /// The final snapshot arrived: the run is over.
    Finished,
}

/// The label a Byzantine robot's moves carry (no label of the algorithm's).
pub const BYZANTINE_LABEL: u8 = u8::MAX - 1;

pub struct Agent {
    slot: u32,
    input: Input,
    /// This robot is Byzantine: its strategy and the run's seed.
    byzantine: Option<(model::ByzantineStrategy, u64)>,
    pid: u32,
    robogram: Arc<dyn Robogram>,
    model: ModelOptions,
    cells: Vec<Cell>,
    header: SnapshotHeader,
    have_snapshot: bool,
    activated_once: bool,
    /// When the hello is repeated next (while never activated), and the gap after that.
    next_hello_ns: u64,
    hello_gap_ns: u64,
    /// The proof of this agent's slot carried by every message (`auth::binding_tag`).
    proof: [u8; 16],
    /// The answer sent for the latest cycle: a re-sent activation of that cycle gets it again.
    /// The world takes one answer per cycle, so a second Look could only be refused (at
    /// N = 4096, 37 % of the agents' Looks were such repeats); nothing of it reaches Compute.
    answered: Option<MoveMsg>,
}

impl Agent {
    /// `robogram`: the run's algorithm (`AgentSetup::robogram`); `proof`: `auth::binding_tag`
    /// of the agent's key for its slot and its link's binding.
    pub fn new(
        setup: &AgentSetup,
        robogram: Arc<dyn Robogram>,
        slot: u32,
        input: Input,
        proof: [u8; 16],
    ) -> Agent {
        Agent {
            slot,
            input,
            byzantine: setup
                .byzantine
                .contains(&slot)
                .then_some((setup.byzantine_strategy, setup.seed)),
            pid: std::process::id(),
            robogram,
            model: setup.algorithm.model,
            cells: Vec::new(),
            header: SnapshotHeader::default(),
            have_snapshot: false,
            activated_once: false,
            next_hello_ns: 0,
            hello_gap_ns: HELLO_REPEAT_FIRST_NS,
            proof,
            answered: None,
        }
    }

    fn hello(&self) -> MoveMsg {
        MoveMsg {
            slot: self.slot,
            pid: self.pid,
            kind: MOVE_KIND_HELLO,
            light: NO_LIGHT,
            tag: self.proof,
            ..Default::default()
        }
    }

    /// Introduces the agent to the world-server.
    pub fn greet(&mut self, link: &mut dyn AgentLink) -> anyhow::Result<()> {
        link.send_move(self.hello())?;
        self.next_hello_ns = monotonic_ns() + self.hello_gap_ns;
        debug!(slot = self.slot, "connected");
        Ok(())
    }

    /// A hello sent before the world-server subscribed is lost: repeat it until activated,
    /// less and less often.
    fn repeat_hello(&mut self, link: &mut dyn AgentLink, now_ns: u64) -> anyhow::Result<()> {
        if !self.activated_once && now_ns >= self.next_hello_ns && !link.hello_acknowledged() {
            link.send_move(self.hello())?;
            self.hello_gap_ns = (2 * self.hello_gap_ns).min(HELLO_REPEAT_MAX_NS);
            self.next_hello_ns = now_ns + self.hello_gap_ns;
        }
        Ok(())
    }

    /// How long the next wait may last: `longest`, or less while a hello is due (a hello lost
    /// before the world-server subscribed is repeated on time, not at the next idle wake-up).
    pub fn next_wait(
        &self,
        longest: std::time::Duration,
        hello_acknowledged: bool,
    ) -> std::time::Duration {
        if self.activated_once || hello_acknowledged {
            return longest;
        }
        let due = self.next_hello_ns.saturating_sub(monotonic_ns());
        longest.min(std::time::Duration::from_nanos(due.max(1_000_000)))
    }

    /// One wake-up: the newest snapshot and activation, and a move if activated.
    pub fn on_wake(&mut self, link: &mut dyn AgentLink) -> anyhow::Result<Wake> {
        let received_ns = monotonic_ns();
        let mut activation = link.latest_activation()?;
        if activation.is_none() {
            // Idle: only whether the run is over matters, and over iceoryx2 that is one word
            // of the snapshot's head (thousands of idle agents copying a snapshot of thousands
            // of cells at every wake-up cost more than their start-up).
            if let Some(h) = link.snapshot_header()? {
                if h.finished == 1 {
                    info!(slot = self.slot, "run over; exiting");
                    return Ok(Wake::Finished);
                }
                // Every hello arrived (this world-server's word): no need to repeat ours.
                if h.connected != 1 {
                    self.repeat_hello(link, received_ns)?;
                }
                return Ok(Wake::Idle);
            }
        }
        // Over iceoryx2 the run's end is one word away: thousands of agents activated when the
        // run ended need not copy the final snapshot to see it.
        if link.snapshot_header()?.is_some_and(|h| h.finished == 1) {
            info!(slot = self.slot, "run over; exiting");
            return Ok(Wake::Finished);
        }
        if let Some(h) = link.latest_snapshot(&mut self.cells)? {
            self.header = h;
            self.have_snapshot = true;
        }
        if self.have_snapshot && self.header.finished == 1 {
            info!(slot = self.slot, "run over; exiting");
            return Ok(Wake::Finished);
        }
        if activation.is_none() {
            // Over a socket, taking the snapshot also takes in the frames behind it, an
            // activation among them.
            activation = link.latest_activation()?;
        }
        if activation.is_some() {
            self.activated_once = true;
        } else {
            self.repeat_hello(link, received_ns)?;
        }
        let (Some(act), true) = (activation, self.have_snapshot) else {
            if activation.is_some() {
                debug!(
                    slot = self.slot,
                    "activated before the first snapshot arrived"
                );
            }
            return Ok(Wake::Idle);
        };
        if let Some(again) = self.answered.filter(|m| m.seq == act.seq) {
            link.send_move(again)?;
            return Ok(Wake::Repeated);
        }
        // Look: the newest snapshot (re-read so that the Look is as fresh as possible).
        if let Some(h) = link.latest_snapshot(&mut self.cells)? {
            self.header = h;
        }
        let occ = (self.header.occupied as usize).min(self.cells.len());
        let Some(me) = self.cells.get(occ + self.slot as usize).copied() else {
            debug!(
                slot = self.slot,
                cells = self.cells.len(),
                occ,
                "snapshot lacks this robot's slot"
            );
            return Ok(Wake::Idle);
        };
        let view: Vec<Occupied> = self.cells[..occ]
            .iter()
            .map(|c| Occupied {
                at: Point::new(c.x, c.y),
                count: c.count,
                lights: c.lights,
            })
            .collect();
        let frame = Iso::from_index(act.frame).unwrap_or(Iso::IDENTITY);
        let compute_start_ns = monotonic_ns();
        let my_light = me.lights.min(u8::MAX as u32) as u8;
        let (world_move, label, light) = match self.byzantine {
            Some((strategy, seed)) => {
                // The snapshot's cells after the occupied ones: each slot's node.
                let positions: Vec<Point> = self.cells[occ..]
                    .iter()
                    .map(|c| Point::new(c.x, c.y))
                    .collect();
                let mv = model::byzantine_move(
                    strategy,
                    self.model.space,
                    seed,
                    self.slot,
                    act.seq,
                    &positions,
                );
                (mv, BYZANTINE_LABEL, NO_LIGHT)
            }
            None => {
                let Some(a) = activate(
                    &*self.robogram,
                    &view,
                    Point::new(me.x, me.y),
                    my_light,
                    frame,
                    &self.model,
                    self.input,
                ) else {
                    return Ok(Wake::Idle);
                };
                (
                    a.world_move,
                    a.decision.label.0,
                    a.decision.light.unwrap_or(NO_LIGHT),
                )
            }
        };
        let compute_end_ns = monotonic_ns();
        debug!(slot = self.slot, seq = act.seq, version = self.header.version, mv = %world_move, label, "computed");
        let answer = MoveMsg {
            slot: self.slot,
            pid: self.pid,
            kind: MOVE_KIND_MOVE,
            dir: world_move.code(),
            frame: act.frame,
            label,
            light,
            _pad: [0; 3],
            seq: act.seq,
            seen_version: self.header.version,
            activation_decided_ns: act.decided_ns,
            look_delay_us: act.look_delay_us as u64,
            activation_sent_ns: act.sent_ns,
            activation_received_ns: received_ns,
            snapshot_published_ns: self.header.published_ns,
            compute_start_ns,
            compute_end_ns,
            sent_ns: monotonic_ns(),
            tag: self.proof,
        };
        link.send_move(answer)?;
        self.answered = Some(answer);
        Ok(Wake::Moved)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use algorithm::params::{points_value, Table};
    use messages::memory::MemoryHub;

    fn setup() -> AgentSetup {
        let mut params = Table::new();
        params.insert(
            "pattern".into(),
            points_value(&[Point::new(0, 0), Point::new(2, 0)]),
        );
        AgentSetup {
            run_id: "t".into(),
            robots: 2,
            algorithm: Selection::new("two-teams", &params, ModelOptions::default()),
            transport: Transport::Iceoryx2,
            zenoh_router: None,
            bus_key: None,
            byzantine: Vec::new(),
            byzantine_strategy: model::ByzantineStrategy::default(),
            seed: 0,
        }
    }

    #[test]
    fn an_agent_hellos_until_activated_then_answers_with_its_cycle_and_exits_at_the_end() {
        let hub = MemoryHub::new(1);
        let mut link = hub.agent(0, 5);
        let setup = setup();
        let mut a = Agent::new(&setup, setup.robogram().unwrap(), 0, Input(0), [1; 16]);
        a.greet(&mut link).unwrap();
        let hellos = |hub: &MemoryHub| {
            hub.0
                .borrow()
                .moves
                .iter()
                .filter(|m| m.0.kind == MOVE_KIND_HELLO)
                .count()
        };
        assert_eq!(a.on_wake(&mut link).unwrap(), Wake::Idle);
        assert_eq!(hellos(&hub), 1, "not repeated at once");
        std::thread::sleep(std::time::Duration::from_nanos(HELLO_REPEAT_FIRST_NS));
        assert_eq!(a.on_wake(&mut link).unwrap(), Wake::Idle);
        assert_eq!(hellos(&hub), 2, "a hello is repeated while not activated");
        assert_eq!(a.on_wake(&mut link).unwrap(), Wake::Idle);
        assert_eq!(hellos(&hub), 2, "then less often");
        // A snapshot of one robot at (3, 4), then an activation.
        let mut world = hub.world();
        let cells = [
            Cell {
                x: 3,
                y: 4,
                count: 1,
                lights: 0,
            },
            Cell {
                x: 3,
                y: 4,
                count: 0,
                lights: 0,
            },
        ];
        let header = SnapshotHeader {
            version: 7,
            occupied: 1,
            robots: 1,
            ..Default::default()
        };
        world.publish_snapshot(header, &cells).unwrap();
        let mut sched = hub.scheduler();
        sched
            .activate(
                0,
                Activation {
                    seq: 9,
                    frame: 2,
                    ..Default::default()
                },
            )
            .unwrap();
        assert_eq!(a.on_wake(&mut link).unwrap(), Wake::Moved);
        let (m, port) = *hub.0.borrow().moves.back().unwrap();
        assert_eq!(
            (m.kind, m.seq, m.seen_version, m.frame, port),
            (MOVE_KIND_MOVE, 9, 7, 2, 5)
        );
        assert_eq!(m.tag, [1; 16], "every message carries the proof");
        // The same cycle activated again (our answer's note was not seen yet): the same answer
        // again, without a second Look; a new cycle gets a Look of its own.
        let again = Activation {
            seq: 9,
            frame: 5,
            ..Default::default()
        };
        sched.activate(0, again).unwrap();
        assert_eq!(a.on_wake(&mut link).unwrap(), Wake::Repeated);
        let (m2, _) = *hub.0.borrow().moves.back().unwrap();
        let stamps = |m: &MoveMsg| (m.seq, m.frame, m.dir, m.compute_start_ns, m.sent_ns);
        assert_eq!(stamps(&m2), stamps(&m), "the first answer, sent again");
        let next = Activation { seq: 10, ..again };
        sched.activate(0, next).unwrap();
        assert_eq!(a.on_wake(&mut link).unwrap(), Wake::Moved);
        let (m3, _) = *hub.0.borrow().moves.back().unwrap();
        assert_eq!((m3.seq, m3.frame), (10, 5));
        world
            .publish_snapshot(
                SnapshotHeader {
                    finished: 1,
                    ..header
                },
                &cells,
            )
            .unwrap();
        assert_eq!(a.on_wake(&mut link).unwrap(), Wake::Finished);
    }
}
