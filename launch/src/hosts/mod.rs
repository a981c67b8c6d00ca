//! Runs across hosts: the hosts file (`launch run --hosts`), the host secret, which robots go
//! to which worker, the orders between a launcher and its workers, the worker's loop and its
//! network faults, and the launcher's side of its workers. The world-server and the scheduler
//! stay with the launcher; nothing here decides a rule of the model.

pub mod netns;
pub mod network;
pub mod orders;
pub mod remote;
pub mod worker;

use serde::Deserialize;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use thiserror::Error;

pub use worker::HOST_SECRET_ENV;

/// The most bytes of a hosts file or a secret file read.
const MAX_FILE_BYTES: u64 = 1 << 20;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct HostsFileToml {
    /// The host secret's file (relative to the hosts file); else `ROBOTS_HOST_SECRET`.
    #[serde(default)]
    secret_file: Option<PathBuf>,
    #[serde(default)]
    workers: Vec<WorkerToml>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WorkerToml {
    endpoint: String,
    #[serde(default)]
    robots: Option<usize>,
}

/// A checked hosts file.
#[derive(Clone, Debug)]
pub struct HostsPlan {
    pub workers: Vec<WorkerPlan>,
    /// The host secret (never printed).
    pub secret: Vec<u8>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct WorkerPlan {
    pub endpoint: String,
    /// The robot slots this worker runs.
    pub slots: Vec<u32>,
}

#[derive(Debug, Error)]
pub enum HostsError {
    #[error("{file}: {detail}")]
    File { file: PathBuf, detail: String },
    #[error("{file}: {field}: {detail}")]
    Field {
        file: PathBuf,
        field: String,
        detail: String,
    },
}

/// A secret file: opened once, never through a link, and checked as opened (no race between
/// the check and the read): a regular file of this process's user that no one else may read.
fn read_secret_file(path: &Path) -> Result<Vec<u8>, String> {
    use std::io::Read;
    use std::os::unix::fs::OpenOptionsExt;
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK | libc::O_CLOEXEC)
        .open(path)
        .map_err(|e| match e.raw_os_error() {
            Some(libc::ELOOP) => "is a symbolic link: name the secret file itself".to_string(),
            _ => format!("cannot be read: {e}"),
        })?;
    let meta = file
        .metadata()
        .map_err(|e| format!("cannot be read: {e}"))?;
    if !meta.is_file() {
        return Err("is not a regular file".into());
    }
    // SAFETY: geteuid has no preconditions.
    let me = unsafe { libc::geteuid() };
    if meta.uid() != me {
        return Err(format!(
            "holds a secret but belongs to user {} (this process runs as user {me}): a secret \
             file must be its reader's own",
            meta.uid()
        ));
    }
    if meta.mode() & 0o077 != 0 {
        return Err(format!(
            "holds a secret but others may read it (mode {:o}): chmod 600 it",
            meta.mode() & 0o777
        ));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(format!("is larger than {MAX_FILE_BYTES} bytes"));
    }
    let mut bytes = Vec::new();
    file.take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("cannot be read: {e}"))?;
    Ok(bytes)
}

/// The host secret: a file's contents (trailing newline dropped), or the environment's.
pub fn secret_from(file: Option<&Path>) -> Result<Vec<u8>, String> {
    let secret = match file {
        Some(p) => {
            let mut b = read_secret_file(p).map_err(|e| format!("{}: {e}", p.display()))?;
            while b.last().is_some_and(|c| c.is_ascii_whitespace()) {
                b.pop();
            }
            b
        }
        None => std::env::var(HOST_SECRET_ENV)
            .map_err(|_| format!("no host secret: give a secret file or set {HOST_SECRET_ENV}"))?
            .into_bytes(),
    };
    if secret.len() < 16 {
        return Err("the host secret is shorter than 16 bytes".into());
    }
    Ok(secret)
}

impl HostsPlan {
    /// Reads `path` and shares `robots` among its workers (each worker's `robots`, the rest
    /// evenly over those without, in the file's order).
    pub fn from_path(path: &Path, robots: usize) -> Result<HostsPlan, HostsError> {
        let file = || path.to_path_buf();
        let text = model::input_file::read_regular_text(path, MAX_FILE_BYTES).map_err(|e| {
            HostsError::File {
                file: file(),
                detail: e.to_string(),
            }
        })?;
        let t: HostsFileToml = toml::from_str(&text).map_err(|e| HostsError::File {
            file: file(),
            detail: e.to_string(),
        })?;
        let field = |field: String, detail: String| HostsError::Field {
            file: file(),
            field,
            detail,
        };
        if t.workers.is_empty() {
            return Err(field("workers".into(), "no [[workers]] given".into()));
        }
        for (i, w) in t.workers.iter().enumerate() {
            if network::tcp_address(&w.endpoint).is_none() {
                return Err(field(
                    format!("workers[{i}].endpoint"),
                    format!("{:?} is not tcp/HOST:PORT", w.endpoint),
                ));
            }
            if t.workers[..i].iter().any(|o| o.endpoint == w.endpoint) {
                return Err(field(
                    format!("workers[{i}].endpoint"),
                    "named twice".into(),
                ));
            }
        }
        let shares = share(&t.workers, robots).map_err(|(i, d)| field(i, d))?;
        let secret_path = t.secret_file.map(|p| {
            if p.is_absolute() {
                p
            } else {
                path.parent().unwrap_or(Path::new(".")).join(p)
            }
        });
        let secret = secret_from(secret_path.as_deref())
            .map_err(|detail| field("secret_file".into(), detail))?;
        // The shares sum to `robots`, which names u32 slots.
        if u32::try_from(robots).is_err() {
            return Err(field(
                "robots".into(),
                format!("{robots} robots are more than the slots a run can name"),
            ));
        }
        let mut next = 0u32;
        let workers = t
            .workers
            .into_iter()
            .zip(shares)
            .map(|(w, k)| {
                let end = next + k as u32;
                let slots = (next..end).collect();
                next = end;
                WorkerPlan {
                    endpoint: w.endpoint,
                    slots,
                }
            })
            .collect();
        Ok(HostsPlan { workers, secret })
    }
}

/// How many robots each worker takes; `Err((field, why))`. Sums are checked: shares that
/// overflow are refused, never wrapped.
fn share(workers: &[WorkerToml], robots: usize) -> Result<Vec<usize>, (String, String)> {
    let too_many = |taken: String| {
        (
            "workers[].robots".to_string(),
            format!("the workers take {taken} robots; the scenario has {robots}"),
        )
    };
    let fixed = workers
        .iter()
        .filter_map(|w| w.robots)
        .try_fold(0usize, usize::checked_add)
        .ok_or_else(|| too_many("more than 2^64".into()))?;
    let free = workers.iter().filter(|w| w.robots.is_none()).count();
    if fixed > robots || (free == 0 && fixed != robots) {
        return Err(too_many(fixed.to_string()));
    }
    let rest = robots - fixed;
    let mut k = 0;
    Ok(workers
        .iter()
        .map(|w| {
            w.robots.unwrap_or_else(|| {
                k += 1;
                rest / free + usize::from(k <= rest % free)
            })
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;
    use std::os::unix::fs::PermissionsExt;

    fn write(dir: &Path, name: &str, text: &str, mode: u32) -> PathBuf {
        let p = dir.join(name);
        let mut f = std::fs::File::create(&p).unwrap();
        f.write_all(text.as_bytes()).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(mode)).unwrap();
        p
    }

    fn temp() -> PathBuf {
        let d = std::env::temp_dir().join(format!(
            "hosts-test-{}-{}",
            std::process::id(),
            rand::random::<u32>()
        ));
        std::fs::create_dir(&d).unwrap();
        d
    }

    #[test]
    fn robots_are_shared_in_order_with_the_fixed_shares_kept() {
        let d = temp();
        write(&d, "s", "0123456789abcdef-secret\n", 0o600);
        let p = write(
            &d,
            "h.toml",
            "secret_file = \"s\"\n[[workers]]\nendpoint = \"tcp/127.0.0.2:1\"\n\
             [[workers]]\nendpoint = \"tcp/127.0.0.3:1\"\nrobots = 3\n\
             [[workers]]\nendpoint = \"tcp/127.0.0.4:1\"\n",
            0o644,
        );
        let plan = HostsPlan::from_path(&p, 10).unwrap();
        let sizes: Vec<usize> = plan.workers.iter().map(|w| w.slots.len()).collect();
        assert_eq!(sizes, [4, 3, 3]);
        assert_eq!(plan.workers[1].slots, [4, 5, 6]);
        assert_eq!(plan.secret, b"0123456789abcdef-secret");
        std::fs::remove_dir_all(d).unwrap();
    }

    #[test]
    fn a_secret_file_of_another_user_or_behind_a_link_is_refused() {
        let d = temp();
        let theirs = write(&d, "theirs", "0123456789abcdef-secret", 0o600);
        let c = std::ffi::CString::new(theirs.to_str().unwrap()).unwrap();
        // SAFETY: a valid path; gives the file to user 4242 (the tests run as root).
        assert_eq!(unsafe { libc::chown(c.as_ptr(), 4242, 4242) }, 0);
        let e = secret_from(Some(&theirs)).unwrap_err();
        assert!(e.contains("belongs to user 4242"), "{e}");
        let mine = write(&d, "mine", "0123456789abcdef-secret", 0o600);
        let link = d.join("link");
        std::os::unix::fs::symlink(&mine, &link).unwrap();
        let e = secret_from(Some(&link)).unwrap_err();
        assert!(e.contains("symbolic link"), "{e}");
        assert_eq!(
            secret_from(Some(&mine)).unwrap(),
            b"0123456789abcdef-secret"
        );
        std::fs::remove_dir_all(d).unwrap();
    }

    #[test]
    fn bad_hosts_files_name_the_field() {
        let d = temp();
        write(&d, "open", "0123456789abcdef-secret", 0o644);
        write(&d, "s", "0123456789abcdef-secret", 0o600);
        for (text, field) in [
            ("secret_file = \"s\"\n", "workers"),
            (
                "secret_file = \"s\"\n[[workers]]\nendpoint = \"udp/127.0.0.5:5\"\n",
                "workers[0].endpoint",
            ),
            (
                "secret_file = \"s\"\n[[workers]]\nendpoint = \"tcp/127.0.0.5:5\"\nrobots = 99\n",
                "workers[].robots",
            ),
            (
                "secret_file = \"open\"\n[[workers]]\nendpoint = \"tcp/127.0.0.5:5\"\n",
                "secret_file",
            ),
            (
                "[[workers]]\nendpoint = \"tcp/127.0.0.5:5\"\nport = 3\n",
                "port",
            ),
            (
                "secret_file = \"s\"\n[[workers]]\nendpoint = \"tcp/127.0.0.5:5\"\n\
                 robots = 9223372036854775807\n[[workers]]\nendpoint = \"tcp/127.0.0.6:5\"\n\
                 robots = 9223372036854775807\n[[workers]]\nendpoint = \"tcp/127.0.0.7:5\"\n\
                 robots = 12\n",
                "workers[].robots",
            ),
        ] {
            let p = write(&d, "h.toml", text, 0o644);
            let e = HostsPlan::from_path(&p, 10).unwrap_err().to_string();
            assert!(e.contains(field) && e.contains("h.toml"), "{text}: {e}");
            std::fs::remove_file(p).unwrap();
        }
        std::fs::remove_dir_all(d).unwrap();
    }
}
