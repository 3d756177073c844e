//! Output: atomic file writes, standard output that never panics, and numbers that never
//! leave as NaN.
//!
//! Standard output: a reader that closes the pipe early (`pkcal ... | head -1`) ends the
//! run quietly with exit code 0, as a reader that has what it wants is no error; any other
//! write error (a full device) ends it with `error: cannot write standard output: ...` and
//! exit code 1.

use std::fmt;
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

mod atomic;

pub use atomic::{write_atomic, write_atomic_with};

/// Prints to standard output through [`emit`] (never panics).
macro_rules! out {
    ($($arg:tt)*) => { $crate::output::emit_fmt(format_args!($($arg)*)) };
}

/// Prints a line to standard output through [`emit`] (never panics).
macro_rules! outln {
    ($($arg:tt)*) => { $crate::output::emit_fmt(format_args!("{}\n", format_args!($($arg)*))) };
}

/// Prints a line to standard error, ignoring a failed write (a full device, a closed
/// pipe): a notice nobody can read is no reason to fail a run that did its work, and
/// `eprintln!` would panic (exit code 101) there.
macro_rules! errln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

/// Writes `text` to standard output and flushes it; see the module's doc for what a failed
/// write does.
pub fn emit(text: &[u8]) {
    let mut stdout = io::stdout().lock();
    if let Err(err) = stdout.write_all(text).and_then(|()| stdout.flush()) {
        stdout_failed(&err.to_string(), err.kind() == io::ErrorKind::BrokenPipe);
    }
}

/// [`emit`] for formatted text.
pub fn emit_fmt(args: fmt::Arguments<'_>) {
    emit(args.to_string().as_bytes());
}

/// Ends the run after standard output failed: quietly on a closed pipe, else with `error:`.
fn stdout_failed(err: &str, closed_pipe: bool) -> ! {
    if closed_pipe {
        std::process::exit(0);
    }
    // stderr may be gone too: then there is nobody to tell.
    let _ = writeln!(io::stderr(), "error: cannot write standard output: {err}");
    std::process::exit(1);
}

/// A safety net for `print!`/`println!` left in code that does not use [`emit`]: their
/// panic on a failed write ends the run as [`emit`] would, not with a panic message; an
/// `eprintln!` (code that does not use `errln!`) that fails ends it with exit code 1.
pub fn guard_stdout_panics() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if let Some(err) = message.strip_prefix("failed printing to stdout: ") {
            stdout_failed(err, err.contains("os error 32"));
        }
        // An `eprintln!` that could not write: there is nobody to tell, and no panic.
        if message.starts_with("failed printing to stderr: ") {
            std::process::exit(1);
        }
        default(info);
    }));
}

/// Refuses an output path that is one of the inputs, by path or by file identity (a hard
/// link or a symbolic link to an input is the same file): nothing is lost.
pub fn ensure_distinct(output: &Path, inputs: &[&Path]) -> Result<()> {
    let canon = |p: &Path| fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let out = canon(output);
    let out_id = file_id(output);
    for input in inputs {
        let same_file = out_id.is_some() && file_id(input) == out_id;
        if canon(input) == out || same_file {
            bail!(
                "the output {} is also an input{}: refusing to overwrite an input",
                output.display(),
                if same_file && canon(input) != out {
                    format!(" (the same file as {})", input.display())
                } else {
                    String::new()
                }
            );
        }
    }
    Ok(())
}

/// The device and inode of an existing file (symbolic links followed).
#[cfg(unix)]
fn file_id(path: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
}

/// Without inodes, only paths are compared.
#[cfg(not(unix))]
fn file_id(_path: &Path) -> Option<(u64, u64)> {
    None
}

/// The folder a path lives in (`.` for a bare name).
fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Refuses a non-finite number at an output boundary.
pub fn finite(what: &str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        bail!("internal error: {what} is {value}; nothing was written")
    }
}

/// Prints a JSON value on one line.
pub fn print_json(value: &serde_json::Value) {
    outln!("{value}");
}

/// Syncs a folder so that a new name in it is durable (where a folder can be opened;
/// elsewhere the rename or link is still atomic).
fn sync_folder(dir: &Path) {
    if let Ok(d) = fs::File::open(dir) {
        let _ = d.sync_all();
    }
}

/// Writes and syncs the whole of `contents` to an open file.
fn write_synced(file: &mut fs::File, contents: &[u8], shown: &Path) -> Result<()> {
    file.write_all(contents)
        .with_context(|| format!("cannot write {}", shown.display()))?;
    file.sync_all()
        .with_context(|| format!("cannot sync {}", shown.display()))
}
