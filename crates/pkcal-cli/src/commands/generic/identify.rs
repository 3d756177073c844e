//! `identify` for any kind through the generic identification (`pkcal_calib::ident`):
//! full or partial poses (a bed probe's `z` alone), the kind's own parameters, standard
//! errors `null` ("not determined") where the data cannot determine them.

use std::path::Path;

use anyhow::{Context, Result, ensure};
use pkcal_calib::ident::{
    Combination, IdentError, IdentOptions, Identifiability, Observation, assess, held_out_check,
    identify as fit,
};
use pkcal_core::{AnyMachine, Kind, Pose, with_machine};
use pkcal_io::machine_file::any_machine_to_toml;
use pkcal_io::samples::{parse_measurement_set, parse_pose_set};
use pkcal_io::survey::with_kind_hint;
use serde_json::{Value, json};

use super::{name, pose_text};
use crate::cli::IdentifyArgs;
use crate::commands::read_text;
use crate::output::{ensure_distinct, finite, print_json, write_atomic};

/// σ of every measured coordinate, in the pose axis's unit (mm or degrees): the weights
/// of the fit. Only their ratios matter to the solution; standard errors scale with it.
pub const SIGMA: f64 = 0.01;

/// `identify` on a machine of another kind than the scissor.
pub fn identify(args: &IdentifyArgs, machine: &AnyMachine) -> Result<()> {
    let kind = machine.info().name;
    for (given, flag) in [
        (args.frame, "--frame"),
        (args.loss != "l2", "--loss huber"),
        (args.drop_outliers, "--drop-outliers"),
    ] {
        ensure!(
            !given,
            "`pkcal identify {flag}` supports only scissor-2015 machines so far; this machine is {kind}"
        );
    }
    let list = |t: &str| -> Vec<String> {
        t.split(',')
            .map(|n| n.trim().to_owned())
            .filter(|n| !n.is_empty())
            .collect()
    };
    let options = IdentOptions {
        free: (args.params.trim() != "all").then(|| list(&args.params)),
        fix: args.fix.as_deref().map(list).unwrap_or_default(),
        ..IdentOptions::default()
    };
    with_machine!(machine, m => identify_kind(args, machine, m, &options))
}

fn ident_error(file: &str, lines: &[usize], e: IdentError) -> anyhow::Error {
    match e {
        IdentError::Kinematics { index, source } => anyhow::Error::new(source).context(format!(
            "{file}:{}: the model cannot place this command during identification",
            lines.get(index).copied().unwrap_or(0)
        )),
        IdentError::Observation { index, reason } => {
            anyhow::anyhow!("{file}:{}: {reason}", lines.get(index).copied().unwrap_or(0))
        }
        other => anyhow::Error::new(other).context(format!("{file}: identification failed")),
    }
}

fn identify_kind<K: Kind<N, M>, const N: usize, const M: usize>(
    args: &IdentifyArgs,
    machine: &AnyMachine,
    m: &K,
    options: &IdentOptions,
) -> Result<()> {
    if let Some(path) = &args.analyze {
        return analyze(path, m, options, args.json.json);
    }
    let info = K::INFO;
    let meas = args
        .measurements
        .as_ref()
        .context("--measurements or --analyze is needed")?;
    let output = args
        .output
        .as_ref()
        .context("-o FILE is needed: where to write the identified machine")?;
    let inputs: Vec<&Path> = [args.machine.as_deref(), Some(meas.as_path())]
        .into_iter()
        .flatten()
        .collect();
    ensure_distinct(output, &inputs)?;
    ensure!(
        args.force || !output.exists(),
        "{} exists already: pass --force to overwrite it; nothing was written",
        output.display()
    );
    let (file, text) = (name(meas), read_text(meas)?);
    let set =
        parse_measurement_set::<N, M>(info, &file, &text).map_err(|e| with_kind_hint(e, info, &text))?;
    super::check_plausible(m, &file, &set)?;
    let lines: Vec<usize> = set.rows.iter().map(|r| r.lines[0]).collect();
    let observations = observations_of(args, &file, &set)?;
    let spin = crate::progress::spinner("identifying");
    let mut id = fit(m, &observations, options).map_err(|e| ident_error(&file, &lines, e))?;
    let sigma_estimated = scale_by_residuals(&mut id.report, id.chi_square, id.residual_count);
    let held = held_out_check(m, &observations, options).map_err(|e| ident_error(&file, &lines, e))?;
    spin.finish_and_clear();
    if let Some(h) = held {
        ensure!(
            h.fitted_rms < h.start_rms,
            "{file}: refused: the identified model predicts the {} measurements held out of the fit worse than the starting model ({:.4} against {:.4}, rms of residual/σ); nothing was written",
            h.held,
            h.fitted_rms,
            h.start_rms
        );
    }
    for v in &id.params {
        finite("an identified value", *v)?;
    }
    let identified = machine.try_with_params(&id.params)?;
    write_atomic(output, any_machine_to_toml(&identified).as_bytes(), args.force)?;
    let residual_rms = (id.chi_square / id.residual_count.max(1) as f64).sqrt();
    let params = parameters_json(info, &id.params, &id.report);
    if args.json.json {
        let mut v = report_json(&id.report);
        v["parameters"] = params;
        v["measured_axes"] = json!(
            info.pose_names()
                .zip(set.measured_axes)
                .filter(|(_, m)| *m)
                .map(|(n, _)| n)
                .collect::<Vec<_>>()
        );
        v["sigma"] = json!(SIGMA);
        v["residuals"] = json!(args.residuals);
        v["sigma_estimated"] = json!(sigma_estimated);
        v["residual_rms_over_sigma"] = json!(residual_rms);
        v["evaluations"] = json!(id.evaluations);
        print_json(&v);
        return Ok(());
    }
    outln!(
        "identify: {} measured poses ({} measured), Levenberg–Marquardt ({} evaluations) -> {}",
        observations.len(),
        info.pose_names()
            .zip(set.measured_axes)
            .filter(|(_, m)| *m)
            .map(|(n, _)| n)
            .collect::<Vec<_>>()
            .join(","),
        id.evaluations,
        output.display()
    );
    let per = if args.residuals == "ik" {
        "command (IK residuals: the commands the model needs for the measured poses)"
    } else {
        "coordinate"
    };
    outln!("  residual rms after: {residual_rms:.6} σ (σ = {SIGMA} per {per})");
    match sigma_estimated {
        Some(s) => outln!(
            "  σ estimated from the residuals: {s:.6} per {}; the standard errors are scaled to it",
            per.split(' ').next().unwrap_or(per)
        ),
        None => outln!("  no residual degrees of freedom: the standard errors are for σ = {SIGMA}"),
    }
    print_parameters(info, &id.params, &id.report);
    print_report(&id.report);
    Ok(())
}

/// The fit's observations: measured poses (any coordinates measured), or with
/// `--residuals ik` the same full poses compared in command space (σ [`SIGMA`] in command
/// units: mm of leg or carriage).
fn observations_of<const N: usize, const M: usize>(
    args: &IdentifyArgs,
    file: &str,
    set: &pkcal_io::samples::MeasurementSet<N, M>,
) -> Result<Vec<Observation<N, M>>> {
    if args.residuals == "ik" {
        ensure!(
            !set.measured_axes.contains(&false),
            "{file}:1: `--residuals ik` needs every pose coordinate measured (the model's inverse kinematics of the measured pose)"
        );
        return Ok(set
            .rows
            .iter()
            .map(|r| Observation::inverse_residual(r.command, r.measured, SIGMA))
            .collect());
    }
    Ok(set
        .rows
        .iter()
        .map(|r| Observation::Pose {
            command: r.command,
            measured: r.measured,
            mask: set.measured_axes,
            sigma: Pose::<M>::repeat(SIGMA),
        })
        .collect())
}

/// Scales the standard errors (computed for the assumed σ = [`SIGMA`]) by the residuals'
/// own scale sqrt(χ² / (rows − rank)), the a-posteriori variance factor, so that they are
/// those of the data's actual noise; returns that σ. `None` (no scaling) when the data
/// leave no degree of freedom.
fn scale_by_residuals(report: &mut Identifiability, chi_square: f64, rows: usize) -> Option<f64> {
    let dof = rows.checked_sub(report.rank).filter(|d| *d > 0)?;
    let factor = (chi_square / dof as f64).sqrt();
    for s in report.standard_errors.iter_mut().flatten() {
        *s *= factor;
    }
    Some(SIGMA * factor)
}

/// `identify --analyze POSES`: what a measurement of full poses there would determine.
fn analyze<K: Kind<N, M>, const N: usize, const M: usize>(
    path: &Path,
    m: &K,
    options: &IdentOptions,
    json: bool,
) -> Result<()> {
    let info = K::INFO;
    let (file, text) = (name(path), read_text(path)?);
    let poses = parse_pose_set::<M>(info, &file, &text).map_err(|e| with_kind_hint(e, info, &text))?;
    let mut observations = Vec::with_capacity(poses.len());
    for (line, p) in &poses {
        let at = || {
            format!(
                "{file}:{line}: target {}",
                pose_text(info.pose_names(), p.as_slice())
            )
        };
        m.check_pose(p).with_context(at)?;
        let q = m.ideal_inverse(p).with_context(at)?;
        observations.push(Observation::full_pose(q, m.forward(&q).with_context(at)?, SIGMA));
    }
    let lines: Vec<usize> = poses.iter().map(|(l, _)| *l).collect();
    let report = assess(m, &observations, options).map_err(|e| ident_error(&file, &lines, e))?;
    if json {
        print_json(&report_json(&report));
    } else {
        outln!(
            "identify --analyze: {} planned poses, {} parameters",
            poses.len(),
            report.names.len()
        );
        print_report(&report);
    }
    Ok(())
}

fn combination_json(c: &Combination) -> Value {
    json!({
        "text": c.text,
        "terms": c.terms.iter().map(|(n, v)| (n.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
        "singular_value": c.singular_value,
        "hidden_position_um": c.hidden_position_um,
    })
}

fn report_json(r: &Identifiability) -> Value {
    json!({
        "unknowns": r.names,
        "singular_values": r.singular_values,
        "rank": r.rank,
        "base_set": r.base_set,
        "unseen": r.unseen.iter().map(combination_json).collect::<Vec<_>>(),
        "weak": r.weak.iter().map(combination_json).collect::<Vec<_>>(),
        "advice": r.advice,
    })
}

/// The standard error of each parameter of the kind: that of its unknown, `None` for a
/// fixed parameter or one the data do not determine.
fn std_errors(info: &pkcal_core::KindInfo, r: &Identifiability) -> Vec<Option<f64>> {
    info.params
        .iter()
        .map(|p| {
            r.names
                .iter()
                .position(|n| n == p.name)
                .and_then(|j| r.standard_errors[j])
        })
        .collect()
}

fn parameters_json(info: &pkcal_core::KindInfo, values: &[f64], r: &Identifiability) -> Value {
    let errors = std_errors(info, r);
    let map: serde_json::Map<String, Value> = info
        .params
        .iter()
        .zip(values.iter().zip(errors))
        .map(|(p, (v, e))| (p.name.to_owned(), json!({"value": v, "std_error": e})))
        .collect();
    Value::Object(map)
}

fn print_parameters(info: &pkcal_core::KindInfo, values: &[f64], r: &Identifiability) {
    outln!("  {:<22}{:>20}{:>16}", "parameter", "value", "std error");
    for (p, (v, e)) in info.params.iter().zip(values.iter().zip(std_errors(info, r))) {
        match e {
            Some(e) => outln!("  {:<22}{v:>20.10}{e:>16.3e}", p.name),
            None => outln!("  {:<22}{v:>20.10}{:>16}", p.name, "not determined"),
        }
    }
}

fn print_report(r: &Identifiability) {
    outln!(
        "  rank {} of {} unknowns; base set: {}",
        r.rank,
        r.names.len(),
        r.base_set.join(", ")
    );
    let hidden = |c: &Combination| {
        c.hidden_position_um.map_or(String::new(), |h| {
            format!(" (hides up to {h:.3} µm per typical error)")
        })
    };
    if !r.unseen.is_empty() {
        outln!("  combinations the data cannot see (kept at their prior value):");
        for c in &r.unseen {
            outln!("    {}{}", c.text, hidden(c));
        }
    }
    if !r.weak.is_empty() {
        outln!("  combinations seen only weakly (worse than one typical error):");
        for c in &r.weak {
            outln!("    {}{}", c.text, hidden(c));
        }
    }
    for a in &r.advice {
        outln!("  advice: {a}");
    }
}
