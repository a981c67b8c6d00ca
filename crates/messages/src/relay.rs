//! The delaying TCP relay that a worker host puts in front of its endpoint for `net-delay`
//! faults: it forwards every connection it accepts, each chunk after the delay in force, in
//! order. It knows nothing of zenoh, orders or faults beyond the delay it is told.

use rand::Rng;
use std::io::{Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::channel;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tracing::{info, warn};

/// The most a relay reads at once (one chunk, delayed as one).
const RELAY_CHUNK: usize = 64 * 1024;
/// How often the relay's accept loop looks at its stop flag.
const RELAY_ACCEPT_POLL: Duration = Duration::from_millis(20);

/// The relay's delay, shared with its pumps: (ms, jitter ms).
#[derive(Default)]
struct DelaySetting {
    ms: AtomicU64,
    jitter_ms: AtomicU64,
}

/// A TCP relay that forwards every connection it accepts to the worker's own endpoint, each
/// chunk after the delay in force (delivery order kept: a chunk never overtakes the one before).
pub struct Relay {
    pub endpoint: String,
    delay: Arc<DelaySetting>,
    stop: Arc<AtomicBool>,
    /// Every socket the relay holds, shut down when it stops.
    sockets: Arc<Mutex<Vec<TcpStream>>>,
}

impl Relay {
    /// Listens on a free port of `host` and forwards every connection to `target`.
    pub fn start(host: &str, target: (String, u16)) -> Result<Relay, String> {
        let (th, tp) = target;
        let listener = TcpListener::bind((host, 0))
            .map_err(|e| format!("the relay cannot listen on {host}: {e}"))?;
        let port = listener.local_addr().map_err(|e| e.to_string())?.port();
        listener
            .set_nonblocking(true)
            .map_err(|e| format!("the relay's listener: {e}"))?;
        let endpoint = if host.contains(':') {
            format!("tcp/[{host}]:{port}")
        } else {
            format!("tcp/{host}:{port}")
        };
        let delay = Arc::new(DelaySetting::default());
        let stop = Arc::new(AtomicBool::new(false));
        let sockets = Arc::new(Mutex::new(Vec::new()));
        let (d, st, so) = (delay.clone(), stop.clone(), sockets.clone());
        std::thread::spawn(move || accept_loop(listener, (th, tp), d, st, so));
        info!(%endpoint, "relay started");
        Ok(Relay {
            endpoint,
            delay,
            stop,
            sockets,
        })
    }

    /// The delay each chunk gets from now on (each way), and its jitter.
    pub fn set(&self, ms: u64, jitter_ms: u64) {
        self.delay.ms.store(ms, Ordering::Relaxed);
        self.delay.jitter_ms.store(jitter_ms, Ordering::Relaxed);
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Ok(s) = self.sockets.lock() {
            for sock in s.iter() {
                let _ = sock.shutdown(Shutdown::Both);
            }
        }
    }
}

fn accept_loop(
    listener: TcpListener,
    target: (String, u16),
    delay: Arc<DelaySetting>,
    stop: Arc<AtomicBool>,
    sockets: Arc<Mutex<Vec<TcpStream>>>,
) {
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((inbound, _)) => {
                let _ = inbound.set_nonblocking(false);
                let Ok(outbound) = TcpStream::connect((target.0.as_str(), target.1)) else {
                    warn!("the relay cannot reach its target");
                    continue;
                };
                let _ = inbound.set_nodelay(true);
                let _ = outbound.set_nodelay(true);
                let clones = [&inbound, &outbound].map(|s| s.try_clone());
                if let (Ok(list), [Ok(a), Ok(b)]) = (sockets.lock().as_mut(), clones) {
                    list.push(a);
                    list.push(b);
                }
                for (from, to) in [
                    (inbound.try_clone(), outbound.try_clone()),
                    (outbound.try_clone(), inbound.try_clone()),
                ] {
                    if let (Ok(from), Ok(to)) = (from, to) {
                        pump(from, to, delay.clone());
                    }
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(RELAY_ACCEPT_POLL)
            }
            Err(_) => std::thread::sleep(RELAY_ACCEPT_POLL),
        }
    }
}

/// One direction: a reader stamps each chunk with its delivery time, a writer delivers it then.
fn pump(mut from: TcpStream, mut to: TcpStream, delay: Arc<DelaySetting>) {
    let (tx, rx) = channel::<(Instant, Vec<u8>)>();
    std::thread::spawn(move || {
        let mut buf = vec![0u8; RELAY_CHUNK];
        let mut last = Instant::now();
        let mut rng = rand::thread_rng();
        loop {
            let n = match from.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => n,
            };
            let ms = delay.ms.load(Ordering::Relaxed);
            let jitter = delay.jitter_ms.load(Ordering::Relaxed);
            let extra = if jitter > 0 {
                rng.gen_range(0..=jitter)
            } else {
                0
            };
            let at = (Instant::now() + Duration::from_millis(ms + extra)).max(last);
            last = at;
            if tx.send((at, buf[..n].to_vec())).is_err() {
                break;
            }
        }
    });
    std::thread::spawn(move || {
        for (at, chunk) in rx {
            let now = Instant::now();
            if at > now {
                std::thread::sleep(at - now);
            }
            if to.write_all(&chunk).is_err() {
                break;
            }
        }
        let _ = to.shutdown(Shutdown::Write);
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_relay_forwards_in_order_and_adds_the_delay_in_force() {
        let server = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = server.local_addr().unwrap().port();
        let echo = std::thread::spawn(move || {
            let (mut s, _) = server.accept().unwrap();
            let mut buf = [0u8; 4];
            for _ in 0..2 {
                s.read_exact(&mut buf).unwrap();
                s.write_all(&buf).unwrap();
            }
        });
        let relay = Relay::start("127.0.0.1", ("127.0.0.1".into(), port)).unwrap();
        let rport: u16 = relay.endpoint.rsplit(':').next().unwrap().parse().unwrap();
        let mut c = TcpStream::connect(("127.0.0.1", rport)).unwrap();
        let round_trip = |c: &mut TcpStream, msg: &[u8; 4]| {
            let t = Instant::now();
            c.write_all(msg).unwrap();
            let mut back = [0u8; 4];
            c.read_exact(&mut back).unwrap();
            assert_eq!(&back, msg);
            t.elapsed()
        };
        round_trip(&mut c, b"ping");
        relay.set(30, 0);
        // 30 ms each way: at least 60 ms for the round trip.
        assert!(round_trip(&mut c, b"pong") >= Duration::from_millis(60));
        echo.join().unwrap();
    }
}
