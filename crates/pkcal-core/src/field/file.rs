//! The map file, format version 2 (JSON): a self-describing compensation map that holds
//! the fitted coefficients, so that this crate alone loads and evaluates it, bit for bit
//! as at fit time, with no fit and no calibration code.
//!
//! ```json
//! { "format": "pkcal-map", "version": 2, "kind": "scissor-2015",
//!   "command_axes": ["d1", "d2"], "pose_axes": ["x", "y"],
//!   "machine_sha256": "…",
//!   "field": { "method": "tensor-spline", "knots": [[…], […]], "coefficients": [[…], […]] },
//!   "audit": { … } }
//! ```
//!
//! `audit` holds what a person or the calibration tools want to keep (the raw
//! measurements, the fit report); this crate keeps it as opaque JSON and never reads it.
//! Floats are written in shortest round-trip form and read back exactly.

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Field, FieldError, PolyharmonicData, TensorSplineData};

/// The format name stored in every map file.
pub const FORMAT: &str = "pkcal-map";
/// The version of the map format this module reads and writes.
pub const VERSION: u32 = 2;

/// A field's coefficients, tagged by the method that fitted them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "method", rename_all = "kebab-case")]
pub enum FieldData {
    /// A tensor-product cubic spline on a grid.
    TensorSpline(TensorSplineData),
    /// A polyharmonic RBF on any layout.
    Polyharmonic(PolyharmonicData),
}

impl FieldData {
    /// `"tensor-spline"` or `"polyharmonic"`.
    #[must_use]
    pub fn method(&self) -> &'static str {
        match self {
            FieldData::TensorSpline(_) => "tensor-spline",
            FieldData::Polyharmonic(_) => "polyharmonic",
        }
    }

    /// The plain form of a field.
    #[must_use]
    pub fn of<const M: usize>(field: &Field<M>) -> Self {
        match field {
            Field::TensorSpline(f) => FieldData::TensorSpline(f.to_data()),
            Field::Polyharmonic(f) => FieldData::Polyharmonic(f.to_data()),
        }
    }

    /// The field, validated.
    ///
    /// # Errors
    /// [`FieldError`] as the field's constructor.
    pub fn build<const M: usize>(&self) -> Result<Field<M>, FieldError> {
        Ok(match self {
            FieldData::TensorSpline(d) => Field::TensorSpline(d.clone().try_into()?),
            FieldData::Polyharmonic(d) => Field::Polyharmonic(d.clone().try_into()?),
        })
    }
}

/// A map file's content (version 2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// The mechanism kind the map belongs to (`scissor-2015`, …).
    pub kind: String,
    /// The names of the command axes (`d1`, `d2` for the scissor).
    pub command_axes: Vec<String>,
    /// The names of the pose axes, one per field dimension (`x`, `y` for the scissor).
    pub pose_axes: Vec<String>,
    /// SHA-256 (hex) of the machine file of the machine the map was measured on.
    pub machine_sha256: String,
    /// The field: its method and exactly the coefficients evaluation needs.
    pub field: FieldData,
    /// What this crate does not interpret: the raw measurements, the fit report.
    #[serde(default)]
    pub audit: serde_json::Value,
}

/// Why a text is not a usable version-2 map.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MapFormatError {
    /// Not JSON of the map file's shape (syntax, a missing or unknown field, truncation).
    #[error("line {line}, column {column}: not a valid map file: {message}")]
    Syntax {
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        column: usize,
        /// The parser's message.
        message: String,
    },
    /// Another format.
    #[error("`format` is {found:?}, not {FORMAT:?}: not a pkcal map")]
    Format {
        /// The format found.
        found: String,
    },
    /// A version-1 map: it holds measurements, not coefficients.
    #[error(
        "a version-1 map stores the measurements and was refitted on loading; this version reads only version {VERSION}, which stores the fitted coefficients: rebuild the map from its measurements with `pkcal calibrate`"
    )]
    Version1,
    /// Another version.
    #[error("`version` is {found}; this build reads version {VERSION}")]
    Version {
        /// The version found.
        found: u64,
    },
    /// Axis names that do not describe the field.
    #[error("{0}")]
    Axes(String),
    /// The map is for another number of pose coordinates than asked for.
    #[error("the map has {found} pose axes ({axes}), the caller needs {expected}")]
    Dimension {
        /// The pose axes in the file.
        found: usize,
        /// Their names, comma-separated.
        axes: String,
        /// The number needed.
        expected: usize,
    },
    /// Coefficients that do not make a field.
    #[error("the field ({method}): {source}")]
    Field {
        /// The method.
        method: &'static str,
        /// What is wrong.
        source: FieldError,
    },
}

/// Only the fields that tell which format a text is.
#[derive(Deserialize)]
struct Header {
    format: Option<String>,
    version: Option<u64>,
    format_version: Option<u64>,
}

fn syntax(e: &serde_json::Error) -> MapFormatError {
    MapFormatError::Syntax {
        line: e.line(),
        // serde_json counts columns from 1 but reports 0 for an end of input after a newline.
        column: e.column().max(1),
        message: e.to_string(),
    }
}

fn check_header(text: &str) -> Result<(), MapFormatError> {
    let header: Header = serde_json::from_str(text).map_err(|e| syntax(&e))?;
    match header.format.as_deref() {
        Some(FORMAT) => {}
        Some(other) => {
            return Err(MapFormatError::Format {
                found: other.to_owned(),
            });
        }
        None => return Err(MapFormatError::Format { found: String::new() }),
    }
    match (header.version, header.format_version) {
        (Some(v), _) if v == u64::from(VERSION) => Ok(()),
        (None, Some(1)) => Err(MapFormatError::Version1),
        (Some(found), _) | (None, Some(found)) => Err(MapFormatError::Version { found }),
        (None, None) => Err(MapFormatError::Version { found: 0 }),
    }
}

fn check_axes(names: &[String], what: &str) -> Result<(), MapFormatError> {
    if names.is_empty() {
        return Err(MapFormatError::Axes(format!("`{what}` is empty")));
    }
    if let Some(k) = names.iter().position(|n| n.trim().is_empty()) {
        return Err(MapFormatError::Axes(format!("`{what}` entry {} is blank", k + 1)));
    }
    for (k, n) in names.iter().enumerate() {
        if let Some(j) = names[..k].iter().position(|m| m == n) {
            return Err(MapFormatError::Axes(format!(
                "`{what}` names {n:?} twice (entries {} and {})",
                j + 1,
                k + 1
            )));
        }
    }
    Ok(())
}

impl MapFile {
    /// A version-2 map file of `field`.
    #[must_use]
    pub fn new<const M: usize>(
        kind: &str,
        command_axes: &[&str],
        pose_axes: &[&str; M],
        machine_sha256: &str,
        field: &Field<M>,
        audit: serde_json::Value,
    ) -> Self {
        Self {
            format: FORMAT.to_owned(),
            version: VERSION,
            kind: kind.to_owned(),
            command_axes: command_axes.iter().map(|s| (*s).to_owned()).collect(),
            pose_axes: pose_axes.iter().map(|s| (*s).to_owned()).collect(),
            machine_sha256: machine_sha256.to_owned(),
            field: FieldData::of(field),
            audit,
        }
    }

    /// Parses and validates a map file: its format and version (a version-1 map is
    /// refused with how to rebuild it), its axes, and its field, built in its own
    /// dimension (1 to 6 pose axes; a tensor spline 1 to 3) to check the coefficients.
    ///
    /// # Errors
    /// [`MapFormatError`] saying what is wrong, with the line and column for syntax.
    pub fn from_json(text: &str) -> Result<Self, MapFormatError> {
        check_header(text)?;
        let file: MapFile = serde_json::from_str(text).map_err(|e| syntax(&e))?;
        check_axes(&file.command_axes, "command_axes")?;
        check_axes(&file.pose_axes, "pose_axes")?;
        match file.pose_axes.len() {
            1 => file.field::<1>().map(drop),
            2 => file.field::<2>().map(drop),
            3 => file.field::<3>().map(drop),
            4 => file.field::<4>().map(drop),
            5 => file.field::<5>().map(drop),
            6 => file.field::<6>().map(drop),
            n => Err(MapFormatError::Field {
                method: file.field.method(),
                source: FieldError::Dimension(n),
            }),
        }?;
        Ok(file)
    }

    /// The field, for a caller with M pose coordinates.
    ///
    /// # Errors
    /// [`MapFormatError::Dimension`] when the map has another number of pose axes,
    /// [`MapFormatError::Field`] when the coefficients do not make a field.
    pub fn field<const M: usize>(&self) -> Result<Field<M>, MapFormatError> {
        if self.pose_axes.len() != M {
            return Err(MapFormatError::Dimension {
                found: self.pose_axes.len(),
                axes: self.pose_axes.join(","),
                expected: M,
            });
        }
        self.field.build::<M>().map_err(|source| MapFormatError::Field {
            method: self.field.method(),
            source,
        })
    }

    /// The file as pretty-printed JSON (floats in shortest round-trip form).
    #[must_use]
    pub fn to_json(&self) -> String {
        // Serialising strings, numbers and a `Value` cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

/// Parses a map file and builds its field for M pose coordinates: what a controller
/// does on loading a map.
///
/// # Errors
/// As [`MapFile::from_json`] and [`MapFile::field`].
pub fn from_json<const M: usize>(text: &str) -> Result<(MapFile, Field<M>), MapFormatError> {
    let file = MapFile::from_json(text)?;
    let field = file.field::<M>()?;
    Ok((file, field))
}
