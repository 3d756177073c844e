//! D-optimal choice of measurement poses for parametric identification: of a set of
//! candidate observations, the `n` whose stacked weighted Jacobian J maximises det(JᵀJ)
//! over the parameters the candidates can identify, the plan that shrinks the joint
//! confidence ellipsoid of the identified parameters the most. Generic over every kind
//! ([`pkcal_core::Kind`]): a scissor's (x, y) grid, a delta's probe points, a hexapod's
//! poses across positions and orientations.
//!
//! The search is greedy forward selection followed by Fedorov exchange (swap a chosen
//! candidate for an unchosen one while det grows), both through the determinant lemma
//! ln det(A + BᵀB) = ln det A + ln det(I + B·A⁻¹·Bᵀ), so that one step costs a p×p
//! factorisation and a small r×r determinant per candidate. The result is exchange-optimal
//! (no single swap raises the determinant), not necessarily the global optimum, which is
//! a combinatorial search.

use nalgebra::DMatrix;
use pkcal_core::Kind;

use crate::ident::{IdentError, IdentOptions, Observation, assess, weighted_jacobian};

#[cfg(test)]
mod tests;

/// The chosen plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// Indices of the chosen candidates, ascending.
    pub chosen: Vec<usize>,
    /// ln det(JᵀJ) of the chosen candidates (and the options' priors) over `parameters`,
    /// columns scaled by each parameter's typical error.
    pub log_det: f64,
    /// The parameters the plan is optimal for: the base set that all the candidates can
    /// identify (a singular information matrix has determinant 0 for every choice).
    pub parameters: Vec<String>,
}

/// Why no plan could be chosen.
#[derive(Debug, thiserror::Error)]
pub enum DesignError {
    /// `n` is 0 or more than the candidates.
    #[error("{wanted} poses asked of {available} candidates; ask for 1 to {available}")]
    Count {
        /// Poses asked for.
        wanted: usize,
        /// Candidates given.
        available: usize,
    },
    /// Fewer residual rows than identifiable parameters.
    #[error(
        "{parameters} identifiable parameters need more measured coordinates than {wanted} poses give ({rows})"
    )]
    TooFew {
        /// Poses asked for.
        wanted: usize,
        /// The rows the largest `wanted` candidates give at most.
        rows: usize,
        /// Parameters in the base set.
        parameters: usize,
    },
    /// The candidates determine no parameter at all.
    #[error("the candidates determine no parameter (rank 0)")]
    NothingIdentifiable,
    /// The Jacobian could not be evaluated at a candidate.
    #[error(transparent)]
    Ident(#[from] IdentError),
}

/// The `n` of `candidates` that are D-optimal for identifying `machine`'s parameters
/// with `options` (free, fixed and tied parameters; priors count as information every
/// plan has).
///
/// # Errors
/// [`DesignError`]: a count out of range, too few rows, or the candidates' kinematics.
pub fn choose<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    candidates: &[Observation<N, M>],
    n: usize,
    options: &IdentOptions,
) -> Result<Design, DesignError> {
    if n == 0 || n > candidates.len() {
        return Err(DesignError::Count {
            wanted: n,
            available: candidates.len(),
        });
    }
    for (i, c) in candidates.iter().enumerate() {
        c.validate(i)?;
    }
    let report = assess(machine, candidates, options)?;
    let scaled = weighted_jacobian(machine, candidates, options)?;
    let columns: Vec<usize> = report
        .base_set
        .iter()
        .filter_map(|name| scaled.names.iter().position(|n| n == name))
        .collect();
    if columns.is_empty() {
        return Err(DesignError::NothingIdentifiable);
    }
    let (blocks, prior) = split_rows(&scaled.matrix, candidates, &columns);
    let mut sizes: Vec<usize> = blocks.iter().map(DMatrix::nrows).collect();
    sizes.sort_unstable_by(|a, b| b.cmp(a));
    let rows = sizes.iter().take(n).sum::<usize>() + prior.nrows();
    if rows < columns.len() {
        return Err(DesignError::TooFew {
            wanted: n,
            rows,
            parameters: columns.len(),
        });
    }
    let (chosen, log_det) = d_optimal(&blocks, &prior, n);
    Ok(Design {
        chosen,
        log_det,
        parameters: report.base_set,
    })
}

/// Each candidate's rows of `j` (and the prior rows after them), restricted to `columns`.
fn split_rows<const N: usize, const M: usize>(
    j: &DMatrix<f64>,
    candidates: &[Observation<N, M>],
    columns: &[usize],
) -> (Vec<DMatrix<f64>>, DMatrix<f64>) {
    let take = |start: usize, count: usize| {
        DMatrix::from_fn(count, columns.len(), |r, c| j[(start + r, columns[c])])
    };
    let mut start = 0;
    let blocks = candidates
        .iter()
        .map(|c| {
            let block = take(start, c.rows());
            start += c.rows();
            block
        })
        .collect();
    (blocks, take(start, j.nrows() - start))
}

/// ln det of a symmetric matrix by Cholesky, −∞ when it is not positive definite.
fn log_det(m: &DMatrix<f64>) -> f64 {
    m.clone().cholesky().map_or(f64::NEG_INFINITY, |c| {
        2.0 * c.l().diagonal().iter().map(|d| d.ln()).sum::<f64>()
    })
}

/// ln det(I + B·A⁻¹·Bᵀ): what adding the rows B to an information matrix A (given as
/// A⁻¹) adds to its ln det.
fn gain(inverse: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    let mut s = b * inverse * b.transpose();
    for i in 0..s.nrows() {
        s[(i, i)] += 1.0;
    }
    log_det(&s)
}

/// A⁻¹ of a positive definite matrix, `None` when Cholesky fails (the callers keep a
/// ridge on A, so only rounding can make it fail).
fn inverse(a: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    a.clone().cholesky().map(|c| c.inverse())
}

/// The unchosen candidate of largest gain against `inverse` (the lowest index on ties).
fn best_addition(blocks: &[DMatrix<f64>], chosen: &[bool], inverse: &DMatrix<f64>) -> Option<(usize, f64)> {
    (0..blocks.len())
        .filter(|k| !chosen[*k])
        .map(|k| (k, gain(inverse, &blocks[k])))
        .fold(None, |best, (k, g)| match best {
            Some((_, b)) if b >= g => best,
            _ => Some((k, g)),
        })
}

/// Greedy selection then Fedorov exchange over `blocks` (one r×p block per candidate)
/// with the fixed information `prior`ᵀ·`prior`: the chosen indices (ascending) and ln det
/// of their information matrix. A ridge of 1e-9 of the average information per
/// parameter lets the first, rank-deficient steps of the greedy phase compare.
#[must_use]
pub fn d_optimal(blocks: &[DMatrix<f64>], prior: &DMatrix<f64>, n: usize) -> (Vec<usize>, f64) {
    let p = prior.ncols();
    let info = |b: &DMatrix<f64>| b.transpose() * b;
    let total_trace: f64 = blocks.iter().map(|b| b.norm_squared()).sum();
    let ridge = 1e-9 * (total_trace / (p.max(1) * blocks.len().max(1)) as f64).max(f64::MIN_POSITIVE);
    let mut a = info(prior) + DMatrix::identity(p, p) * ridge;
    let mut chosen = vec![false; blocks.len()];
    let mut order = Vec::with_capacity(n);
    while order.len() < n {
        let Some((k, _)) = inverse(&a).and_then(|inv| best_addition(blocks, &chosen, &inv)) else {
            break;
        };
        chosen[k] = true;
        order.push(k);
        a += info(&blocks[k]);
    }
    exchange(blocks, &mut chosen, &mut order, &mut a);
    order.sort_unstable();
    let mut exact = info(prior);
    for &k in &order {
        exact += info(&blocks[k]);
    }
    (order, log_det(&exact))
}

/// Fedorov exchange: for each chosen slot, the unchosen candidate that adds the most to
/// the information without it replaces it when that raises ln det; until no swap does
/// (at most 100 sweeps, a safety net).
fn exchange(blocks: &[DMatrix<f64>], chosen: &mut [bool], order: &mut [usize], a: &mut DMatrix<f64>) {
    for _ in 0..100 {
        let mut improved = false;
        for slot in 0..order.len() {
            let current = &blocks[order[slot]];
            let without = &*a - current.transpose() * current;
            let Some(inv) = inverse(&without) else { continue };
            let keep = gain(&inv, current);
            match best_addition(blocks, chosen, &inv) {
                Some((k, g)) if g > keep + 1e-10 * keep.abs().max(1.0) => {
                    chosen[order[slot]] = false;
                    chosen[k] = true;
                    order[slot] = k;
                    *a = without + blocks[k].transpose() * &blocks[k];
                    improved = true;
                }
                _ => {}
            }
        }
        if !improved {
            return;
        }
    }
}

/// ln det(JᵀJ) of `observations` (and the options' priors) over `parameters`, columns
/// scaled as in [`choose`]: how a given plan compares with a chosen one.
///
/// # Errors
/// [`DesignError::Ident`] when the Jacobian cannot be evaluated; a parameter that is not
/// an unknown of `options` is skipped.
pub fn log_det_of<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    observations: &[Observation<N, M>],
    options: &IdentOptions,
    parameters: &[String],
) -> Result<f64, DesignError> {
    let scaled = weighted_jacobian(machine, observations, options)?;
    let columns: Vec<usize> = parameters
        .iter()
        .filter_map(|name| scaled.names.iter().position(|n| n == name))
        .collect();
    let j = DMatrix::from_fn(scaled.matrix.nrows(), columns.len(), |r, c| {
        scaled.matrix[(r, columns[c])]
    });
    Ok(log_det(&(j.transpose() * j)))
}
