//! Parametric identification (`pkcal identify`, `identify --analyze`), with the CLI's
//! checks and guards, on arrays instead of files (a "row" is the array's row index, from 0).

use numpy::ndarray::ArrayView2;
use pkcal_calib::identify::{Analysis, IdentifyOptions, Loss, analyze as analyse, identify as run_identify};
use pkcal_calib::maps::{Sample, find_outliers};
use pkcal_core::{Command, Mechanism, Pose, Scissor};
use serde_json::{Value, json};

use super::maps::{outlier_list, samples_of, two_d};
use super::{Failure, Machine, chain, finite};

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
    /// What to measure next, in plain words (the generic engine's advice; empty for the
    /// scissor's analysis).
    pub advice: Vec<String>,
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
        advice: Vec::new(),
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
    let m = two_d(machine)?;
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
    pub std_errors: Vec<Option<f64>>,
    /// The combinations of the identified parameters the data do not determine (name →
    /// coefficient, largest ±1); empty when every parameter is determined.
    pub not_determined: Vec<Vec<(String, f64)>>,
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
    /// Rows (of the given arrays) whose residual is a gross error: those dropped, else
    /// those down-weighted (the CLI's `outlier_lines`).
    pub outlier_rows: Vec<usize>,
    /// The other kinds' gross errors as the residual test found them (the dropped ones,
    /// else those the Huber loss down-weighted); empty for the scissor.
    pub gross_errors: Vec<GrossRow>,
    /// The other kinds' rows left out by `drop_outliers`.
    pub dropped_rows: Vec<usize>,
    /// Solver evaluations.
    pub evaluations: usize,
    /// The identified frame when asked for: (name, value, standard error) of tx, ty
    /// (mm), rotation (rad) for the scissor; tx, ty, tz (mm), rx, ry, rz (degrees) for the
    /// 3-D kinds.
    pub frame: Option<Vec<(String, f64, Option<f64>)>>,
    /// Warnings (dropped or down-weighted gross errors), as the CLI prints them.
    pub warnings: Vec<String>,
    /// `pkcal identify --json`'s object (with `outlier_rows` for `outlier_lines`).
    pub json: Value,
}

/// A gross error of the residual test (the other kinds than the scissor).
#[derive(Debug, Clone, PartialEq)]
pub struct GrossRow {
    /// Its row in the given arrays, from 0.
    pub row: usize,
    /// Its deleted residual (fit − measured, the fit made without it) per measured
    /// coordinate, in the pose axes' units (mm; degrees for the Stewart's angles).
    pub residual: Vec<f64>,
    /// Its leave-one-out statistic, robust σ.
    pub statistic: f64,
    /// The threshold it exceeds, robust σ.
    pub threshold: f64,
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
    let start = two_d(machine)?;
    let (samples, rows, warnings) = screen(start, samples_of(&commands, &measured), args)?;
    let options = IdentifyOptions {
        free: args.free.clone(),
        frame: args.frame,
        loss: args.loss,
    };
    let id = run_identify(start, &samples, &options)
        .map_err(|e| Failure::Calibration(format!("identification failed: {}", chain(&e))))?;
    guard_held_out(start, &samples, &options)?;
    for v in id.values.iter().chain(id.std_errors.iter().flatten()) {
        finite("an identified value", *v)?;
    }
    let outlier_rows: Vec<usize> = id.outliers.iter().map(|k| rows[*k]).collect();
    Ok(identified(&id, outlier_rows, args.frame, warnings))
}

/// The samples kept, their rows in the given arrays, and the warnings.
type Screened = (Vec<Sample>, Vec<usize>, Vec<String>);

/// The CLI's screen for gross errors: refused, dropped (`drop_outliers`) or left to the
/// Huber loss. The samples kept, their rows in the given arrays, and the warnings.
fn screen(start: &Scissor, samples: Vec<Sample>, args: &IdentifyArgs) -> Result<Screened, Failure> {
    super::maps::check_plausible(start, &samples, args.frame)?;
    let rows: Vec<usize> = (0..samples.len()).collect();
    let outliers = if args.frame {
        Vec::new()
    } else {
        find_outliers(start, &samples)
            .map_err(|e| Failure::Calibration(format!("cannot check the measurements: {}", chain(&e))))?
    };
    let Some(list) = outlier_list(&rows, &outliers) else {
        return Ok((samples, rows, Vec::new()));
    };
    if !args.drop_outliers && args.loss != Loss::Huber {
        return Err(Failure::Calibration(format!(
            "{list}; check those readings, pass drop_outliers=True to leave them out, or loss=\"huber\" to down-weight them"
        )));
    }
    if !args.drop_outliers {
        return Ok((
            samples,
            rows,
            vec![format!("down-weighted by the Huber loss: {list}")],
        ));
    }
    let keep = |i: &usize| !outliers.iter().any(|o| o.index == *i);
    let kept = rows.iter().filter(|i| keep(i)).map(|i| samples[*i]).collect();
    let rows = rows.into_iter().filter(keep).collect();
    Ok((kept, rows, vec![format!("left out: {list}")]))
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
        // A parameter the data do not determine has no standard error: null, as the CLI.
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
        o.insert("not_determined".into(), json!(directions_json(&id.undetermined)));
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
        not_determined: id.undetermined.clone(),
        correlation,
        analysis,
        start_analysis,
        not_identified: id.fixed_unidentifiable.clone(),
        rms_um: [id.rms_before_um, id.rms_after_um],
        outlier_rows,
        evaluations: id.evaluations,
        frame: frame.then(|| {
            let se = |n: &str| {
                id.names
                    .iter()
                    .position(|m| m == n)
                    .and_then(|j| id.std_errors[j])
            };
            let frame = [id.frame.tx, id.frame.ty, id.frame.rotation];
            ["tx", "ty", "rotation"]
                .iter()
                .zip(pkcal_calib::identify::FRAME_NAMES.iter().zip(frame))
                .map(|(n, (key, v))| ((*n).to_owned(), v, se(key)))
                .collect()
        }),
        gross_errors: Vec::new(),
        dropped_rows: Vec::new(),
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
