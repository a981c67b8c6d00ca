//! The files one multi-process run owns: its marker and iceoryx2 domain in `/dev/shm` and its
//! work folder in the temp directory. They are created exclusively (never through a planted
//! name or link), with owner-only permissions, and stamped with a random token; clean-up removes
//! a path only after checking, without following links, that it is a real directory or regular
//! file owned by this user and stamped by a run. It must not remove anything else.

use messages::Domain;
use std::fs::{DirBuilder, OpenOptions};
use std::io::Write;
use std::os::fd::AsRawFd;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};
use thiserror::Error;
use tracing::{debug, warn};

/// Where every run keeps its shared memory (tmpfs; the iceoryx2 domain's root lives here).
pub const SHM_DIR: &str = "/dev/shm";
/// The name of the stamp file inside a run's folders: it holds the run's token.
const STAMP: &str = ".robots-run-stamp";
/// A marker is a few dozen bytes; anything larger is not ours.
const MAX_MARKER_BYTES: u64 = 256;

#[derive(Debug, Error)]
pub enum RunFilesError {
    #[error("creating {path}: {cause}")]
    Create {
        path: PathBuf,
        cause: std::io::Error,
    },
}

/// The files of one run, removed on `remove` (or when dropped).
#[derive(Debug)]
pub struct RunFiles {
    pub id: String,
    pub token: u64,
    /// The launcher's work folder: setup files, journal, summaries, traces (0700).
    pub work: PathBuf,
    marker: PathBuf,
    /// The marker held open under a shared `flock` and lent to every process of the run, so
    /// that the lock lasts as long as the last of them (see `run_has_live_processes`).
    marker_lock: Option<std::fs::File>,
    domain: Domain,
    /// Keep the work folder at the end (a damaged journal the user must see).
    keep_work: bool,
    removed: bool,
}

fn create_err(path: &Path) -> impl FnOnce(std::io::Error) -> RunFilesError + '_ {
    move |cause| RunFilesError::Create {
        path: path.to_path_buf(),
        cause,
    }
}

/// `mkdir` with mode 0700 that fails if anything (a file, a folder, a link) has the name.
fn create_private_dir(path: &Path, token: u64) -> Result<(), RunFilesError> {
    DirBuilder::new()
        .mode(0o700)
        .create(path)
        .map_err(create_err(path))?;
    write_private_file(&path.join(STAMP), token.to_string().as_bytes())
}

/// Creates a new file with mode 0600 holding `bytes`, and returns it open (read and write);
/// fails if the name exists (a planted link included).
fn create_private_file(path: &Path, bytes: &[u8]) -> Result<std::fs::File, RunFilesError> {
    let mut f = OpenOptions::new()
        .read(true)
        .write(true)
        .create_new(true)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)
        .map_err(create_err(path))?;
    f.write_all(bytes).map_err(create_err(path))?;
    Ok(f)
}

/// Creates a new file with mode 0600; fails if the name exists (a planted link included).
pub fn write_private_file(path: &Path, bytes: &[u8]) -> Result<(), RunFilesError> {
    create_private_file(path, bytes).map(drop)
}

/// Writes a run's marker (`pid start token`) as a new 0600 file and keeps it open under a shared
/// `flock`, the lock a later run's clean-up must take exclusively before it removes anything.
fn create_locked_marker(
    path: &Path,
    pid: u32,
    start: u64,
    token: u64,
) -> Result<std::fs::File, RunFilesError> {
    let f = create_private_file(path, format!("{pid} {start} {token}\n").as_bytes())?;
    // SAFETY: flock on a descriptor this function owns.
    if unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_SH) } != 0 {
        return Err(create_err(path)(std::io::Error::last_os_error()));
    }
    Ok(f)
}

/// Whether some process still holds the shared lock of the run whose marker is `path`: its
/// launcher died, but processes it started (or that those started) are still running and may
/// still write into the run's folders, so the run is not stale yet. A marker that cannot be
/// opened without following a link counts as held (nothing is removed on its word).
fn run_has_live_processes(path: &Path) -> bool {
    let Ok(f) = OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .open(path)
    else {
        return true;
    };
    // SAFETY: flock on a descriptor this function owns; the lock ends when `f` is closed.
    unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) != 0 }
}

/// The start time of process `pid` in clock ticks since boot (`/proc/PID/stat`, field 22), which
/// tells a live launcher from a later process that got the same pid.
fn process_start_time(pid: i32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) may hold spaces and parentheses: count from the last ')'.
    let rest = &stat[stat.rfind(')')? + 1..];
    rest.split_whitespace().nth(19)?.parse().ok()
}

fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() }
}

impl RunFiles {
    /// A new run: a fresh id, its marker, the iceoryx2 root folder and the work folder under
    /// `temp`, each created exclusively with owner-only permissions.
    pub fn create(temp: &Path) -> Result<RunFiles, RunFilesError> {
        let pid = std::process::id();
        let token: u64 = rand::random();
        let id = format!("{pid}x{:08x}", token as u32);
        let marker = marker_path(&id);
        let start = process_start_time(pid as i32).unwrap_or(0);
        let marker_lock = create_locked_marker(&marker, pid, start, token)?;
        messages::lifecycle::lend_to_children(marker_lock.as_raw_fd());
        let domain = Domain::for_run(&id);
        let mut files = RunFiles {
            work: temp.join(format!("robots-run-{id}")),
            id,
            token,
            marker,
            marker_lock: Some(marker_lock),
            domain,
            keep_work: false,
            removed: false,
        };
        create_private_dir(&root_dir(&files.domain), token)?;
        create_private_dir(&files.work, token)?;
        files.removed = false;
        Ok(files)
    }

    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// Keeps the work folder when the run's files are removed (its path is reported).
    pub fn keep_work_folder(&mut self) {
        self.keep_work = true;
    }

    /// iceoryx2 creates its node-counter segment readable and writable by everyone: make it the
    /// owner's only, like the rest of the run's shared memory.
    pub fn restrict_shared_memory(&self) {
        for path in prefixed_files(&self.domain.prefix) {
            if let Ok(meta) = std::fs::symlink_metadata(&path) {
                if meta.is_file() && meta.uid() == euid() && meta.mode() & 0o077 != 0 {
                    use std::os::unix::fs::PermissionsExt;
                    let _ = std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600));
                }
            }
        }
    }

    /// Removes the run's shared memory, its work folder (unless kept) and its marker.
    pub fn remove(&mut self) {
        if self.removed {
            return;
        }
        self.removed = true;
        remove_domain_files(&self.domain, self.token);
        if !self.keep_work {
            remove_stamped_dir(&self.work, self.token);
        }
        remove_owned_file(&self.marker);
        if let Some(lock) = self.marker_lock.take() {
            messages::lifecycle::take_back_from_children(lock.as_raw_fd());
        }
    }
}

impl Drop for RunFiles {
    fn drop(&mut self) {
        self.remove();
    }
}

fn marker_path(id: &str) -> PathBuf {
    Path::new(SHM_DIR).join(format!("robots-run-{id}.launcher"))
}

/// The domain's root folder, without the trailing slash iceoryx2 wants (a trailing slash makes
/// the file system follow a link with that name).
fn root_dir(domain: &Domain) -> PathBuf {
    let s = domain.root.to_string_lossy();
    PathBuf::from(s.trim_end_matches('/'))
}

fn prefixed_files(prefix: &str) -> Vec<PathBuf> {
    let Ok(dir) = std::fs::read_dir(SHM_DIR) else {
        return Vec::new();
    };
    dir.flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
        .map(|e| e.path())
        .collect()
}

/// Removes `path` if it is a regular file (not a link) owned by this user.
fn remove_owned_file(path: &Path) -> bool {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_file() && m.uid() == euid() => std::fs::remove_file(path).is_ok(),
        Ok(_) => {
            warn!(path = %path.display(), "not removed: not a regular file of this user");
            false
        }
        Err(_) => false,
    }
}

/// Removes `path` and everything under it if it is a real folder (not a link) owned by this user
/// whose stamp holds `token`. The removal itself never follows links (`remove_dir_all` removes a
/// link, not its target, and the path has no trailing slash).
fn remove_stamped_dir(path: &Path, token: u64) -> bool {
    let Ok(meta) = std::fs::symlink_metadata(path) else {
        return false;
    };
    if !meta.is_dir() || meta.uid() != euid() {
        warn!(path = %path.display(), "not removed: not a folder of this user (a link?)");
        return false;
    }
    let stamp = std::fs::symlink_metadata(path.join(STAMP))
        .ok()
        .filter(|m| m.is_file() && m.len() <= MAX_MARKER_BYTES)
        .and_then(|_| std::fs::read_to_string(path.join(STAMP)).ok());
    if stamp.as_deref().map(str::trim) != Some(token.to_string().as_str()) {
        warn!(path = %path.display(), "not removed: it is not stamped by this run");
        return false;
    }
    std::fs::remove_dir_all(path).is_ok()
}

fn remove_domain_files(domain: &Domain, token: u64) {
    remove_stamped_dir(&root_dir(domain), token);
    for path in prefixed_files(&domain.prefix) {
        remove_owned_file(&path);
    }
}

/// Removes the domains of earlier runs whose launcher died (SIGKILL leaves them behind). A
/// marker is trusted only if it is a small regular file of this user naming a launcher that no
/// longer runs (pid and start time), and a folder only if it carries the marker's token.
pub fn clean_stale_runs(temp: &Path) -> usize {
    let Ok(dir) = std::fs::read_dir(SHM_DIR) else {
        return 0;
    };
    let mut cleaned = 0;
    for e in dir.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(id) = name
            .strip_prefix("robots-run-")
            .and_then(|s| s.strip_suffix(".launcher"))
        else {
            continue;
        };
        if !id.chars().all(|c| c.is_ascii_alphanumeric()) {
            continue;
        }
        let path = e.path();
        let Some((pid, start, token)) = read_marker(&path) else {
            debug!(path = %path.display(), "ignoring a marker that is not a run's");
            continue;
        };
        let alive = process_start_time(pid).is_some_and(|s| s == start || start == 0);
        if alive {
            continue;
        }
        if run_has_live_processes(&path) {
            debug!(path = %path.display(), "a dead launcher's processes still run: not yet");
            continue;
        }
        remove_domain_files(&Domain::for_run(id), token);
        remove_stamped_dir(&temp.join(format!("robots-run-{id}")), token);
        remove_owned_file(&path);
        cleaned += 1;
    }
    cleaned
}

/// A marker's pid, launcher start time and token, if it is a small regular file of this user.
fn read_marker(path: &Path) -> Option<(i32, u64, u64)> {
    let meta = std::fs::symlink_metadata(path).ok()?;
    if !meta.is_file() || meta.uid() != euid() || meta.len() > MAX_MARKER_BYTES {
        return None;
    }
    let text = std::fs::read_to_string(path).ok()?;
    let mut parts = text.split_whitespace();
    let pid: i32 = parts.next()?.parse().ok().filter(|p| *p > 0)?;
    let start: u64 = parts.next()?.parse().ok()?;
    let token: u64 = parts.next()?.parse().ok()?;
    Some((pid, start, token))
}

/// The launcher pid a run marker names (for tools and tests that look for a run).
pub fn marker_launcher(path: &Path) -> Option<u32> {
    read_marker(path).map(|(pid, _, _)| pid as u32)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let p = std::env::temp_dir().join(format!(
            "run-files-test-{}-{name}-{:x}",
            std::process::id(),
            rand::random::<u32>()
        ));
        std::fs::create_dir(&p).unwrap();
        p
    }

    #[test]
    fn a_run_creates_private_folders_and_removes_them() {
        let temp = scratch("own");
        let mut files = RunFiles::create(&temp).unwrap();
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&files.work).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o700);
        let root = root_dir(files.domain());
        assert_eq!(
            std::fs::metadata(&root).unwrap().permissions().mode() & 0o777,
            0o700
        );
        std::fs::write(files.work.join("journal.bin"), b"x").unwrap();
        files.remove();
        assert!(!files.work.exists() && !root.exists() && !marker_path(&files.id).exists());
        std::fs::remove_dir_all(&temp).unwrap();
    }

    #[test]
    fn a_planted_link_and_a_forged_marker_delete_nothing() {
        let temp = scratch("plant");
        let victim = scratch("victim");
        std::fs::write(victim.join("precious"), b"keep me").unwrap();
        let id = format!("9{:x}", rand::random::<u32>());
        let link = Path::new(SHM_DIR).join(format!("robots-run-{id}"));
        std::os::unix::fs::symlink(&victim, &link).unwrap();
        let work_link = temp.join(format!("robots-run-{id}"));
        std::os::unix::fs::symlink(&victim, &work_link).unwrap();
        let marker = marker_path(&id);
        // A dead pid, with and without a token.
        std::fs::write(&marker, "2999999\n").unwrap();
        clean_stale_runs(&temp);
        std::fs::write(&marker, "2999999 0 7\n").unwrap();
        clean_stale_runs(&temp);
        assert_eq!(std::fs::read(victim.join("precious")).unwrap(), b"keep me");
        assert!(
            std::fs::symlink_metadata(&link).is_ok(),
            "the link is not ours either"
        );
        // A real folder of a dead run with the wrong stamp is left alone too.
        std::fs::remove_file(&link).unwrap();
        std::fs::create_dir(&link).unwrap();
        std::fs::write(link.join(STAMP), "8").unwrap();
        std::fs::write(&marker, "2999999 0 7\n").unwrap();
        clean_stale_runs(&temp);
        assert!(link.exists());
        // With the right stamp it is a stale run of ours and goes.
        std::fs::write(link.join(STAMP), "7").unwrap();
        std::fs::write(&marker, "2999999 0 7\n").unwrap();
        assert_eq!(clean_stale_runs(&temp), 1);
        assert!(!link.exists() && !marker.exists());
        assert_eq!(std::fs::read(victim.join("precious")).unwrap(), b"keep me");
        let _ = std::fs::remove_file(&work_link);
        std::fs::remove_dir_all(&victim).unwrap();
        std::fs::remove_dir_all(&temp).unwrap();
    }

    #[test]
    fn a_dead_launchers_run_is_not_removed_while_a_process_of_it_holds_the_marker_lock() {
        let temp = scratch("held");
        let id = format!("9{:x}", rand::random::<u32>());
        let root = Path::new(SHM_DIR).join(format!("robots-run-{id}"));
        std::fs::create_dir(&root).unwrap();
        std::fs::write(root.join(STAMP), "7").unwrap();
        let marker = marker_path(&id);
        std::fs::write(&marker, "2999999 0 7\n").unwrap();
        // A process of the run (here: another open description of the marker) still lives.
        let held = std::fs::File::open(&marker).unwrap();
        // SAFETY: flock on a descriptor the test owns.
        assert_eq!(unsafe { libc::flock(held.as_raw_fd(), libc::LOCK_SH) }, 0);
        clean_stale_runs(&temp);
        assert!(
            root.exists() && marker.exists(),
            "a dying run is left alone"
        );
        drop(held);
        clean_stale_runs(&temp);
        assert!(!root.exists() && !marker.exists(), "a dead one goes");
        std::fs::remove_dir_all(&temp).unwrap();
    }

    #[test]
    fn a_runs_marker_lock_is_held_until_its_files_go() {
        let temp = scratch("lock");
        let mut files = RunFiles::create(&temp).unwrap();
        assert!(run_has_live_processes(&files.marker));
        files.remove();
        assert!(!files.marker.exists());
        std::fs::remove_dir_all(&temp).unwrap();
    }

    #[test]
    fn creation_refuses_a_name_that_exists() {
        let temp = scratch("exists");
        let target = temp.join("elsewhere");
        std::os::unix::fs::symlink(&target, temp.join("link")).unwrap();
        assert!(write_private_file(&temp.join("link"), b"x").is_err());
        assert!(!target.exists(), "the link was not followed");
        std::fs::remove_dir_all(&temp).unwrap();
    }
}
