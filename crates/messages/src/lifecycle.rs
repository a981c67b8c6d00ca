//! What every process of a run does first, before it opens anything: die with the launcher that
//! started it, keep its files the owner's only, and take the niceness the launcher asked for.
//! The launcher starts its processes with `posix_spawn` (no code runs in the child before exec,
//! so spawning costs the same whatever the launcher's size); these steps are the child's.

/// The launcher's pid, in the environment of every process it starts.
pub const LAUNCHER_PID_ENV: &str = "ROBOTS_LAUNCHER_PID";
/// The niceness a process adds to itself (agents run below the world-server and scheduler).
pub const NICE_ENV: &str = "ROBOTS_NICE";

#[derive(Debug, thiserror::Error)]
pub enum LifecycleError {
    #[error("the launcher (pid {0}) is gone: not starting")]
    LauncherGone(u32),
    #[error("{name}={value:?} is not a number")]
    BadEnv { name: &'static str, value: String },
}

fn env_number<T: std::str::FromStr>(name: &'static str) -> Result<Option<T>, LifecycleError> {
    match std::env::var(name) {
        Ok(value) => value
            .parse()
            .map(Some)
            .map_err(|_| LifecycleError::BadEnv { name, value }),
        Err(_) => Ok(None),
    }
}

/// Ties this process to its launcher (named by `LAUNCHER_PID_ENV`): the kernel kills it when
/// the launcher dies, and if the launcher died before this ran, it refuses to start. Sets the
/// owner-only umask and the niceness of `NICE_ENV`. A process started by hand (no launcher in
/// the environment) only gets the umask and the niceness.
pub fn adopt_launcher() -> Result<(), LifecycleError> {
    // SAFETY: umask only changes this process's file creation mask.
    unsafe { libc::umask(0o077) };
    if let Some(nice) = env_number::<i32>(NICE_ENV)? {
        if nice > 0 {
            // SAFETY: lowering one's own priority is always permitted.
            unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, nice) };
        }
    }
    if let Some(launcher) = env_number::<u32>(LAUNCHER_PID_ENV)? {
        // SAFETY: prctl with integer arguments; asks for SIGKILL when the parent ends.
        unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) };
        // The launcher may have died before the request was made: then the parent is another.
        // SAFETY: getppid cannot fail.
        if unsafe { libc::getppid() } as u32 != launcher {
            return Err(LifecycleError::LauncherGone(launcher));
        }
    }
    Ok(())
}

/// A process forked by a hatchery that will end, handing it to the launcher (a child
/// subreaper): it cannot ask to die with its parent while that parent is the hatchery (it would
/// die when the hatchery ends), so it asks once it sees itself handed over. Until then the
/// hatchery, tied to the launcher, stands in: if the launcher dies, the hatchery dies, and the
/// orphan goes to another reaper, which `check` notices.
pub struct PendingAdoption {
    hatchery: i32,
    launcher: Option<u32>,
    adopted: bool,
    /// The hatchery's "ready" pipe: one byte once this agent has set up its ports.
    ready: Option<libc::c_int>,
}

impl PendingAdoption {
    /// Right after the fork, in the child. `hatchery`: the forking process's pid, taken before
    /// the fork (asking `getppid` here would name the next reaper if the hatchery had just
    /// died); `ready`: the write end of the hatchery's pipe that paces its forks.
    pub fn after_fork(
        hatchery: u32,
        ready: libc::c_int,
    ) -> Result<PendingAdoption, LifecycleError> {
        Ok(PendingAdoption {
            hatchery: hatchery as i32,
            launcher: env_number::<u32>(LAUNCHER_PID_ENV)?,
            adopted: false,
            ready: Some(ready),
        })
    }

    /// Tells the hatchery that this agent's ports are set up (it forks the next one).
    pub fn set_up(&mut self) {
        if let Some(fd) = self.ready.take() {
            let byte = 1u8;
            // SAFETY: a one-byte write from a valid buffer to our own descriptor, then closing
            // it; a failed write only lets the hatchery wait for its timeout.
            unsafe {
                libc::write(fd, (&byte as *const u8).cast(), 1);
                libc::close(fd);
            }
        }
    }

    /// Cheap (one getppid) once adopted or while the hatchery lives; call it at every wake-up.
    /// On the hand-over to the launcher: die with it from now on. Handed to anyone else: the
    /// launcher is gone.
    pub fn check(&mut self) -> Result<(), LifecycleError> {
        // SAFETY: getppid cannot fail.
        if self.adopted || unsafe { libc::getppid() } == self.hatchery {
            return Ok(());
        }
        if let Some(launcher) = self.launcher {
            // SAFETY: prctl with integer arguments; asks for SIGKILL when the parent ends.
            unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) };
            // SAFETY: getppid cannot fail.
            if unsafe { libc::getppid() } as u32 != launcher {
                return Err(LifecycleError::LauncherGone(launcher));
            }
        }
        self.adopted = true;
        Ok(())
    }
}

/// `close_range`'s flag that marks descriptors close-on-exec instead of closing them.
const CLOSE_RANGE_CLOEXEC: libc::c_uint = 4;
/// Descriptors marked one by one where the kernel has no `close_range` (before Linux 5.11).
const FALLBACK_CLOEXEC_FDS: libc::c_int = 65_536;

/// The one descriptor every child inherits (the run's marker, shared-locked: `lend_to_children`);
/// -1 while none is lent.
static LENT_DESCRIPTOR: std::sync::atomic::AtomicI32 = std::sync::atomic::AtomicI32::new(-1);

/// Makes `fd` the one descriptor that `keep_descriptors_from_children` leaves inheritable. The
/// launcher lends its run marker, which it holds under a shared `flock`: every process of the run
/// (and every process those start) then holds the lock, and the kernel drops it only when the
/// last of them is gone, which is how a later run tells a dead run from one still dying.
pub fn lend_to_children(fd: std::os::fd::RawFd) {
    LENT_DESCRIPTOR.store(fd, std::sync::atomic::Ordering::SeqCst);
}

/// Stops lending `fd` (about to be closed), if it is the descriptor lent.
pub fn take_back_from_children(fd: std::os::fd::RawFd) {
    let _ = LENT_DESCRIPTOR.compare_exchange(
        fd,
        -1,
        std::sync::atomic::Ordering::SeqCst,
        std::sync::atomic::Ordering::SeqCst,
    );
}

/// Marks every descriptor of this process above standard error close-on-exec, except the one
/// lent to children. The launcher calls it before starting processes: it holds every service of
/// the run open, iceoryx2 opens its files without O_CLOEXEC, and an agent that inherited them
/// held two descriptors per robot of the run (2,053 each at N = 1000).
pub fn keep_descriptors_from_children() {
    // SAFETY: a raw syscall with integer arguments; it only changes descriptor flags.
    let r = unsafe {
        libc::syscall(
            libc::SYS_close_range,
            3 as libc::c_uint,
            libc::c_uint::MAX,
            CLOSE_RANGE_CLOEXEC,
        )
    };
    if r != 0 {
        for fd in 3..FALLBACK_CLOEXEC_FDS {
            // SAFETY: fcntl on a descriptor number; an unused number fails harmlessly.
            unsafe { libc::fcntl(fd, libc::F_SETFD, libc::FD_CLOEXEC) };
        }
    }
    let lent = LENT_DESCRIPTOR.load(std::sync::atomic::Ordering::SeqCst);
    if lent > 2 {
        // SAFETY: fcntl on a descriptor this process holds open for the run's whole length.
        unsafe { libc::fcntl(lent, libc::F_SETFD, 0) };
    }
}
