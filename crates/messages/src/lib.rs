//! The hot-path messages between processes (`#[repr(C)]`, `ZeroCopySend`, no serialization) and
//! the one place where service names, limits and the run's iceoryx2 domain are declared.
//! Nothing else in the project names an iceoryx2 type; this crate knows nothing of the rules.

pub mod auth;
pub mod clock;
pub mod endpoint;
pub mod floor;
pub mod lifecycle;
pub mod link;
pub mod mailbox;
pub mod memory;
pub mod relay;
pub mod transport;
pub mod types;
pub mod uds;
pub mod wire;
pub mod zenoh_bus;
pub mod zenoh_hosts;

pub use clock::{cpu_ms_self, monotonic_ns};
pub use link::{AgentLink, BusError, InjectorLink, SchedulerLink, Transport, WorldLink};
pub use transport::{Bus, Domain, Role};
pub use types::*;
