//! Reading the files a user names on the command line: regular files only (a FIFO or a device
//! would block or never end), opened without blocking and read with a size cap, so that bad
//! input gets an error instead of a hang or unbounded memory. It interprets no content.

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
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
