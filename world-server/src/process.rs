//! The world-server process loop: open the run's link, start (or recover) the world, then wait,
//! drain every message through the state's handlers, and stop at the verdict. The only source
//! of truth for positions in a multi-process run; no policy or algorithm decision lives here.

use crate::setup::{WorldSetup, WorldSummary};
use crate::state::WorldServer;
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
    let mut domain = Domain::for_run(&setup.run_id);
    domain.bus_key = Some(key.bus());
    let mut endpoint =
        messages::endpoint::open_world(setup.transport, &domain, n, setup.incarnation)?;
    let summary = run(setup, key, endpoint.link());
    if summary.is_ok() {
        endpoint.end_of_run();
    }
    summary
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
