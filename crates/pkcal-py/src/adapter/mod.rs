//! The one place that calls pkcal's Rust APIs. Everything else in the binding speaks plain
//! Rust (`Vec<f64>`, strings, [`Failure`]) and Python; when a pkcal API changes, only this
//! module follows.
//!
//! A machine of any kind is a [`Machine`]: one enum arm per mechanism kind. Adding a kind
//! is one line in [`KINDS`], one arm in [`Machine`] and one in [`with_mechanism!`], plus
//! its file format and defaults in [`machine`].

pub mod identify;
pub mod kinematics;
pub mod machine;
pub mod maps;
pub mod sim;

use pkcal_core::Scissor;

/// The mechanism kinds this build knows: the canonical name and its aliases.
pub const KINDS: &[(&str, &[&str])] = &[("scissor-2015", &["scissor"])];

/// A machine of one of the registered kinds, with its error parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum Machine {
    /// The scissor mechanism of Li et al. (2015): 2 sliders, planar pose.
    Scissor(Scissor),
}

/// Runs `$body` with `$m` bound to the concrete mechanism of a [`Machine`].
macro_rules! with_mechanism {
    ($machine:expr, $m:ident => $body:expr) => {
        match $machine {
            $crate::adapter::Machine::Scissor($m) => $body,
        }
    };
}
pub(crate) use with_mechanism;

/// What went wrong, sorted by the Python exception it becomes. Messages are the CLI's.
#[derive(Debug, Clone, PartialEq)]
pub enum Failure {
    /// A file or text that cannot be parsed (TOML, JSON, CSV): file, line, column, key.
    Format(String),
    /// A map file that cannot be used (digest, version, another machine).
    MapFile(String),
    /// Geometry or error parameters that do not describe a physical machine.
    InvalidModel(String),
    /// A row of a batch failed in the kinematics (`row` from 0).
    Kinematics {
        /// The first failing row, from 0 (`None` for a single computation).
        row: Option<usize>,
        /// The message.
        message: String,
    },
    /// A target could not be compensated (`row` from 0).
    Compensation {
        /// The first failing row, from 0.
        row: Option<usize>,
        /// The message.
        message: String,
    },
    /// A fit or identification that fails or is refused.
    Calibration(String),
    /// A simulation that cannot run.
    Simulation(String),
    /// A file that cannot be read or written.
    Io(String),
    /// An argument that is not acceptable (a bad name or option value).
    Argument(String),
}

/// Resolves a kind name or alias to its canonical name.
///
/// # Errors
/// [`Failure::Argument`] listing the known kinds.
pub fn canonical_kind(kind: &str) -> Result<&'static str, Failure> {
    KINDS
        .iter()
        .find(|(name, aliases)| *name == kind || aliases.contains(&kind))
        .map(|(name, _)| *name)
        .ok_or_else(|| {
            let known: Vec<String> = KINDS
                .iter()
                .map(|(n, a)| format!("{n} (alias {})", a.join(", ")))
                .collect();
            Failure::Argument(format!(
                "unknown mechanism kind {kind:?}; the known kinds are {}",
                known.join(", ")
            ))
        })
}

/// Reads a text file as the CLI does (UTF-8, a byte-order mark ignored).
///
/// # Errors
/// [`Failure::Io`] naming the file.
pub fn read_text(path: &str) -> Result<String, Failure> {
    let bytes = std::fs::read(path).map_err(|e| Failure::Io(format!("cannot read {path}: {e}")))?;
    let text = String::from_utf8(bytes).map_err(|e| Failure::Io(format!("{path} is not UTF-8 text: {e}")))?;
    Ok(text.strip_prefix('\u{feff}').map(str::to_owned).unwrap_or(text))
}

/// Writes a file atomically (a synced temporary file renamed over the target), refusing to
/// replace an existing file unless `overwrite`.
///
/// # Errors
/// [`Failure::Io`] naming the file.
pub fn write_atomic(path: &str, contents: &[u8], overwrite: bool) -> Result<(), Failure> {
    use std::io::Write as _;
    let target = std::path::Path::new(path);
    if target.exists() && !overwrite {
        return Err(Failure::Io(format!(
            "{path} exists already: pass overwrite=True to replace it"
        )));
    }
    let io = |what: &str, e: std::io::Error| Failure::Io(format!("cannot {what} {path}: {e}"));
    let dir = target.parent().filter(|p| !p.as_os_str().is_empty());
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir
        .unwrap_or(std::path::Path::new("."))
        .join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp).map_err(|e| io("create a temporary file for", e))?;
        f.write_all(contents).map_err(|e| io("write", e))?;
        f.sync_all().map_err(|e| io("sync", e))?;
        std::fs::rename(&tmp, target).map_err(|e| io("rename onto", e))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// An error with its causes, one line, as the CLI prints it (`error: a: b: c`).
#[must_use]
pub fn chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}

/// Refuses a number that is not finite at an output boundary, as the CLI does.
///
/// # Errors
/// [`Failure::Calibration`] naming the quantity.
pub fn finite(what: &str, value: f64) -> Result<f64, Failure> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Failure::Calibration(format!(
            "internal error: {what} is {value}; nothing was written"
        )))
    }
}
