//! The solve of an identification: Levenberg–Marquardt, reweighted for Huber's loss, and
//! the weights and robust σ of that loss.

use levenberg_marquardt::LevenbergMarquardt;
use pkcal_core::Mechanism;
use pkcal_core::nalgebra::{DVector, Vector2};

use super::problem::{Problem, rms_um};
use super::{IdentifyError, Loss};

/// Levenberg–Marquardt, reweighted for Huber's loss; returns the solved problem and the
/// evaluations used.
pub(super) fn solve<Mech: Mechanism<2, 2>>(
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
pub(super) fn huber_threshold(sigma: f64) -> f64 {
    (1.345 * sigma).max(1e-6)
}

/// Square-root weights of iteratively reweighted least squares for Huber's loss,
/// w = sqrt(min(1, k/|r|)), from the unweighted residuals `r`.
pub(super) fn huber_weights(r: &DVector<f64>) -> Vec<f64> {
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
pub(super) fn robust_sigma(r: &DVector<f64>) -> f64 {
    crate::stats::median_sigma(
        (0..r.len() / 2)
            .map(|i| Vector2::new(r[2 * i], r[2 * i + 1]).norm())
            .collect(),
    )
}
