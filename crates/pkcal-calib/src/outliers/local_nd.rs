//! The N-D local fit of [`super::poses`]: a least-squares polynomial in the local command
//! offsets (complete of degree 1 or 2) through a measurement's neighbours, one fit for
//! every pose coordinate (they share the design), trimmed of neighbours that disagree, and
//! the measurement's studentized prediction residual per group of pose axes.
//!
//! For Gaussian noise of σ per axis within a group of m axes (the positions, mm; the
//! angles, degrees) and a field the polynomial represents, the left-out residual
//! r = e − ê has variance σ²(1 + h₀) per axis, and s² = RSS / (m ν) over the group's axes
//! (ν = k − rank) is independent of it, so |r|² / (m s² (1 + h₀)) follows F(m, m ν)
//! exactly (the scissor's test, [`super::local_fit`], is the case m = 2 of one group).

use pkcal_core::nalgebra::{DMatrix, DVector};

use super::fdist::f_critical;
use super::lstsq::{Fit, fit};

/// The fewest residual degrees of freedom a trimmed fit keeps.
const MIN_DOF: usize = 6;

/// Pose axes judged together: one unit, one noise scale.
#[derive(Debug, Clone)]
pub(crate) struct Group {
    /// The pose axes, by index.
    pub axes: Vec<usize>,
    /// Added to s² (a resolution below which nothing is called gross), squared units.
    pub floor2: f64,
}

/// The degree of the local polynomial.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Degree {
    /// 1, xᵢ.
    Linear,
    /// 1, xᵢ, xᵢxⱼ (i ≤ j).
    Quadratic,
}

impl Degree {
    /// Terms of the polynomial in `n` variables.
    pub(crate) fn terms(self, n: usize) -> usize {
        match self {
            Degree::Linear => 1 + n,
            Degree::Quadratic => 1 + n + n * (n + 1) / 2,
        }
    }

    fn row(self, d: &[f64]) -> Vec<f64> {
        let mut t = Vec::with_capacity(self.terms(d.len()));
        t.push(1.0);
        t.extend_from_slice(d);
        if self == Degree::Quadratic {
            for i in 0..d.len() {
                for j in i..d.len() {
                    t.push(d[i] * d[j]);
                }
            }
        }
        t
    }
}

/// The prediction of one measurement from its neighbours.
#[derive(Debug, Clone)]
pub(crate) struct Judged {
    /// The predicted error, per pose axis.
    pub error: DVector<f64>,
    /// Per group: |r|² / (m s² (1 + h₀)), an F(m, m ν) variate.
    pub statistics: Vec<f64>,
    /// The residual degrees of freedom per axis ν.
    pub dof: usize,
}

/// Σ of the squares of row `r`'s entries in the group's axes.
fn row_sq(m: &DMatrix<f64>, r: usize, g: &Group) -> f64 {
    g.axes.iter().map(|a| m[(r, *a)].powi(2)).sum()
}

/// The neighbour that most disagrees with the others beyond the critical level in any
/// group: externally studentized (s from the fit without it), an F(m, m(ν − 1)) variate.
fn worst_neighbour(fit: &Fit, groups: &[Group], p: f64) -> Option<usize> {
    let n = fit.hat.len();
    let dof = n.checked_sub(fit.rank)?;
    if dof <= MIN_DOF {
        return None;
    }
    let mut worst: Option<(usize, f64)> = None;
    for g in groups {
        let m = g.axes.len();
        let rss: f64 = (0..n).map(|r| row_sq(&fit.residuals, r, g)).sum();
        let critical = f_critical(m, m * (dof - 1), p);
        for r in (0..n).filter(|r| 1.0 - fit.hat[*r] > 1e-9) {
            let deleted = row_sq(&fit.residuals, r, g) / (1.0 - fit.hat[r]);
            let s2 = ((rss - deleted) / (m * (dof - 1)) as f64).max(f64::MIN_POSITIVE);
            let ratio = deleted / (m as f64 * s2) / critical;
            if ratio > 1.0 && worst.is_none_or(|(_, w)| ratio > w) {
                worst = Some((r, ratio));
            }
        }
    }
    worst.map(|(r, _)| r)
}

/// Predicts the error at the origin of `offsets` (rows: neighbours' local command
/// offsets, already scaled) from the neighbours' `errors` (rows: their errors per pose
/// axis), dropping up to a third of them, one at a time, while one disagrees with the
/// others at level `p`; `own` is the measurement's own error.
pub(crate) fn predict(
    offsets: &[Vec<f64>],
    errors: &[Vec<f64>],
    own: &[f64],
    groups: &[Group],
    degree: Degree,
    p: f64,
) -> Option<Judged> {
    if offsets.is_empty() {
        return None;
    }
    let mut chosen: Vec<usize> = (0..offsets.len()).collect();
    let most_dropped = offsets.len() / 3;
    loop {
        let rows: Vec<Vec<f64>> = chosen.iter().map(|i| degree.row(&offsets[*i])).collect();
        let x = DMatrix::from_fn(rows.len(), rows[0].len(), |r, c| rows[r][c]);
        let z = DMatrix::from_fn(chosen.len(), own.len(), |r, c| errors[chosen[r]][c]);
        let fit = fit(&x, &z)?;
        match worst_neighbour(&fit, groups, p) {
            Some(r) if offsets.len() - chosen.len() < most_dropped => {
                chosen.remove(r);
            }
            _ => return Some(conclude(&fit, own, groups)),
        }
    }
}

fn conclude(fit: &Fit, own: &[f64], groups: &[Group]) -> Judged {
    let n = fit.hat.len();
    let dof = n.saturating_sub(fit.rank).max(1);
    let error = DVector::from_fn(own.len(), |a, _| fit.coefficients[(0, a)]);
    let statistics = groups
        .iter()
        .map(|g| {
            let m = g.axes.len() as f64;
            let rss: f64 = (0..n).map(|r| row_sq(&fit.residuals, r, g)).sum();
            let s2 = rss / (m * dof as f64) + g.floor2;
            let r2: f64 = g.axes.iter().map(|a| (own[*a] - error[*a]).powi(2)).sum();
            r2 / (m * s2.max(f64::MIN_POSITIVE) * (1.0 + fit.centre_leverage))
        })
        .collect();
    Judged {
        error,
        statistics,
        dof,
    }
}
