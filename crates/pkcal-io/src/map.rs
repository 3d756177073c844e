//! The compensation map file (JSON).
//!
//! It holds what is needed to rebuild the map exactly, and to refuse it where it does not
//! belong: a format version; the machine it belongs to (its machine file and that file's
//! SHA-256); the method and its smoothing parameters; the region; the raw measurements in
//! actuator space (so a map can be rebuilt later without measuring again); the fit
//! statistics; and a SHA-256 of the content, so that a truncated or hand-edited file is
//! refused. The field itself is rebuilt from the measurements on loading.

use pkcal_core::Scissor;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::machine::machine_to_toml;

// Writing a map from a fit and rebuilding its field on loading need the fitting code
// (`pkcal-calib`): behind the `calib` feature, so that a reader of the format alone (the C
// ABI) does not pull it in.
#[cfg(feature = "calib")]
mod rebuild;
#[cfg(feature = "calib")]
pub use rebuild::{LoadedMap, load_map};

/// The format name stored in every map file.
pub const FORMAT: &str = "pkcal-map";
/// The version of the map format that this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// The machine a map belongs to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapMachine {
    /// The machine file, as `pkcal machine` would print it.
    pub toml: String,
    /// SHA-256 of `toml`, hex.
    pub sha256: String,
}

/// One measured pose, in actuator space.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapMeasurement {
    /// Commanded input of slider A, mm.
    pub d1: f64,
    /// Commanded input of slider B, mm.
    pub d2: f64,
    /// Mean measured x, mm.
    pub x: f64,
    /// Mean measured y, mm.
    pub y: f64,
    /// Readings averaged.
    pub readings: usize,
}

/// The region where the map interpolates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MapRegion {
    /// A rectangle of model poses (bicubic).
    Rectangle {
        /// [x0, x1], mm.
        x: [f64; 2],
        /// [y0, y1], mm.
        y: [f64; 2],
    },
    /// A convex polygon of model poses, counter-clockwise (scattered).
    Hull {
        /// The vertices, mm.
        vertices: Vec<[f64; 2]>,
    },
}

/// The fit statistics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapFit {
    /// Measured poses.
    pub samples: usize,
    /// RMS of map − measurement at the measured poses, µm.
    pub residual_rms_um: f64,
    /// RMS error at poses left out of a refit, µm (includes the instrument's noise);
    /// absent when the grid is too small to leave lines out.
    pub leave_out_rms_um: Option<f64>,
    /// How the leave-out estimate was made.
    pub leave_out: String,
}

/// A map file's content.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`FORMAT_VERSION`] when written by this build.
    pub format_version: u32,
    /// The machine the map belongs to.
    pub machine: MapMachine,
    /// `bicubic` or `scattered`.
    pub method: String,
    /// The smoothing parameters used, along x and y.
    pub lambda: [f64; 2],
    /// How the smoothing was chosen: `auto`, `off` or `value`.
    pub smoothing: String,
    /// The region where the map interpolates.
    pub region: MapRegion,
    /// The measurements, in actuator space (on a grid, a dropped outlier's node holds what
    /// the other measurements predict there).
    pub measurements: Vec<MapMeasurement>,
    /// Measurements left out as gross errors (`--drop-outliers`), as they were read.
    #[serde(default)]
    pub dropped_outliers: Vec<MapMeasurement>,
    /// The fit statistics.
    pub fit: MapFit,
    /// SHA-256 of the content above (see [`MapFile::content_digest`]), hex.
    pub content_sha256: String,
}

/// Why a map file cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MapFileError {
    /// Not a JSON map file (syntax, missing or unknown fields, truncation).
    #[error("{file}:{line}:{column}: not a valid map file: {message}")]
    Syntax {
        /// The file.
        file: String,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        column: usize,
        /// The parser's message.
        message: String,
    },
    /// Another format or version.
    #[error(
        "{file}: `format` = {format:?}, `format_version` = {version}: this build reads {FORMAT:?} version {FORMAT_VERSION}"
    )]
    Version {
        /// The file.
        file: String,
        /// The format found.
        format: String,
        /// The version found.
        version: u32,
    },
    /// The content does not match its digest: the file was edited or damaged.
    #[error(
        "{file}: the content does not match its `content_sha256` (the file was edited or damaged); rebuild it with `pkcal calibrate`"
    )]
    Digest {
        /// The file.
        file: String,
    },
    /// The map belongs to another machine.
    #[error(
        "{file}: the map belongs to another machine (its machine file has SHA-256 {map}, the given machine {given}); use the machine it was built for"
    )]
    Machine {
        /// The file.
        file: String,
        /// The map's machine hash.
        map: String,
        /// The given machine's hash.
        given: String,
    },
    /// The stored content does not make a map.
    #[error("{file}: {message}")]
    Content {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 of a machine's canonical machine file, hex.
#[must_use]
pub fn machine_digest(machine: &Scissor) -> String {
    hex(&Sha256::digest(machine_to_toml(machine).as_bytes()))
}

impl MapFile {
    /// SHA-256 over every field but the digest itself, in a fixed textual form.
    #[must_use]
    pub fn content_digest(&self) -> String {
        let mut copy = self.clone();
        copy.content_sha256 = String::new();
        // serde_json writes struct fields in declaration order and floats in shortest
        // round-trip form: a stable canonical form for our own structs.
        let text = serde_json::to_string(&copy).unwrap_or_default();
        hex(&Sha256::digest(text.as_bytes()))
    }

    /// The file as pretty-printed JSON.
    #[must_use]
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).unwrap_or_default();
        s.push('\n');
        s
    }
}
