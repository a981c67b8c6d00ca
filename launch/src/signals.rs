//! SIGINT and SIGTERM as a flag: set by the signal, polled by whoever must stop (a run's
//! supervisor, at any moment of its start-up too; a batch; an all-starts sweep); and SIGCHLD as
//! a flag, so that the supervisor looks for ended processes only when one ended. The handlers
//! only store to an atomic; nothing else runs in signal context.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

static STOP: OnceLock<Arc<AtomicBool>> = OnceLock::new();

extern "C" fn on_stop_signal(_: libc::c_int) {
    // Only an atomic store: async-signal-safe.
    if let Some(flag) = STOP.get() {
        flag.store(true, Ordering::Relaxed);
    }
}

/// The flag that SIGINT and SIGTERM set (the handler is installed on the first call). It is
/// installed without `SA_RESTART`, so that a blocked system call is interrupted rather than
/// restarted and a signal always works.
pub fn stop_flag() -> Arc<AtomicBool> {
    let flag = STOP
        .get_or_init(|| Arc::new(AtomicBool::new(false)))
        .clone();
    // SAFETY: a zeroed sigaction with our handler and an empty mask; the handler only stores
    // to an atomic.
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = on_stop_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
        libc::sigemptyset(&mut sa.sa_mask);
        sa.sa_flags = 0;
        libc::sigaction(libc::SIGINT, &sa, std::ptr::null_mut());
        libc::sigaction(libc::SIGTERM, &sa, std::ptr::null_mut());
    }
    flag
}

/// Whether SIGINT or SIGTERM arrived since the flag was installed.
pub fn stop_requested() -> bool {
    STOP.get().is_some_and(|f| f.load(Ordering::Relaxed))
}

static CHILD_ENDED: AtomicBool = AtomicBool::new(false);
static CHILD_WATCH: OnceLock<bool> = OnceLock::new();

/// Starts noting SIGCHLD (once per process; later calls do nothing). Until it has been called,
/// `child_may_have_ended` always says yes. The action is added beside any other (tokio's child
/// reaper registers through the same registry), so nothing else stops hearing the signal.
pub fn watch_children() {
    CHILD_WATCH.get_or_init(|| {
        // SAFETY: the action only stores to an atomic (async-signal-safe).
        let r = unsafe {
            signal_hook_registry::register(libc::SIGCHLD, || {
                CHILD_ENDED.store(true, Ordering::Relaxed)
            })
        };
        r.is_ok()
    });
}

/// Whether a child process may have ended (or stopped) since the last call: SIGCHLD arrived, or
/// SIGCHLD is not watched. Clears the flag.
pub fn child_may_have_ended() -> bool {
    let watched = CHILD_WATCH.get().copied().unwrap_or(false);
    CHILD_ENDED.swap(false, Ordering::Relaxed) || !watched
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sigchld_is_noted() {
        watch_children();
        assert_eq!(CHILD_WATCH.get(), Some(&true), "SIGCHLD is watched");
        let mut c = std::process::Command::new("true").spawn().unwrap();
        c.wait().unwrap();
        // (Other tests of this binary may end children too: only the "yes" is certain.)
        assert!(child_may_have_ended(), "the child's end was noted");
    }
}
