//! The floor a cycle is measured against: a raw iceoryx2 ping-pong between two processes, with
//! the wake-up the runtime uses (publish, notify, a listener's timed wait) or with busy polling.
//! Bench-only: it shares the run's domain rules but none of its services.

use crate::clock::monotonic_ns;
use crate::transport::{Bus, BusError, Domain, Role, Svc};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};

/// How a side of the ping-pong waits for the other.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FloorMode {
    /// Publish, notify; the other blocks on a listener (what the runtime does).
    Blocking,
    /// Publish; the other spins on its subscriber.
    BusyPoll,
}

impl FloorMode {
    pub fn name(self) -> &'static str {
        match self {
            FloorMode::Blocking => "blocking",
            FloorMode::BusyPoll => "busy-poll",
        }
    }
}

impl std::str::FromStr for FloorMode {
    type Err = String;
    fn from_str(s: &str) -> Result<FloorMode, String> {
        match s {
            "blocking" => Ok(FloorMode::Blocking),
            "busy-poll" => Ok(FloorMode::BusyPoll),
            o => Err(format!(
                "unknown floor mode `{o}`: expected blocking or busy-poll"
            )),
        }
    }
}

fn e<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> BusError {
    move |x| BusError {
        what: what.into(),
        detail: format!("{x:?}"),
    }
}

struct Side {
    _bus: Bus,
    tx: Publisher<Svc, u64, ()>,
    rx: Subscriber<Svc, u64, ()>,
    wake_other: Notifier<Svc>,
    woken: Listener<Svc>,
}

/// Opens (or creates) the two directions; `ping` says which side this is.
fn side(run_id: &str, ping: bool) -> Result<Side, BusError> {
    let bus = Bus::new(&Domain::for_run(run_id), Role::Launcher, 2)?;
    let names = ["floor/ping", "floor/pong"];
    let (out, inn) = if ping {
        (names[0], names[1])
    } else {
        (names[1], names[0])
    };
    let svc = |n: &str| -> Result<_, BusError> {
        bus.node
            .service_builder(&ServiceName::new(n).map_err(e("service name"))?)
            .publish_subscribe::<u64>()
            .subscriber_max_buffer_size(4)
            .open_or_create()
            .map_err(e("floor service"))
    };
    let ev = |n: &str| -> Result<_, BusError> {
        bus.node
            .service_builder(&ServiceName::new(n).map_err(e("service name"))?)
            .event()
            .open_or_create()
            .map_err(e("floor event"))
    };
    let tx = svc(out)?
        .publisher_builder()
        .create()
        .map_err(e("publisher"))?;
    let rx = svc(inn)?
        .subscriber_builder()
        .create()
        .map_err(e("subscriber"))?;
    let wake_other = ev(out)?
        .notifier_builder()
        .create()
        .map_err(e("notifier"))?;
    let woken = ev(inn)?
        .listener_builder()
        .create()
        .map_err(e("listener"))?;
    Ok(Side {
        _bus: bus,
        tx,
        rx,
        wake_other,
        woken,
    })
}

impl Side {
    fn send(&self, v: u64, mode: FloorMode) -> Result<(), BusError> {
        self.tx.update_connections().map_err(e("connections"))?;
        self.tx.send_copy(v).map_err(e("send"))?;
        if mode == FloorMode::Blocking {
            self.wake_other
                .update_connections()
                .map_err(e("connections"))?;
            self.wake_other.notify().map_err(e("notify"))?;
        }
        Ok(())
    }

    /// The next value, waiting at most `timeout`.
    fn recv(&self, mode: FloorMode, timeout: Duration) -> Result<Option<u64>, BusError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.rx.receive().map_err(e("receive"))? {
                return Ok(Some(*s.payload()));
            }
            if Instant::now() > deadline {
                return Ok(None);
            }
            if mode == FloorMode::Blocking {
                crate::transport::wait(&self.woken, Duration::from_millis(10))?;
            } else {
                std::hint::spin_loop();
            }
        }
    }
}

/// The pong side: echoes every value until it receives `u64::MAX` or hears nothing for 10 s.
pub fn pong(run_id: &str, mode: FloorMode) -> Result<(), BusError> {
    let s = side(run_id, false)?;
    while let Some(v) = s.recv(mode, Duration::from_secs(10))? {
        s.send(v, mode)?;
        if v == u64::MAX {
            break;
        }
    }
    Ok(())
}

/// The ping side: after the peer answers, `rounds` timed round trips; their times in ns.
pub fn ping(run_id: &str, mode: FloorMode, rounds: usize) -> Result<Vec<u64>, BusError> {
    let s = side(run_id, true)?;
    // Handshake: repeat value 0 until the pong side has subscribed and answers.
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        s.send(0, mode)?;
        if s.recv(mode, Duration::from_millis(20))? == Some(0) {
            break;
        }
        if Instant::now() > deadline {
            return Err(BusError {
                what: "floor ping-pong".into(),
                detail: "the pong process did not answer in 10 s".into(),
            });
        }
    }
    while s.rx.receive().map_err(e("receive"))?.is_some() {}
    let mut rtt = Vec::with_capacity(rounds);
    for i in 1..=rounds as u64 {
        let t0 = monotonic_ns();
        s.send(i, mode)?;
        loop {
            match s.recv(mode, Duration::from_secs(5))? {
                Some(v) if v == i => break,
                Some(_) => continue,
                None => {
                    return Err(BusError {
                        what: "floor ping-pong".into(),
                        detail: format!("round {i} unanswered for 5 s"),
                    })
                }
            }
        }
        rtt.push(monotonic_ns() - t0);
    }
    s.send(u64::MAX, mode)?;
    Ok(rtt)
}
