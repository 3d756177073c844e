//! Identification and identifiability of any kind other than the scissor (the linear
//! delta, the Stewart platform) by pkcal-calib's generic engine (`pkcal_calib::ident`):
//! full or partial poses (a NaN in a measured column: that coordinate was not measured,
//! as a bed probe measures z alone), fixed, tied, bounded parameters and priors, the base
//! set, standard errors (`None`, never 0, outside it) and advice. The results are the
//! plain data of [`super::identify`], so that Python sees one result type.

use numpy::ndarray::ArrayView2;
use pkcal_calib::ident::{
    Bound, Combination, IdentOptions, Identifiability, Identified as Fit, Observation, Prior, assess,
};
use pkcal_core::kind::Unit;
use pkcal_core::{Command, Kind, Pose};
use serde_json::{Value, json};

use super::identify::{AnalysisOut, Identified};
use super::{Failure, Machine, chain, finite, with_mechanism};

/// The options of [`identify`] and [`analyze`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NdArgs {
    /// Parameters to identify (`None`: all).
    pub free: Option<Vec<String>>,
    /// Parameters held at their start values.
    pub fix: Vec<String>,
    /// Groups of parameters that move together by the same amount.
    pub tie: Vec<Vec<String>>,
    /// Enforced bounds (name, min, max) in parameter units.
    pub bounds: Vec<(String, f64, f64)>,
    /// Prior σ (name, σ) in parameter units.
    pub priors: Vec<(String, f64)>,
    /// σ of a measured length coordinate, µm.
    pub sigma_um: f64,
    /// σ of a measured angle coordinate, µrad.
    pub sigma_urad: f64,
    /// The measured coordinates for [`analyze`] (`None`: all).
    pub axes: Option<Vec<String>>,
}

impl NdArgs {
    /// The options as pkcal-calib's.
    pub(super) fn options(&self) -> IdentOptions {
        IdentOptions {
            free: self.free.clone(),
            fix: self.fix.clone(),
            tie: self.tie.clone(),
            bounds: self
                .bounds
                .iter()
                .map(|(name, min, max)| Bound {
                    name: name.clone(),
                    min: *min,
                    max: *max,
                })
                .collect(),
            priors: self
                .priors
                .iter()
                .map(|(name, sigma)| Prior {
                    name: name.clone(),
                    sigma: *sigma,
                })
                .collect(),
            ..IdentOptions::default()
        }
    }
}

pub(super) fn ident_failure(what: &str, e: &dyn std::error::Error) -> Failure {
    Failure::Calibration(format!("{what}: {}", chain(e)))
}

/// σ per pose coordinate, in the axis' unit.
pub(super) fn sigmas<K: Kind<N, M>, const N: usize, const M: usize>(
    args: &NdArgs,
) -> Result<Pose<M>, Failure> {
    for (name, v) in [("sigma_um", args.sigma_um), ("sigma_urad", args.sigma_urad)] {
        if !(v > 0.0 && v.is_finite()) {
            return Err(Failure::Argument(format!("{name}={v}: must be a number > 0")));
        }
    }
    Ok(Pose::<M>::from_fn(|i, _| match K::INFO.pose_axes[i].unit {
        Unit::Radian => args.sigma_urad * 1e-6,
        Unit::Degree => (args.sigma_urad * 1e-6).to_degrees(),
        _ => args.sigma_um * 1e-3,
    }))
}

/// The observations of the rows: the finite coordinates of each measured row.
pub(super) fn observations<K: Kind<N, M>, const N: usize, const M: usize>(
    commands: &ArrayView2<'_, f64>,
    measured: &ArrayView2<'_, f64>,
    sigma: Pose<M>,
) -> Result<Vec<Observation<N, M>>, Failure> {
    (0..commands.nrows())
        .map(|k| {
            let command = Command::<N>::from_fn(|i, _| commands[[k, i]]);
            let raw = Pose::<M>::from_fn(|i, _| measured[[k, i]]);
            let mask: [bool; M] = std::array::from_fn(|i| !raw[i].is_nan());
            if let Some(i) = (0..M).find(|i| mask[*i] && !raw[*i].is_finite()) {
                return Err(Failure::Argument(format!(
                    "measured row {k}: `{}` is {}; give a finite value or NaN for a coordinate not measured",
                    K::INFO.pose_axes[i].name,
                    raw[i]
                )));
            }
            if !mask.contains(&true) {
                return Err(Failure::Argument(format!(
                    "measured row {k}: every coordinate is NaN (nothing measured); leave the row out"
                )));
            }
            let measured = raw.map(|v| if v.is_nan() { 0.0 } else { v });
            Ok(Observation::Pose {
                command,
                measured,
                mask,
                sigma,
            })
        })
        .collect()
}

/// RMS over the observations of the residual's length coordinates (µm): the position
/// error the data show.
pub(super) fn position_rms_um<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    observations: &[Observation<N, M>],
) -> Result<f64, Failure> {
    let (mut sq, mut count) = (0.0, 0usize);
    for (k, o) in observations.iter().enumerate() {
        let Observation::Pose {
            command,
            measured,
            mask,
            ..
        } = o
        else {
            continue;
        };
        let p = machine.forward(command).map_err(|e| Failure::Kinematics {
            row: Some(k),
            message: format!("row {k}: {}", chain(&e)),
        })?;
        let r = machine.pose_error(measured, &p);
        for i in (0..M).filter(|i| mask[*i] && K::INFO.pose_axes[*i].unit == Unit::Millimetre) {
            sq += r[i] * r[i];
            count += 1;
        }
    }
    Ok(if count == 0 {
        f64::NAN
    } else {
        (sq / count as f64).sqrt() * 1e3
    })
}

fn terms(list: &[Combination]) -> Vec<Vec<(String, f64)>> {
    list.iter().map(|c| c.terms.clone()).collect()
}

fn combinations_json(list: &[Combination]) -> Vec<Value> {
    list.iter()
        .map(|c| {
            json!({
                "combination": c.text,
                "terms": Value::Object(c.terms.iter().map(|(n, v)| (n.clone(), json!(v))).collect()),
                "singular_value": c.singular_value,
                "hidden_position_um": c.hidden_position_um,
            })
        })
        .collect()
}

/// An identifiability report as the binding's [`AnalysisOut`].
fn analysis_out(r: &Identifiability) -> AnalysisOut {
    let sv = &r.singular_values;
    let (max, min) = (
        sv.first().copied().unwrap_or(0.0),
        sv.last().copied().unwrap_or(0.0),
    );
    let condition_number = if r.rank < r.names.len() || !(min > 0.0) {
        f64::INFINITY
    } else {
        max / min
    };
    let observability = [sv.iter().product(), if max > 0.0 { min / max } else { 0.0 }, min];
    let json = json!({
        "parameters": r.names,
        "singular_values": sv,
        "condition_number": if condition_number.is_finite() { json!(condition_number) } else { Value::Null },
        "rank": r.rank,
        "unidentifiable": combinations_json(&r.unseen),
        "weakly_identifiable": combinations_json(&r.weak),
        "base": r.base_set,
        "standard_errors": Value::Object(r.names.iter().zip(&r.standard_errors).map(|(n, e)| (n.clone(), json!(e))).collect()),
        "advice": r.advice,
        "observability": { "o1": observability[0], "o2": observability[1], "o3": observability[2] },
    });
    AnalysisOut {
        names: r.names.clone(),
        singular_values: sv.clone(),
        condition_number,
        rank: r.rank,
        unidentifiable: terms(&r.unseen),
        weak: terms(&r.weak),
        base: r.base_set.clone(),
        observability,
        advice: r.advice.clone(),
        json,
    }
}

/// The identifiability of the error parameters from planned poses (n, M), before anything
/// is measured: each pose checked and taken to its command by the ideal inverse; the
/// coordinates `args.axes` (all when `None`) measured with `args.sigma_*`.
///
/// # Errors
/// [`Failure::Kinematics`] for a pose outside the workspace, [`Failure::Argument`] for an
/// unknown axis or option, [`Failure::Calibration`] when the analysis cannot run.
pub fn analyze(machine: &Machine, poses: ArrayView2<'_, f64>, args: &NdArgs) -> Result<AnalysisOut, Failure> {
    with_mechanism!(machine, m => analyze_generic(m, &poses, args))
}

fn measured_mask<K: Kind<N, M>, const N: usize, const M: usize>(
    axes: Option<&[String]>,
) -> Result<[bool; M], Failure> {
    let Some(axes) = axes else {
        return Ok([true; M]);
    };
    let names: Vec<&str> = K::INFO.pose_names().collect();
    let mut mask = [false; M];
    for a in axes {
        let i = names.iter().position(|n| n == a).ok_or_else(|| {
            Failure::Argument(format!(
                "axes: `{a}` is not a pose axis of a {} machine ({})",
                K::INFO.name,
                names.join(", ")
            ))
        })?;
        mask[i] = true;
    }
    if !mask.contains(&true) {
        return Err(Failure::Argument(
            "axes: name at least one measured pose axis".into(),
        ));
    }
    Ok(mask)
}

fn analyze_generic<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    poses: &ArrayView2<'_, f64>,
    args: &NdArgs,
) -> Result<AnalysisOut, Failure> {
    let sigma = sigmas::<K, N, M>(args)?;
    let mask = measured_mask::<K, N, M>(args.axes.as_deref())?;
    let names: Vec<&str> = K::INFO.pose_names().collect();
    let observations: Vec<Observation<N, M>> = (0..poses.nrows())
        .map(|k| {
            let p = Pose::<M>::from_fn(|i, _| poses[[k, i]]);
            let shown: Vec<String> = p.iter().map(f64::to_string).collect();
            let at = |e: pkcal_core::KinematicsError| Failure::Kinematics {
                row: Some(k),
                message: format!(
                    "row {k}: target ({}) = ({}): {}",
                    names.join(", "),
                    shown.join(", "),
                    chain(&e)
                ),
            };
            machine.check_pose(&p).map_err(at)?;
            let command = machine.ideal_inverse(&p).map_err(at)?;
            Ok(Observation::Pose {
                command,
                measured: p,
                mask,
                sigma,
            })
        })
        .collect::<Result<_, _>>()?;
    let report =
        assess(machine, &observations, &args.options()).map_err(|e| ident_failure("cannot analyse", &e))?;
    Ok(analysis_out(&report))
}

/// The binding's result of a fit `id` of `start` (a kind, or a kind with the instrument's
/// frame) on `observations`: the values of `id.report`'s unknowns, the correlations of the
/// base set, the residual rms before and after, `machine` the identified machine.
///
/// # Errors
/// [`Failure::Calibration`] for a value that is not finite, [`Failure::Kinematics`] for a
/// command the model cannot place.
pub(super) fn result_of<K: Kind<N, M>, const N: usize, const M: usize>(
    start: &K,
    machine: Machine,
    observations: &[Observation<N, M>],
    id: &Fit<K>,
    at_start: &Identifiability,
) -> Result<Identified, Failure> {
    for v in &id.params {
        finite("an identified value", *v)?;
    }
    let report = &id.report;
    let index = |name: &str| name.split('+').next().and_then(|n| K::INFO.param_index(n));
    let values: Vec<f64> = report
        .names
        .iter()
        .map(|n| index(n).map_or(f64::NAN, |i| id.params[i]))
        .collect();
    let p = report.names.len();
    let base_pos = |j: usize| report.base_set.iter().position(|b| *b == report.names[j]);
    let correlation: Vec<f64> = (0..p * p)
        .map(|k| match (base_pos(k / p), base_pos(k % p)) {
            (Some(a), Some(b)) => report.correlation[(a, b)],
            _ => f64::NAN,
        })
        .collect();
    let not_identified: Vec<String> = report
        .names
        .iter()
        .zip(&report.in_base)
        .filter(|(_, b)| !**b)
        .map(|(n, _)| n.clone())
        .collect();
    let rms_um = [
        position_rms_um(start, observations)?,
        position_rms_um(&id.machine, observations)?,
    ];
    let analysis = analysis_out(report);
    let mut json = analysis.json.clone();
    if let Value::Object(o) = &mut json {
        let values_json = report
            .names
            .iter()
            .zip(&values)
            .map(|(n, v)| (n.clone(), json!(v)));
        o.insert("values".into(), Value::Object(values_json.collect()));
        let params = K::INFO.params.iter().zip(&id.params);
        let params_json = params.map(|(d, v)| (d.name.to_owned(), json!(v)));
        o.insert("machine_params".into(), Value::Object(params_json.collect()));
        o.insert("not_identified".into(), json!(not_identified));
        o.insert("rms_before_um".into(), json!(rms_um[0]));
        o.insert("rms_after_um".into(), json!(rms_um[1]));
        o.insert("chi_square".into(), json!(id.chi_square));
        o.insert("evaluations".into(), json!(id.evaluations));
        o.insert("termination".into(), json!(id.termination));
    }
    Ok(Identified {
        machine,
        names: report.names.clone(),
        values,
        std_errors: report.standard_errors.clone(),
        not_determined: terms(&report.unseen),
        correlation,
        analysis,
        start_analysis: analysis_out(at_start),
        not_identified,
        rms_um,
        outlier_rows: Vec::new(),
        gross_errors: Vec::new(),
        dropped_rows: Vec::new(),
        evaluations: id.evaluations,
        frame: None,
        warnings: Vec::new(),
        json,
    })
}
