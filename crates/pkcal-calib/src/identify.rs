//! Parametric calibration: identification of the error parameters by Levenberg–Marquardt on
//! the forward residuals, with the analytic parameter Jacobian, and the identifiability
//! analysis that says which parameters the poses can separate.
//!
//! The residual of measured pose i is R(φ)·FK(q_i; θ) + t − p_i, where θ are the mechanism's
//! error parameters and (t, φ) the optional frame of the instrument.
//!
//! The least-squares problem (residuals, Jacobian) is in `problem`, the Levenberg–Marquardt
//! solve with Huber's reweighting in `solve`; this file holds the options, the result and
//! the staged identification that frees what becomes identifiable at the estimate.

use pkcal_core::nalgebra::{DMatrix, DVector, Vector2};
use pkcal_core::{Command, KinematicsError, Mechanism, Pose};

use crate::maps::Sample;

mod analysis;
mod covariance;
mod frame;
mod problem;
mod solve;

use analysis::greedy_base;
pub use analysis::{Analysis, RANK_TOLERANCE, WEAK_TOLERANCE, analyze};
pub use frame::Frame;
pub use problem::residual_jacobian;
use problem::{Problem, names_of, problem_for, rms_um};
use solve::{huber_threshold, huber_weights, robust_sigma, solve};

/// The names of the frame's parameters in reports.
pub const FRAME_NAMES: [&str; 3] = ["frame_tx", "frame_ty", "frame_rotation"];

/// The loss of the identification.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Loss {
    /// Least squares.
    #[default]
    L2,
    /// Huber's loss (iteratively reweighted), robust to gross errors.
    Huber,
}

/// What to identify.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IdentifyOptions {
    /// Indices (in the mechanism's `param_names`) of the parameters to identify; the others
    /// keep their starting values.
    pub free: Vec<usize>,
    /// Identify the instrument's frame too.
    pub frame: bool,
    /// The loss.
    pub loss: Loss,
}

/// The result of an identification.
#[derive(Debug, Clone)]
pub struct Identification<Mech> {
    /// The identified machine.
    pub machine: Mech,
    /// The identified frame (identity when not identified).
    pub frame: Frame,
    /// Names of the identified parameters (base set), with the frame's when identified.
    pub names: Vec<String>,
    /// Their values (mm, rad or 1, as the parameter).
    pub values: Vec<f64>,
    /// Their standard errors, from s²(JᵀJ)⁺ (s² = RSS/(m − p), or Huber's robust
    /// equivalent): `None` for a parameter the data do not determine at the estimate (it
    /// lies along a direction of [`Identification::undetermined`]).
    pub std_errors: Vec<Option<f64>>,
    /// Correlation matrix of the identified parameters (0 off the diagonal for a
    /// parameter not determined).
    pub correlation: DMatrix<f64>,
    /// The combinations of the identified parameters that the data do not determine at
    /// the estimate (JᵀJ singular there), per parameter in its own units, largest
    /// coefficient ±1; empty when every parameter is determined.
    pub undetermined: Vec<Vec<(String, f64)>>,
    /// Identifiability of all requested parameters at the identified machine.
    pub analysis: Analysis,
    /// The same at the starting machine (the nominal one, usually), where symmetric
    /// geometries hide exact combinations.
    pub start_analysis: Analysis,
    /// Requested parameters left at their starting values because the poses cannot
    /// separate them from the others.
    pub fixed_unidentifiable: Vec<String>,
    /// RMS of the Euclidean residual before, µm.
    pub rms_before_um: f64,
    /// After, µm.
    pub rms_after_um: f64,
    /// Indices of samples whose residual is a gross error (more than 5 robust σ).
    pub outliers: Vec<usize>,
    /// Function evaluations of the solver.
    pub evaluations: usize,
}

/// Why an identification fails.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IdentifyError {
    /// Fewer residuals than parameters.
    #[error(
        "{samples} measured poses give {residuals} residuals for {params} parameters: more poses are needed"
    )]
    TooFew {
        /// Measured poses.
        samples: usize,
        /// Residuals (2 per pose).
        residuals: usize,
        /// Parameters to identify.
        params: usize,
    },
    /// Nothing identifiable.
    #[error("none of the requested parameters is identifiable from these poses")]
    NothingIdentifiable,
    /// The model fails at a measured command.
    #[error("measured pose {} (counting from 1): the model cannot place its command", index + 1)]
    Kinematics {
        /// Index of the measurement, from 0.
        index: usize,
        /// The failure.
        source: KinematicsError,
    },
    /// The solver did not converge.
    #[error(
        "Levenberg–Marquardt did not converge ({reason}) after {evaluations} evaluations: residual rms {rms_um:.4} µm"
    )]
    NoConvergence {
        /// The solver's reason.
        reason: String,
        /// Evaluations done.
        evaluations: usize,
        /// The residual left, µm rms.
        rms_um: f64,
    },
}

/// Identifies the error parameters `options.free` of `start` (and the instrument's frame)
/// from measured poses. Parameters that the poses cannot separate are left at their
/// starting values and named in [`Identification::fixed_unidentifiable`]: the solve is
/// made on a base set chosen by pivoted QR, never on a singular system.
///
/// # Errors
/// [`IdentifyError`] naming what failed.
pub fn identify<Mech: Mechanism<2, 2>>(
    start: &Mech,
    samples: &[Sample],
    options: &IdentifyOptions,
) -> Result<Identification<Mech>, IdentifyError> {
    let commands: Vec<Command<2>> = samples.iter().map(|s| s.command).collect();
    let (j0, names) = residual_jacobian(start, &commands, &options.free, options.frame)?;
    let start_analysis = analyze(&j0, &names);
    if start_analysis.rank == 0 {
        return Err(IdentifyError::NothingIdentifiable);
    }
    let frame0 = if options.frame {
        locate_frame(start, &commands, samples)?
    } else {
        Frame::default()
    };
    let r0 = {
        let p0 = problem_for(start, &[], false, samples, Frame::default());
        p0.residuals_at(&p0.x)?
    };
    let rms_before_um = rms_um(&r0);
    let first = Stage {
        machine: start.clone(),
        frame: frame0,
        analysis: start_analysis.clone(),
        jacobian: j0,
    };
    let staged = solve_in_stages(first, samples, options, &commands, &names)?;
    finish(
        start,
        samples,
        options,
        &names,
        staged,
        start_analysis,
        rms_before_um,
    )
}

/// Locates the instrument in closed form from the model's poses: LM then starts next to
/// the solution instead of a rotation away from it.
fn locate_frame<Mech: Mechanism<2, 2>>(
    start: &Mech,
    commands: &[Command<2>],
    samples: &[Sample],
) -> Result<Frame, IdentifyError> {
    let model: Vec<Pose<2>> = commands
        .iter()
        .enumerate()
        .map(|(index, q)| {
            start
                .forward(q)
                .map_err(|source| IdentifyError::Kinematics { index, source })
        })
        .collect::<Result<_, _>>()?;
    let measured: Vec<Pose<2>> = samples.iter().map(|s| s.measured).collect();
    Ok(Frame::fit(&model, &measured))
}

/// The estimate between two stages: the machine and frame, their identifiability and the
/// residual Jacobian there.
struct Stage<Mech> {
    machine: Mech,
    frame: Frame,
    analysis: Analysis,
    jacobian: DMatrix<f64>,
}

/// The last converged stage: its solved problem, its estimate and the evaluations of all
/// stages.
struct Staged<'a, Mech> {
    problem: Problem<'a, Mech>,
    stage: Stage<Mech>,
    evaluations: usize,
}

/// A degeneracy of the nominal point (all links equal, say) need not hold at the real
/// machine: solves on the base set, re-analyses at the estimate, and frees what has become
/// identifiable, until the base set stops growing.
fn solve_in_stages<'a, Mech: Mechanism<2, 2>>(
    first: Stage<Mech>,
    samples: &'a [Sample],
    options: &IdentifyOptions,
    commands: &[Command<2>],
    names: &[String],
) -> Result<Staged<'a, Mech>, IdentifyError> {
    let all = first.machine.param_names();
    let mut stage = first;
    let mut evaluations = 0;
    let mut solved: Option<Problem<'a, Mech>> = None;
    for _stage in 0..4 {
        let (free, frame) = base_set(&stage, all, samples.len(), options, names)?;
        let (problem, evals) = match solve(
            problem_for(&stage.machine, &free, frame, samples, stage.frame),
            options.loss,
            samples.len(),
        ) {
            Ok(done) => done,
            // Directions freed at a later stage may be too weak for the noise to pin
            // down: keep the converged solution of the stage before.
            Err(IdentifyError::NoConvergence { evaluations: e, .. }) if solved.is_some() => {
                evaluations += e;
                break;
            }
            Err(e) => return Err(e),
        };
        evaluations += evals;
        let (machine, frame_id) = problem.split(&problem.x);
        let (j, _) = residual_jacobian(&machine, commands, &options.free, options.frame)?;
        let next = analyze(&j, names);
        let grew = next.rank > stage.analysis.rank;
        stage = Stage {
            machine,
            frame: frame_id,
            analysis: next,
            jacobian: j,
        };
        solved = Some(problem);
        if !grew {
            break;
        }
    }
    let Some(problem) = solved else {
        return Err(IdentifyError::NothingIdentifiable);
    };
    Ok(Staged {
        problem,
        stage,
        evaluations,
    })
}

/// The parameters to solve for at `stage` (and whether the frame is among them): the frame
/// first (an instrument must be located), then the parameters in pivot order, each kept
/// when it raises the rank.
///
/// # Errors
/// [`IdentifyError::TooFew`] when the poses give fewer residuals than that.
fn base_set<Mech: Mechanism<2, 2>>(
    stage: &Stage<Mech>,
    all: &[&str],
    samples: usize,
    options: &IdentifyOptions,
    names: &[String],
) -> Result<(Vec<usize>, bool), IdentifyError> {
    let keep = greedy_base(&stage.jacobian, names, &stage.analysis.base, options.frame);
    let free: Vec<usize> = options
        .free
        .iter()
        .copied()
        .filter(|i| keep.iter().any(|b| b == all[*i]))
        .collect();
    let frame = options.frame && FRAME_NAMES.iter().all(|n| keep.iter().any(|b| b == n));
    let p = free.len() + if frame { 3 } else { 0 };
    if 2 * samples < p {
        return Err(IdentifyError::TooFew {
            samples,
            residuals: 2 * samples,
            params: p,
        });
    }
    Ok((free, frame))
}

/// The identification from the last stage: the unweighted residuals, the gross errors,
/// the uncertainty of the identified parameters and the ones left fixed; `start_analysis`
/// and `rms_before_um` are passed through.
fn finish<Mech: Mechanism<2, 2>>(
    start: &Mech,
    samples: &[Sample],
    options: &IdentifyOptions,
    names: &[String],
    staged: Staged<'_, Mech>,
    start_analysis: Analysis,
    rms_before_um: f64,
) -> Result<Identification<Mech>, IdentifyError> {
    let Staged {
        mut problem,
        stage,
        evaluations,
    } = staged;
    let (free, frame) = (problem.free.clone(), problem.frame);
    let p = free.len() + if frame { 3 } else { 0 };
    problem.weights = vec![1.0; samples.len()];
    let r = problem.residuals_at(&problem.x)?;
    let rms_after_um = rms_um(&r);
    let (outliers, s2) = gross_errors_and_variance(&r, p, options.loss);
    let identified = names_of(start, &free, frame);
    let uncertainty = uncertainty_at(&stage, samples, options, s2, names)?.select(names, &identified);
    let fixed_unidentifiable: Vec<String> = names
        .iter()
        .filter(|n| !identified.contains(n))
        .cloned()
        .collect();
    let mut values: Vec<f64> = problem.x.iter().copied().collect();
    if frame {
        let f = free.len();
        (values[f], values[f + 1], values[f + 2]) = (stage.frame.tx, stage.frame.ty, stage.frame.rotation);
    }
    Ok(Identification {
        machine: stage.machine,
        frame: stage.frame,
        names: identified,
        values,
        std_errors: uncertainty.std_errors,
        correlation: uncertainty.correlation,
        undetermined: uncertainty.undetermined,
        analysis: stage.analysis,
        start_analysis,
        fixed_unidentifiable,
        rms_before_um,
        rms_after_um,
        outliers,
        evaluations,
    })
}

/// The samples whose unweighted residual `r` is a gross error (more than 5 robust σ), and
/// the residual variance s² for `p` parameters under `loss`.
fn gross_errors_and_variance(r: &DVector<f64>, p: usize, loss: Loss) -> (Vec<usize>, f64) {
    let n = r.len() / 2;
    let norms: Vec<f64> = (0..n)
        .map(|i| Vector2::new(r[2 * i], r[2 * i + 1]).norm())
        .collect();
    let sigma = robust_sigma(r);
    let outliers: Vec<usize> = (0..n).filter(|i| norms[*i] > 5.0 * sigma.max(1e-9)).collect();
    let huber = (loss == Loss::Huber).then(|| huber_threshold(sigma));
    (outliers, covariance::residual_variance(&norms, p, huber))
}

/// The uncertainty of all the requested parameters at the estimate: a reported parameter
/// that trades against one left at its start value is not determined either.
fn uncertainty_at<Mech: Mechanism<2, 2>>(
    stage: &Stage<Mech>,
    samples: &[Sample],
    options: &IdentifyOptions,
    s2: f64,
    names: &[String],
) -> Result<covariance::Uncertainty, IdentifyError> {
    let mut full = problem_for(&stage.machine, &options.free, options.frame, samples, stage.frame);
    if options.loss == Loss::Huber {
        full.weights = huber_weights(&full.residuals_at(&full.x)?);
    }
    let rss = |x: &DVector<f64>| full.residuals_at(x).ok().map(|r| r.norm_squared());
    let at = rss(&full.x).unwrap_or(f64::NAN);
    let rise = |d: &[f64]| rss(&(&full.x + DVector::from_column_slice(d))).map(|r| r - at);
    Ok(covariance::uncertainty(
        &full.jacobian_at(&full.x)?,
        s2,
        names,
        rise,
    ))
}

#[cfg(test)]
mod coverage_tests;
#[cfg(test)]
mod tests;
