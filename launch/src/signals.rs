//! SIGINT and SIGTERM as a flag: set by the signal, polled by whoever must stop (a run's
//! supervisor, at any moment of its start-up too; a batch; an all-starts sweep). The handler
//! only stores to an atomic; nothing else runs in signal context.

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
