//! Files read and written by the binding, under the CLI's rules (`pkcal-cli`'s
//! `output::atomic`): only regular files are read (a FIFO, a device or a folder is refused
//! by name before it is opened, so nothing blocks or reads forever) and at most
//! [`MAX_TEXT_BYTES`] of them; only regular files are ever replaced, atomically, and only
//! when asked (`overwrite`); a symbolic link is followed (its target replaced, the link
//! kept), a link to nothing is written through only with `overwrite`; a new file is linked
//! in with no-replace semantics, so a file that appeared meanwhile is never clobbered.

use std::fs;
use std::io::{Read as _, Write as _};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::Failure;

/// The most bytes a text input (machine file, scenario, map) may have: 1 GiB. A larger
/// file is refused before it is read whole.
pub const MAX_TEXT_BYTES: u64 = 1 << 30;

/// Symbolic links followed before giving up (Linux's own limit).
const MAX_LINKS: usize = 40;

fn io(what: &str, path: &Path, e: &std::io::Error) -> Failure {
    Failure::Io(format!("cannot {what} {}: {e}", path.display()))
}

/// What kind of file that is not a regular file this is, in words.
fn kind_of(t: &fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt as _;
    if t.is_fifo() {
        "a FIFO"
    } else if t.is_char_device() || t.is_block_device() {
        "a device"
    } else if t.is_socket() {
        "a socket"
    } else if t.is_dir() {
        "a folder"
    } else {
        "not a regular file"
    }
}

fn empty_path(what: &str) -> Failure {
    Failure::Io(format!("an empty path: name the file to {what}"))
}

/// Reads a text file as the CLI does (UTF-8, a byte-order mark ignored): a regular file (a
/// link to one is followed) of at most [`MAX_TEXT_BYTES`].
///
/// # Errors
/// [`Failure::Io`] naming the file: missing or unreadable, not a regular file, too large,
/// not UTF-8 (naming the first invalid byte, from 1).
pub fn read_text(path: &str) -> Result<String, Failure> {
    if path.is_empty() {
        return Err(empty_path("read"));
    }
    let p = Path::new(path);
    let meta = fs::metadata(p).map_err(|e| io("read", p, &e))?;
    if !meta.is_file() {
        return Err(Failure::Io(format!(
            "cannot read {path}: it is {}, not a regular file: pkcal reads inputs from regular files only",
            kind_of(&meta.file_type())
        )));
    }
    let file = fs::File::open(p).map_err(|e| io("read", p, &e))?;
    let mut bytes = Vec::new();
    file.take(MAX_TEXT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| io("read", p, &e))?;
    if bytes.len() as u64 > MAX_TEXT_BYTES {
        return Err(Failure::Io(format!(
            "cannot read {path}: it is larger than {MAX_TEXT_BYTES} bytes (1 GiB), the most a text input may have"
        )));
    }
    let text = String::from_utf8(bytes).map_err(|e| {
        Failure::Io(format!(
            "{path} is not UTF-8 text (byte {} is invalid): save it as UTF-8",
            e.utf8_error().valid_up_to() + 1
        ))
    })?;
    Ok(text.strip_prefix('\u{feff}').map(str::to_owned).unwrap_or(text))
}

/// The file to write: where it is, and whether it replaces an existing one.
struct Target {
    path: PathBuf,
    replaces: Option<fs::Permissions>,
}

fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

fn shown(path: &Path, target: &Path) -> String {
    if path == target {
        path.display().to_string()
    } else {
        format!("{} (a symbolic link to {})", path.display(), target.display())
    }
}

/// Follows symbolic links from `path` to the file to write, refusing what is not a regular
/// file, an existing file without `overwrite` and a link to nothing without `overwrite`.
fn resolve(path: &Path, overwrite: bool) -> Result<Target, Failure> {
    let mut current = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        let meta = match fs::symlink_metadata(&current) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return missing(path, current, overwrite),
            Err(e) => return Err(io("inspect", &current, &e)),
            Ok(meta) => meta,
        };
        if meta.file_type().is_symlink() {
            let link = fs::read_link(&current).map_err(|e| io("read the link", &current, &e))?;
            current = folder_of(&current).join(link);
        } else if meta.is_file() {
            if !overwrite {
                return Err(Failure::Io(format!(
                    "{} exists already: pass overwrite=True to replace it",
                    shown(path, &current)
                )));
            }
            return Ok(Target {
                path: current,
                replaces: Some(meta.permissions()),
            });
        } else {
            return Err(Failure::Io(format!(
                "{} is {}, not a regular file: pkcal writes to regular files only",
                shown(path, &current),
                kind_of(&meta.file_type())
            )));
        }
    }
    Err(Failure::Io(format!(
        "{}: more than {MAX_LINKS} symbolic links",
        path.display()
    )))
}

/// A name that does not exist yet: new, unless a symbolic link leads to it.
fn missing(path: &Path, target: PathBuf, overwrite: bool) -> Result<Target, Failure> {
    if target != path && !overwrite {
        return Err(Failure::Io(format!(
            "{} is a symbolic link to {}, which does not exist: pass overwrite=True to write through the link",
            path.display(),
            target.display()
        )));
    }
    Ok(Target {
        path: target,
        replaces: None,
    })
}

/// A new temporary file in `dir` that no other writer (thread or process) has: created
/// with `create_new` (never an existing file or link), a name of the process, a counter
/// and the clock.
fn temporary(dir: &Path, name: &str) -> Result<(PathBuf, fs::File), Failure> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let mut last = None;
    for _ in 0..16 {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp = dir.join(format!(".{name}.tmp-{}-{n}-{nanos}", std::process::id()));
        match fs::OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(file) => return Ok((tmp, file)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => last = Some(e),
            Err(e) => return Err(io("create a temporary file in", dir, &e)),
        }
    }
    let e = last.unwrap_or_else(|| std::io::Error::other("no free name"));
    Err(io("create a temporary file in", dir, &e))
}

/// Writes a file atomically (a synced temporary file beside it, then renamed over the file
/// it replaces or linked in under a new name without replacing anything), under the rules
/// of this module's doc. On any error nothing is left: no temporary file, the old file kept.
///
/// # Errors
/// [`Failure::Io`] naming the file: an empty path, not a regular file, existing without
/// `overwrite`, created meanwhile, a folder that is missing or read-only, a full disk.
pub fn write_atomic(path: &str, contents: &[u8], overwrite: bool) -> Result<(), Failure> {
    if path.is_empty() {
        return Err(empty_path("write"));
    }
    let target = resolve(Path::new(path), overwrite)?;
    let dir = folder_of(&target.path);
    let name = target
        .path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let (tmp, file) = temporary(&dir, &name)?;
    let result = fill_and_place(file, &tmp, &target, contents);
    // After a rename the temporary name is gone; after a link (or an error) it is removed.
    let _ = fs::remove_file(&tmp);
    result?;
    if let Ok(d) = fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// Writes and syncs `contents` into the temporary file, then puts it in place.
fn fill_and_place(mut file: fs::File, tmp: &Path, target: &Target, contents: &[u8]) -> Result<(), Failure> {
    let shown = &target.path;
    file.write_all(contents).map_err(|e| io("write", shown, &e))?;
    file.sync_all().map_err(|e| io("write (sync)", shown, &e))?;
    match &target.replaces {
        Some(permissions) => {
            file.set_permissions(permissions.clone())
                .map_err(|e| io("keep the permissions of", shown, &e))?;
            fs::rename(tmp, shown).map_err(|e| io("replace", shown, &e))
        }
        None => match fs::hard_link(tmp, shown) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(Failure::Io(format!(
                "{} was created meanwhile (by another writer?): pass overwrite=True to replace it",
                shown.display()
            ))),
            // A file system without hard links: renamed in, if the name is still free.
            Err(_) if fs::symlink_metadata(shown).is_err() => {
                fs::rename(tmp, shown).map_err(|e| io("create", shown, &e))
            }
            Err(e) => Err(io("create", shown, &e)),
        },
    }
}
