//! Parametric calibration: identification of the error parameters by Levenberg–Marquardt on
//! the forward residuals, with the analytic parameter Jacobian, and the identifiability
//! analysis that says which parameters the poses can separate.
//!
//! The residual of measured pose i is R(φ)·FK(q_i; θ) + t − p_i, where θ are the mechanism's
//! error parameters and (t, φ) the optional frame of the instrument.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use pkcal_core::nalgebra::{DMatrix, DVector, Dyn, Owned, Vector2};
use pkcal_core::{Command, KinematicsError, Mechanism, Pose};

use crate::maps::Sample;

mod analysis;
mod covariance;
mod frame;

use analysis::greedy_base;
pub use analysis::{Analysis, RANK_TOLERANCE, WEAK_TOLERANCE, analyze};
pub use frame::Frame;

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

/// Parameters of the least-squares problem: the free mechanism parameters, then the frame.
struct Problem<'a, Mech> {
    start: Mech,
    base: Vec<f64>,
    free: Vec<usize>,
    frame: bool,
    samples: &'a [Sample],
    weights: Vec<f64>,
    // The frame's parameters are solved as corrections to this estimate, so that LM's
    // step bound (relative to |x|) is not inflated by a translation of a metre.
    frame0: Frame,
    x: DVector<f64>,
}

impl<Mech: Mechanism<2, 2>> Problem<'_, Mech> {
    fn split(&self, x: &DVector<f64>) -> (Mech, Frame) {
        let mut theta = self.base.clone();
        for (k, &i) in self.free.iter().enumerate() {
            theta[i] = x[k];
        }
        let f = self.free.len();
        let frame = if self.frame {
            Frame {
                tx: self.frame0.tx + x[f],
                ty: self.frame0.ty + x[f + 1],
                rotation: self.frame0.rotation + x[f + 2],
            }
        } else {
            Frame::default()
        };
        (self.start.with_params(&theta), frame)
    }

    fn residuals_at(&self, x: &DVector<f64>) -> Result<DVector<f64>, IdentifyError> {
        let (m, frame) = self.split(x);
        let mut r = DVector::zeros(2 * self.samples.len());
        for (i, s) in self.samples.iter().enumerate() {
            let p = m
                .forward(&s.command)
                .map_err(|source| IdentifyError::Kinematics { index: i, source })?;
            let d = (frame.to_instrument(&p) - s.measured) * self.weights[i];
            r[2 * i] = d.x;
            r[2 * i + 1] = d.y;
        }
        Ok(r)
    }

    fn jacobian_at(&self, x: &DVector<f64>) -> Result<DMatrix<f64>, IdentifyError> {
        let (m, frame) = self.split(x);
        let cols = self.free.len() + if self.frame { 3 } else { 0 };
        let mut j = DMatrix::zeros(2 * self.samples.len(), cols);
        let (s, c) = frame.rotation.sin_cos();
        for (i, sample) in self.samples.iter().enumerate() {
            let err = |source| IdentifyError::Kinematics { index: i, source };
            let jp = m.param_jacobian(&sample.command).map_err(err)?;
            let w = self.weights[i];
            for (k, &pi) in self.free.iter().enumerate() {
                let (dx, dy) = (jp[(0, pi)], jp[(1, pi)]);
                j[(2 * i, k)] = (c * dx - s * dy) * w;
                j[(2 * i + 1, k)] = (s * dx + c * dy) * w;
            }
            if self.frame {
                let p = m.forward(&sample.command).map_err(err)?;
                let f = self.free.len();
                j[(2 * i, f)] = w;
                j[(2 * i + 1, f + 1)] = w;
                j[(2 * i, f + 2)] = (-s * p.x - c * p.y) * w;
                j[(2 * i + 1, f + 2)] = (c * p.x - s * p.y) * w;
            }
        }
        Ok(j)
    }
}

impl<Mech: Mechanism<2, 2>> LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_, Mech> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x.copy_from(x);
    }
    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }
    fn residuals(&self) -> Option<DVector<f64>> {
        self.residuals_at(&self.x).ok()
    }
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        self.jacobian_at(&self.x).ok()
    }
}

fn rms_um(r: &DVector<f64>) -> f64 {
    let n = r.len() / 2;
    if n == 0 {
        0.0
    } else {
        (r.norm_squared() / n as f64).sqrt() * 1e3
    }
}

/// The Jacobian of the forward residuals with respect to the mechanism's parameters
/// `free` (and the frame) at `machine`, for the commands of `samples`, with its column
/// names: the input of [`analyze`] before anything is measured.
///
/// # Errors
/// A kinematics failure at a command.
pub fn residual_jacobian<Mech: Mechanism<2, 2>>(
    machine: &Mech,
    commands: &[Command<2>],
    free: &[usize],
    frame: bool,
) -> Result<(DMatrix<f64>, Vec<String>), IdentifyError> {
    let samples: Vec<Sample> = commands
        .iter()
        .map(|q| Sample {
            command: *q,
            measured: Pose::<2>::zeros(),
        })
        .collect();
    let problem = Problem {
        start: machine.clone(),
        base: machine.params(),
        free: free.to_vec(),
        frame,
        samples: &samples,
        weights: vec![1.0; samples.len()],
        frame0: Frame::default(),
        x: DVector::zeros(free.len() + if frame { 3 } else { 0 }),
    };
    let x = initial(machine, free, frame);
    let names = names_of(machine, free, frame);
    Ok((problem.jacobian_at(&x)?, names))
}

fn initial<Mech: Mechanism<2, 2>>(machine: &Mech, free: &[usize], frame: bool) -> DVector<f64> {
    let theta = machine.params();
    let mut x: Vec<f64> = free.iter().map(|i| theta[*i]).collect();
    if frame {
        x.extend([0.0; 3]);
    }
    DVector::from_vec(x)
}

fn names_of<Mech: Mechanism<2, 2>>(machine: &Mech, free: &[usize], frame: bool) -> Vec<String> {
    let all = machine.param_names();
    let mut names: Vec<String> = free.iter().map(|i| all[*i].to_owned()).collect();
    if frame {
        names.extend(FRAME_NAMES.iter().map(|s| (*s).to_owned()));
    }
    names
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
    let first = start_analysis.clone();
    if start_analysis.rank == 0 {
        return Err(IdentifyError::NothingIdentifiable);
    }
    let all = start.param_names();
    let mut current = start.clone();
    // Locate the instrument first, in closed form from the model's poses: LM then starts
    // next to the solution instead of a rotation away from it.
    let mut current_frame = if options.frame {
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
        Frame::fit(&model, &measured)
    } else {
        Frame::default()
    };
    let mut analysis = first;
    let mut evaluations = 0;
    let r0 = {
        let p0 = problem_for(start, &[], false, samples, Frame::default());
        p0.residuals_at(&p0.x)?
    };
    let rms_before_um = rms_um(&r0);
    // A degeneracy of the nominal point (all links equal, say) need not hold at the real
    // machine: solve on the base set, re-analyse at the estimate, and free what has become
    // identifiable, until the base set stops growing.
    let mut solved: Option<Problem<'_, Mech>> = None;
    let mut jacobian = j0;
    for _stage in 0..4 {
        // The frame first (an instrument must be located), then the parameters in pivot
        // order, each kept when it raises the rank.
        let keep = greedy_base(&jacobian, &names, &analysis.base, options.frame);
        let free: Vec<usize> = options
            .free
            .iter()
            .copied()
            .filter(|i| keep.iter().any(|b| b == all[*i]))
            .collect();
        let frame = options.frame && FRAME_NAMES.iter().all(|n| keep.iter().any(|b| b == n));
        let p = free.len() + if frame { 3 } else { 0 };
        if 2 * samples.len() < p {
            return Err(IdentifyError::TooFew {
                samples: samples.len(),
                residuals: 2 * samples.len(),
                params: p,
            });
        }
        let (problem, evals) = match solve(
            problem_for(&current, &free, frame, samples, current_frame),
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
        let (j, _) = residual_jacobian(&machine, &commands, &options.free, options.frame)?;
        let next = analyze(&j, &names);
        let grew = next.rank > analysis.rank;
        jacobian = j;
        (current, current_frame, analysis) = (machine, frame_id, next);
        solved = Some(problem);
        if !grew {
            break;
        }
    }
    let Some(mut problem) = solved else {
        return Err(IdentifyError::NothingIdentifiable);
    };
    let (free, frame) = (problem.free.clone(), problem.frame);
    let p = free.len() + if frame { 3 } else { 0 };
    problem.weights = vec![1.0; samples.len()];
    let r = problem.residuals_at(&problem.x)?;
    let rms_after_um = rms_um(&r);
    let norms: Vec<f64> = (0..samples.len())
        .map(|i| Vector2::new(r[2 * i], r[2 * i + 1]).norm())
        .collect();
    let sigma = robust_sigma(&r);
    let outliers: Vec<usize> = (0..samples.len())
        .filter(|i| norms[*i] > 5.0 * sigma.max(1e-9))
        .collect();
    let huber = (options.loss == Loss::Huber).then(|| huber_threshold(sigma));
    let s2 = covariance::residual_variance(&norms, p, huber);
    // Over all the requested parameters at the estimate: a reported parameter that trades
    // against one left at its start value is not determined either.
    let full = problem_for(&current, &options.free, options.frame, samples, current_frame);
    let identified = names_of(start, &free, frame);
    let mut full = full;
    if options.loss == Loss::Huber {
        full.weights = huber_weights(&full.residuals_at(&full.x)?);
    }
    let rss = |x: &DVector<f64>| full.residuals_at(x).ok().map(|r| r.norm_squared());
    let at = rss(&full.x).unwrap_or(f64::NAN);
    let rise = |d: &[f64]| rss(&(&full.x + DVector::from_column_slice(d))).map(|r| r - at);
    let uncertainty =
        covariance::uncertainty(&full.jacobian_at(&full.x)?, s2, &names, rise).select(&names, &identified);
    let fixed_unidentifiable: Vec<String> = names
        .iter()
        .filter(|n| !identified.contains(n))
        .cloned()
        .collect();
    Ok(Identification {
        machine: current,
        frame: current_frame,
        names: identified,
        values: {
            let mut v: Vec<f64> = problem.x.iter().copied().collect();
            if frame {
                let f = free.len();
                (v[f], v[f + 1], v[f + 2]) = (current_frame.tx, current_frame.ty, current_frame.rotation);
            }
            v
        },
        std_errors: uncertainty.std_errors,
        correlation: uncertainty.correlation,
        undetermined: uncertainty.undetermined,
        analysis,
        start_analysis,
        fixed_unidentifiable,
        rms_before_um,
        rms_after_um,
        outliers,
        evaluations,
    })
}

fn problem_for<'a, Mech: Mechanism<2, 2>>(
    start: &Mech,
    free: &[usize],
    frame: bool,
    samples: &'a [Sample],
    frame_start: Frame,
) -> Problem<'a, Mech> {
    Problem {
        start: start.clone(),
        base: start.params(),
        free: free.to_vec(),
        frame,
        samples,
        weights: vec![1.0; samples.len()],
        frame0: frame_start,
        x: initial(start, free, frame),
    }
}

/// Levenberg–Marquardt, reweighted for Huber's loss; returns the solved problem and the
/// evaluations used.
fn solve<Mech: Mechanism<2, 2>>(
    mut problem: Problem<'_, Mech>,
    loss: Loss,
    n: usize,
) -> Result<(Problem<'_, Mech>, usize), IdentifyError> {
    let passes = if loss == Loss::Huber { 8 } else { 1 };
    let mut evaluations = 0;
    if loss == Loss::Huber {
        // Weights from the start already: a first unweighted pass would let one reading
        // off by metres pull the model wherever it likes.
        problem.weights = huber_weights(&problem.residuals_at(&problem.x)?);
    }
    for _ in 0..passes {
        let solver = LevenbergMarquardt::new().with_patience(50).with_stepbound(1.0);
        let (solved, report) = solver.minimize(problem);
        problem = solved;
        evaluations += report.number_of_evaluations;
        if !report.termination.was_successful() {
            let r = problem.residuals_at(&problem.x)?;
            return Err(IdentifyError::NoConvergence {
                reason: format!("{:?}", report.termination),
                evaluations,
                rms_um: rms_um(&r),
            });
        }
        if loss == Loss::Huber {
            problem.weights = vec![1.0; n];
            let r = problem.residuals_at(&problem.x)?;
            problem.weights = huber_weights(&r);
        }
    }
    Ok((problem, evaluations))
}

/// Huber's threshold for residuals of robust σ `sigma` per axis, mm: 1.345 σ (95 %
/// efficiency under Gaussian noise), floored at 1 nm so that exact data keep weight 1.
fn huber_threshold(sigma: f64) -> f64 {
    (1.345 * sigma).max(1e-6)
}

/// Square-root weights of iteratively reweighted least squares for Huber's loss,
/// w = sqrt(min(1, k/|r|)), from the unweighted residuals `r`.
fn huber_weights(r: &DVector<f64>) -> Vec<f64> {
    let k = huber_threshold(robust_sigma(r));
    (0..r.len() / 2)
        .map(|i| {
            let norm = Vector2::new(r[2 * i], r[2 * i + 1]).norm();
            if norm > k { (k / norm).sqrt() } else { 1.0 }
        })
        .collect()
}

/// σ per axis from the median Euclidean residual: for 2-D Gaussian noise the median of
/// |r| is σ·sqrt(2 ln 2).
fn robust_sigma(r: &DVector<f64>) -> f64 {
    crate::stats::median_sigma(
        (0..r.len() / 2)
            .map(|i| Vector2::new(r[2 * i], r[2 * i + 1]).norm())
            .collect(),
    )
}

#[cfg(test)]
mod coverage_tests;
#[cfg(test)]
mod tests;
