//! Atomic writes of output files.
//!
//! The rules: only a regular file is ever replaced (a directory, FIFO, device or socket as
//! output is an error; `-` writes to standard output). A symbolic link is followed: with
//! `--force` its target is replaced and the link kept; a link to nothing counts as an
//! existing output, so it is followed only with `--force`. A new output is created with
//! no-replace semantics, so of two runs racing for the same new name one fails.
//!
//! The contents are written and synced in a file of the output's folder with no name at
//! all (Linux `O_TMPFILE`), which is then linked in: a run killed at any moment, even by
//! SIGKILL, leaves neither a partial output nor a temporary file. Where the folder cannot
//! hold such a file, a named temporary (`.pkcal-XXXXXX.tmp`) is used instead, which a
//! SIGKILL during the write can leave behind.

use std::fs;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use tempfile::Builder;

use super::{emit, folder_of, stdout_failed, sync_folder, write_synced};

/// What writes an output's contents: called once, with the (temporary) file or standard
/// output; an error leaves no output at all.
pub type Produce<'a> = dyn FnMut(&mut dyn Write) -> Result<()> + 'a;

/// Symbolic links followed before giving up (Linux's own limit).
const MAX_LINKS: usize = 40;

/// The file to write: where it is, and, if it replaces one, that file's permissions.
struct Target {
    path: PathBuf,
    replaces: Option<fs::Permissions>,
}

/// Writes `contents` to `path` atomically (see the module's doc): a run killed at any
/// moment leaves either the old file or the complete new one. An existing file is
/// replaced only with `force`. `-` is standard output.
pub fn write_atomic(path: &Path, contents: &[u8], force: bool) -> Result<()> {
    if path.as_os_str() == "-" {
        emit(contents);
        return Ok(());
    }
    write_atomic_with(path, force, &mut |w| Ok(w.write_all(contents)?))
}

/// [`write_atomic`] for contents written as they are made: `produce` writes them (in
/// large writes: it is given the file itself) into the temporary file, which becomes the
/// output only once `produce` has returned and the file is synced. If `produce` fails,
/// its error is returned and nothing is written: no output, the old file kept. `-` gives
/// `produce` standard output (a closed pipe ends the run quietly, as [`emit`]).
///
/// # Errors
/// What `produce` returns; an output that is not a regular file, or exists without
/// `force`; a file that cannot be created, written, synced or linked in.
pub fn write_atomic_with(path: &Path, force: bool, produce: &mut Produce<'_>) -> Result<()> {
    if path.as_os_str() == "-" {
        let mut stdout = Stdout(std::io::stdout().lock());
        produce(&mut stdout)?;
        return Ok(stdout.flush()?);
    }
    let target = resolve(path, force)?;
    let dir = folder_of(&target.path);
    match &target.replaces {
        None => create_new(path, &target.path, &dir, produce)?,
        Some(permissions) => replace(&target.path, &dir, produce, permissions)?,
    }
    sync_folder(&dir);
    Ok(())
}

/// Standard output for [`write_atomic_with`]: a failed write ends the run as [`emit`]'s.
struct Stdout<'a>(std::io::StdoutLock<'a>);

impl Write for Stdout<'_> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.write(buf).or_else(|e| closed(&e))
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush().or_else(|e| closed(&e))
    }
}

fn closed<T>(err: &std::io::Error) -> std::io::Result<T> {
    stdout_failed(&err.to_string(), err.kind() == std::io::ErrorKind::BrokenPipe)
}

/// Fills an open file with what `produce` writes, then syncs it.
fn fill(file: &mut fs::File, produce: &mut Produce<'_>, shown: &Path) -> Result<()> {
    // A failed write (a full disk) names the file; other errors of `produce` say their own.
    produce(file).map_err(|e| {
        if e.downcast_ref::<std::io::Error>().is_some() {
            e.context(format!("cannot write {}", shown.display()))
        } else {
            e
        }
    })?;
    write_synced(file, &[], shown)
}

/// Follows symbolic links from `path` to the file to write, refusing what is not a regular
/// file and an existing output without `force`.
fn resolve(path: &Path, force: bool) -> Result<Target> {
    let mut current = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        let meta = match fs::symlink_metadata(&current) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return missing(path, current, force);
            }
            other => other.with_context(|| format!("cannot inspect {}", current.display()))?,
        };
        if meta.file_type().is_symlink() {
            let link = fs::read_link(&current)
                .with_context(|| format!("cannot read the link {}", current.display()))?;
            current = folder_of(&current).join(link);
        } else if meta.is_file() {
            return existing(path, current, meta.permissions(), force);
        } else {
            bail!(
                "{} is {}, not a regular file: outputs are written to regular files only{}",
                shown(path, &current),
                kind_of(&meta.file_type()),
                " (`-` writes to standard output)"
            );
        }
    }
    bail!("{}: more than {MAX_LINKS} symbolic links", path.display())
}

/// A name that does not exist yet: new, unless a symbolic link leads to it.
fn missing(path: &Path, target: PathBuf, force: bool) -> Result<Target> {
    if target != path && !force {
        bail!(
            "{} is a symbolic link to {}, which does not exist: pass --force to write through the link",
            path.display(),
            target.display()
        );
    }
    Ok(Target {
        path: target,
        replaces: None,
    })
}

/// An existing regular file: replaced only with `force`.
fn existing(path: &Path, target: PathBuf, permissions: fs::Permissions, force: bool) -> Result<Target> {
    if !force {
        bail!(
            "{} exists already: pass --force to overwrite it",
            shown(path, &target)
        );
    }
    Ok(Target {
        path: target,
        replaces: Some(permissions),
    })
}

/// `path`, with the file a symbolic link leads to when it differs.
fn shown(path: &Path, target: &Path) -> String {
    if path == target {
        path.display().to_string()
    } else {
        format!("{} (a symbolic link to {})", path.display(), target.display())
    }
}

/// What kind of non-regular file this is, in words.
fn kind_of(t: &fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() { "a folder" } else { "not a file" }
}

/// Creates `target` with the contents; fails if the name appeared meanwhile.
fn create_new(path: &Path, target: &Path, dir: &Path, produce: &mut Produce<'_>) -> Result<()> {
    let raced = || {
        format!(
            "{} was created meanwhile (by another run?): pass --force to overwrite it",
            path.display()
        )
    };
    let tmp = match unnamed::create(dir) {
        Some(mut file) => {
            fill(&mut file, produce, target)?;
            match unnamed::link(&file, target) {
                Ok(()) => return Ok(()),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => bail!(raced()),
                // No /proc to link through: the contents copied into a named temporary.
                Err(_) => named_temporary(dir, &mut |w| copy_back(&mut file, w))?,
            }
        }
        None => named_temporary(dir, produce)?,
    };
    tmp.persist_noclobber(target).map_err(|e| {
        if e.error.kind() == std::io::ErrorKind::AlreadyExists {
            anyhow::anyhow!(raced())
        } else {
            anyhow::Error::new(e.error).context(format!("cannot create {}", target.display()))
        }
    })?;
    Ok(())
}

/// Copies an unnamed file's contents, written already, to `w`.
fn copy_back(file: &mut fs::File, w: &mut dyn Write) -> Result<()> {
    file.rewind()?;
    std::io::copy(file, w)?;
    Ok(())
}

/// Replaces the regular file `target`, keeping its permissions.
fn replace(
    target: &Path,
    dir: &Path,
    produce: &mut Produce<'_>,
    permissions: &fs::Permissions,
) -> Result<()> {
    let cannot = || format!("cannot replace {}", target.display());
    let (linked, written) = match unnamed::create(dir) {
        Some(mut file) => {
            file.set_permissions(permissions.clone()).with_context(cannot)?;
            fill(&mut file, produce, target)?;
            // Named for the moment of the rename only (no /proc to link through: `None`).
            let linked = temporary_name()
                .make_in(dir, |name| unnamed::link(&file, name))
                .ok()
                .map(tempfile::NamedTempFile::into_temp_path);
            (linked, Some(file))
        }
        None => (None, None),
    };
    let tmp = match (linked, written) {
        (Some(tmp), _) => tmp,
        (None, written) => {
            let tmp = match written {
                Some(mut file) => named_temporary(dir, &mut |w| copy_back(&mut file, w))?,
                None => named_temporary(dir, produce)?,
            };
            tmp.as_file()
                .set_permissions(permissions.clone())
                .with_context(cannot)?;
            tmp.into_temp_path()
        }
    };
    tmp.persist(target)
        .map_err(|e| anyhow::Error::new(e.error))
        .with_context(cannot)
}

/// The temporary names: short (well within NAME_MAX whatever the output's name), hidden.
fn temporary_name() -> Builder<'static, 'static> {
    let mut b = Builder::new();
    b.prefix(".pkcal-").suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // As a plain create would: 0666 less the umask.
        b.permissions(fs::Permissions::from_mode(0o666));
    }
    b
}

/// A named temporary file in `dir` holding what `produce` writes, synced; removed again if
/// `produce` fails.
fn named_temporary(dir: &Path, produce: &mut Produce<'_>) -> Result<tempfile::NamedTempFile> {
    let mut tmp = temporary_name()
        .tempfile_in(dir)
        .with_context(|| format!("cannot create a temporary file in {}", dir.display()))?;
    let shown = tmp.path().to_path_buf();
    fill(tmp.as_file_mut(), produce, &shown)?;
    Ok(tmp)
}

/// Files with no name until linked in (Linux `O_TMPFILE`).
#[cfg(target_os = "linux")]
mod unnamed {
    use std::fs::File;
    use std::os::fd::AsRawFd;
    use std::path::Path;

    use rustix::fs::{AtFlags, CWD, Mode, OFlags};

    /// A file with no name in `dir` (readable too, to copy it to a named file where it
    /// cannot be linked in), or `None` where the file system cannot hold one.
    pub fn create(dir: &Path) -> Option<File> {
        let flags = OFlags::TMPFILE | OFlags::RDWR | OFlags::CLOEXEC;
        // 0666 less the umask, as a plain create would.
        let fd = rustix::fs::openat(CWD, dir, flags, Mode::from_bits_truncate(0o666)).ok()?;
        Some(File::from(fd))
    }

    /// Gives the unnamed `file` the name `path`; fails (AlreadyExists) if the name exists.
    pub fn link(file: &File, path: &Path) -> std::io::Result<()> {
        let proc_path = format!("/proc/self/fd/{}", file.as_raw_fd());
        rustix::fs::linkat(CWD, proc_path.as_str(), CWD, path, AtFlags::SYMLINK_FOLLOW)
            .map_err(std::io::Error::from)
    }
}

/// Elsewhere every temporary is named.
#[cfg(not(target_os = "linux"))]
mod unnamed {
    use std::fs::File;
    use std::path::Path;

    /// Never available here.
    pub fn create(_dir: &Path) -> Option<File> {
        None
    }

    /// Never called: [`create`] gives no file.
    pub fn link(_file: &File, _path: &Path) -> std::io::Result<()> {
        Err(std::io::ErrorKind::Unsupported.into())
    }
}
