//! The hatchery: one robot-agent process that forks the run's agents, so that each starts
//! without an exec. Starting a process costs this machine about 3 ms of CPU, most of it the
//! dynamic loader's and the runtime's CPU-feature probes (CPUID traps to the hypervisor) and
//! the fresh address space's page faults; a fork of the small, single-threaded hatchery skips
//! all of it. Each child is then an agent like any other: its own process, its own node and
//! ports, sharing nothing. Owns the order protocol with the launcher; it decides nothing.

use crate::agent::AgentSetup;
use crate::process::serve_with_key;
use algorithm::Input;
use algorithm::Robogram;
use messages::auth::Key;
use std::io::{Read, Write};
use std::sync::Arc;

/// One order from the launcher: a fixed-size record `slot input key-hex`, space-padded and
/// ending in a newline, so that the hatchery reads exactly one order at a time and no child
/// ever inherits another agent's key in a read-ahead buffer.
pub const ORDER_BYTES: usize = 128;

/// The record for one agent.
pub fn order(slot: u32, input: Input, key: &Key) -> [u8; ORDER_BYTES] {
    let mut rec = [b' '; ORDER_BYTES];
    let text = format!("{slot} {} {}", input.0, key.to_hex());
    let n = text.len().min(ORDER_BYTES - 1);
    rec[..n].copy_from_slice(&text.as_bytes()[..n]);
    rec[ORDER_BYTES - 1] = b'\n';
    rec
}

fn parse(rec: &[u8; ORDER_BYTES]) -> anyhow::Result<(u32, Input, Key)> {
    let text = std::str::from_utf8(rec)?;
    let mut it = text.split_whitespace();
    let (Some(slot), Some(input), Some(key)) = (it.next(), it.next(), it.next()) else {
        anyhow::bail!("an order of the launcher is not `slot input key`");
    };
    let key = Key::from_hex(key).ok_or_else(|| anyhow::anyhow!("an order's key is not hex"))?;
    Ok((slot.parse()?, Input(input.parse()?), key))
}

/// Child side, right after the fork: standard input and output away from the launcher's
/// pipes, then be the agent at once. The hatchery ends once it has forked everyone, which hands
/// this agent to the launcher (a child subreaper); `PendingAdoption` then ties it to the
/// launcher. Started by hand (no launcher), it dies with nobody.
fn become_agent(
    setup: &AgentSetup,
    robogram: Arc<dyn Robogram>,
    order: (u32, Input, Key),
    hatchery: u32,
    ready: [libc::c_int; 2],
) -> i32 {
    let (slot, input, key) = order;
    // SAFETY: descriptor calls on this (single-threaded, just forked) process's own
    // standard input and output.
    unsafe {
        let null = libc::open(c"/dev/null".as_ptr(), libc::O_RDWR | libc::O_CLOEXEC);
        if null >= 0 {
            libc::dup2(null, 0);
            libc::dup2(null, 1);
            libc::close(null);
        }
        libc::close(ready[0]);
    }
    let _span = tracing::info_span!("robot-agent", slot).entered();
    let served = messages::lifecycle::PendingAdoption::after_fork(hatchery, ready[1])
        .map_err(anyhow::Error::from)
        .and_then(|adoption| serve_with_key(setup, robogram, slot, input, key, Some(adoption)));
    match served {
        Ok(()) => 0,
        Err(e) => {
            tracing::error!("agent {slot}: {e:#}");
            1
        }
    }
}

/// How many forked agents may be setting up their ports at once. More than a few per core only
/// adds contention: thousands of processes opening the same services at once took 6.6 ms of
/// CPU each at N = 4096, against N-independent cost when paced.
const SETTING_UP_MAX: usize = 8;
/// How long the hatchery waits for a forked agent's "ready" before it forks the next anyway
/// (an agent that failed to start never writes it).
const READY_WAIT_MS: libc::c_int = 200;

/// Waits until an agent that is setting up says it is ready (or the wait times out).
fn wait_ready(ready: libc::c_int) {
    let mut fd = libc::pollfd {
        fd: ready,
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: poll on one valid pollfd, then a read of at most one byte into a local.
    unsafe {
        if libc::poll(&mut fd, 1, READY_WAIT_MS) > 0 {
            let mut byte = 0u8;
            libc::read(ready, (&mut byte as *mut u8).cast(), 1);
        }
    }
}

/// From this many agents on, the hatchery (and so every agent it forks) has a session of its own.
/// Where the kernel groups the scheduling of each session (`sched_autogroup_enabled`), the
/// agents then share one CPU weight between them. At N = 4096 the first wave makes every agent
/// runnable at once, and, niced or not, they took all but a fraction of a percent of the CPU from
/// the world-server and the scheduler: the first landing waited for the whole wave (moves landed
/// within an 8 s wall limit in 2 runs of 4 without the session, 13 of 14 with it). Below, a group
/// of their own costs the agents: at N = 256 and 1000 (`launch bench`, side by side) 27 % and
/// 37 % fewer cycles/s, the servers taking half the CPU when both groups are busy.
pub const AGENTS_IN_A_SESSION_FROM: usize = 2048;

/// Makes the hatchery lead a process group of its own (so the launcher can stop every agent it
/// forked, reported or not, at once), in a session of its own from `AGENTS_IN_A_SESSION_FROM`
/// agents on. Ctrl-C reaches the launcher, which stops every agent itself.
fn own_process_group(robots: usize) {
    // SAFETY: setsid and setpgid have no memory effects; setsid fails only for a group leader.
    let failed = unsafe {
        if robots >= AGENTS_IN_A_SESSION_FROM {
            libc::setsid() < 0
        } else {
            libc::setpgid(0, 0) < 0
        }
    };
    if failed {
        tracing::debug!("own process group: {}", std::io::Error::last_os_error());
    }
}

/// Reads orders from standard input until it closes, forking one agent per order and writing
/// `slot pid` for each to standard output; then returns (the process ends, which opens the
/// agents to the launcher, not to a hatchery that lingers).
pub fn hatch(setup: &AgentSetup) -> anyhow::Result<()> {
    let mut ready = [0 as libc::c_int; 2];
    // SAFETY: a pipe into a valid two-element array.
    if unsafe { libc::pipe2(ready.as_mut_ptr(), libc::O_CLOEXEC) } != 0 {
        anyhow::bail!("pipe failed: {}", std::io::Error::last_os_error());
    }
    own_process_group(setup.robots);
    let robogram = setup.robogram()?;
    let mut setting_up = 0usize;
    let hatchery = std::process::id();
    let mut stdin = std::io::stdin().lock();
    let mut stdout = std::io::stdout().lock();
    let mut rec = [0u8; ORDER_BYTES];
    loop {
        match stdin.read_exact(&mut rec) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => break,
            Err(e) => return Err(e.into()),
        }
        let (slot, input, key) = parse(&rec)?;
        rec.fill(0);
        if setting_up >= SETTING_UP_MAX {
            wait_ready(ready[0]);
            setting_up -= 1;
        }
        // SAFETY: the hatchery is single-threaded (no runtime, no logging threads), so the
        // child may run any code after the fork.
        let pid = unsafe { libc::fork() };
        if pid == 0 {
            let order = (slot, input, key);
            std::process::exit(become_agent(setup, robogram, order, hatchery, ready));
        }
        if pid < 0 {
            anyhow::bail!("fork failed: {}", std::io::Error::last_os_error());
        }
        setting_up += 1;
        writeln!(stdout, "{slot} {pid}")?;
        stdout.flush()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_order_round_trips_and_fills_its_record() {
        let key = Key::random();
        let rec = order(4095, Input(1), &key);
        assert_eq!(rec.len(), ORDER_BYTES);
        assert_eq!(rec[ORDER_BYTES - 1], b'\n');
        let (slot, input, k) = parse(&rec).unwrap();
        assert_eq!((slot, input), (4095, Input(1)));
        assert_eq!(k.to_hex(), key.to_hex());
        assert!(parse(&[b' '; ORDER_BYTES]).is_err());
    }
}
