//! `pkcal.identify` of the other kinds than the scissor (the linear delta, the Stewart
//! platform) as `pkcal identify` runs it (pkcal-cli's `commands::generic::identify`,
//! `robust` and `frame`), step for step so that the results are the CLI's bit for bit on
//! the same data: the data's locks, the count of measured values, the fit (or the joint
//! fit of the machine and the instrument's frame, `frame`) with its gross errors treated
//! (refused by default, left out with `drop_outliers`, down-weighted with `loss="huber"`,
//! both: left out, then the rest fitted under Huber's loss; pkcal-calib's
//! `identify_robust` and `identify_drop_then_huber`, as the CLI calls them), the held-out
//! check, and the standard errors scaled by the residuals' variance factor. Rows are named
//! from 0 where the CLI names `file:line`, options by their Python names.

use numpy::ndarray::ArrayView2;
use pkcal_calib::ident::robust::{Gross, Robust, Treatment, identify_drop_then_huber, identify_robust};
use pkcal_calib::ident::{
    FrameKind, Framed, GaugeOverlap, IdentError, IdentOptions, Identifiability, Observation, RigidFrame,
    assess, data_locks, frame_gauge, frame_std_errors, held_options, held_out_check, weighted_jacobian,
};
use pkcal_core::kind::Unit;
use pkcal_core::{Kind, LinearDelta, Stewart};
use serde_json::{Value, json};

use super::identify::{GrossRow, Identified};
use super::nd_ident::{NdArgs, ident_failure, observations, result_of, sigmas};
use super::{Failure, Machine, chain};

/// What to do besides the plain fit: `frame=True`, `loss="huber"`, `drop_outliers=True`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Treat {
    /// Fit the instrument's frame (tx, ty, tz mm; rx, ry, rz degrees) jointly.
    pub frame: bool,
    /// Huber's loss (gross errors down-weighted).
    pub huber: bool,
    /// Gross errors left out.
    pub drop_outliers: bool,
}

/// Identifies the error parameters (and the frame) from commands (n, N) and measured
/// poses (n, M) as `pkcal identify` does; NaN marks a coordinate not measured.
///
/// # Errors
/// [`Failure::Argument`] for a bad option, row or combination the CLI refuses,
/// [`Failure::Calibration`] for gross errors not treated, too few values, a held-out check
/// failed or a solve that fails, [`Failure::Kinematics`] for a command the model cannot
/// place.
pub fn identify(
    machine: &Machine,
    commands: ArrayView2<'_, f64>,
    measured: ArrayView2<'_, f64>,
    args: &NdArgs,
    treat: Treat,
) -> Result<Identified, Failure> {
    let data = Data {
        machine,
        commands: &commands,
        measured: &measured,
        args,
    };
    match machine {
        Machine::LinearDelta(m) => run::<LinearDelta, 3, 3>(m, &data, treat),
        Machine::Stewart(m) => run::<Stewart, 6, 6>(m, &data, treat),
        Machine::Scissor(_) => Err(Failure::Argument(
            "internal error: the scissor is identified by adapter::identify".into(),
        )),
    }
}

/// The inputs of [`identify`].
struct Data<'a, 'v> {
    machine: &'a Machine,
    commands: &'a ArrayView2<'v, f64>,
    measured: &'a ArrayView2<'v, f64>,
    args: &'a NdArgs,
}

fn run<K: FrameKind<N, M>, const N: usize, const M: usize>(
    start: &K,
    data: &Data<'_, '_>,
    treat: Treat,
) -> Result<Identified, Failure> {
    let sigma = sigmas::<K, N, M>(data.args)?;
    let obs = observations::<K, N, M>(data.commands, data.measured, sigma)?;
    let mut options = data.args.options();
    let locks = data_locks(start, &obs).apply(&mut options);
    if treat.frame {
        return framed(start, data.machine, &obs, &options, locks, treat);
    }
    check_count(start, &obs, &options)?;
    let at_start = assess(start, &obs, &options).map_err(|e| ident_error(&e))?;
    let robust = robust_fit(start, &obs, &options, treat)?;
    let held = held_out_check(start, &robust.observations, &options).map_err(|e| ident_error(&e))?;
    if let Some(h) = held.filter(|h| h.fitted_rms >= h.start_rms) {
        return Err(Failure::Calibration(format!(
            "refused: the identified model predicts the {} measurements held out of the fit worse than the starting model ({:.4} against {:.4}, rms of residual/σ)",
            h.held, h.fitted_rms, h.start_rms
        )));
    }
    let mut id = robust.identified.clone();
    let factor = scale_by_residuals(&mut id.report, id.chi_square, id.residual_count);
    let machine = data.machine.with_params(&id.params)?;
    let mut out = result_of(start, machine, &obs, &id, &at_start)?;
    add_findings::<K, N, M>(&mut out, &obs, &robust, treat.huber);
    add_common(&mut out, &locks, factor);
    Ok(out)
}

/// The treatment `loss` and `drop_outliers` ask for, and whether the rest is then fitted
/// under Huber's loss (both together, as the CLI's `robust::treatment`: the gross errors
/// left out, then the rest fitted under Huber's loss).
fn treatment(treat: Treat) -> (Treatment, bool) {
    match (treat.huber, treat.drop_outliers) {
        (true, true) => (Treatment::Drop, true),
        (true, false) => (Treatment::Huber, false),
        (false, true) => (Treatment::Drop, false),
        (false, false) => (Treatment::Test, false),
    }
}

/// The fit with its gross errors treated as `treat` says (pkcal-calib's
/// `identify_robust`, or `identify_drop_then_huber` for both), the ones not treated
/// refused in the CLI's words: the CLI's `robust::fit`, for the plain and the joint fit.
fn robust_fit<K: Kind<N, M>, const N: usize, const M: usize>(
    start: &K,
    obs: &[Observation<N, M>],
    options: &IdentOptions,
    treat: Treat,
) -> Result<Robust<K, N, M>, Failure> {
    let (treatment, then_huber) = treatment(treat);
    let robust = if then_huber {
        identify_drop_then_huber(start, obs, options)
    } else {
        identify_robust(start, obs, options, treatment)
    }
    .map_err(|e| ident_error(&e))?;
    refuse_gross::<K, N, M>(obs, &robust, treatment, then_huber)?;
    Ok(robust)
}

/// pkcal-calib's error, with the row (from 0) of the observation it names.
fn ident_error(e: &IdentError) -> Failure {
    match e {
        IdentError::Kinematics { index, source } => Failure::Kinematics {
            row: Some(*index),
            message: format!(
                "row {index}: the model cannot place this command during identification: {}",
                chain(source)
            ),
        },
        IdentError::Observation { index, reason } => Failure::Argument(format!("row {index}: {reason}")),
        IdentError::Option { .. } => Failure::Argument(chain(e)),
        other => ident_failure("identification failed", other),
    }
}

fn value_count<const N: usize, const M: usize>(obs: &[Observation<N, M>]) -> usize {
    obs.iter().map(Observation::rows).sum()
}

/// Refuses fewer measured values than free unknowns (after the locks and `fix`).
fn check_count<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    obs: &[Observation<N, M>],
    options: &IdentOptions,
) -> Result<(), Failure> {
    let unknowns = weighted_jacobian(m, obs, options)
        .map_err(|e| ident_error(&e))?
        .names;
    let values = value_count(obs);
    if values >= unknowns.len() {
        return Ok(());
    }
    Err(Failure::Calibration(format!(
        "{values} measured values ({} observations) for {} free parameters ({}): fewer points than parameters; measure more points, or hold some with fix or params",
        obs.len(),
        unknowns.len(),
        unknowns.join(", ")
    )))
}

/// The gross errors the CLI refuses: any under the plain least squares, those that
/// remain after leaving out a fifth under `drop_outliers` alone (with `loss="huber"` too
/// they are down-weighted).
fn refuse_gross<K: Kind<N, M>, const N: usize, const M: usize>(
    obs: &[Observation<N, M>],
    robust: &Robust<K, N, M>,
    treatment: Treatment,
    then_huber: bool,
) -> Result<(), Failure> {
    let scale = robust.test.scale;
    let found: Vec<&Gross> = robust.dropped.iter().chain(&robust.test.gross).collect();
    if treatment == Treatment::Test && !found.is_empty() {
        return Err(Failure::Calibration(format!(
            "{}; check those readings, pass drop_outliers=True to leave them out, or loss=\"huber\" to down-weight them",
            gross_list::<K, N, M>(obs, &found, scale)
        )));
    }
    if treatment == Treatment::Drop && !then_huber && !robust.test.gross.is_empty() {
        let remaining: Vec<&Gross> = robust.test.gross.iter().collect();
        return Err(Failure::Calibration(format!(
            "{}; they remain after leaving out {} measurements (at most a fifth are): the data disagree more widely than a few blunders; check the machine and the σ given",
            gross_list::<K, N, M>(obs, &remaining, scale),
            robust.dropped.len()
        )));
    }
    Ok(())
}

/// "row 7: residual z +1.0012 mm (fit − measured) is 98.1 robust σ …" for each, as the
/// CLI words them.
fn gross_list<K: Kind<N, M>, const N: usize, const M: usize>(
    obs: &[Observation<N, M>],
    gross: &[&Gross],
    scale: f64,
) -> String {
    let rows: Vec<String> = gross
        .iter()
        .map(|g| {
            format!(
                "row {}: {} (fit − measured) is {:.1} robust σ (leave-one-out), above the threshold {:.2}",
                g.index,
                residual_text::<K, N, M>(obs, g),
                g.statistic,
                g.threshold
            )
        })
        .collect();
    format!(
        "{} gross error(s) among the measurements (studentized leave-one-out residual test, robust σ = {scale:.3} × the σ given): {}",
        gross.len(),
        rows.join("; ")
    )
}

fn residual_text<K: Kind<N, M>, const N: usize, const M: usize>(
    obs: &[Observation<N, M>],
    g: &Gross,
) -> String {
    let unit = |u: Unit| if u == Unit::Degree { "°" } else { "mm" };
    let parts: Vec<String> = match obs.get(g.index) {
        Some(Observation::Pose { mask, .. }) => K::INFO
            .pose_axes
            .iter()
            .zip(mask)
            .filter(|(_, m)| **m)
            .zip(&g.residual)
            .map(|((a, _), r)| format!("{} {r:+.4} {}", a.name, unit(a.unit)))
            .collect(),
        _ => g.residual.iter().map(|r| format!("{r:+.4}")).collect(),
    };
    format!("residual {}", parts.join(", "))
}

/// The a-posteriori variance factor sqrt(χ² / (rows − rank)) applied to the standard
/// errors (as the CLI's `scale_by_residuals`); `None` without a degree of freedom.
fn scale_by_residuals(report: &mut Identifiability, chi_square: f64, rows: usize) -> Option<f64> {
    let dof = rows.checked_sub(report.rank).filter(|d| *d > 0)?;
    let factor = (chi_square / dof as f64).sqrt();
    for s in report.standard_errors.iter_mut().flatten() {
        *s *= factor;
    }
    Some(factor)
}

/// The gross errors into the result: rows, residuals, warnings and the CLI's JSON keys.
fn add_findings<K: Kind<N, M>, const N: usize, const M: usize>(
    out: &mut Identified,
    obs: &[Observation<N, M>],
    robust: &Robust<K, N, M>,
    huber: bool,
) {
    let shown = if robust.dropped.is_empty() {
        &robust.test.gross
    } else {
        &robust.dropped
    };
    out.gross_errors = shown
        .iter()
        .map(|g| GrossRow {
            row: g.index,
            residual: g.residual.clone(),
            statistic: g.statistic,
            threshold: g.threshold,
        })
        .collect();
    out.outlier_rows = shown.iter().map(|g| g.index).collect();
    out.dropped_rows = robust.dropped.iter().map(|g| g.index).collect();
    let scale = robust.test.scale;
    if !robust.dropped.is_empty() {
        let all: Vec<&Gross> = robust.dropped.iter().collect();
        out.warnings
            .push(format!("left out: {}", gross_list::<K, N, M>(obs, &all, scale)));
    }
    if huber && !robust.test.gross.is_empty() {
        let all: Vec<&Gross> = robust.test.gross.iter().collect();
        out.warnings.push(format!(
            "down-weighted by the Huber loss: {}",
            gross_list::<K, N, M>(obs, &all, scale)
        ));
    }
    if let Value::Object(o) = &mut out.json {
        let gross: Vec<Value> = out
            .gross_errors
            .iter()
            .map(|g| json!({"row": g.row, "residual": g.residual, "statistic": g.statistic, "threshold": g.threshold}))
            .collect();
        o.insert("outlier_rows".into(), json!(out.outlier_rows));
        o.insert("gross_errors".into(), json!(gross));
        o.insert("dropped_rows".into(), json!(out.dropped_rows));
        o.insert("loss".into(), json!(if huber { "huber" } else { "l2" }));
        o.insert("robust_scale".into(), json!(scale));
        o.insert("untestable_rows".into(), json!(robust.test.untestable));
    }
}

/// The data's locks (also advice, as the CLI's `--json` has them) and the variance factor.
fn add_common(out: &mut Identified, locks: &[String], factor: Option<f64>) {
    let mut advice = locks.to_vec();
    advice.extend(out.analysis.advice.iter().cloned());
    out.analysis.advice = advice;
    if let Value::Object(o) = &mut out.json {
        o.insert("locked".into(), json!(locks));
        o.insert("advice".into(), json!(out.analysis.advice));
        o.insert("variance_factor".into(), json!(factor));
    }
}

/// `frame=True`: the machine and the instrument's frame jointly, as `pkcal identify
/// --frame` (full poses only), its gross errors tested, left out or down-weighted as in
/// the plain fit; the held-out check over the observations the final fit used.
fn framed<K: FrameKind<N, M>, const N: usize, const M: usize>(
    start: &K,
    machine: &Machine,
    obs: &[Observation<N, M>],
    options: &IdentOptions,
    mut reasons: Vec<String>,
    treat: Treat,
) -> Result<Identified, Failure> {
    let (framed, joint, gauge, robust) = joint_fit(start, obs, options, treat)?;
    let held = held_out_check(&framed, &robust.observations, &joint).map_err(|e| ident_error(&e))?;
    if let Some(h) = held.filter(|h| h.fitted_rms >= h.start_rms) {
        return Err(Failure::Calibration(format!(
            "refused: the identified model and frame predict the {} measurements held out of the fit worse than the start ({:.4} against {:.4}, rms of residual/σ)",
            h.held, h.fitted_rms, h.start_rms
        )));
    }
    let mut id = robust.identified.clone();
    let factor = scale_by_residuals(&mut id.report, id.chi_square, id.residual_count);
    let at_start = assess(&framed, obs, &joint).map_err(|e| ident_error(&e))?;
    let identified = machine.with_params(&pkcal_core::Mechanism::params(&id.machine.machine))?;
    let mut out = result_of(&framed, identified, obs, &id, &at_start)?;
    let se = frame_std_errors(&id);
    let names = ["tx", "ty", "tz", "rx", "ry", "rz"];
    let terms: Vec<(String, f64, Option<f64>)> = names
        .iter()
        .zip(id.machine.frame.params().iter().zip(se))
        .map(|(n, (v, e))| ((*n).to_owned(), *v, e))
        .collect();
    reasons.extend(gauge.explain());
    if let Value::Object(o) = &mut out.json {
        let frame_json: serde_json::Map<String, Value> = terms
            .iter()
            .map(|(n, v, e)| (n.clone(), json!({"value": v, "std_error": e})))
            .collect();
        o.insert("frame".into(), Value::Object(frame_json));
        o.insert("gauge_held".into(), json!(gauge.held));
    }
    out.frame = Some(terms);
    add_findings::<Framed<K>, N, M>(&mut out, obs, &robust, treat.huber);
    add_common(&mut out, &reasons, factor);
    Ok(out)
}

/// The joint fit's pieces: the framed start, the joint options, the gauge and the robust fit.
type JointFit<K, const N: usize, const M: usize> =
    (Framed<K>, IdentOptions, GaugeOverlap, Robust<Framed<K>, N, M>);

/// The joint fit as the CLI's `frame::joint_fit`: the gauge the frame shares with the
/// machine (from every measurement: it depends on where they were taken, not on what was
/// read), the count of values against the free unknowns, then the robust fit.
fn joint_fit<K: FrameKind<N, M>, const N: usize, const M: usize>(
    start: &K,
    obs: &[Observation<N, M>],
    options: &IdentOptions,
    treat: Treat,
) -> Result<JointFit<K, N, M>, Failure> {
    full_poses::<K, N, M>(obs)?;
    let frame = RigidFrame::default();
    let gauge = frame_gauge(start, frame, obs, options).map_err(|e| ident_error(&e))?;
    let joint = held_options(options, &gauge);
    let framed = Framed {
        machine: start.clone(),
        frame,
    };
    let unknowns = weighted_jacobian(&framed, obs, &joint)
        .map_err(|e| ident_error(&e))?
        .names
        .len();
    let values = value_count(obs);
    if values < unknowns {
        return Err(Failure::Calibration(format!(
            "{values} measured values for {unknowns} free unknowns (the machine's and the frame's six): measure more points, or hold some with fix"
        )));
    }
    let robust = robust_fit(&framed, obs, &joint, treat)?;
    Ok((framed, joint, gauge, robust))
}

/// Refuses a row that does not measure every pose coordinate (the CLI's words).
fn full_poses<K: Kind<N, M>, const N: usize, const M: usize>(
    obs: &[Observation<N, M>],
) -> Result<(), Failure> {
    let names: Vec<&str> = K::INFO.pose_names().collect();
    for (k, o) in obs.iter().enumerate() {
        let Observation::Pose { mask, .. } = o else {
            continue;
        };
        if let Some(i) = mask.iter().position(|m| !m) {
            return Err(Failure::Argument(format!(
                "measured row {k}: `pkcal identify --frame` (frame=True) needs full poses: the row does not measure {} ({} poses are {}); a probe's z alone cannot see x or y: identify without frame",
                names[i],
                K::INFO.name,
                names.join(",")
            )));
        }
    }
    Ok(())
}
