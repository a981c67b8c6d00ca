//! The robot-agent process: one robot. It blocks until the scheduler activates it, Looks at the
//! latest snapshot, runs the pure algorithm and publishes one move. The only things it carries
//! across activations are its ports and a copy of the newest snapshot; the brain gets a Look.

use crate::activate;
use algorithm::{PatternPlan, Team, TwoTeams};
use grid::{Iso, Point};
use messages::uds::UdsAgent;
use messages::*;
use std::time::Duration;
use tracing::{debug, info};
use world_server::Occupied;

pub struct AgentSetup {
    pub run_id: String,
    pub slot: u32,
    pub robots: usize,
    pub team: Team,
    pub pattern: Vec<Point>,
    pub transport: Transport,
}

pub fn serve(setup: &AgentSetup) -> anyhow::Result<()> {
    let plan = PatternPlan::new(&setup.pattern)?;
    let robogram = TwoTeams::new(plan);
    let domain = Domain::for_run(&setup.run_id);
    // The node must outlive its ports: declared first, dropped last.
    let bus;
    let mut link: Box<dyn AgentLink> = match setup.transport {
        Transport::Iceoryx2 => {
            bus = Bus::new(&domain, Role::Agent(setup.slot), setup.robots)?;
            Box::new(bus.agent_ports(setup.slot)?)
        }
        Transport::Uds => Box::new(UdsAgent::connect(domain.root(), setup.slot)?),
    };
    let link = &mut *link;
    let pid = std::process::id();
    let hello = MoveMsg {
        slot: setup.slot,
        pid,
        kind: MOVE_KIND_HELLO,
        ..Default::default()
    };
    link.send_move(hello)?;
    debug!(slot = setup.slot, "connected");
    // A hello sent before the world-server subscribed is lost: repeat it until activated.
    let mut activated_once = false;
    let mut cells: Vec<Cell> = Vec::new();
    let mut header = SnapshotHeader::default();
    let mut have_snapshot = false;
    loop {
        // A lost or coalesced notification costs at most one timeout: the activation itself
        // waits in its subscriber.
        link.wait(Duration::from_millis(100))?;
        let received_ns = monotonic_ns();
        if let Some(h) = link.latest_snapshot(&mut cells)? {
            header = h;
            have_snapshot = true;
        }
        if have_snapshot && header.finished == 1 {
            info!(slot = setup.slot, "run over; exiting");
            return Ok(());
        }
        let activation = link.latest_activation()?;
        if activation.is_some() {
            activated_once = true;
        } else if !activated_once {
            link.send_move(hello)?;
        }
        let (Some(act), true) = (activation, have_snapshot) else {
            if activation.is_some() {
                debug!(
                    slot = setup.slot,
                    "activated before the first snapshot arrived"
                );
            }
            continue;
        };
        // Look: the newest snapshot (re-read so that the Look is as fresh as possible).
        if let Some(h) = link.latest_snapshot(&mut cells)? {
            header = h;
        }
        let occ = header.occupied as usize;
        let me = cells
            .get(occ + setup.slot as usize)
            .map(|c| Point::new(c.x, c.y));
        let Some(me) = me else {
            debug!(
                slot = setup.slot,
                cells = cells.len(),
                occ,
                "snapshot lacks this robot's slot"
            );
            continue;
        };
        let view: Vec<Occupied> = cells[..occ.min(cells.len())]
            .iter()
            .map(|c| Occupied {
                at: Point::new(c.x, c.y),
                count: c.count,
            })
            .collect();
        let frame = Iso::from_index(act.frame).unwrap_or(Iso::IDENTITY);
        let compute_start_ns = monotonic_ns();
        let Some(a) = activate(&robogram, &view, me, frame, setup.team) else {
            continue;
        };
        let compute_end_ns = monotonic_ns();
        debug!(slot = setup.slot, seq = act.seq, version = header.version, mv = %a.world_move, stage = ?a.decision.stage, "computed");
        link.send_move(MoveMsg {
            slot: setup.slot,
            pid,
            kind: MOVE_KIND_MOVE,
            dir: a.world_move.code(),
            frame: act.frame,
            stage: a.decision.stage.code(),
            _pad: [0; 4],
            seq: act.seq,
            seen_version: header.version,
            activation_decided_ns: act.decided_ns,
            look_delay_us: act.look_delay_us as u64,
            activation_sent_ns: act.sent_ns,
            activation_received_ns: received_ns,
            snapshot_published_ns: header.published_ns,
            compute_start_ns,
            compute_end_ns,
            sent_ns: monotonic_ns(),
        })?;
    }
}
