//! Calibration: compensation maps (`pkcal calibrate`, `pkcal compensate`) and parametric
//! identification (`pkcal identify`, `identify --analyze`), with the CLI's checks and
//! guards, on arrays instead of files (a "row" is the array's row index, from 0).

use numpy::ndarray::ArrayView2;
use pkcal_calib::identify::{Analysis, IdentifyOptions, Loss, analyze as analyse, identify as run_identify};
use pkcal_calib::maps::{FitReport, FittedField, Method, Outlier, Sample, Smoothing, find_outliers};
use pkcal_core::compensation::Outside;
use pkcal_core::{Command, Mechanism, Pose, Scissor};
use pkcal_io::map::{MapFile, MapMeasurement};
use rayon::prelude::*;
use serde_json::{Value, json};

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

fn two_d(machine: &Machine) -> &Scissor {
    match machine {
        Machine::Scissor(m) => m,
    }
}

fn samples_of(commands: &ArrayView2<'_, f64>, measured: &ArrayView2<'_, f64>) -> Vec<Sample> {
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
fn outlier_list(rows: &[usize], outliers: &[Outlier]) -> Option<String> {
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
    let machine = two_d(machine);
    let mut samples = samples_of(&commands, &measured);
    check_commands(machine, &samples)?;
    let calibration =
        |what: &str, e: &dyn std::error::Error| Failure::Calibration(format!("{what}: {}", chain(e)));
    let outliers =
        find_outliers(machine, &samples).map_err(|e| calibration("cannot check the measurements", &e))?;
    let rows: Vec<usize> = (0..samples.len()).collect();
    let mut warnings = Vec::new();
    let mut dropped = Vec::new();
    if let Some(list) = outlier_list(&rows, &outliers) {
        if !drop_outliers {
            return Err(Failure::Calibration(format!(
                "{list}; check those readings, or pass drop_outliers=True to leave them out"
            )));
        }
        warnings.push(format!("left out: {list}"));
        for o in &outliers {
            let s = &mut samples[o.index];
            dropped.push(MapMeasurement {
                d1: s.command.x,
                d2: s.command.y,
                x: s.measured.x,
                y: s.measured.y,
                readings: 1,
            });
            // A grid needs every node: there the prediction of the others stands in.
            s.measured = o.predicted;
        }
    }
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
    warnings.extend(report.gaps.iter().map(|gap| {
        format!(
            "the measurements leave a gap around (x, y) = ({:.1}, {:.1}) mm: {:.1} mm to the nearest measured pose (typical spacing {:.1} mm); the map is less accurate there",
            gap.at.x, gap.at.y, gap.radius, gap.typical
        )
    }));
    Ok(Map {
        file,
        machine: *machine,
        field,
        report: Some(report),
        source: "fit_map".into(),
        warnings,
    })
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
        Some(m) => *two_d(m),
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
fn own_machine(file: &str, text: &str) -> Result<Scissor, Failure> {
    let value: Value = serde_json::from_str(text).map_err(|e| {
        Failure::MapFile(format!(
            "{file}:{}:{}: not a valid map file: {e}",
            e.line(),
            e.column()
        ))
    })?;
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
    let given = pkcal_io::map::machine_digest(two_d(machine));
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

/// The parameter indices of `params` (all when `None`) less `fix`, as `identify --params
/// --fix` reads them.
///
/// # Errors
/// [`Failure::Argument`] for an unknown name or an empty set.
pub fn free_params(
    machine: &Machine,
    params: Option<&[String]>,
    fix: &[String],
) -> Result<Vec<usize>, Failure> {
    let names = machine.param_names();
    let index = |name: &str, what: &str| {
        names.iter().position(|n| *n == name).ok_or_else(|| {
            Failure::Argument(format!(
                "{what}: unknown parameter `{name}`; the parameters are {}",
                names.join(", ")
            ))
        })
    };
    let mut free: Vec<usize> = match params {
        None => (0..names.len()).collect(),
        Some(list) => list
            .iter()
            .map(|n| index(n.trim(), "params"))
            .collect::<Result<_, _>>()?,
    };
    for n in fix {
        let k = index(n.trim(), "fix")?;
        free.retain(|i| *i != k);
    }
    free.sort_unstable();
    free.dedup();
    if free.is_empty() {
        return Err(Failure::Argument(
            "params/fix leave no parameter to identify".into(),
        ));
    }
    Ok(free)
}

/// `loss=` → the identification's loss.
///
/// # Errors
/// [`Failure::Argument`] for another value.
pub fn parse_loss(text: &str) -> Result<Loss, Failure> {
    match text {
        "l2" => Ok(Loss::L2),
        "huber" => Ok(Loss::Huber),
        other => Err(Failure::Argument(format!(
            "loss={other:?}: expected \"l2\" or \"huber\""
        ))),
    }
}

/// An identifiability analysis, as plain data.
#[derive(Debug, Clone, PartialEq)]
pub struct AnalysisOut {
    /// The parameters analysed.
    pub names: Vec<String>,
    /// Singular values of the column-scaled Jacobian, largest first.
    pub singular_values: Vec<f64>,
    /// σ_max/σ_min (infinite when rank-deficient).
    pub condition_number: f64,
    /// The numerical rank.
    pub rank: usize,
    /// Directions the poses cannot see: coefficients per parameter.
    pub unidentifiable: Vec<Vec<(String, f64)>>,
    /// Directions seen only weakly.
    pub weak: Vec<Vec<(String, f64)>>,
    /// A base (identifiable) set.
    pub base: Vec<String>,
    /// Observability indices O1, O2, O3.
    pub observability: [f64; 3],
    /// `pkcal identify --analyze --json`'s object.
    pub json: Value,
}

fn finite_or_null(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

fn directions_json(directions: &[Vec<(String, f64)>]) -> Vec<Value> {
    directions
        .iter()
        .map(|d| Value::Object(d.iter().map(|(n, c)| (n.clone(), json!(c))).collect()))
        .collect()
}

fn analysis_out(a: &Analysis) -> AnalysisOut {
    let json = json!({
        "parameters": a.names,
        "singular_values": a.singular_values,
        "condition_number": finite_or_null(a.condition_number),
        "rank": a.rank,
        "unidentifiable": directions_json(&a.unidentifiable),
        "weakly_identifiable": directions_json(&a.weak),
        "base": a.base,
        "observability": { "o1": a.o1, "o2": a.o2, "o3": a.o3 },
    });
    AnalysisOut {
        names: a.names.clone(),
        singular_values: a.singular_values.clone(),
        condition_number: a.condition_number,
        rank: a.rank,
        unidentifiable: a.unidentifiable.clone(),
        weak: a.weak.clone(),
        base: a.base.clone(),
        observability: [a.o1, a.o2, a.o3],
        json,
    }
}

/// Identifiability of planned poses, as `pkcal identify --analyze`.
///
/// # Errors
/// [`Failure::Kinematics`] for a pose outside the workspace.
pub fn analyze(
    machine: &Machine,
    poses: ArrayView2<'_, f64>,
    free: &[usize],
    frame: bool,
) -> Result<AnalysisOut, Failure> {
    let m = two_d(machine);
    let commands: Vec<Command<2>> = (0..poses.nrows())
        .map(|k| {
            let p = Pose::<2>::new(poses[[k, 0]], poses[[k, 1]]);
            let at = |e: pkcal_core::KinematicsError| Failure::Kinematics {
                row: Some(k),
                message: format!("row {k}: target (x, y) = ({}, {}): {}", p.x, p.y, chain(&e)),
            };
            m.check_pose(&p).map_err(at)?;
            m.ideal_inverse(&p).map_err(at)
        })
        .collect::<Result<_, _>>()?;
    let (j, names) = pkcal_calib::identify::residual_jacobian(m, &commands, free, frame)
        .map_err(|e| Failure::Calibration(chain(&e)))?;
    Ok(analysis_out(&analyse(&j, &names)))
}

/// The options of [`identify`].
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifyArgs {
    /// Parameter indices to identify.
    pub free: Vec<usize>,
    /// The loss.
    pub loss: Loss,
    /// Identify the instrument's frame too.
    pub frame: bool,
    /// Leave gross errors out instead of refusing them.
    pub drop_outliers: bool,
}

/// An identification, as plain data.
#[derive(Debug, Clone)]
pub struct Identified {
    /// The identified machine.
    pub machine: Machine,
    /// Names of the identified parameters (and the frame's).
    pub names: Vec<String>,
    /// Their values.
    pub values: Vec<f64>,
    /// Their standard errors.
    pub std_errors: Vec<f64>,
    /// Correlation matrix, row-major, names × names.
    pub correlation: Vec<f64>,
    /// Identifiability at the identified machine.
    pub analysis: AnalysisOut,
    /// Identifiability at the start.
    pub start_analysis: AnalysisOut,
    /// Requested parameters left at their start values.
    pub not_identified: Vec<String>,
    /// Residual RMS before and after, µm.
    pub rms_um: [f64; 2],
    /// Rows (of the given arrays) whose residual is a gross error.
    pub outlier_rows: Vec<usize>,
    /// Solver evaluations.
    pub evaluations: usize,
    /// The identified frame (tx mm, ty mm, rotation rad) when asked for.
    pub frame: Option<[f64; 3]>,
    /// Warnings (dropped or down-weighted gross errors), as the CLI prints them.
    pub warnings: Vec<String>,
    /// `pkcal identify --json`'s object (with `outlier_rows` for `outlier_lines`).
    pub json: Value,
}

/// Identifies error parameters as `pkcal identify` does: gross errors refused unless
/// dropped or down-weighted (`huber`), the solve, and the guard on held-out poses.
///
/// # Errors
/// [`Failure::Calibration`] for a failed or refused identification.
pub fn identify(
    machine: &Machine,
    commands: ArrayView2<'_, f64>,
    measured: ArrayView2<'_, f64>,
    args: &IdentifyArgs,
) -> Result<Identified, Failure> {
    let start = two_d(machine);
    let mut samples = samples_of(&commands, &measured);
    let mut rows: Vec<usize> = (0..samples.len()).collect();
    let outliers = if args.frame {
        Vec::new()
    } else {
        find_outliers(start, &samples)
            .map_err(|e| Failure::Calibration(format!("cannot check the measurements: {}", chain(&e))))?
    };
    let mut warnings = Vec::new();
    if let Some(list) = outlier_list(&rows, &outliers) {
        if !args.drop_outliers && args.loss != Loss::Huber {
            return Err(Failure::Calibration(format!(
                "{list}; check those readings, pass drop_outliers=True to leave them out, or loss=\"huber\" to down-weight them"
            )));
        }
        if args.drop_outliers {
            warnings.push(format!("left out: {list}"));
            let keep = |i: &usize| !outliers.iter().any(|o| o.index == *i);
            samples = samples
                .iter()
                .enumerate()
                .filter(|(i, _)| keep(i))
                .map(|(_, s)| *s)
                .collect();
            rows.retain(keep);
        } else {
            warnings.push(format!("down-weighted by the Huber loss: {list}"));
        }
    }
    let options = IdentifyOptions {
        free: args.free.clone(),
        frame: args.frame,
        loss: args.loss,
    };
    let id = run_identify(start, &samples, &options)
        .map_err(|e| Failure::Calibration(format!("identification failed: {}", chain(&e))))?;
    guard_held_out(start, &samples, &options)?;
    for v in id.values.iter().chain(&id.std_errors) {
        finite("an identified value", *v)?;
    }
    let outlier_rows: Vec<usize> = id.outliers.iter().map(|k| rows[*k]).collect();
    Ok(identified(&id, outlier_rows, args.frame, warnings))
}

fn identified(
    id: &pkcal_calib::identify::Identification<Scissor>,
    outlier_rows: Vec<usize>,
    frame: bool,
    warnings: Vec<String>,
) -> Identified {
    let analysis = analysis_out(&id.analysis);
    let start_analysis = analysis_out(&id.start_analysis);
    let p = id.correlation.nrows();
    let correlation: Vec<f64> = (0..p * p).map(|k| id.correlation[(k / p, k % p)]).collect();
    let params: serde_json::Map<String, Value> = id
        .names
        .iter()
        .zip(id.values.iter().zip(&id.std_errors))
        .map(|(n, (v, e))| (n.clone(), json!({ "value": v, "std_error": e })))
        .collect();
    let matrix: Vec<Vec<f64>> = correlation.chunks(p.max(1)).map(<[f64]>::to_vec).collect();
    let mut json = analysis.json.clone();
    if let Value::Object(o) = &mut json {
        o.remove("observability");
        o.remove("base");
        o.remove("parameters");
        o.insert("parameters".into(), Value::Object(params));
        o.insert("analysis_at_start".into(), start_analysis.json.clone());
        o.insert("not_identified".into(), json!(id.fixed_unidentifiable));
        o.insert(
            "correlation".into(),
            json!({ "parameters": id.names, "matrix": matrix }),
        );
        o.insert("rms_before_um".into(), json!(id.rms_before_um));
        o.insert("rms_after_um".into(), json!(id.rms_after_um));
        o.insert("outlier_rows".into(), json!(outlier_rows));
        o.insert("evaluations".into(), json!(id.evaluations));
    }
    Identified {
        machine: Machine::Scissor(id.machine),
        names: id.names.clone(),
        values: id.values.clone(),
        std_errors: id.std_errors.clone(),
        correlation,
        analysis,
        start_analysis,
        not_identified: id.fixed_unidentifiable.clone(),
        rms_um: [id.rms_before_um, id.rms_after_um],
        outlier_rows,
        evaluations: id.evaluations,
        frame: frame.then_some([id.frame.tx, id.frame.ty, id.frame.rotation]),
        warnings,
        json,
    }
}

/// The CLI's guard: identify again without every fifth pose; refuse a model that predicts
/// those poses worse than the starting model.
fn guard_held_out(start: &Scissor, samples: &[Sample], options: &IdentifyOptions) -> Result<(), Failure> {
    let held: Vec<Sample> = samples.iter().copied().step_by(5).collect();
    let train: Vec<Sample> = samples
        .iter()
        .copied()
        .enumerate()
        .filter(|(i, _)| i % 5 != 0)
        .map(|(_, s)| s)
        .collect();
    if train.len() < 10 || held.is_empty() {
        return Ok(());
    }
    let check = run_identify(start, &train, options).map_err(|e| {
        Failure::Calibration(format!(
            "identification of the held-in poses failed: {}",
            chain(&e)
        ))
    })?;
    let rms = |m: &Scissor, f: &pkcal_calib::identify::Frame| -> Result<f64, Failure> {
        let mut sq = 0.0;
        for s in &held {
            let p = m
                .forward(&s.command)
                .map_err(|e| Failure::Calibration(chain(&e)))?;
            sq += (f.to_instrument(&p) - s.measured).norm_squared();
        }
        Ok((sq / held.len() as f64).sqrt() * 1e3)
    };
    let start_frame = if options.frame {
        check.frame
    } else {
        pkcal_calib::identify::Frame::default()
    };
    let (with, without) = (rms(&check.machine, &check.frame)?, rms(start, &start_frame)?);
    if with < without {
        return Ok(());
    }
    Err(Failure::Calibration(format!(
        "refused: the identified model predicts poses held out of the fit worse than the starting model ({with:.4} µm rms against {without:.4} µm); nothing was written"
    )))
}
