//! The scheduler process loop: open the run's link, then decide, fire due timers, take the
//! launcher's control and the world's notes, tick re-sends and timeouts, and wait for the next
//! due time. The adversary and the clock of a multi-process run; what it decided is journaled
//! by the world-server as it happens, so a crash of the scheduler loses nothing.

use crate::setup::{SchedulerSetup, SchedulerSummary};
use crate::state::{Scheduler, SPIN_BELOW};
use messages::*;
use std::time::Duration;

/// Give up when the agents have not all connected after this long.
pub const CONNECT_TIMEOUT_NS: u64 = 150_000_000_000;
/// How long one wait lasts while the agents connect.
const CONNECT_WAIT: Duration = Duration::from_millis(50);

/// The run key comes from the environment (`auth::RUN_KEY_ENV`), never from the command line.
pub fn serve(setup: SchedulerSetup) -> anyhow::Result<SchedulerSummary> {
    let key = messages::auth::Key::from_env(messages::auth::RUN_KEY_ENV).ok_or_else(|| {
        anyhow::anyhow!(
            "no run key in {}: the scheduler is started by `launch run`",
            messages::auth::RUN_KEY_ENV
        )
    })?;
    let n = setup.robots;
    let mut domain = Domain::for_run(&setup.run_id);
    domain.bus_key = Some(key.bus());
    let mut endpoint = messages::endpoint::open_scheduler(setup.transport, &domain, n, &key)?;
    run(setup, &key, endpoint.link())
}

/// Takes in every note waiting; `true` when the world has finished the run.
fn take_notes(s: &mut Scheduler, link: &mut dyn SchedulerLink) -> anyhow::Result<bool> {
    while let Some(note) = link.next_note()? {
        if s.on_note(note, monotonic_ns()) {
            return Ok(true);
        }
    }
    Ok(false)
}

/// The loop over any link.
pub fn run(
    setup: SchedulerSetup,
    key: &messages::auth::Key,
    link: &mut dyn SchedulerLink,
) -> anyhow::Result<SchedulerSummary> {
    let mut s = Scheduler::new(setup, key);
    let deadline = monotonic_ns() + CONNECT_TIMEOUT_NS;
    while !s.is_connected() {
        link.wait(CONNECT_WAIT)?;
        if take_notes(&mut s, link)? {
            link.wake_all_agents()?;
            anyhow::bail!("the world-server ended the run before all agents connected");
        }
        if monotonic_ns() > deadline {
            anyhow::bail!(
                "agents did not connect in {} s",
                CONNECT_TIMEOUT_NS / 1_000_000_000
            );
        }
    }
    loop {
        s.decide(monotonic_ns());
        let now = monotonic_ns();
        s.fire_due(link, now)?;
        while let Some(c) = link.next_control()? {
            s.on_control(c);
        }
        s.tick(link, monotonic_ns())?;
        let timeout = s.wait_for(monotonic_ns());
        if timeout > SPIN_BELOW {
            link.wait(timeout)?;
        } else {
            link.poll()?;
        }
        if take_notes(&mut s, link)? {
            // Agents sleep long between wake-ups: wake them all to see the final snapshot.
            link.wake_all_agents()?;
            return Ok(s.summary());
        }
    }
}
