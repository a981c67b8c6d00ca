//! The files a user names on the command line: inputs are regular files only (a FIFO or a
//! device would block or never end), opened without blocking and read with a size cap; outputs
//! are written whole or not at all (a temporary file renamed into place, removed on failure).
//! It interprets no content.

use std::io::Read;
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum InputFileError {
    #[error("{0}")]
    Io(std::io::Error),
    #[error("it is not a regular file (a folder, FIFO or device cannot be read as input)")]
    NotRegular,
    #[error("it is larger than {max} bytes, the most this input may have")]
    TooLarge { max: u64 },
}

/// The whole content of the regular file at `path`, at most `max` bytes.
pub fn read_regular_file(path: &Path, max: u64) -> Result<Vec<u8>, InputFileError> {
    // O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer forever.
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(InputFileError::Io)?;
    let meta = file.metadata().map_err(InputFileError::Io)?;
    if !meta.is_file() {
        return Err(InputFileError::NotRegular);
    }
    if meta.len() > max {
        return Err(InputFileError::TooLarge { max });
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(max + 1)
        .read_to_end(&mut bytes)
        .map_err(InputFileError::Io)?;
    if bytes.len() as u64 > max {
        return Err(InputFileError::TooLarge { max });
    }
    Ok(bytes)
}

/// `read_regular_file` as UTF-8 text.
pub fn read_regular_text(path: &Path, max: u64) -> Result<String, InputFileError> {
    let bytes = read_regular_file(path, max)?;
    String::from_utf8(bytes).map_err(|e| {
        InputFileError::Io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "it is not UTF-8 text (byte {})",
                e.utf8_error().valid_up_to()
            ),
        ))
    })
}

/// What an output path names now, as `write_atomically` sees it (never through a link).
#[derive(Debug, PartialEq)]
enum OutputTarget {
    /// Nothing yet: a new file is linked into place.
    Missing,
    /// A regular file the user named: replaced whole.
    Regular,
    /// A character device or a FIFO the user named: written through, never replaced.
    Stream,
}

fn output_target(path: &Path) -> std::io::Result<OutputTarget> {
    use std::io::{Error, ErrorKind};
    use std::os::unix::fs::FileTypeExt;
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(OutputTarget::Missing),
        Err(e) => return Err(e),
    };
    let t = meta.file_type();
    let refuse = |kind, why: &str| Err(Error::new(kind, why.to_string()));
    if t.is_file() {
        Ok(OutputTarget::Regular)
    } else if t.is_char_device() || t.is_fifo() {
        Ok(OutputTarget::Stream)
    } else if t.is_dir() {
        refuse(ErrorKind::IsADirectory, "it is a folder")
    } else if t.is_symlink() {
        refuse(
            ErrorKind::InvalidInput,
            "it is a symbolic link: an output is never written through a link (name the file \
             itself)",
        )
    } else {
        refuse(
            ErrorKind::InvalidInput,
            "it is a block device or a socket: only a regular file, a character device or a FIFO \
             can be an output",
        )
    }
}

/// Writes `bytes` through to the character device or FIFO at `path` (opened without following
/// a link, without creating or truncating anything).
fn write_through(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    // O_NONBLOCK: a FIFO without a reader fails at once (ENXIO) instead of waiting for one.
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK | libc::O_NOCTTY)
        .open(path)?;
    let meta = file.metadata()?;
    {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        if !(t.is_char_device() || t.is_fifo()) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "it changed while being opened",
            ));
        }
    }
    // Back to blocking writes: a full pipe waits for its reader rather than failing.
    let fd = std::os::fd::AsRawFd::as_raw_fd(&file);
    // SAFETY: fcntl on a descriptor this function owns.
    let flags = unsafe { libc::fcntl(fd, libc::F_GETFL) };
    if flags < 0 || unsafe { libc::fcntl(fd, libc::F_SETFL, flags & !libc::O_NONBLOCK) } < 0 {
        return Err(std::io::Error::last_os_error());
    }
    file.write_all(bytes)
}

/// Writes `bytes` to `path`: a regular file through a new temporary file beside it, renamed
/// into place (a crash never leaves half a file under the name, a failed write leaves no
/// temporary behind); a character device or FIFO the user named is written through and never
/// replaced; a link, a folder, a block device or a socket is refused.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    match output_target(path)? {
        OutputTarget::Stream => write_through(path, bytes),
        OutputTarget::Missing => match write_new_atomically(path, bytes) {
            // Made by someone else since it was looked at: look again (once).
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => match output_target(path)? {
                OutputTarget::Stream => write_through(path, bytes),
                _ => replace_regular(path, bytes),
            },
            other => other,
        },
        OutputTarget::Regular => replace_regular(path, bytes),
    }
}

/// The temporary name beside `path` that its new content is written to first.
fn partial_name(path: &Path) -> std::path::PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.partial", std::process::id()))
}

/// Writes the temporary file beside `path`, then `place`s it; the temporary never stays.
fn write_partial_then(
    path: &Path,
    bytes: &[u8],
    place: impl FnOnce(&Path) -> std::io::Result<()>,
) -> std::io::Result<()> {
    use std::io::Write;
    let tmp = partial_name(path);
    let written = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o666)
        .open(&tmp)
        .and_then(|mut f| f.write_all(bytes))
        .and_then(|()| place(&tmp));
    let _ = std::fs::remove_file(&tmp);
    written
}

/// Renames a new file over the regular file at `path`, but only while it still is one: a
/// device, FIFO or link put there in between is left alone.
fn replace_regular(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_partial_then(path, bytes, |tmp| {
        if output_target(path)? == OutputTarget::Stream {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "it changed into a device or FIFO while being written",
            ));
        }
        std::fs::rename(tmp, path)
    })
}

/// `write_atomically`, but never replaces a file: `AlreadyExists` if `path` is taken (the new
/// file is linked into place, which fails rather than overwrites).
pub fn write_new_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_partial_then(path, bytes, |tmp| std::fs::hard_link(tmp, path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fifo_a_folder_and_a_large_file_are_refused_without_blocking() {
        let dir = std::env::temp_dir().join(format!("input-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir(&dir).unwrap();
        let fifo = dir.join("fifo");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a valid path; creates a FIFO.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        assert!(matches!(
            read_regular_file(&fifo, 100),
            Err(InputFileError::NotRegular)
        ));
        assert!(matches!(
            read_regular_file(&dir, 100),
            Err(InputFileError::NotRegular)
        ));
        let big = dir.join("big");
        std::fs::write(&big, vec![b'x'; 101]).unwrap();
        assert!(matches!(
            read_regular_file(&big, 100),
            Err(InputFileError::TooLarge { max: 100 })
        ));
        assert_eq!(read_regular_file(&big, 101).unwrap().len(), 101);
        // Writing onto a folder fails and leaves no temporary file.
        assert!(write_atomically(&dir, b"x").is_err());
        write_atomically(&big, b"new").unwrap();
        assert_eq!(std::fs::read(&big).unwrap(), b"new");
        no_partial_left(&dir);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// No temporary `.partial` file is left in `dir`.
    fn no_partial_left(dir: &Path) {
        let names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        assert!(names.iter().all(|n| !n.contains("partial")), "{names:?}");
    }

    fn temp_dir(tag: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir(&dir).unwrap();
        dir
    }

    #[test]
    fn a_device_is_written_through_and_a_link_to_one_is_refused_never_replaced() {
        use std::os::unix::fs::FileTypeExt;
        let dir = temp_dir("output-device-test");
        // A character device of our own (the null device's numbers): the tests run as root.
        let dev = dir.join("null");
        let c = std::ffi::CString::new(dev.to_str().unwrap()).unwrap();
        // SAFETY: a valid path; makes a character device node 1:3.
        let made = unsafe { libc::mknod(c.as_ptr(), libc::S_IFCHR | 0o666, libc::makedev(1, 3)) };
        assert_eq!(made, 0, "mknod: {}", std::io::Error::last_os_error());
        write_atomically(&dev, b"to the device").unwrap();
        let t = std::fs::symlink_metadata(&dev).unwrap().file_type();
        assert!(t.is_char_device(), "the device was replaced: {t:?}");
        // A link to it is refused and stays a link.
        let link = dir.join("out.log");
        std::os::unix::fs::symlink(&dev, &link).unwrap();
        let e = write_atomically(&link, b"x").unwrap_err();
        assert!(e.to_string().contains("symbolic link"), "{e}");
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        // A link to a regular file: refused, and the file keeps its content.
        let keep = dir.join("keep");
        std::fs::write(&keep, b"kept").unwrap();
        let link2 = dir.join("to-keep");
        std::os::unix::fs::symlink(&keep, &link2).unwrap();
        assert!(write_atomically(&link2, b"x").is_err());
        assert_eq!(std::fs::read(&keep).unwrap(), b"kept");
        // A FIFO with a reader gets the bytes; without one it fails at once, untouched.
        let fifo = dir.join("fifo");
        let cf = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a valid path; makes a FIFO.
        assert_eq!(unsafe { libc::mkfifo(cf.as_ptr(), 0o600) }, 0);
        assert!(write_atomically(&fifo, b"nobody reads").is_err());
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read(fifo).unwrap())
        };
        // The reader opens first; retry the write until it has.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
        while write_atomically(&fifo, b"through the fifo").is_err() {
            assert!(std::time::Instant::now() < deadline, "no reader came");
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        assert_eq!(reader.join().unwrap(), b"through the fifo");
        assert!(std::fs::symlink_metadata(&fifo)
            .unwrap()
            .file_type()
            .is_fifo());
        // A new name is created, a regular file replaced; no temporary is left.
        write_atomically(&dir.join("new"), b"1").unwrap();
        write_atomically(&dir.join("new"), b"2").unwrap();
        assert_eq!(std::fs::read(dir.join("new")).unwrap(), b"2");
        no_partial_left(&dir);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
