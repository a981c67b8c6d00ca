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

/// Writes `bytes` to `path` through a new temporary file beside it, renamed into place: a crash
/// never leaves half a file under the name, and a failed write leaves no temporary behind.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    if std::fs::symlink_metadata(path).is_ok_and(|m| m.is_dir()) {
        return Err(std::io::Error::new(
            std::io::ErrorKind::IsADirectory,
            "it is a folder",
        ));
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.partial", std::process::id()));
    let written = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .and_then(|mut f| f.write_all(bytes))
        .and_then(|()| std::fs::rename(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// `write_atomically`, but never replaces a file: `AlreadyExists` if `path` is taken (the new
/// file is linked into place, which fails rather than overwrites).
pub fn write_new_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.partial", std::process::id()));
    let written = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .and_then(|mut f| f.write_all(bytes))
        .and_then(|()| std::fs::hard_link(&tmp, path));
    let _ = std::fs::remove_file(&tmp);
    written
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
        let names: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        assert!(names.iter().all(|n| !n.contains("partial")), "{names:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
