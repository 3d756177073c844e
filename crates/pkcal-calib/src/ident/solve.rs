//! The identification: analyse at the start, fit the base set, report at the solution.

use levenberg_marquardt::LevenbergMarquardt;
use levenberg_marquardt::TerminationReason;
use nalgebra::{DMatrix, DVector};
use pkcal_core::kind::Unit;
use pkcal_core::{Command, Kind};

use super::IdentError;
use super::advice::advise;
use super::analysis::{Identifiability, analyse_with};
use super::observation::Observation;
use super::options::{IdentOptions, Unknowns};
use super::problem::{Problem, residuals_and_jacobian};

/// The outcome of [`identify`].
#[derive(Debug, Clone)]
pub struct Identified<K> {
    /// The identified machine.
    pub machine: K,
    /// Its error parameters (the kind's order and units).
    pub params: Vec<f64>,
    /// What the data determined, at the solution.
    pub report: Identifiability,
    /// Σ (r/σ)² over the observations and priors at the solution.
    pub chi_square: f64,
    /// How many weighted residuals (observation rows and priors).
    pub residual_count: usize,
    /// Residual evaluations used by Levenberg–Marquardt.
    pub evaluations: usize,
    /// Why the solver stopped.
    pub termination: String,
}

/// A column-scaled weighted Jacobian and what its columns are.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaledJacobian {
    /// Rows: the weighted residuals r/σ (observations, then priors); column j: their
    /// change for one `typical` of unknown j.
    pub matrix: DMatrix<f64>,
    /// The unknowns' names (a tied group is `a+b+c`).
    pub names: Vec<String>,
    /// Their typical errors, in parameter units.
    pub typical: Vec<f64>,
}

/// The column-scaled weighted Jacobian of `observations` at `machine` over the unknowns of
/// `options`.
///
/// # Errors
/// As [`identify`].
pub fn weighted_jacobian<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    observations: &[Observation<N, M>],
    options: &IdentOptions,
) -> Result<ScaledJacobian, IdentError> {
    let theta0 = machine.params();
    let unknowns = options.resolve(K::INFO, &theta0)?;
    let j = scaled_jacobian(machine, observations, &unknowns, &theta0)?;
    Ok(ScaledJacobian {
        matrix: j,
        names: unknowns.names,
        typical: unknowns.typical,
    })
}

fn scaled_jacobian<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    observations: &[Observation<N, M>],
    unknowns: &Unknowns,
    theta0: &[f64],
) -> Result<DMatrix<f64>, IdentError> {
    let (_, jt) = residuals_and_jacobian(machine, observations, &unknowns.priors, theta0, true)?;
    Ok(jt.unwrap_or_else(|| DMatrix::zeros(0, theta0.len())) * &unknowns.map)
}

/// How many leading pose axes are positions (mm), at most three.
fn position_axes<K: Kind<N, M>, const N: usize, const M: usize>() -> usize {
    K::INFO
        .pose_axes
        .iter()
        .take(3)
        .take_while(|a| a.unit == Unit::Millimetre)
        .count()
}

/// The unweighted position rows (mm per unit unknown) at every observation's commands.
fn position_jacobian<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    observations: &[Observation<N, M>],
    unknowns: &Unknowns,
) -> Result<Option<DMatrix<f64>>, IdentError> {
    let axes = position_axes::<K, N, M>();
    if axes == 0 {
        return Ok(None);
    }
    let commands: Vec<(usize, Command<N>)> = observations
        .iter()
        .enumerate()
        .flat_map(|(i, o)| o.commands().into_iter().map(move |c| (i, c)))
        .collect();
    let mut p = DMatrix::zeros(3 * commands.len(), unknowns.names.len());
    for (row, (index, command)) in commands.iter().enumerate() {
        let jp = machine
            .param_jacobian(command)
            .map_err(|source| IdentError::Kinematics {
                index: *index,
                source,
            })?;
        let block = jp.rows(0, axes) * &unknowns.map;
        p.view_mut((3 * row, 0), (axes, block.ncols())).copy_from(&block);
    }
    Ok(Some(p))
}

/// The identifiability report of `observations` at `machine` (no fit): for planning.
///
/// # Errors
/// As [`identify`].
pub fn assess<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    observations: &[Observation<N, M>],
    options: &IdentOptions,
) -> Result<Identifiability, IdentError> {
    let theta0 = machine.params();
    let unknowns = options.resolve(K::INFO, &theta0)?;
    report(
        machine,
        observations,
        &unknowns,
        &theta0,
        options.rank_tolerance,
        &[],
    )
}

fn report<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    observations: &[Observation<N, M>],
    unknowns: &Unknowns,
    theta0: &[f64],
    rank_tolerance: f64,
    forced: &[usize],
) -> Result<Identifiability, IdentError> {
    let j = scaled_jacobian(machine, observations, unknowns, theta0)?;
    let positions = position_jacobian(machine, observations, unknowns)?;
    let (names, typical) = (&unknowns.names, &unknowns.typical);
    let mut r = analyse_with(&j, names, typical, positions.as_ref(), rank_tolerance, forced);
    r.advice = advise(K::INFO.name, &r.names, &r.unseen, &r.weak);
    Ok(r)
}

/// Identifies the error parameters of a machine from `observations`, starting from (and
/// with priors centred on) `start`'s parameters. The base set is chosen at the start (and
/// extended if the rank grows at the solution); the unknowns outside it are not moved (they stay at their prior value) and are reported
/// `None` ("not determined").
///
/// # Errors
/// [`IdentError`]: an unusable observation or option, a model that cannot be evaluated at
/// an observation's command, or a solver that did not converge.
pub fn identify<K: Kind<N, M>, const N: usize, const M: usize>(
    start: &K,
    observations: &[Observation<N, M>],
    options: &IdentOptions,
) -> Result<Identified<K>, IdentError> {
    for (i, o) in observations.iter().enumerate() {
        o.validate(i)?;
    }
    let theta0 = start.params();
    let unknowns = options.resolve(K::INFO, &theta0)?;
    let tol = options.rank_tolerance;
    let mut base = base_indices(&report(start, observations, &unknowns, &theta0, tol, &[])?);
    let mut offset = DVector::zeros(unknowns.names.len());
    let mut evaluations = 0;
    for _ in 0..BASE_ROUNDS {
        let in_base: Vec<bool> = (0..unknowns.names.len()).map(|j| base.contains(&j)).collect();
        let (problem, used, termination) = fit_base(
            start,
            observations,
            &unknowns,
            &theta0,
            &in_base,
            &offset,
            options.patience,
        )?;
        evaluations += used;
        offset = problem.values(&problem.x);
        let machine = problem.machine(&problem.x)?;
        let final_report = report(&machine, observations, &unknowns, &theta0, tol, &base)?;
        if final_report.rank <= base.len() {
            let fit = Fit {
                machine,
                report: final_report,
                evaluations,
                termination,
            };
            return finish(fit, observations, &unknowns, &theta0, &in_base);
        }
        // The rank grew away from the start (a nominal machine's symmetries hid some
        // unknowns): keep the base set fitted so far and add the new pivots.
        base = base_indices(&final_report);
    }
    Err(IdentError::NoConvergence {
        reason: format!("the base set still grew after {BASE_ROUNDS} rounds"),
        evaluations,
    })
}

/// The base set's unknown indices, in pivot order.
fn base_indices(report: &Identifiability) -> Vec<usize> {
    report
        .base_set
        .iter()
        .filter_map(|n| report.names.iter().position(|m| m == n))
        .collect()
}

/// A converged fit before its summary.
struct Fit<K> {
    machine: K,
    report: Identifiability,
    evaluations: usize,
    termination: String,
}

fn finish<K: Kind<N, M>, const N: usize, const M: usize>(
    mut fit: Fit<K>,
    observations: &[Observation<N, M>],
    unknowns: &Unknowns,
    theta0: &[f64],
    fitted: &[bool],
) -> Result<Identified<K>, IdentError> {
    let (r, _) = residuals_and_jacobian(&fit.machine, observations, &unknowns.priors, theta0, false)?;
    hold_undetermined(&mut fit.report, fitted);
    Ok(Identified {
        params: fit.machine.params(),
        machine: fit.machine,
        chi_square: r.norm_squared(),
        residual_count: r.len(),
        report: fit.report,
        evaluations: fit.evaluations,
        termination: fit.termination,
    })
}

/// Rounds of (choose the base set at the current point, fit it): the base set at the
/// start can be smaller than at the solution (a nominal machine's symmetries hide
/// parameters that the real one shows).
const BASE_ROUNDS: usize = 4;

/// Fits the unknowns marked `active` from values `start_values` (dimensionless).
fn fit_base<'a, K: Kind<N, M>, const N: usize, const M: usize>(
    start: &'a K,
    observations: &'a [Observation<N, M>],
    unknowns: &'a Unknowns,
    theta0: &[f64],
    active: &[bool],
    start_values: &DVector<f64>,
    patience: usize,
) -> Result<(Problem<'a, K, N, M>, usize, String), IdentError> {
    let active: Vec<usize> = (0..active.len()).filter(|&j| active[j]).collect();
    let mut problem = Problem {
        start,
        observations,
        unknowns,
        x: DVector::zeros(active.len()),
        offset: DVector::zeros(active.len()),
        active,
        theta0: theta0.to_vec(),
    };
    for k in 0..problem.active.len() {
        problem.x[k] = problem.variable(k, start_values[problem.active[k]]);
    }
    minimise(problem, patience)
}

/// Unknowns left out of the fit keep `None` even if the solution's Jacobian differs.
fn hold_undetermined(report: &mut Identifiability, fitted: &[bool]) {
    for (j, in_base) in fitted.iter().enumerate() {
        if !in_base {
            report.standard_errors[j] = None;
        }
    }
}

/// Levenberg–Marquardt, restarted (at most [`PASSES`] times) while a pass still lowers
/// χ² by more than a relative 1e-9: MINPACK's step bound can stall far from the minimum
/// of a poorly conditioned problem (seen on the scissor: χ² 1e-3 after one pass, 4e-20
/// after two).
fn minimise<K: Kind<N, M>, const N: usize, const M: usize>(
    mut problem: Problem<'_, K, N, M>,
    patience: usize,
) -> Result<(Problem<'_, K, N, M>, usize, String), IdentError> {
    if problem.active.is_empty() {
        return Ok((problem, 0, "nothing to fit".to_owned()));
    }
    let mut evaluations = 0;
    let mut reason = String::new();
    let mut previous = f64::INFINITY;
    for _ in 0..PASSES {
        problem.recentre();
        let (solved, chi2, used, why) = one_pass(problem, patience)?;
        problem = solved;
        evaluations += used;
        reason = why;
        if !(chi2 < previous * (1.0 - 1e-9)) {
            break;
        }
        previous = chi2;
    }
    Ok((problem, evaluations, reason))
}

/// At most this many Levenberg–Marquardt passes.
const PASSES: usize = 5;

fn one_pass<K: Kind<N, M>, const N: usize, const M: usize>(
    problem: Problem<'_, K, N, M>,
    patience: usize,
) -> Result<(Problem<'_, K, N, M>, f64, usize, String), IdentError> {
    let solver = LevenbergMarquardt::new().with_patience(patience);
    let (problem, report) = solver.minimize(problem);
    let reason = format!("{:?}", report.termination);
    let acceptable = report.termination.was_successful()
        || matches!(report.termination, TerminationReason::NoImprovementPossible(_));
    if !acceptable {
        return Err(IdentError::NoConvergence {
            reason,
            evaluations: report.number_of_evaluations,
        });
    }
    let chi2 = 2.0 * report.objective_function;
    Ok((problem, chi2, report.number_of_evaluations, reason))
}
