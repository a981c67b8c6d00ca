//! Activation mailboxes: one cache line per agent in one shared file of the run's domain. The
//! scheduler writes an agent's activation into its line under a sequence lock, and the lock's
//! word is also a futex, so that the write wakes exactly that agent. It replaces one iceoryx2
//! pub/sub service and one event service per agent, which cost the scheduler five descriptors
//! per agent (20,480 at N = 4096, above this machine's hard limit of 20,000); the mailboxes
//! cost one mapping whatever N, and a restarted scheduler simply goes on writing. The first
//! line is a directory: the world-server's current incarnation, which readers of the snapshot
//! follow. The last line is the world-server's doorbell: a counter that whoever sends it
//! something rings (the agents after each move), whose futex wakes it; it replaces an iceoryx2
//! event service that cost every agent a service and a notifier (0.27 ms of CPU each to open).
//! Owns the file's layout, the lock and the futex calls; nothing of the rules.

use crate::types::Activation;
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;
use std::sync::atomic::{fence, AtomicU32, AtomicU64, Ordering};
use std::time::Duration;

/// Bytes per line: one cache line each, so that writing one agent's never bounces another's.
pub const LINE_BYTES: usize = 64;
/// The activation's words in a line (after the sequence word and its pad).
const WORDS: usize = std::mem::size_of::<Activation>() / 8;
const _: () = assert!(std::mem::size_of::<Activation>().is_multiple_of(8));
const _: () = assert!(8 + WORDS * 8 <= LINE_BYTES);
/// Byte offset in a line of the hello acknowledgement: the world-server incarnation (plus one)
/// that took in this agent's hello, written by the world-server only (0: none yet).
pub const HELLO_ACK_OFFSET: usize = 8 + WORDS * 8;
const _: () = assert!(HELLO_ACK_OFFSET + 4 <= LINE_BYTES);
/// How many times a reader starts again when the writer is in the middle of a write.
pub const READ_RETRIES: usize = 10_000;

/// The words of the directory line.
#[derive(Copy, Clone, Debug)]
pub enum Incarnation {
    /// The world-server's incarnation: each writes snapshot entries of its own, since a crashed
    /// writer's blackboard entries cannot be taken over.
    World = 0,
}

/// The mapped mailboxes of a run.
pub struct Mailboxes {
    base: *mut u8,
    len: usize,
    count: usize,
}

// SAFETY: the mapping is shared memory accessed only through atomics.
unsafe impl Send for Mailboxes {}
// SAFETY: as above.
unsafe impl Sync for Mailboxes {}

fn map(file: &std::fs::File, len: usize) -> std::io::Result<*mut u8> {
    use std::os::fd::AsRawFd;
    // SAFETY: a fresh shared mapping of a file we opened, of its full length.
    let p = unsafe {
        libc::mmap(
            std::ptr::null_mut(),
            len,
            libc::PROT_READ | libc::PROT_WRITE,
            libc::MAP_SHARED,
            file.as_raw_fd(),
            0,
        )
    };
    if p == libc::MAP_FAILED {
        return Err(std::io::Error::last_os_error());
    }
    Ok(p.cast())
}

fn futex(word: &AtomicU32, op: libc::c_int, val: u32, timeout: Option<&libc::timespec>) {
    let ts = timeout.map_or(std::ptr::null(), |t| t as *const libc::timespec);
    // SAFETY: a futex operation on a word of a shared mapping, with a valid or null timeout.
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            op,
            val,
            ts,
            std::ptr::null::<u32>(),
            0,
        )
    };
}

/// The directory line, one line per agent, the doorbell line.
fn file_len(count: usize) -> usize {
    (count + 2) * LINE_BYTES
}

impl Mailboxes {
    /// Creates the mailbox file of `count` agents (it must not exist; links are not followed)
    /// and maps it.
    pub fn create(path: &Path, count: usize) -> std::io::Result<Mailboxes> {
        let len = file_len(count);
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW)
            .open(path)?;
        file.set_len(len as u64)?;
        Ok(Mailboxes {
            base: map(&file, len)?,
            len,
            count,
        })
    }

    /// Maps the mailbox file of `count` agents (a regular file of exactly that size).
    pub fn open(path: &Path, count: usize) -> std::io::Result<Mailboxes> {
        let len = file_len(count);
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .custom_flags(libc::O_NOFOLLOW)
            .open(path)?;
        let meta = file.metadata()?;
        if !meta.is_file() || meta.len() != len as u64 {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("{} is not the mailboxes of {count} agents", path.display()),
            ));
        }
        Ok(Mailboxes {
            base: map(&file, len)?,
            len,
            count,
        })
    }

    /// Agent `k`'s sequence word and activation words (line k + 1).
    fn line(&self, k: usize) -> Option<(&AtomicU32, &[AtomicU64; WORDS])> {
        (k < self.count).then(|| {
            // SAFETY: line k + 1 lies within the mapping and is 64-byte aligned; its words are
            // only accessed atomically.
            unsafe {
                let at = self.base.add((k + 1) * LINE_BYTES);
                (
                    &*(at as *const AtomicU32),
                    &*(at.add(8) as *const [AtomicU64; WORDS]),
                )
            }
        })
    }

    fn directory(&self, which: Incarnation) -> &AtomicU32 {
        // SAFETY: the first line of the mapping, 4-byte aligned words, only accessed atomically.
        unsafe { &*(self.base.add(which as usize * 4) as *const AtomicU32) }
    }

    /// The current incarnation of `which` (0 for the first).
    pub fn incarnation(&self, which: Incarnation) -> u32 {
        self.directory(which).load(Ordering::Acquire)
    }

    /// Announces a new incarnation (the launcher, before it starts it).
    pub fn set_incarnation(&self, which: Incarnation, k: u32) {
        self.directory(which).store(k, Ordering::Release);
    }

    /// Writes agent `k`'s activation and wakes it. One writer at a time (the scheduler); one
    /// that died in the middle of a write left the sequence odd, and the next write goes on
    /// from there.
    pub fn post(&self, k: usize, a: &Activation) {
        let Some((seq, words)) = self.line(k) else {
            return;
        };
        let s = seq.load(Ordering::Relaxed);
        let s = s + (s & 1);
        seq.store(s.wrapping_add(1), Ordering::Relaxed);
        fence(Ordering::Release);
        let bytes = bytemuck::bytes_of(a);
        for (w, chunk) in words.iter().zip(bytes.chunks_exact(8)) {
            let mut b = [0u8; 8];
            b.copy_from_slice(chunk);
            w.store(u64::from_ne_bytes(b), Ordering::Relaxed);
        }
        seq.store(s.wrapping_add(2), Ordering::Release);
        futex(seq, libc::FUTEX_WAKE, 1, None);
    }

    /// Agent `k`'s latest activation and its sequence number (0: none was ever posted).
    pub fn read(&self, k: usize) -> Option<(u32, Activation)> {
        let (seq, words) = self.line(k)?;
        for _ in 0..READ_RETRIES {
            let before = seq.load(Ordering::Acquire);
            if before & 1 == 1 {
                std::hint::spin_loop();
                continue;
            }
            let mut bytes = [0u8; WORDS * 8];
            for (w, chunk) in words.iter().zip(bytes.chunks_exact_mut(8)) {
                chunk.copy_from_slice(&w.load(Ordering::Relaxed).to_ne_bytes());
            }
            fence(Ordering::Acquire);
            if seq.load(Ordering::Relaxed) == before {
                return Some((before, bytemuck::pod_read_unaligned(&bytes)));
            }
        }
        None
    }

    fn hello_ack_word(&self, k: usize) -> Option<&AtomicU32> {
        (k < self.count).then(|| {
            // SAFETY: within line k + 1 of the mapping, 4-byte aligned, only accessed atomically.
            unsafe {
                &*(self.base.add((k + 1) * LINE_BYTES + HELLO_ACK_OFFSET) as *const AtomicU32)
            }
        })
    }

    /// The world-server's incarnation `world` took in agent `k`'s hello.
    pub fn acknowledge_hello(&self, k: usize, world: u32) {
        if let Some(w) = self.hello_ack_word(k) {
            w.store(world.wrapping_add(1), Ordering::Release);
        }
    }

    /// Whether the current world-server took in agent `k`'s hello (then repeating it is noise).
    pub fn hello_acknowledged(&self, k: usize) -> bool {
        let world = self.incarnation(Incarnation::World);
        self.hello_ack_word(k)
            .is_some_and(|w| w.load(Ordering::Acquire) == world.wrapping_add(1))
    }

    fn doorbell(&self) -> &AtomicU32 {
        // SAFETY: the first word of the last line of the mapping, only accessed atomically.
        unsafe { &*(self.base.add((self.count + 1) * LINE_BYTES) as *const AtomicU32) }
    }

    /// Rings the world-server's doorbell: after a message to it has been sent.
    pub fn ring_world(&self) {
        let bell = self.doorbell();
        bell.fetch_add(1, Ordering::Release);
        futex(bell, libc::FUTEX_WAKE, 1, None);
    }

    /// How many times the world-server's doorbell has rung (wrapping).
    pub fn world_rings(&self) -> u32 {
        self.doorbell().load(Ordering::Acquire)
    }

    /// Sleeps until the doorbell rings again after `seen` rings, or `timeout` (a signal counts
    /// as a spurious wake-up); returns the rings now.
    pub fn wait_world(&self, seen: u32, timeout: Duration) -> u32 {
        let bell = self.doorbell();
        if bell.load(Ordering::Acquire) == seen {
            futex(bell, libc::FUTEX_WAIT, seen, Some(&timespec(timeout)));
        }
        bell.load(Ordering::Acquire)
    }

    /// Agent `k`'s sequence word now.
    pub fn sequence(&self, k: usize) -> u32 {
        self.line(k).map_or(0, |(s, _)| s.load(Ordering::Acquire))
    }

    /// Wakes agent `k` without posting anything new (at the end of a run): the sequence grows
    /// by 2 over the same bytes, so that an agent between its last look and its futex wait
    /// does not sleep through it (a wake-up alone, with the word unchanged, was lost then and
    /// cost one default run in four half a second). The activation it reads again is one it
    /// had; an agent checks the snapshot's `finished` before acting on any activation.
    pub fn nudge(&self, k: usize) {
        if let Some((seq, _)) = self.line(k) {
            let s = seq.load(Ordering::Relaxed);
            let s = s + (s & 1);
            seq.store(s.wrapping_add(2), Ordering::Release);
            futex(seq, libc::FUTEX_WAKE, 1, None);
        }
    }

    /// Sleeps until agent `k`'s mailbox changes from sequence `seen`, a nudge, or `timeout`
    /// (a signal counts as a spurious wake-up); returns the sequence now.
    pub fn wait(&self, k: usize, seen: u32, timeout: Duration) -> u32 {
        let Some((seq, _)) = self.line(k) else {
            std::thread::sleep(timeout);
            return 0;
        };
        if seq.load(Ordering::Acquire) == seen {
            futex(seq, libc::FUTEX_WAIT, seen, Some(&timespec(timeout)));
        }
        seq.load(Ordering::Acquire)
    }
}

fn timespec(d: Duration) -> libc::timespec {
    libc::timespec {
        tv_sec: d.as_secs() as libc::time_t,
        tv_nsec: d.subsec_nanos() as libc::c_long,
    }
}

impl Drop for Mailboxes {
    fn drop(&mut self) {
        // SAFETY: the mapping made in `create`/`open`, of that length, unmapped once.
        unsafe { libc::munmap(self.base.cast(), self.len) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn activation(seq: u64) -> Activation {
        Activation {
            seq,
            sent_ns: seq * 10,
            frame: 3,
            ..Default::default()
        }
    }

    #[test]
    fn a_hello_acknowledgement_holds_for_its_world_incarnation_only_and_survives_posts() {
        let path = std::env::temp_dir().join(format!("mailboxes-ack-{}", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let boxes = Mailboxes::create(&path, 3).unwrap();
        assert!(!boxes.hello_acknowledged(1));
        boxes.acknowledge_hello(1, 0);
        assert!(boxes.hello_acknowledged(1) && !boxes.hello_acknowledged(0));
        boxes.post(1, &activation(5));
        assert!(
            boxes.hello_acknowledged(1),
            "a post leaves the acknowledgement alone"
        );
        assert_eq!(boxes.read(1).map(|r| r.1), Some(activation(5)));
        // A restarted world-server has not heard anyone's hello yet.
        boxes.set_incarnation(Incarnation::World, 1);
        assert!(!boxes.hello_acknowledged(1));
        boxes.acknowledge_hello(1, 1);
        assert!(boxes.hello_acknowledged(1));
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn a_post_reaches_its_own_agent_and_wakes_it_alone() {
        let path = std::env::temp_dir().join(format!("mailboxes-test-{}", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let boxes = Mailboxes::create(&path, 4).unwrap();
        let other = Mailboxes::open(&path, 4).unwrap();
        assert!(
            Mailboxes::create(&path, 4).is_err(),
            "never replaces a file"
        );
        assert!(Mailboxes::open(&path, 5).is_err(), "the size must match");
        assert_eq!(other.read(2).map(|r| r.0), Some(0), "nothing posted yet");
        let seen = other.sequence(2);
        let waiter = std::thread::spawn(move || {
            let now = other.wait(2, seen, Duration::from_secs(10));
            (now, other.read(2))
        });
        std::thread::sleep(Duration::from_millis(50));
        boxes.post(1, &activation(5));
        boxes.post(2, &activation(7));
        let (now, got) = waiter.join().unwrap();
        assert_ne!(now, seen);
        let (s, a) = got.unwrap();
        assert_eq!((a.seq, a.sent_ns, a.frame), (7, 70, 3));
        assert_eq!(s % 2, 0);
        assert_eq!(boxes.read(1).unwrap().1.seq, 5);
        assert_eq!(boxes.sequence(3), 0);
        // A writer that died mid-write left the word odd: the next post goes on from there.
        let (seq, _) = boxes.line(3).unwrap();
        seq.store(5, Ordering::Relaxed);
        boxes.post(3, &activation(9));
        assert_eq!(boxes.read(3).unwrap(), (8, activation(9)));
        // Nothing changes: a wait ends at its timeout.
        let t = std::time::Instant::now();
        assert_eq!(boxes.wait(0, 0, Duration::from_millis(30)), 0);
        assert!(t.elapsed() >= Duration::from_millis(25));
        assert_eq!(boxes.incarnation(Incarnation::World), 0);
        boxes.set_incarnation(Incarnation::World, 2);
        assert_eq!(boxes.incarnation(Incarnation::World), 2);
        assert_eq!(boxes.sequence(0), 0, "the directory is not a mailbox");
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn a_nudge_before_the_agent_sleeps_is_not_lost() {
        let path = std::env::temp_dir().join(format!("mailboxes-nudge-{}", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let boxes = Mailboxes::create(&path, 2).unwrap();
        let agent = Mailboxes::open(&path, 2).unwrap();
        boxes.post(1, &activation(4));
        // The agent looks (the run is not over yet), then the nudge comes before it sleeps.
        let seen = agent.sequence(1);
        boxes.nudge(1);
        let started = std::time::Instant::now();
        let now = agent.wait(1, seen, Duration::from_secs(30));
        assert_ne!(now, seen, "the nudge changed the word");
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "slept through the nudge"
        );
        assert_eq!(
            now & 1,
            0,
            "a nudge leaves the word even (no write under way)"
        );
        assert_eq!(agent.read(1).unwrap().1.seq, 4, "same bytes");
        drop((boxes, agent));
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn a_ring_wakes_the_world_and_no_ring_is_missed() {
        let path = std::env::temp_dir().join(format!("mailboxes-bell-{}", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let boxes = Mailboxes::create(&path, 2).unwrap();
        let world = Mailboxes::open(&path, 2).unwrap();
        let seen = world.world_rings();
        let waiter = std::thread::spawn(move || world.wait_world(seen, Duration::from_secs(10)));
        std::thread::sleep(Duration::from_millis(50));
        boxes.post(1, &activation(3));
        boxes.ring_world();
        assert_eq!(waiter.join().unwrap(), seen.wrapping_add(1));
        // A ring before the wait: the wait returns at once.
        let world = Mailboxes::open(&path, 2).unwrap();
        let seen = world.world_rings();
        boxes.ring_world();
        let t = std::time::Instant::now();
        assert_eq!(
            world.wait_world(seen, Duration::from_secs(10)),
            seen.wrapping_add(1)
        );
        assert!(t.elapsed() < Duration::from_secs(5));
        // The bell is not any agent's line.
        assert_eq!((boxes.sequence(0), boxes.read(1).unwrap().1.seq), (0, 3));
        let _ = std::fs::remove_file(&path);
    }
}
