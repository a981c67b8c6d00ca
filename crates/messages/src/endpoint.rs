//! Opening a role's link over the run's transport: the one place where a transport is chosen,
//! one match arm per transport and role. Owns the pairing of a link with the node it needs;
//! it holds no message logic (that is each transport's module) and no process loop.

use crate::auth::{binding_tag, Key};
use crate::link::BusError;
use crate::link::{AgentLink, InjectorLink, SchedulerLink, Transport, WorldLink};
use crate::transport::{Bus, Domain, IceoryxInjector, Role, Services};
use crate::uds::{UdsAgent, UdsInjector, UdsScheduler, UdsWorld};
use crate::zenoh_bus::{ZenohAgent, ZenohInjector, ZenohRouter, ZenohScheduler, ZenohWorld};

/// A role's link and, where the transport has one, the node its ports belong to.
pub struct Endpoint<L: ?Sized> {
    // Declared first, so dropped first: ports must not outlive their node.
    link: Box<L>,
    _node: Option<Bus>,
}

impl<L: ?Sized> Endpoint<L> {
    pub fn link(&mut self) -> &mut L {
        &mut self.link
    }

    /// At the end of the run, leaves the node and its ports to the process's exit instead of
    /// taking them apart (unmapping, unlinking, releasing every port's slot): the launcher
    /// removes the run's whole domain afterwards. At N = 4096 the agents' own clean-up was
    /// most of the two seconds they took to leave. Other transports close as usual (a zenoh
    /// session flushes what it still holds).
    pub fn end_of_run(self) {
        if self._node.is_some() {
            std::mem::forget(self);
        }
    }
}

/// The world-server's link (`incarnation` counts its restarts within the run).
pub fn open_world(
    transport: Transport,
    domain: &Domain,
    robots: usize,
    incarnation: u32,
) -> Result<Endpoint<dyn WorldLink>, BusError> {
    Ok(match transport {
        Transport::Iceoryx2 => {
            let node = Bus::new(domain, Role::World, robots)?;
            Endpoint {
                link: Box::new(node.world_ports(incarnation)?),
                _node: Some(node),
            }
        }
        Transport::Uds => Endpoint {
            link: Box::new(UdsWorld::bind(domain.root())?),
            _node: None,
        },
        Transport::Zenoh => Endpoint {
            link: Box::new(ZenohWorld::open(domain)?),
            _node: None,
        },
    })
}

/// The scheduler's link; `run_key` signs its landing orders.
pub fn open_scheduler(
    transport: Transport,
    domain: &Domain,
    robots: usize,
    run_key: &Key,
) -> Result<Endpoint<dyn SchedulerLink>, BusError> {
    Ok(match transport {
        Transport::Iceoryx2 => {
            let node = Bus::new(domain, Role::Scheduler, robots)?;
            Endpoint {
                link: Box::new(node.scheduler_ports()?),
                _node: Some(node),
            }
        }
        Transport::Uds => Endpoint {
            link: Box::new(UdsScheduler::connect(domain.root(), run_key.clone())?),
            _node: None,
        },
        Transport::Zenoh => Endpoint {
            link: Box::new(ZenohScheduler::open(domain)?),
            _node: None,
        },
    })
}

/// Robot `slot`'s link; `agent_key` proves the slot to the world.
pub fn open_agent(
    transport: Transport,
    domain: &Domain,
    robots: usize,
    slot: u32,
    agent_key: &Key,
) -> Result<Endpoint<dyn AgentLink>, BusError> {
    Ok(match transport {
        Transport::Iceoryx2 => {
            let node = Bus::new(domain, Role::Agent(slot), robots)?;
            Endpoint {
                link: Box::new(node.agent_ports(slot)?),
                _node: Some(node),
            }
        }
        Transport::Uds => {
            // A socket is bound to its connection at once: proof against binding 0.
            let proof = binding_tag(agent_key, slot, 0);
            Endpoint {
                link: Box::new(UdsAgent::connect(domain.root(), slot, proof)?),
                _node: None,
            }
        }
        Transport::Zenoh => Endpoint {
            link: Box::new(ZenohAgent::open(domain, slot)?),
            _node: None,
        },
    })
}

/// What the launcher holds for the run's transport: iceoryx2's node (it creates every
/// service, with limits sized for the robot count, before any process starts), zenoh's router
/// (every process is its client), nothing for Unix sockets (each server binds its own).
pub enum LauncherNode {
    Iceoryx2(Bus),
    Zenoh(ZenohRouter),
    Uds,
}

/// `peers`: the zenoh routers of the run's worker hosts (zenoh only; empty on one host).
pub fn open_launcher(
    transport: Transport,
    domain: &Domain,
    robots: usize,
    peers: &[String],
) -> Result<LauncherNode, BusError> {
    Ok(match transport {
        Transport::Iceoryx2 => LauncherNode::Iceoryx2(Bus::new(domain, Role::Launcher, robots)?),
        Transport::Zenoh => LauncherNode::Zenoh(ZenohRouter::open(domain, peers)?),
        Transport::Uds => LauncherNode::Uds,
    })
}

impl LauncherNode {
    /// The iceoryx2 node, where the transport has one (to list the domain's nodes).
    pub fn bus(&self) -> Option<&Bus> {
        match self {
            LauncherNode::Iceoryx2(b) => Some(b),
            LauncherNode::Zenoh(_) | LauncherNode::Uds => None,
        }
    }

    /// Creates every service of the run where the transport has services to create (iceoryx2:
    /// all of them, sized for the run, held until dropped).
    pub fn create_services(&self) -> Result<Option<Services>, BusError> {
        self.bus().map(Bus::create_services).transpose()
    }

    /// The launcher's fault-injector link over this node's transport (`follow_notes`: it also
    /// takes in the world's notes). Over zenoh, `domain.bus_key` must hold the run's bus key.
    pub fn open_injector<'a>(
        &'a self,
        domain: &Domain,
        follow_notes: bool,
    ) -> Result<Box<dyn InjectorLink + 'a>, BusError> {
        Ok(match self {
            LauncherNode::Iceoryx2(bus) => Box::new(IceoryxInjector {
                ports: bus.injector_ports(follow_notes)?,
                bus,
            }),
            LauncherNode::Zenoh(_) => Box::new(ZenohInjector::open(domain, follow_notes)?),
            LauncherNode::Uds => Box::new(UdsInjector::new(domain.root(), follow_notes)),
        })
    }
}
