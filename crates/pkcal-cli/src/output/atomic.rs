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
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use tempfile::Builder;

use super::{emit, folder_of, sync_folder, write_synced};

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
    let target = resolve(path, force)?;
    let dir = folder_of(&target.path);
    match &target.replaces {
        None => create_new(path, &target.path, &dir, contents)?,
        Some(permissions) => replace(&target.path, &dir, contents, permissions)?,
    }
    sync_folder(&dir);
    Ok(())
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
fn create_new(path: &Path, target: &Path, dir: &Path, contents: &[u8]) -> Result<()> {
    let raced = || {
        format!(
            "{} was created meanwhile (by another run?): pass --force to overwrite it",
            path.display()
        )
    };
    if let Some(mut file) = unnamed::create(dir) {
        write_synced(&mut file, contents, target)?;
        match unnamed::link(&file, target) {
            Ok(()) => return Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => bail!(raced()),
            // No /proc to link through: a named temporary below.
            Err(_) => {}
        }
    }
    let tmp = named_temporary(dir, contents)?;
    tmp.persist_noclobber(target).map_err(|e| {
        if e.error.kind() == std::io::ErrorKind::AlreadyExists {
            anyhow::anyhow!(raced())
        } else {
            anyhow::Error::new(e.error).context(format!("cannot create {}", target.display()))
        }
    })?;
    Ok(())
}

/// Replaces the regular file `target`, keeping its permissions.
fn replace(target: &Path, dir: &Path, contents: &[u8], permissions: &fs::Permissions) -> Result<()> {
    let cannot = || format!("cannot replace {}", target.display());
    let linked = match unnamed::create(dir) {
        Some(mut file) => {
            file.set_permissions(permissions.clone()).with_context(cannot)?;
            write_synced(&mut file, contents, target)?;
            // Named for the moment of the rename only (no /proc to link through: `None`).
            temporary_name()
                .make_in(dir, |name| unnamed::link(&file, name))
                .ok()
                .map(tempfile::NamedTempFile::into_temp_path)
        }
        None => None,
    };
    let tmp = match linked {
        Some(tmp) => tmp,
        None => {
            let tmp = named_temporary(dir, contents)?;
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

/// A named temporary file in `dir` holding `contents`, synced.
fn named_temporary(dir: &Path, contents: &[u8]) -> Result<tempfile::NamedTempFile> {
    let mut tmp = temporary_name()
        .tempfile_in(dir)
        .with_context(|| format!("cannot create a temporary file in {}", dir.display()))?;
    let shown = tmp.path().to_path_buf();
    write_synced(tmp.as_file_mut(), contents, &shown)?;
    Ok(tmp)
}

/// Files with no name until linked in (Linux `O_TMPFILE`).
#[cfg(target_os = "linux")]
mod unnamed {
    use std::fs::File;
    use std::os::fd::AsRawFd;
    use std::path::Path;

    use rustix::fs::{AtFlags, CWD, Mode, OFlags};

    /// A file with no name in `dir`, or `None` where the file system cannot hold one.
    pub fn create(dir: &Path) -> Option<File> {
        let flags = OFlags::TMPFILE | OFlags::WRONLY | OFlags::CLOEXEC;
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
