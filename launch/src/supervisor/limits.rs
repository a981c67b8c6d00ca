//! The machine's limits a run of N agents needs, checked (and raised where the launcher may)
//! before any process starts: descriptors per process, processes, shared memory. A run the
//! machine cannot hold is refused up front with the limit named and how to raise it.

use thiserror::Error;

/// Descriptors the busiest process, the world-server, holds per agent (each agent's moves
/// publisher: its data segment and its connection), measured 2.0 at N = 1000, with room. The
/// scheduler's are constant (activations in one blackboard, wake-ups by doorbell).
pub const WORLD_FDS_PER_AGENT: u64 = 3;
/// Descriptors any process of the run holds whatever N (measured 32 for an agent), with room.
pub const FDS_BASE: u64 = 256;
/// Processes of a run besides the agents (world-server, scheduler, restarts), with room.
pub const PROCESSES_BASE: u64 = 64;
/// Shared memory per agent (measured 68 KiB at N = 1000, 100 KiB at N = 64), with room.
pub const SHM_BYTES_PER_AGENT: u64 = 256 << 10;
/// Shared memory of a run whatever N, with room.
pub const SHM_BYTES_BASE: u64 = 64 << 20;
/// Where iceoryx2 puts a run's shared memory.
pub const SHM_MOUNT: &str = "/dev/shm";

#[derive(Debug, Error)]
pub enum LimitError {
    #[error(
        "{robots} robots need about {need} open files in the world-server, and the hard limit \
         (RLIMIT_NOFILE) is {hard}: raise it, e.g. `ulimit -Hn {need}` as root or a `nofile` \
         line in /etc/security/limits.conf (the kernel's ceiling, fs.nr_open, is {nr_open})"
    )]
    Descriptors {
        robots: usize,
        need: u64,
        hard: u64,
        nr_open: u64,
    },
    #[error("{robots} robots need about {need} processes and {what} is {limit}: raise it ({how})")]
    Processes {
        robots: usize,
        need: u64,
        what: &'static str,
        limit: u64,
        how: &'static str,
    },
    #[error(
        "{robots} robots need about {need_mib} MiB of shared memory and {SHM_MOUNT} has \
         {free_mib} MiB free: free some or remount it larger (`mount -o remount,size=...`)"
    )]
    SharedMemory {
        robots: usize,
        need_mib: u64,
        free_mib: u64,
    },
}

/// What the check found and did, for the log.
#[derive(Debug, Clone, Copy)]
pub struct Granted {
    pub descriptors: u64,
    pub raised_hard_limit: bool,
}

fn read_number(path: &str) -> Option<u64> {
    std::fs::read_to_string(path).ok()?.trim().parse().ok()
}

fn rlimit(resource: libc::__rlimit_resource_t) -> (u64, u64) {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes into a valid rlimit struct.
    unsafe { libc::getrlimit(resource, &mut lim) };
    (lim.rlim_cur, lim.rlim_max)
}

/// The descriptors a run of `robots` needs in its busiest process (the world-server).
pub fn descriptors_needed(robots: usize) -> u64 {
    WORLD_FDS_PER_AGENT * robots as u64 + FDS_BASE
}

/// Raises this process's descriptor limit for a run of `robots` (its children inherit it): the
/// soft limit to the hard one, and the hard one too where the launcher may (as root), up to
/// what the run needs. Refuses a run the limit cannot hold.
fn descriptors(robots: usize) -> Result<Granted, LimitError> {
    let need = descriptors_needed(robots);
    let (soft, hard) = rlimit(libc::RLIMIT_NOFILE);
    let nr_open = read_number("/proc/sys/fs/nr_open").unwrap_or(hard);
    let mut target_hard = hard;
    let mut raised = false;
    if hard < need && need <= nr_open {
        let lim = libc::rlimit {
            rlim_cur: need,
            rlim_max: need,
        };
        // SAFETY: setrlimit reads a valid rlimit struct; it fails without privilege.
        if unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &lim) } == 0 {
            target_hard = need;
            raised = true;
        }
    }
    if target_hard < need {
        return Err(LimitError::Descriptors {
            robots,
            need,
            hard,
            nr_open,
        });
    }
    if soft < target_hard {
        let lim = libc::rlimit {
            rlim_cur: target_hard,
            rlim_max: target_hard,
        };
        // SAFETY: as above; raising the soft limit up to the hard one is always permitted.
        unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &lim) };
    }
    Ok(Granted {
        descriptors: target_hard,
        raised_hard_limit: raised,
    })
}

/// Process limits: the kernel's pid and thread ceilings, and this user's process limit.
fn processes(robots: usize) -> Result<(), LimitError> {
    let need = robots as u64 + PROCESSES_BASE;
    let running = std::fs::read_dir("/proc")
        .map(|d| {
            d.filter_map(Result::ok)
                .filter(|e| {
                    e.file_name()
                        .to_string_lossy()
                        .bytes()
                        .all(|b| b.is_ascii_digit())
                })
                .count() as u64
        })
        .unwrap_or(0);
    let checks = [
        (
            read_number("/proc/sys/kernel/pid_max"),
            "kernel.pid_max (less the processes running now)",
            "sysctl -w kernel.pid_max=4194304",
        ),
        (
            read_number("/proc/sys/kernel/threads-max"),
            "kernel.threads-max (less the processes running now)",
            "sysctl -w kernel.threads-max=...",
        ),
    ];
    for (limit, what, how) in checks {
        if let Some(limit) = limit {
            if limit.saturating_sub(running) < need {
                return Err(LimitError::Processes {
                    robots,
                    need,
                    what,
                    limit,
                    how,
                });
            }
        }
    }
    let (soft, _) = rlimit(libc::RLIMIT_NPROC);
    // SAFETY: geteuid cannot fail.
    let root = unsafe { libc::geteuid() } == 0;
    if !root && soft != libc::RLIM_INFINITY && soft < need + running {
        return Err(LimitError::Processes {
            robots,
            need,
            what: "this user's process limit (RLIMIT_NPROC)",
            limit: soft,
            how: "`ulimit -u` or an `nproc` line in /etc/security/limits.conf",
        });
    }
    Ok(())
}

/// Free space on the shared-memory file system.
fn shared_memory(robots: usize) -> Result<(), LimitError> {
    let need = SHM_BYTES_BASE + SHM_BYTES_PER_AGENT * robots as u64;
    let Ok(path) = std::ffi::CString::new(SHM_MOUNT) else {
        return Ok(());
    };
    // SAFETY: an all-zero statvfs is a valid value to write into.
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: a valid C string and a valid statvfs to write into.
    if unsafe { libc::statvfs(path.as_ptr(), &mut st) } != 0 {
        return Ok(());
    }
    let free = st.f_bavail * st.f_frsize;
    if free < need {
        return Err(LimitError::SharedMemory {
            robots,
            need_mib: need >> 20,
            free_mib: free >> 20,
        });
    }
    Ok(())
}

/// Checks every limit a run of `robots` agents meets, raising the descriptor limit on the way.
pub fn check_and_raise(robots: usize) -> Result<Granted, LimitError> {
    let granted = descriptors(robots)?;
    processes(robots)?;
    shared_memory(robots)?;
    Ok(granted)
}
