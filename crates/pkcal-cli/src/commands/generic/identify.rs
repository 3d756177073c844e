//! `identify` for any kind through the generic identification (`pkcal_calib::ident`):
//! full or partial poses (a bed probe's `z` alone), the kind's own parameters, standard
//! errors `null` ("not determined") where the data cannot determine them.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail, ensure};
use pkcal_calib::ident::{
    IdentError, IdentOptions, Identifiability, Identified, Observation, assess, data_locks, held_out_check,
    weighted_jacobian,
};
use pkcal_core::{AnyMachine, Kind, with_machine};
use pkcal_io::ident_options::{parse_bounds, tolerance_priors};
use pkcal_io::machine_file::any_machine_to_toml;
use pkcal_io::samples::parse_pose_set;
use pkcal_io::survey::with_kind_hint;

pub(super) use super::identify_print::{
    parameters_json, print_noise, print_parameters, print_report, report_json,
};
use super::identify_print::{print_outcome_json, print_outcome_text};
use super::observations::{Loaded, load, pose_sigma, sigma_deg, sigma_mm};
use super::robust::Findings;
use super::{name, pose_text};
use crate::cli::IdentifyArgs;
use crate::commands::read_text;
use crate::output::{ensure_distinct, finite, print_json, write_atomic};

/// σ of every coordinate of a planned pose (`--analyze`, `plan --optimal`), in the pose
/// axis's unit (mm or degrees); `--sigma-um` gives the measured poses' own.
pub const SIGMA: f64 = 0.01;

/// `identify` on a machine of another kind than the scissor.
pub fn identify(args: &IdentifyArgs, machine: &AnyMachine) -> Result<()> {
    let list = |t: &str| -> Vec<String> {
        t.split(',')
            .map(|n| n.trim().to_owned())
            .filter(|n| !n.is_empty())
            .collect()
    };
    if args.weights == "klipper" {
        return super::klipper_weights::identify(args, machine);
    }
    let mut options = IdentOptions {
        free: (args.params.trim() != "all").then(|| list(&args.params)),
        fix: args.fix.as_deref().map(list).unwrap_or_default(),
        ..IdentOptions::default()
    };
    bounds_and_priors(args, machine.info(), &mut options)?;
    if args.frame {
        return super::frame::identify(args, machine, &options);
    }
    with_machine!(machine, m => identify_kind(args, machine, m, &options))
}

/// `--bounds` and `--tolerances` (prior σ per parameter; a tolerance of 0 holds it) into
/// `options`.
fn bounds_and_priors(
    args: &IdentifyArgs,
    kind: &pkcal_core::KindInfo,
    options: &mut IdentOptions,
) -> Result<()> {
    if let Some(text) = &args.bounds {
        options.bounds = parse_bounds(text, kind).map_err(anyhow::Error::msg)?;
    }
    if let Some(path) = &args.tolerances {
        let from_file = tolerance_priors(&path.display().to_string(), &read_text(path)?, kind)?;
        options.priors = from_file.priors;
        options.fix.extend(from_file.fixed);
    }
    Ok(())
}

pub(super) fn ident_error<const N: usize, const M: usize>(
    loaded: &Loaded<N, M>,
    e: IdentError,
) -> anyhow::Error {
    match e {
        IdentError::Kinematics { index, source } => anyhow::Error::new(source).context(format!(
            "{}: the model cannot place this command during identification",
            loaded.at(index)
        )),
        IdentError::Observation { index, reason } => anyhow::anyhow!("{}: {reason}", loaded.at(index)),
        other => anyhow::Error::new(other).context("identification failed"),
    }
}

/// The data's locks ([`data_locks`]) applied to `options`, and the sentences that say so.
fn lock<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    loaded: &Loaded<N, M>,
    options: &mut IdentOptions,
) -> Vec<String> {
    data_locks(m, &loaded.observations).apply(options)
}

/// Refuses fewer measured values than free unknowns (after the locks and `--fix`).
fn check_count<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    loaded: &Loaded<N, M>,
    options: &IdentOptions,
    files: &str,
) -> Result<()> {
    let unknowns = weighted_jacobian(m, &loaded.observations, options)
        .map_err(|e| ident_error(loaded, e))?
        .names;
    ensure!(
        loaded.rows() >= unknowns.len(),
        "{files}: {} measured values ({} observations) for {} free parameters ({}): fewer points than parameters; measure more points, or hold some with --fix or --params; nothing was written",
        loaded.rows(),
        loaded.observations.len(),
        unknowns.len(),
        unknowns.join(", ")
    );
    Ok(())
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
    let output = checked_output(args, &input_paths(args))?;
    let sigmas = Sigmas::of(args)?;
    let mut loaded = load(
        m,
        args.measurements.as_deref(),
        args.distances.as_deref(),
        pose_sigma::<K, N, M>(sigmas.pose, sigmas.angle),
        sigmas.distance,
    )?;
    if args.residuals == "ik" {
        to_inverse(&mut loaded, sigmas.pose)?;
    }
    let data = [args.measurements.as_deref(), args.distances.as_deref()];
    let files: Vec<String> = data.into_iter().flatten().map(name).collect();
    let files = files.join(" + ");
    let mut options = options.clone();
    let locks = lock(m, &loaded, &mut options);
    check_count(m, &loaded, &options, &files)?;
    let (id, loaded, findings, factor) = fit_guarded(m, loaded, &options, args, &files)?;
    for v in &id.params {
        finite("an identified value", *v)?;
    }
    let identified = machine.try_with_params(&id.params)?;
    write_atomic(output, any_machine_to_toml(&identified).as_bytes(), args.force)?;
    let outcome = Outcome {
        info: K::INFO,
        residual_rms: (id.chi_square / id.residual_count.max(1) as f64).sqrt(),
        id,
        loaded,
        findings,
        locks,
        sigmas,
        factor,
    };
    if args.json.json {
        print_outcome_json(args, &outcome);
    } else {
        print_outcome_text(args, &outcome, output);
    }
    Ok(())
}

/// `-o`, which must not be an input, and not exist unless `--force`.
fn checked_output<'a>(args: &'a IdentifyArgs, inputs: &[&Path]) -> Result<&'a PathBuf> {
    let output = args
        .output
        .as_ref()
        .context("-o FILE is needed: where to write the identified machine")?;
    ensure_distinct(output, inputs)?;
    ensure!(
        args.force || !output.exists(),
        "{} exists already: pass --force to overwrite it; nothing was written",
        output.display()
    );
    Ok(output)
}

/// The σ of the observations: pose coordinates and distances in mm, angles in degrees.
#[derive(Debug, Clone, Copy)]
pub(super) struct Sigmas {
    pub(super) pose: f64,
    pub(super) angle: f64,
    pub(super) distance: f64,
}

impl Sigmas {
    fn of(args: &IdentifyArgs) -> Result<Self> {
        Ok(Self {
            pose: sigma_mm("--sigma-um", args.sigma_um)?,
            angle: sigma_deg(args.sigma_deg)?,
            distance: sigma_mm("--distance-sigma-um", args.distance_sigma_um)?,
        })
    }
}

/// The robust fit, its covariance scaled by the residuals (the factor returned), refused
/// when the identified model predicts held-out measurements worse than the start.
fn fit_guarded<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    loaded: Loaded<N, M>,
    options: &IdentOptions,
    args: &IdentifyArgs,
    files: &str,
) -> Result<(Identified<K>, Loaded<N, M>, Findings, Option<f64>)> {
    let spin = crate::progress::spinner("identifying");
    let (mut id, loaded, findings) = super::robust::fit(m, loaded, options, args, ident_error)?;
    let observations = &loaded.observations;
    let factor = scale_by_residuals(&mut id.report, id.chi_square, id.residual_count);
    let held = held_out_check(m, observations, options).map_err(|e| ident_error(&loaded, e))?;
    spin.finish_and_clear();
    if let Some(h) = held {
        ensure!(
            h.fitted_rms < h.start_rms,
            "{files}: refused: the identified model predicts the {} measurements held out of the fit worse than the starting model ({:.4} against {:.4}, rms of residual/σ); nothing was written",
            h.held,
            h.fitted_rms,
            h.start_rms
        );
    }
    Ok((id, loaded, findings, factor))
}

/// What an identification found, for printing.
pub(super) struct Outcome<K, const N: usize, const M: usize> {
    pub(super) info: &'static pkcal_core::KindInfo,
    pub(super) id: Identified<K>,
    pub(super) loaded: Loaded<N, M>,
    pub(super) findings: Findings,
    pub(super) locks: Vec<String>,
    pub(super) sigmas: Sigmas,
    pub(super) factor: Option<f64>,
    pub(super) residual_rms: f64,
}

impl<K, const N: usize, const M: usize> Outcome<K, N, M> {
    /// The names of the pose axes the pose file measured.
    pub(super) fn axes(&self) -> Vec<&'static str> {
        self.loaded.measured_axes.map_or_else(Vec::new, |axes| {
            self.info
                .pose_names()
                .zip(axes)
                .filter(|(_, m)| *m)
                .map(|(n, _)| n)
                .collect()
        })
    }

    /// The measured poses (the observations that are not distances).
    pub(super) fn poses(&self) -> usize {
        self.loaded.observations.len() - self.loaded.distances
    }
}

/// With `--residuals ik`, the measured poses compared in command space (σ `sigma` in
/// command units: mm of leg or carriage); distances stay distances.
pub(super) fn to_inverse<const N: usize, const M: usize>(
    loaded: &mut Loaded<N, M>,
    sigma: f64,
) -> Result<()> {
    if loaded.measured_axes.is_some_and(|a| a.contains(&false)) {
        let file = loaded.origin.first().map_or("?", |(f, _)| f.as_str());
        bail!(
            "{file}:1: `--residuals ik` needs every pose coordinate measured (the model's inverse kinematics of the measured pose)"
        );
    }
    for o in &mut loaded.observations {
        if let Observation::Pose {
            command, measured, ..
        } = o
        {
            *o = Observation::inverse_residual(*command, *measured, sigma);
        }
    }
    Ok(())
}

/// Scales the standard errors (computed for the σ given) by the residuals' own scale
/// sqrt(χ² / (rows − rank)), the a-posteriori variance factor, so that they are those of
/// the data's actual noise; returns that factor. `None` (no scaling) when the data leave
/// no degree of freedom.
pub(super) fn scale_by_residuals(report: &mut Identifiability, chi_square: f64, rows: usize) -> Option<f64> {
    let dof = rows.checked_sub(report.rank).filter(|d| *d > 0)?;
    let factor = (chi_square / dof as f64).sqrt();
    for s in report.standard_errors.iter_mut().flatten() {
        *s *= factor;
    }
    Some(factor)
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
    let origin = Loaded::<N, M> {
        observations: Vec::new(),
        origin: lines.iter().map(|l| (file.clone(), *l)).collect(),
        measured_axes: None,
        distances: 0,
    };
    let report = assess(m, &observations, options).map_err(|e| ident_error(&origin, e))?;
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

/// The files `identify` reads (the machine, measurements, distances, tolerances), which no
/// output may be.
pub(super) fn input_paths(args: &IdentifyArgs) -> Vec<&Path> {
    [
        args.machine.as_deref(),
        args.measurements.as_deref(),
        args.distances.as_deref(),
        args.tolerances.as_deref(),
    ]
    .into_iter()
    .flatten()
    .collect()
}
