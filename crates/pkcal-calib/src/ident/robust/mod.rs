//! Gross errors among the observations of a generic identification (a tracker reading
//! 2 mm off, a probe that triggered on dust, a caliper misread): found after the fit by a
//! studentized, leave-one-out residual test with a robust scale, then left out
//! ([`Treatment::Drop`]) or down-weighted by Huber's loss ([`Treatment::Huber`]), or both:
//! left out, then the rest fitted under Huber's loss ([`identify_drop_then_huber`], the
//! scissor's `--drop-outliers --loss huber`).
//!
//! The test, per observation i with k rows (a probe: 1; a full Stewart pose: 6; a
//! distance: 1): rᵢ are its weighted residuals r/σ at the fit, Hᵢᵢ the k×k diagonal block
//! of the hat matrix J(JᵀJ)⁻¹Jᵀ of the fitted unknowns (priors included as rows). The
//! deleted residual statistic Tᵢ = rᵢᵀ(I − Hᵢᵢ)⁻¹rᵢ is what observation i misses by when
//! the fit is made without it (the leave-one-out identity), so a point of high leverage
//! cannot hide its own error by pulling the fit onto itself. Each row is first divided by
//! its group's scale s (a group: one pose axis, one command, the distances): the MAD of
//! the group's studentized residuals rⱼ/√(1 − hⱼⱼ) (the data's actual noise over the σ
//! given; one gross value cannot move it), floored at [`SCALE_FLOOR`]. Observation i is
//! gross when Tᵢ (of the scaled rows) exceeds the χ²ₖ critical value at level [`FALSE_ALARM_RATE`]/n
//! (Bonferroni over the n observations). An observation whose own rows alone determine a
//! direction of the fit (an eigenvalue of I − Hᵢᵢ below [`MIN_FREEDOM`]) cannot be tested
//! against the others: it is listed as untestable, never called gross.

mod fit;
mod stats;
#[cfg(test)]
mod tests;

pub use fit::{Robust, Treatment, identify_drop_then_huber, identify_robust};

pub use stats::{HUBER_K, MAD_TO_SIGMA, chi2_critical, chi2_survival, huber_weight, mad_scale};

use nalgebra::{DMatrix, DVector};
use pkcal_core::Kind;

use super::observation::Observation;
use super::problem::residuals_and_jacobian;
use super::solve::{Identified, weighted_jacobian};
use super::{IdentError, IdentOptions};

/// Probability that a data set of good observations (Gaussian noise of the σ given, up to
/// a common factor) raises any alarm; the level per observation is this over n.
pub const FALSE_ALARM_RATE: f64 = 1e-6;

/// Smallest robust scale, in units of the σ given: residuals of 1 % of the stated σ are
/// never judged against a spread of zero (noise-free simulated data).
pub const SCALE_FLOOR: f64 = 1e-2;

/// Below this eigenvalue of I − Hᵢᵢ an observation determines a direction of the fit on
/// its own: its leave-one-out residual is undefined and it is not tested.
pub const MIN_FREEDOM: f64 = 1e-6;

/// At most this fraction of the observations is left out as gross (one a round, the worst
/// first); beyond it the data disagree more widely than a few blunders and the gross
/// errors that remain are reported.
pub const MAX_DROPPED_FRACTION: f64 = 0.2;

/// Passes of iteratively reweighted least squares under [`Treatment::Huber`], at most.
pub const HUBER_PASSES: usize = 20;

/// An observation the test calls gross.
#[derive(Debug, Clone, PartialEq)]
pub struct Gross {
    /// Index of the observation in the list given, from 0.
    pub index: usize,
    /// Its deleted residuals (fit − measured, the fit made without it: (I − Hᵢᵢ)⁻¹rᵢ), one
    /// per row, in the rows' own units (the pose axes' mm or degrees, mm of distance,
    /// command units for IK residuals): about the blunder itself, where the residual of
    /// the fit with it is smaller by the share its leverage pulled onto it.
    pub residual: Vec<f64>,
    /// Its leave-one-out statistic √(Tᵢ)/s, in robust σ.
    pub statistic: f64,
    /// The critical value it exceeds, √χ²ₖ(α/n), in robust σ.
    pub threshold: f64,
}

/// The outcome of [`residual_test`].
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualTest {
    /// The largest robust scale of the row groups (each pose axis, each command, the
    /// distances), in units of the σ given.
    pub scale: f64,
    /// The gross observations, by index.
    pub gross: Vec<Gross>,
    /// Observations that alone determine a direction of the fit: not testable.
    pub untestable: Vec<usize>,
}

/// The residual test of `observations` at the fitted `identified` machine, the unknowns
/// of `options` restricted to those it fitted (its base set).
///
/// # Errors
/// [`IdentError`] if the model cannot be evaluated at an observation's command.
pub fn residual_test<K: Kind<N, M>, const N: usize, const M: usize>(
    identified: &Identified<K>,
    observations: &[Observation<N, M>],
    options: &IdentOptions,
) -> Result<ResidualTest, IdentError> {
    let machine = &identified.machine;
    let theta = machine.params();
    let (r, _) = residuals_and_jacobian(machine, observations, &[], &theta, false)?;
    let j = weighted_jacobian(machine, observations, options)?;
    let fitted: Vec<usize> = (0..j.names.len())
        .filter(|c| identified.report.in_base.get(*c).copied().unwrap_or(false))
        .collect();
    let u = column_basis(&j.matrix.select_columns(&fitted));
    let blocks = blocks_of(observations);
    let ones = vec![1.0; r.len()];
    let first: Vec<Option<Deleted>> = blocks
        .iter()
        .map(|&(row, k)| deleted(&r, &u, row, k, &ones))
        .collect();
    let groups: Vec<usize> = observations.iter().flat_map(row_groups).collect();
    let scales = group_scales(&first, &blocks, &groups);
    let row_scale: Vec<f64> = groups.iter().map(|g| scales[*g]).collect();
    let per: Vec<Option<Deleted>> = blocks
        .iter()
        .map(|&(row, k)| deleted(&r, &u, row, k, &row_scale))
        .collect();
    let scale = scales.iter().copied().fold(SCALE_FLOOR, f64::max);
    let level = FALSE_ALARM_RATE / observations.len().max(1) as f64;
    let mut test = ResidualTest {
        scale,
        gross: Vec::new(),
        untestable: Vec::new(),
    };
    for (index, (d, &(row, k))) in per.iter().zip(&blocks).enumerate() {
        let Some(d) = d else {
            test.untestable.push(index);
            continue;
        };
        let (statistic, threshold) = (d.t.sqrt(), chi2_critical(k, level).sqrt());
        if statistic > threshold {
            let sigma = row_sigmas(&observations[index]);
            let residual = (0..k)
                .map(|a| d.residual[a] * sigma[a] * row_scale[row + a])
                .collect();
            test.gross.push(Gross {
                index,
                residual,
                statistic,
                threshold,
            });
        }
    }
    Ok(test)
}

/// (first row, rows) of each observation.
fn blocks_of<const N: usize, const M: usize>(observations: &[Observation<N, M>]) -> Vec<(usize, usize)> {
    let mut row = 0;
    observations
        .iter()
        .map(|o| {
            let b = (row, o.rows());
            row += o.rows();
            b
        })
        .collect()
}

/// An orthonormal basis of the column space of `j` (its left singular vectors above a
/// relative 1e-12): H = U Uᵀ.
fn column_basis(j: &DMatrix<f64>) -> DMatrix<f64> {
    if j.ncols() == 0 || j.nrows() == 0 {
        return DMatrix::zeros(j.nrows(), 0);
    }
    let svd = j.clone().svd(true, false);
    let top = svd.singular_values.iter().copied().fold(0.0, f64::max);
    let keep: Vec<usize> = (0..svd.singular_values.len())
        .filter(|i| svd.singular_values[*i] > 1e-12 * top)
        .collect();
    svd.u
        .map_or_else(|| DMatrix::zeros(j.nrows(), 0), |u| u.select_columns(&keep))
}

/// One observation's deleted statistic and its rows' studentized residuals.
struct Deleted {
    t: f64,
    /// (I − Hᵢᵢ)⁻¹rᵢ, in units of σ.
    residual: DVector<f64>,
    studentized: Vec<f64>,
}

/// Tᵢ = r̃ᵢᵀ(I − Hᵢᵢ)⁻¹r̃ᵢ for the k rows from `row`, r̃ = r / `scale` row by row;
/// `None` when I − Hᵢᵢ is (nearly) singular.
fn deleted(r: &DVector<f64>, u: &DMatrix<f64>, row: usize, k: usize, scale: &[f64]) -> Option<Deleted> {
    let ub = u.rows(row, k);
    let a = DMatrix::<f64>::identity(k, k) - ub * ub.transpose();
    let eig = a.clone().symmetric_eigen();
    if eig.eigenvalues.iter().any(|e| *e < MIN_FREEDOM) {
        return None;
    }
    let ri = DVector::from_fn(k, |c, _| r[row + c] / scale[row + c]);
    let inv = &eig.eigenvectors
        * DMatrix::from_diagonal(&eig.eigenvalues.map(|e| 1.0 / e))
        * eig.eigenvectors.transpose();
    let residual = &inv * &ri;
    let t = ri.dot(&residual);
    let studentized = (0..k).map(|c| ri[c] / a[(c, c)].sqrt()).collect();
    Some(Deleted {
        t,
        residual,
        studentized,
    })
}

/// The group of each residual row of `o`: its pose axis, its command (IK residuals) or
/// "distance". Each group has its own robust scale: an instrument whose angles are
/// noisier than the σ given, relative to its positions, must not make good angles gross.
fn row_groups<const N: usize, const M: usize>(o: &Observation<N, M>) -> Vec<usize> {
    match o {
        Observation::Pose { mask, .. } => (0..M).filter(|k| mask[*k]).collect(),
        Observation::Inverse { .. } => (M..M + N).collect(),
        Observation::Distance { .. } => vec![M + N],
    }
}

/// The MAD scale of each group's studentized rows (the pooled one below
/// [`MIN_GROUP_ROWS`]), floored at [`SCALE_FLOOR`].
fn group_scales(first: &[Option<Deleted>], blocks: &[(usize, usize)], groups: &[usize]) -> Vec<f64> {
    let count = groups.iter().copied().max().map_or(0, |g| g + 1);
    let mut values = vec![Vec::new(); count];
    for (d, &(row, _)) in first.iter().zip(blocks) {
        for (c, v) in d.iter().flat_map(|d| d.studentized.iter().enumerate()) {
            values[groups[row + c]].push(*v);
        }
    }
    let all: Vec<f64> = values.iter().flatten().copied().collect();
    let pooled = mad_scale(&all).max(SCALE_FLOOR);
    values
        .iter()
        .map(|v| {
            if v.len() >= MIN_GROUP_ROWS {
                mad_scale(v).max(SCALE_FLOOR)
            } else {
                pooled
            }
        })
        .collect()
}

/// Fewest rows for a group's own scale; a smaller group (a dozen distances, which one
/// blunder drags together through the parameters they share) takes the pooled MAD of
/// every row.
pub const MIN_GROUP_ROWS: usize = 30;

/// σ of each residual row of `o`, in the rows' units.
fn row_sigmas<const N: usize, const M: usize>(o: &Observation<N, M>) -> Vec<f64> {
    match o {
        Observation::Pose { mask, sigma, .. } => (0..M).filter(|k| mask[*k]).map(|k| sigma[k]).collect(),
        Observation::Inverse { sigma, .. } => sigma.iter().copied().collect(),
        Observation::Distance { sigma, .. } => vec![*sigma],
    }
}

/// `o` with every σ divided by √`w` (IRLS: weight w on its squared residual).
fn reweighted<const N: usize, const M: usize>(o: &Observation<N, M>, w: f64) -> Observation<N, M> {
    let f = 1.0 / w.sqrt();
    let mut o = o.clone();
    match &mut o {
        Observation::Pose { sigma, .. } => *sigma *= f,
        Observation::Inverse { sigma, .. } => *sigma *= f,
        Observation::Distance { sigma, .. } => *sigma *= f,
    }
    o
}
