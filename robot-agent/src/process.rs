//! The robot-agent process loop: open the run's link, greet the world-server, then wait for a
//! wake-up and hand it to the agent's handler until the run is over.

use crate::agent::{Agent, AgentSetup, Wake};
use algorithm::Input;
use algorithm::Robogram;
use messages::auth::{binding_tag, Key, AGENT_KEY_ENV};
use messages::lifecycle::PendingAdoption;
use messages::*;
use std::sync::Arc;
use std::time::Duration;

/// How long one wait lasts. Over iceoryx2 no wake-up is lost (a doorbell counts its rings) and
/// the scheduler rings every agent at the end, so an idle agent only wakes this often to repeat
/// its hello; at 100 ms, 4096 idle agents woke 41,000 times a second. Over Unix sockets a
/// frame wakes the agent whatever the timeout.
pub const WAIT: Duration = Duration::from_millis(500);

/// The agent's key comes from the environment (`auth::AGENT_KEY_ENV`), never from the command
/// line; every message it sends proves its slot with it.
pub fn serve(setup: &AgentSetup, slot: u32, input: Input) -> anyhow::Result<()> {
    let key = Key::from_env(AGENT_KEY_ENV).ok_or_else(|| {
        anyhow::anyhow!("no agent key in {AGENT_KEY_ENV}: agents are started by `launch run`")
    })?;
    serve_with_key(setup, setup.robogram()?, slot, input, key, None)
}

/// `serve` with the agent's key given (the hatchery's children get it from their order, and
/// their tie to the launcher is made once the hatchery hands them over: `adoption`).
pub fn serve_with_key(
    setup: &AgentSetup,
    robogram: Arc<dyn Robogram>,
    slot: u32,
    input: Input,
    key: Key,
    mut adoption: Option<PendingAdoption>,
) -> anyhow::Result<()> {
    let mut domain = Domain::for_run(&setup.run_id);
    domain.router = setup.zenoh_router.clone();
    domain.bus_key = setup.bus_key.as_deref().and_then(Key::from_hex);
    let mut endpoint =
        messages::endpoint::open_agent(setup.transport, &domain, setup.robots, slot, &key)?;
    let link = endpoint.link();
    let proof = binding_tag(&key, slot, link.binding());
    let mut agent = Agent::new(setup, robogram, slot, input, proof);
    agent.greet(link)?;
    if let Some(a) = adoption.as_mut() {
        a.set_up();
    }
    loop {
        let acknowledged = link.hello_acknowledged();
        link.wait(agent.next_wait(WAIT, acknowledged))?;
        if let Some(a) = adoption.as_mut() {
            a.check()?;
        }
        if agent.on_wake(link)? == Wake::Finished {
            break;
        }
    }
    endpoint.end_of_run();
    Ok(())
}
