//! The multi-host tests' networks (`launch::hosts::netns`), with the tests' policy: where
//! namespaces cannot be made, CI (`CI=true`) fails and a developer's machine skips, saying so.

pub use launch::hosts::netns::{namespaces, NamespaceNet, WorkerInNamespace};

/// `hosts` namespaces on one bridge, or `None` (said on standard error) where this machine does
/// not let us make them, outside CI.
pub fn test_net(hosts: usize) -> Option<NamespaceNet> {
    match NamespaceNet::make(hosts) {
        Ok(net) => Some(net),
        Err(e) => {
            assert!(!crate::in_ci(), "cannot make the test network in CI: {e}");
            eprintln!("SKIPPED: cannot make network namespaces here ({e}); run as root");
            None
        }
    }
}

/// A worker in host `h` of `net`.
pub fn worker_in(
    net: &NamespaceNet,
    h: usize,
    port: u16,
    secret: &std::path::Path,
) -> WorkerInNamespace {
    WorkerInNamespace::start(
        net,
        h,
        port,
        &crate::bin_dir().join("launch"),
        secret,
        &std::env::temp_dir(),
    )
    .expect("a worker in its namespace")
}
