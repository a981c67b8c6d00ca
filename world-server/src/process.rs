//! The world-server process loop: open the run's link, start (or recover) the world, then wait,
//! drain every message through the state's handlers, and stop at the verdict. The only source
//! of truth for positions in a multi-process run; no policy or algorithm decision lives here.

use crate::setup::{WorldSetup, WorldSummary};
use crate::state::WorldServer;
use messages::uds::UdsWorld;
use messages::*;
use std::time::Duration;

/// How long one wait for messages lasts before the verdict is looked at again.
pub const WAIT: Duration = Duration::from_millis(20);

/// Runs the world-server until the run is over; returns its summary. The run key comes from
/// the environment (`auth::RUN_KEY_ENV`), never from the command line.
pub fn serve(setup: WorldSetup) -> anyhow::Result<WorldSummary> {
    let key = messages::auth::Key::from_env(messages::auth::RUN_KEY_ENV).ok_or_else(|| {
        anyhow::anyhow!(
            "no run key in {}: the world-server is started by `launch run`",
            messages::auth::RUN_KEY_ENV
        )
    })?;
    let n = setup.positions.len();
    let domain = Domain::for_run(&setup.run_id);
    // The node must outlive its ports: it is declared first so that it is dropped last.
    let bus;
    let mut link: Box<dyn WorldLink> = match setup.transport {
        Transport::Iceoryx2 => {
            bus = Bus::new(&domain, Role::World, n)?;
            Box::new(bus.world_ports(setup.incarnation)?)
        }
        Transport::Uds => Box::new(UdsWorld::bind(domain.root())?),
    };
    run(setup, key, &mut *link)
}

/// The loop over any link.
pub fn run(
    setup: WorldSetup,
    key: messages::auth::Key,
    link: &mut dyn WorldLink,
) -> anyhow::Result<WorldSummary> {
    let mut world = WorldServer::start(setup, key, link)?;
    let (outcome, reason) = loop {
        link.wait(WAIT)?;
        world.drain(link)?;
        if let Some(end) = world.verdict(monotonic_ns()) {
            break end;
        }
    };
    world.finish(link, outcome, reason)
}
