//! The decision service's child process: started with `--decide --setup FILE`, asked a batch
//! of Looks on its standard input, answering the decisions on its standard output, within a
//! deadline per batch. Owns the pipe, the deadline and the child's end; knows no Look's meaning.

use crate::wire::{self, WireError};
use std::io::{Read, Write};
use std::os::fd::AsRawFd;
use std::path::PathBuf;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

/// How long a program may take to answer one batch (from the first byte asked to the last
/// byte answered) before it counts as hung.
pub const BATCH_DEADLINE: Duration = Duration::from_secs(10);
/// The flag a program is started with to serve decisions instead of joining a run.
pub const DECIDE_FLAG: &str = "--decide";

#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    #[error("could not start the decision service `{command}`: {source}")]
    Spawn {
        command: String,
        source: std::io::Error,
    },
    #[error("could not write the decision service's setup file {path}: {source}")]
    Setup {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("the decision service `{command}` ended ({status}) while deciding {look}")]
    Ended {
        command: String,
        status: String,
        look: String,
    },
    #[error(
        "the decision service `{command}` did not answer within {} s while deciding {look}",
        BATCH_DEADLINE.as_secs()
    )]
    Hung { command: String, look: String },
    #[error("the decision service `{command}` answered garbage while deciding {look}: {why}")]
    Garbage {
        command: String,
        look: String,
        why: WireError,
    },
    #[error("the decision service `{command}` is not a function: it decided {first} and then {second} for {look}")]
    NotAFunction {
        command: String,
        look: String,
        first: String,
        second: String,
    },
    #[error("the decision service was stopped while still asked")]
    Stopped,
    #[error("the decision service `{command}`: {why}")]
    Pipe {
        command: String,
        why: std::io::Error,
    },
}

/// One running program answering decisions. Dropping it ends the program (its standard input
/// closes; it is killed if it does not go).
pub struct DecisionService {
    command: String,
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: ChildStdout,
    setup_dir: PathBuf,
}

/// A private folder for the setup file, made here (never one that was there before).
fn private_dir() -> std::io::Result<PathBuf> {
    use std::os::unix::fs::DirBuilderExt;
    let base = std::env::temp_dir();
    let pid = std::process::id();
    for k in 0..1000u32 {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let dir = base.join(format!("robots-decide-{pid}-{nanos:08x}-{k}"));
        match std::fs::DirBuilder::new().mode(0o700).create(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::other("no fresh folder for the setup file"))
}

fn set_nonblocking(fd: i32) -> std::io::Result<()> {
    // SAFETY: fcntl on a descriptor this process owns, with integer arguments only.
    let flags = unsafe { libc::fcntl(fd, libc::F_GETFL) };
    if flags < 0 || unsafe { libc::fcntl(fd, libc::F_SETFL, flags | libc::O_NONBLOCK) } < 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

impl DecisionService {
    /// Starts `command` (program and arguments) with `--decide --setup FILE`, FILE holding
    /// `setup_json` (the agents' setup of `docs/wire-abi.md`).
    pub fn start(command: &[String], setup_json: &str) -> Result<DecisionService, ServiceError> {
        let shown = command.join(" ");
        let (program, args) = command.split_first().ok_or_else(|| ServiceError::Spawn {
            command: shown.clone(),
            source: std::io::Error::other("an empty command"),
        })?;
        let setup_dir = private_dir().map_err(|source| ServiceError::Setup {
            path: std::env::temp_dir(),
            source,
        })?;
        let setup = setup_dir.join("setup.json");
        let written = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&setup)
            .and_then(|mut f| f.write_all(setup_json.as_bytes()));
        if let Err(source) = written {
            let _ = std::fs::remove_dir_all(&setup_dir);
            return Err(ServiceError::Setup {
                path: setup,
                source,
            });
        }
        let spawned = Command::new(program)
            .args(args)
            .arg(DECIDE_FLAG)
            .arg("--setup")
            .arg(&setup)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn();
        let mut child = match spawned {
            Ok(c) => c,
            Err(source) => {
                let _ = std::fs::remove_dir_all(&setup_dir);
                return Err(ServiceError::Spawn {
                    command: shown,
                    source,
                });
            }
        };
        let (Some(stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
            let _ = child.kill();
            let _ = child.wait();
            let _ = std::fs::remove_dir_all(&setup_dir);
            return Err(ServiceError::Spawn {
                command: shown,
                source: std::io::Error::other("no pipes to the program"),
            });
        };
        let pipe = |why| ServiceError::Pipe {
            command: shown.clone(),
            why,
        };
        set_nonblocking(stdin.as_raw_fd()).map_err(pipe)?;
        set_nonblocking(stdout.as_raw_fd()).map_err(pipe)?;
        tracing::debug!(command = %shown, pid = child.id(), "decision service started");
        Ok(DecisionService {
            command: shown,
            child,
            stdin: Some(stdin),
            stdout,
            setup_dir,
        })
    }

    pub fn command(&self) -> &str {
        &self.command
    }

    /// Asks one batch: `body` holds `count` Looks (`wire::push_look`); the decisions' bytes
    /// come back checked for length and header. `describe(i)` names Look i in an error (the
    /// first Look of the batch where no one Look is to blame).
    pub fn ask(
        &mut self,
        count: usize,
        body: &[u8],
        describe: &dyn Fn(usize) -> String,
    ) -> Result<Vec<algorithm::Decision>, ServiceError> {
        let mut request = wire::header(wire::ASK_MAGIC, count, body.len()).to_vec();
        request.extend_from_slice(body);
        let deadline = Instant::now() + BATCH_DEADLINE;
        let mut answer = vec![0u8; wire::HEADER_BYTES];
        let mut got = 0usize;
        let mut sent = 0usize;
        let mut body_len = None;
        loop {
            let want = wire::HEADER_BYTES + body_len.unwrap_or(0);
            if body_len.is_some() && got == want {
                break;
            }
            if body_len.is_none() && got == wire::HEADER_BYTES {
                let mut h = [0u8; wire::HEADER_BYTES];
                h.copy_from_slice(&answer[..wire::HEADER_BYTES]);
                let len =
                    wire::answer_header(&h, count).map_err(|why| self.garbage(describe(0), why))?;
                answer.resize(wire::HEADER_BYTES + len, 0);
                body_len = Some(len);
                continue;
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(ServiceError::Hung {
                    command: self.command.clone(),
                    look: describe(0),
                });
            }
            let (readable, writable) = self.wait(sent < request.len(), left, describe)?;
            if writable {
                sent += self.write_some(&request[sent..], describe)?;
            }
            if readable {
                let end = answer.len();
                match self.stdout.read(&mut answer[got..end]) {
                    Ok(0) => return Err(self.ended(describe(0))),
                    Ok(n) => got += n,
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                    Err(why) => return Err(self.pipe(why)),
                }
            }
        }
        if sent < request.len() {
            // It answered before reading the whole batch: it cannot have decided every Look.
            return Err(self.garbage(
                describe(0),
                WireError::Body {
                    got: 0,
                    want: body.len(),
                },
            ));
        }
        wire::decisions(&answer[wire::HEADER_BYTES..]).map_err(|why| {
            let index = match why {
                WireError::MoveCode { index, .. } | WireError::Reserved { index, .. } => index,
                _ => 0,
            };
            self.garbage(describe(index), why)
        })
    }

    /// Waits until the answer pipe has bytes (or closed) and, if `writing`, until the ask pipe
    /// has room: (readable, writable).
    fn wait(
        &mut self,
        writing: bool,
        left: Duration,
        describe: &dyn Fn(usize) -> String,
    ) -> Result<(bool, bool), ServiceError> {
        let stdin_fd = self.stdin.as_ref().map_or(-1, |s| s.as_raw_fd());
        let mut fds = [
            libc::pollfd {
                fd: self.stdout.as_raw_fd(),
                events: libc::POLLIN,
                revents: 0,
            },
            libc::pollfd {
                fd: if writing { stdin_fd } else { -1 },
                events: libc::POLLOUT,
                revents: 0,
            },
        ];
        let ms = left.as_millis().clamp(1, i32::MAX as u128) as i32;
        // SAFETY: poll on two pollfd structs this frame owns; a negative fd is ignored.
        let n = unsafe { libc::poll(fds.as_mut_ptr(), 2, ms) };
        if n < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::Interrupted {
                return Ok((false, false));
            }
            return Err(self.pipe(e));
        }
        let closed = libc::POLLERR | libc::POLLHUP;
        if writing && fds[1].revents & closed != 0 && fds[0].revents & libc::POLLIN == 0 {
            return Err(self.ended(describe(0)));
        }
        Ok((
            fds[0].revents & (libc::POLLIN | libc::POLLHUP) != 0,
            fds[1].revents & libc::POLLOUT != 0,
        ))
    }

    fn write_some(
        &mut self,
        bytes: &[u8],
        describe: &dyn Fn(usize) -> String,
    ) -> Result<usize, ServiceError> {
        let Some(stdin) = self.stdin.as_mut() else {
            return Err(self.ended(describe(0)));
        };
        match stdin.write(bytes) {
            Ok(n) => Ok(n),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Ok(0),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => Ok(0),
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(self.ended(describe(0))),
            Err(why) => Err(self.pipe(why)),
        }
    }

    fn ended(&mut self, look: String) -> ServiceError {
        // It closed its end: give it a moment to be reaped, so that its status can be told.
        let mut status = None;
        for _ in 0..50 {
            if let Ok(Some(s)) = self.child.try_wait() {
                status = Some(s.to_string());
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        ServiceError::Ended {
            command: self.command.clone(),
            status: status.unwrap_or_else(|| "its output closed".into()),
            look,
        }
    }

    fn garbage(&self, look: String, why: WireError) -> ServiceError {
        ServiceError::Garbage {
            command: self.command.clone(),
            look,
            why,
        }
    }

    fn pipe(&self, why: std::io::Error) -> ServiceError {
        ServiceError::Pipe {
            command: self.command.clone(),
            why,
        }
    }
}

/// How long a program may take to leave once its input closed, before it is killed.
const EXIT_GRACE: Duration = Duration::from_millis(500);

impl Drop for DecisionService {
    fn drop(&mut self) {
        drop(self.stdin.take());
        let until = Instant::now() + EXIT_GRACE;
        while Instant::now() < until {
            if let Ok(Some(_)) = self.child.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        let _ = std::fs::remove_dir_all(&self.setup_dir);
    }
}
