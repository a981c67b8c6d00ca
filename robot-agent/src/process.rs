//! The robot-agent process loop: open the run's link, greet the world-server, then wait for a
//! wake-up and hand it to the agent's handler until the run is over.

use crate::agent::{Agent, AgentSetup, Wake};
use algorithm::Input;
use messages::uds::UdsAgent;
use messages::*;
use std::time::Duration;

/// How long one wait lasts: a lost or coalesced notification costs at most this, since the
/// activation itself waits in its subscriber.
pub const WAIT: Duration = Duration::from_millis(100);

pub fn serve(setup: &AgentSetup, slot: u32, input: Input) -> anyhow::Result<()> {
    let mut agent = Agent::new(setup, slot, input)?;
    let domain = Domain::for_run(&setup.run_id);
    // The node must outlive its ports: declared first, dropped last.
    let bus;
    let mut link: Box<dyn AgentLink> = match setup.transport {
        Transport::Iceoryx2 => {
            bus = Bus::new(&domain, Role::Agent(slot), setup.robots)?;
            Box::new(bus.agent_ports(slot)?)
        }
        Transport::Uds => Box::new(UdsAgent::connect(domain.root(), slot)?),
    };
    let link = &mut *link;
    agent.greet(link)?;
    loop {
        link.wait(WAIT)?;
        if agent.on_wake(link)? == Wake::Finished {
            return Ok(());
        }
    }
}
