//! Compensation maps (`pkcal calibrate`, `pkcal compensate`), with the CLI's checks and
//! guards, on arrays instead of files (a "row" is the array's row index, from 0).

use numpy::ndarray::ArrayView2;
use pkcal_calib::maps::{FitReport, FittedField, Method, Outlier, Sample, Smoothing, find_outliers};
use pkcal_core::compensation::Outside;
use pkcal_core::{Command, Mechanism, Pose, Scissor};
use pkcal_io::map::{MapFile, MapMeasurement};
use rayon::prelude::*;
use serde_json::Value;

use super::kinematics::Output;
use super::{Failure, Machine, chain, finite};

/// A compensation map: its file content, the machine it belongs to and its field.
#[derive(Debug, Clone)]
pub struct Map {
    /// The map file's content (written by [`Map::to_json`]).
    pub file: MapFile,
    /// The machine the map belongs to (the controller's model).
    pub machine: Scissor,
    /// The fitted field.
    pub field: FittedField,
    /// The fit's diagnostics (`None` for a loaded map: loading does not repeat them).
    pub report: Option<FitReport>,
    /// Where the map came from, for messages (a file name, or `fit_map`).
    pub source: String,
    /// Warnings of the fit (gaps, dropped gross errors), as the CLI prints them.
    pub warnings: Vec<String>,
}

/// The scissor inside `machine`: maps, identification and simulation are the scissor's
/// only, so far.
///
/// # Errors
/// [`Failure::Argument`] naming the kind for any other machine.
pub(super) fn two_d(machine: &Machine) -> Result<&Scissor, Failure> {
    match machine {
        Machine::Scissor(m) => Ok(m),
        other => Err(Failure::Argument(format!(
            "this function supports the scissor-2015 kind only so far, not {}",
            other.kind()
        ))),
    }
}

/// The CLI's physical-plausibility check of the measurements (`pkcal calibrate` and
/// `identify` run it before any fit): data that cannot be this machine's poses at these
/// commands (one pose repeated, swapped columns, another unit, readings that are not finite)
/// are refused with the diagnosis; measurements are numbered from 1. `frame_free`: the
/// instrument's frame is fitted with the machine.
///
/// # Errors
/// [`Failure::Calibration`] with pkcal's diagnosis.
pub(super) fn check_plausible(
    machine: &Scissor,
    samples: &[Sample],
    frame_free: bool,
) -> Result<(), Failure> {
    use pkcal_calib::plausibility::{Options, Source, check};
    let commands: Vec<Command<2>> = samples.iter().map(|s| s.command).collect();
    let measured: Vec<Pose<2>> = samples.iter().map(|s| s.measured).collect();
    let source = Source {
        file: "measured (rows from 1)",
        lines: &[],
    };
    check(machine, &commands, &measured, &source, Options { frame_free })
        .map(|_| ())
        .map_err(|e| Failure::Calibration(e.to_string()))
}

pub(super) fn samples_of(commands: &ArrayView2<'_, f64>, measured: &ArrayView2<'_, f64>) -> Vec<Sample> {
    (0..commands.nrows())
        .map(|k| Sample {
            command: Command::<2>::new(commands[[k, 0]], commands[[k, 1]]),
            measured: Pose::<2>::new(measured[[k, 0]], measured[[k, 1]]),
        })
        .collect()
}

/// `method=` → the map's method: `bicubic`, or `rbf` (also `scattered`, the CLI's name).
///
/// # Errors
/// [`Failure::Argument`] for another name.
pub fn parse_method(text: &str) -> Result<Method, Failure> {
    match text {
        "bicubic" => Ok(Method::Bicubic),
        "rbf" | "scattered" | "thin-plate" => Ok(Method::Scattered),
        other => Err(Failure::Argument(format!(
            "method={other:?}: expected \"bicubic\" (a grid) or \"rbf\" (a thin-plate spline on any layout; \"scattered\" in the CLI)"
        ))),
    }
}

/// `smoothing=` → the smoothing, as `pkcal calibrate --smoothing` reads it.
///
/// # Errors
/// [`Failure::Argument`] for anything but `auto`, `off` or a number ≥ 0.
pub fn parse_smoothing(text: &str) -> Result<Smoothing, Failure> {
    Ok(match text {
        "auto" => Smoothing::Auto,
        "off" => Smoothing::Off,
        other => match other.parse::<f64>() {
            Ok(v) if v.is_finite() && v >= 0.0 => Smoothing::Value(v),
            _ => {
                return Err(Failure::Argument(format!(
                    "smoothing={other:?}: expected \"auto\", \"off\" or a number ≥ 0"
                )));
            }
        },
    })
}

/// The CLI's list of gross errors, with rows instead of file lines.
pub(super) fn outlier_list(rows: &[usize], outliers: &[Outlier]) -> Option<String> {
    if outliers.is_empty() {
        return None;
    }
    let list: Vec<String> = outliers
        .iter()
        .map(|o| format!("row {} ({:.1} µm off)", rows[o.index], o.residual * 1e3))
        .collect();
    Some(format!(
        "{} gross error(s) among the measurements (robust residual test against the other measurements): {}",
        outliers.len(),
        list.join(", ")
    ))
}

fn check_commands(machine: &Scissor, samples: &[Sample]) -> Result<(), Failure> {
    for (k, s) in samples.iter().enumerate() {
        machine
            .check_command(&s.command)
            .map_err(|e| Failure::Kinematics {
                row: Some(k),
                message: format!(
                    "row {k}: command (d1, d2) = ({}, {}): {}",
                    s.command.x,
                    s.command.y,
                    chain(&e)
                ),
            })?;
    }
    Ok(())
}

/// Fits a map as `pkcal calibrate` does: commands checked, gross errors refused (or, with
/// `drop_outliers`, left out), the fit, and the guard that refuses a map which predicts
/// held-out poses worse than no map.
///
/// # Errors
/// [`Failure::Kinematics`] for an inadmissible command, [`Failure::Calibration`] for a fit
/// that fails or is refused.
pub fn fit_map(
    machine: &Machine,
    commands: ArrayView2<'_, f64>,
    measured: ArrayView2<'_, f64>,
    method: Method,
    smoothing: Smoothing,
    drop_outliers: bool,
) -> Result<Map, Failure> {
    let machine = two_d(machine)?;
    let mut samples = samples_of(&commands, &measured);
    check_commands(machine, &samples)?;
    check_plausible(machine, &samples, false)?;
    let calibration =
        |what: &str, e: &dyn std::error::Error| Failure::Calibration(format!("{what}: {}", chain(e)));
    let outliers =
        find_outliers(machine, &samples).map_err(|e| calibration("cannot check the measurements", &e))?;
    let (dropped, mut warnings) = set_outliers_aside(&mut samples, &outliers, drop_outliers)?;
    let fit_samples: Vec<Sample> = samples
        .iter()
        .enumerate()
        .filter(|(i, _)| method == Method::Bicubic || !outliers.iter().any(|o| o.index == *i))
        .map(|(_, s)| *s)
        .collect();
    let (field, report) = pkcal_calib::maps::fit_map(machine, &fit_samples, method, smoothing)
        .map_err(|e| calibration(&format!("cannot build a {} map", method.name()), &e))?;
    guard_against_worse(machine, &fit_samples, &report)?;
    let with_readings: Vec<(Sample, usize)> = fit_samples.iter().map(|s| (*s, 1)).collect();
    let mut file = MapFile::new(machine, &with_readings, &field, &report, smoothing);
    if !dropped.is_empty() {
        file.dropped_outliers = dropped;
        file.content_sha256 = file.content_digest();
    }
    for v in [report.residual_rms_um, report.lambda[0], report.lambda[1]] {
        finite("a fit statistic", v)?;
    }
    warnings.extend(gap_warnings(&report));
    Ok(Map {
        file,
        machine: *machine,
        field,
        report: Some(report),
        source: "fit_map".into(),
        warnings,
    })
}

/// Refuses gross errors, or with `drop` records them (as read) and puts the prediction of
/// the other measurements in their place (a grid needs every node), as `--drop-outliers`.
fn set_outliers_aside(
    samples: &mut [Sample],
    outliers: &[Outlier],
    drop: bool,
) -> Result<(Vec<MapMeasurement>, Vec<String>), Failure> {
    let rows: Vec<usize> = (0..samples.len()).collect();
    let Some(list) = outlier_list(&rows, outliers) else {
        return Ok((Vec::new(), Vec::new()));
    };
    if !drop {
        return Err(Failure::Calibration(format!(
            "{list}; check those readings, or pass drop_outliers=True to leave them out"
        )));
    }
    let mut dropped = Vec::new();
    for o in outliers {
        let s = &mut samples[o.index];
        dropped.push(MapMeasurement {
            d1: s.command.x,
            d2: s.command.y,
            x: s.measured.x,
            y: s.measured.y,
            readings: 1,
        });
        s.measured = o.predicted;
    }
    Ok((dropped, vec![format!("left out: {list}")]))
}

/// The CLI's warnings about places the measurements leave uncovered.
fn gap_warnings(report: &FitReport) -> Vec<String> {
    report
        .gaps
        .iter()
        .map(|gap| {
            format!(
                "the measurements leave a gap around (x, y) = ({:.1}, {:.1}) mm: {:.1} mm to the nearest measured pose (typical spacing {:.1} mm); the map is less accurate there",
                gap.at.x, gap.at.y, gap.radius, gap.typical
            )
        })
        .collect()
}

/// The CLI's guard: a map that predicts held-out poses worse than no map is refused.
fn guard_against_worse(machine: &Scissor, samples: &[Sample], report: &FitReport) -> Result<(), Failure> {
    let mut sq = 0.0;
    for (k, s) in samples.iter().enumerate() {
        let p = machine.forward(&s.command).map_err(|e| Failure::Kinematics {
            row: Some(k),
            message: format!("row {k}: {}", chain(&e)),
        })?;
        sq += (s.measured - p).norm_squared();
    }
    let before_rms_um = (sq / samples.len() as f64).sqrt() * 1e3;
    if report.leave_out_rms_um.is_finite() && report.leave_out_rms_um >= before_rms_um {
        return Err(Failure::Calibration(format!(
            "refused: the map would make the machine worse at poses held out of the fit ({:.4} µm rms with the map, {:.4} µm without); nothing was written",
            report.leave_out_rms_um, before_rms_um
        )));
    }
    Ok(())
}

impl Map {
    /// The map file as `pkcal calibrate` writes it (pretty JSON).
    #[must_use]
    pub fn to_json(&self) -> String {
        self.file.to_json()
    }

    /// The expected accuracy between measured poses, µm (`None` when unknown).
    #[must_use]
    pub fn expected_accuracy_um(&self) -> Option<f64> {
        let report = self.report.as_ref()?;
        report
            .leave_out_rms_um
            .is_finite()
            .then(|| report.expected_accuracy_um())
    }

    /// The noise estimated by the fit, µm per axis.
    #[must_use]
    pub fn noise_um(&self) -> Option<f64> {
        self.report.as_ref().and_then(|r| r.noise_um)
    }

    /// Gaps the measurements leave: (x, y, radius, typical spacing), mm.
    #[must_use]
    pub fn gaps(&self) -> Vec<[f64; 4]> {
        self.report
            .as_ref()
            .map(|r| {
                r.gaps
                    .iter()
                    .map(|g| [g.at.x, g.at.y, g.radius, g.typical])
                    .collect()
            })
            .unwrap_or_default()
    }

    /// The map's machine.
    #[must_use]
    pub fn machine(&self) -> Machine {
        Machine::Scissor(self.machine)
    }

    /// The region where the map interpolates, as JSON (`{"kind": ..., ...}`).
    #[must_use]
    pub fn region_json(&self) -> String {
        serde_json::to_string(&self.file.region).unwrap_or_default()
    }
}

/// Reads a map file as `pkcal compensate` does. Without `given` the map's own machine is
/// taken (its digest then matches by construction).
///
/// # Errors
/// [`Failure::MapFile`] saying what is wrong with the file.
pub fn load_map(file: &str, text: &str, given: Option<&Machine>) -> Result<Map, Failure> {
    let given = match given {
        Some(m) => *two_d(m)?,
        None => own_machine(file, text)?,
    };
    let loaded = pkcal_io::map::load_map(file, text, &given).map_err(|e| Failure::MapFile(chain(&e)))?;
    Ok(Map {
        file: loaded.file,
        machine: loaded.machine,
        field: loaded.field,
        report: None,
        source: file.to_owned(),
        warnings: Vec::new(),
    })
}

/// The machine stored in a map file, without any other check.
/// A JSON error as `file:line:column: not a valid map file: what`, both from 1 (serde
/// counts the column of an error at the end of a line, or of an empty file, from 0), its
/// position said once.
fn json_error(file: &str, e: &serde_json::Error) -> String {
    let (line, column) = (e.line(), e.column());
    let text = e.to_string();
    let what = text
        .strip_suffix(&format!(" at line {line} column {column}"))
        .unwrap_or(&text);
    format!("{file}:{line}:{}: not a valid map file: {what}", column.max(1))
}

fn own_machine(file: &str, text: &str) -> Result<Scissor, Failure> {
    let value: Value = serde_json::from_str(text).map_err(|e| Failure::MapFile(json_error(file, &e)))?;
    let toml = value
        .pointer("/machine/toml")
        .and_then(Value::as_str)
        .ok_or_else(|| Failure::MapFile(format!("{file}: not a valid map file: no `machine.toml`")))?;
    pkcal_io::parse_machine(&format!("{file} (machine)"), toml).map_err(|e| Failure::MapFile(chain(&e)))
}

/// `outside=` → what to do outside the map's region.
///
/// # Errors
/// [`Failure::Argument`] for another value.
pub fn parse_outside(text: &str) -> Result<Outside, Failure> {
    match text {
        "refuse" => Ok(Outside::Refuse),
        "clamp" => Ok(Outside::Clamp),
        "extrapolate" => Ok(Outside::Extrapolate),
        other => Err(Failure::Argument(format!(
            "outside={other:?}: expected \"refuse\", \"clamp\" or \"extrapolate\""
        ))),
    }
}

/// Compensates targets (n, 2) into commands (n, 2) as `pkcal compensate --targets` does:
/// the machine must be the map's, every target is checked against the workspace, the
/// compensation runs in parallel batches, and every command is checked.
///
/// # Errors
/// [`Failure::MapFile`] for another machine, [`Failure::Kinematics`] for a target outside
/// the workspace or an inadmissible command, [`Failure::Compensation`] for a target the map
/// cannot compensate; each names the lowest failing row (unless `nan`).
pub fn compensate(
    map: &Map,
    machine: &Machine,
    targets: ArrayView2<'_, f64>,
    outside: Outside,
    nan: bool,
) -> Result<Output, Failure> {
    let given = pkcal_io::map::machine_digest(two_d(machine)?);
    if given != map.file.machine.sha256 {
        return Err(Failure::MapFile(format!(
            "{}: the map belongs to another machine (its machine file has SHA-256 {}, the given machine {given}); use the machine it was built for",
            map.source, map.file.machine.sha256
        )));
    }
    let n = targets.nrows();
    let mut values = vec![0.0; 2 * n];
    let mut ok = vec![true; n];
    values
        .par_chunks_mut(2)
        .zip(ok.par_iter_mut())
        .enumerate()
        .try_for_each(
            |(k, (out, flag))| match compensate_one(map, &targets, k, outside) {
                Ok(q) => {
                    out.copy_from_slice(q.as_slice());
                    Ok(())
                }
                Err(_) if nan => {
                    out.fill(f64::NAN);
                    *flag = false;
                    Ok(())
                }
                Err(e) => Err((k, e)),
            },
        )
        .or_else(|_| lowest_failure(map, &targets, outside, n))?;
    Ok(Output {
        values,
        ok: nan.then_some(ok),
    })
}

/// Re-runs the targets in order to name the lowest failing one (the parallel pass stops
/// at any failure).
fn lowest_failure(
    map: &Map,
    targets: &ArrayView2<'_, f64>,
    outside: Outside,
    n: usize,
) -> Result<(), Failure> {
    for k in 0..n {
        compensate_one(map, targets, k, outside)?;
    }
    Ok(())
}

fn compensate_one(
    map: &Map,
    targets: &ArrayView2<'_, f64>,
    k: usize,
    outside: Outside,
) -> Result<Command<2>, Failure> {
    let p = Pose::<2>::new(targets[[k, 0]], targets[[k, 1]]);
    let at = format!("row {k}: target (x, y) = ({}, {})", p.x, p.y);
    let model = &map.machine;
    let kin = |e: &dyn std::error::Error| Failure::Kinematics {
        row: Some(k),
        message: format!("{at}: {}", chain(e)),
    };
    model.check_pose(&p).map_err(|e| kin(&e))?;
    let q = pkcal_core::compensation::compensate(model, &map.field, &p, outside).map_err(|e| {
        Failure::Compensation {
            row: Some(k),
            message: format!("{at}: {}", chain(&e)),
        }
    })?;
    model.check_command(&q).map_err(|e| kin(&e))?;
    if !(q.x.is_finite() && q.y.is_finite()) {
        return Err(Failure::Kinematics {
            row: Some(k),
            message: format!("{at}: internal error: the command is not finite; nothing was written"),
        });
    }
    Ok(q)
}
