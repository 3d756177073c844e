//! A map file from a fit, and a map file's field rebuilt from its measurements (the
//! fitting code of `pkcal-calib`; the `calib` feature).

use pkcal_calib::maps::{FitReport, FittedField, Method, Sample, Smoothing, rebuild_map};
use pkcal_core::{Command, Pose, Scissor};

use super::{
    FORMAT, FORMAT_VERSION, MapFile, MapFileError, MapFit, MapMachine, MapMeasurement, MapRegion,
    machine_digest,
};
use crate::machine::{machine_to_toml, parse_machine};

impl MapFile {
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
