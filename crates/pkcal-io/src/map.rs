//! The compensation map file (JSON).
//!
//! It holds what is needed to rebuild the map exactly, and to refuse it where it does not
//! belong: a format version; the machine it belongs to (its machine file and that file's
//! SHA-256); the method and its smoothing parameters; the region; the raw measurements in
//! actuator space (so a map can be rebuilt later without measuring again); the fit
//! statistics; and a SHA-256 of the content, so that a truncated or hand-edited file is
//! refused. The field itself is rebuilt from the measurements on loading.

use pkcal_calib::maps::{FitReport, FittedField, Method, Sample, Smoothing, rebuild_map};
use pkcal_core::{Command, Pose, Scissor};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::machine::{machine_to_toml, parse_machine};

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

    /// A map file for a fitted map.
    #[must_use]
    pub fn new(
        machine: &Scissor,
        samples: &[(Sample, usize)],
        field: &FittedField,
        report: &FitReport,
        smoothing: Smoothing,
    ) -> Self {
        let region = match field {
            FittedField::Bicubic(f) => MapRegion::Rectangle {
                x: [f.xs()[0], f.xs()[f.xs().len() - 1]],
                y: [f.ys()[0], f.ys()[f.ys().len() - 1]],
            },
            FittedField::ThinPlate(f) => MapRegion::Hull {
                vertices: f.hull().iter().map(|p| [p.x, p.y]).collect(),
            },
        };
        let mut file = MapFile {
            format: FORMAT.to_owned(),
            format_version: FORMAT_VERSION,
            machine: MapMachine {
                toml: machine_to_toml(machine),
                sha256: machine_digest(machine),
            },
            method: report.method.name().to_owned(),
            lambda: report.lambda,
            smoothing: match smoothing {
                Smoothing::Auto => "auto",
                Smoothing::Off => "off",
                Smoothing::Value(_) | Smoothing::Axes(_) => "value",
            }
            .to_owned(),
            region,
            measurements: samples
                .iter()
                .map(|(s, readings)| MapMeasurement {
                    d1: s.command.x,
                    d2: s.command.y,
                    x: s.measured.x,
                    y: s.measured.y,
                    readings: *readings,
                })
                .collect(),
            dropped_outliers: Vec::new(),
            fit: MapFit {
                samples: report.samples,
                residual_rms_um: report.residual_rms_um,
                leave_out_rms_um: report
                    .leave_out_rms_um
                    .is_finite()
                    .then_some(report.leave_out_rms_um),
                leave_out: report.leave_out.clone(),
            },
            content_sha256: String::new(),
        };
        file.content_sha256 = file.content_digest();
        file
    }

    /// The file as pretty-printed JSON.
    #[must_use]
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).unwrap_or_default();
        s.push('\n');
        s
    }
}

/// A loaded map: its file, its machine and the rebuilt field.
#[derive(Debug, Clone)]
pub struct LoadedMap {
    /// The file's content.
    pub file: MapFile,
    /// The machine it belongs to.
    pub machine: Scissor,
    /// The field, rebuilt from the measurements.
    pub field: FittedField,
}

/// Reads a map file, checks its format, its digest and its machine (`given`), and
/// rebuilds the field from the stored measurements.
///
/// # Errors
/// [`MapFileError`] saying what is wrong.
pub fn load_map(file: &str, text: &str, given: &Scissor) -> Result<LoadedMap, MapFileError> {
    let content = |message: String| MapFileError::Content {
        file: file.to_owned(),
        message,
    };
    let map: MapFile = serde_json::from_str(text).map_err(|e| MapFileError::Syntax {
        file: file.to_owned(),
        line: e.line(),
        column: e.column(),
        message: e.to_string(),
    })?;
    if map.format != FORMAT || map.format_version != FORMAT_VERSION {
        return Err(MapFileError::Version {
            file: file.to_owned(),
            format: map.format,
            version: map.format_version,
        });
    }
    if map.content_digest() != map.content_sha256 {
        return Err(MapFileError::Digest {
            file: file.to_owned(),
        });
    }
    let given_digest = machine_digest(given);
    if given_digest != map.machine.sha256 {
        return Err(MapFileError::Machine {
            file: file.to_owned(),
            map: map.machine.sha256.clone(),
            given: given_digest,
        });
    }
    let machine =
        parse_machine(&format!("{file} (machine)"), &map.machine.toml).map_err(|e| content(e.to_string()))?;
    let method = match map.method.as_str() {
        "bicubic" => Method::Bicubic,
        "scattered" => Method::Scattered,
        other => return Err(content(format!("unknown method {other:?}"))),
    };
    let samples: Vec<Sample> = map
        .measurements
        .iter()
        .map(|m| Sample {
            command: Command::<2>::new(m.d1, m.d2),
            measured: Pose::<2>::new(m.x, m.y),
        })
        .collect();
    let (field, report) =
        rebuild_map(&machine, &samples, method, map.lambda).map_err(|e| content(e.to_string()))?;
    // The rebuilt map must fit as the stored one did: anything else is a damaged file or a
    // build that computes differently, and neither may move a machine.
    let tolerance = 1e-6 * (1.0 + map.fit.residual_rms_um);
    if (report.residual_rms_um - map.fit.residual_rms_um).abs() > tolerance {
        return Err(content(format!(
            "the rebuilt map fits with {} µm rms, the file says {} µm",
            report.residual_rms_um, map.fit.residual_rms_um
        )));
    }
    Ok(LoadedMap {
        file: map,
        machine,
        field,
    })
}
