//! A least-squares polynomial through a point's neighbours, trimmed of neighbours that
//! disagree with the rest, and the point's studentized prediction residual against it.
//!
//! For Gaussian noise of σ per axis and a field the polynomial represents, the residual of
//! the left-out point r = e − ê has variance σ²(1 + h₀) per axis, h₀ = x₀ᵀ(XᵀX)⁻¹x₀ its
//! leverage, and s² = RSS / (2ν) over both axes (ν = k − rank) is independent of it, so
//! |r|² / (2 s² (1 + h₀)) follows F(2, 2ν) exactly.

use pkcal_core::Pose;
use pkcal_core::nalgebra::DMatrix;

use super::lstsq::{Fit, fit};

/// Terms of the local polynomial: complete of degree 2 in the local coordinates.
const TERMS: usize = 6;

/// The fewest residual degrees of freedom a trimmed fit keeps.
const MIN_DOF: usize = 6;

/// The upper-tail point f with P(F(2, d) > f) = p: (d/2)(p^(−2/d) − 1) (closed form, since
/// the survival function of F(2, d) is (1 + 2f/d)^(−d/2)).
pub(crate) fn f2_critical(d: f64, p: f64) -> f64 {
    d / 2.0 * (p.powf(-2.0 / d) - 1.0)
}

/// The survival function of F(2, d) at f: (1 + 2f/d)^(−d/2).
#[cfg(test)]
pub(crate) fn f2_survival(d: f64, f: f64) -> f64 {
    (1.0 + 2.0 * f / d).powf(-d / 2.0)
}

/// The prediction of one point from its neighbours.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Prediction {
    /// The predicted error, mm.
    pub error: Pose<2>,
    /// The studentized squared residual |r|² / (2 s² (1 + h₀)) (an F(2, 2ν) variate).
    pub statistic: f64,
    /// The residual degrees of freedom per axis ν.
    pub dof: usize,
}

/// The polynomial terms at a local offset (already scaled).
fn terms(d: Pose<2>) -> [f64; TERMS] {
    [1.0, d.x, d.y, d.x * d.x, d.x * d.y, d.y * d.y]
}

/// The design matrix and data of the chosen neighbours.
fn system(offsets: &[Pose<2>], errors: &[Pose<2>], chosen: &[usize]) -> (DMatrix<f64>, DMatrix<f64>) {
    let x = DMatrix::from_fn(chosen.len(), TERMS, |r, c| terms(offsets[chosen[r]])[c]);
    let z = DMatrix::from_fn(chosen.len(), 2, |r, c| errors[chosen[r]][c]);
    (x, z)
}

/// The neighbour that most disagrees with the others, when beyond the critical level:
/// externally studentized (s from the fit without it), an F(2, 2ν − 2) variate.
fn worst_neighbour(fit: &Fit, p: f64) -> Option<usize> {
    let n = fit.hat.len();
    let dof = n.checked_sub(fit.rank)?;
    if dof <= MIN_DOF {
        return None;
    }
    let rss = fit.residuals.norm_squared();
    let critical = f2_critical(2.0 * (dof - 1) as f64, p);
    (0..n)
        .filter_map(|r| {
            let lever = 1.0 - fit.hat[r];
            (lever > 1e-9).then(|| {
                let deleted = fit.residuals.row(r).norm_squared() / lever;
                let s2 = ((rss - deleted) / (2.0 * (dof - 1) as f64)).max(f64::MIN_POSITIVE);
                (r, deleted / (2.0 * s2))
            })
        })
        .filter(|(_, f)| *f > critical)
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(r, _)| r)
}

/// Predicts the error at the origin of `offsets` from the neighbours, dropping up to a
/// third of them, one at a time, while one disagrees with the others at level `p`.
/// `floor_mm2` is added to s² (a resolution below which nothing is called gross).
pub(crate) fn predict(
    offsets: &[Pose<2>],
    errors: &[Pose<2>],
    own_error: Pose<2>,
    p: f64,
    floor_mm2: f64,
) -> Option<Prediction> {
    let mut chosen: Vec<usize> = (0..offsets.len()).collect();
    let most_dropped = offsets.len() / 3;
    loop {
        let (x, z) = system(offsets, errors, &chosen);
        let fit = fit(&x, &z)?;
        match worst_neighbour(&fit, p) {
            Some(r) if offsets.len() - chosen.len() < most_dropped => {
                chosen.remove(r);
            }
            _ => return Some(conclude(&fit, own_error, floor_mm2)),
        }
    }
}

fn conclude(fit: &Fit, own_error: Pose<2>, floor_mm2: f64) -> Prediction {
    let dof = fit.hat.len().saturating_sub(fit.rank).max(1);
    let predicted = Pose::<2>::new(fit.coefficients[(0, 0)], fit.coefficients[(0, 1)]);
    let s2 = fit.residuals.norm_squared() / (2.0 * dof as f64) + floor_mm2;
    let residual2 = (own_error - predicted).norm_squared();
    Prediction {
        error: predicted,
        statistic: residual2 / (2.0 * s2.max(f64::MIN_POSITIVE) * (1.0 + fit.centre_leverage)),
        dof,
    }
}
