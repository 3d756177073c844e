//! Reading an input file whole, with a size cap: a device that never ends (`/dev/zero`),
//! a FIFO fed forever or a file of terabytes is refused by name once it passes the cap,
//! instead of growing memory until the process is killed.

use std::fmt;
use std::io::Read;
use std::path::Path;

/// The largest input file read, bytes (512 MiB): ten times a 10⁶-row measurement file of
/// the six-axis Stewart platform, far below this machine class's memory.
pub const MAX_INPUT_BYTES: u64 = 512 * 1024 * 1024;

/// Why an input could not be read.
#[derive(Debug)]
pub enum InputError {
    /// The file could not be opened or read.
    Io(std::io::Error),
    /// The file holds more than the cap.
    TooLarge {
        /// The cap, bytes.
        limit: u64,
        /// The file's size when known (a regular file), bytes.
        size: Option<u64>,
    },
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InputError::Io(e) => write!(f, "{e}"),
            InputError::TooLarge { limit, size } => {
                let mib = |b: u64| b as f64 / (1024.0 * 1024.0);
                match size {
                    Some(s) => write!(f, "it holds {:.1} MiB", mib(*s))?,
                    None => write!(f, "it holds more than {:.0} MiB", mib(*limit))?,
                }
                write!(f, ", more than the {:.0} MiB an input may hold", mib(*limit))
            }
        }
    }
}

impl std::error::Error for InputError {}

/// Reads the whole of `path` (a regular file, a FIFO, a device), refusing more than
/// [`MAX_INPUT_BYTES`].
///
/// # Errors
/// [`InputError::Io`] when it cannot be opened or read (a folder, a missing file);
/// [`InputError::TooLarge`] past the cap.
pub fn read_capped(path: &Path) -> Result<Vec<u8>, InputError> {
    read_capped_at(path, MAX_INPUT_BYTES)
}

/// [`read_capped`] with the cap `limit`, bytes.
///
/// # Errors
/// As [`read_capped`].
pub fn read_capped_at(path: &Path, limit: u64) -> Result<Vec<u8>, InputError> {
    let file = std::fs::File::open(path).map_err(InputError::Io)?;
    let meta = file.metadata().map_err(InputError::Io)?;
    if meta.is_dir() {
        return Err(InputError::Io(std::io::Error::new(
            std::io::ErrorKind::IsADirectory,
            "it is a folder, not a file",
        )));
    }
    if meta.is_file() && meta.len() > limit {
        return Err(InputError::TooLarge {
            limit,
            size: Some(meta.len()),
        });
    }
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(InputError::Io)?;
    if bytes.len() as u64 > limit {
        return Err(InputError::TooLarge { limit, size: None });
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str, bytes: &[u8]) -> std::path::PathBuf {
        let path = std::env::temp_dir().join(format!("pkcal-io-input-{name}-{}", std::process::id()));
        std::fs::write(&path, bytes).expect("write");
        path
    }

    #[test]
    fn a_file_at_the_cap_is_read_and_one_byte_more_refused() {
        let path = temp("cap", &[b'x'; 100]);
        assert_eq!(read_capped_at(&path, 100).expect("at the cap").len(), 100);
        let e = read_capped_at(&path, 99).expect_err("over");
        assert!(
            matches!(
                e,
                InputError::TooLarge {
                    limit: 99,
                    size: Some(100)
                }
            ),
            "{e}"
        );
        let _ = std::fs::remove_file(path);
    }

    #[cfg(unix)]
    #[test]
    fn an_endless_device_stops_at_the_cap() {
        let e = read_capped_at(Path::new("/dev/zero"), 1 << 20).expect_err("endless");
        assert!(matches!(e, InputError::TooLarge { size: None, .. }), "{e}");
        assert!(e.to_string().contains("more than 1 MiB"), "{e}");
    }

    #[test]
    fn a_folder_is_an_io_error() {
        let e = read_capped(&std::env::temp_dir()).expect_err("folder");
        assert!(e.to_string().contains("folder"), "{e}");
    }
}
