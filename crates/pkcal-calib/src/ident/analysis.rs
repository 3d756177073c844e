//! What the data determine: rank, base set, unseen combinations, standard errors.

use nalgebra::{DMatrix, DVector};

/// A combination of parameters the data cannot see (a right singular vector of the
/// column-scaled weighted Jacobian with a negligible singular value).
#[derive(Debug, Clone, PartialEq)]
pub struct Combination {
    /// (name, coefficient) in units of each parameter's `typical` error, largest first; the
    /// vector has unit norm, coefficients below 0.05 are left out.
    pub terms: Vec<(String, f64)>,
    /// The whole unit vector, one entry per unknown (in `typical` units), sign chosen so
    /// that the largest entry is positive.
    pub direction: DVector<f64>,
    /// Its singular value (weighted residual change per unit step, dimensionless).
    pub singular_value: f64,
    /// The largest effector position change (µm) at the observations' commands that a
    /// unit step along it (one `typical` in norm) causes and the data do not see; `None`
    /// when the kind has no position coordinates.
    pub hidden_position_um: Option<f64>,
    /// The combination written out: `-0.71·angle_a +0.71·angle_b`.
    pub text: String,
}

/// The identifiability report of a set of observations.
#[derive(Debug, Clone, PartialEq)]
pub struct Identifiability {
    /// The unknowns analysed (free parameters or tied groups `a+b`).
    pub names: Vec<String>,
    /// Singular values of the column-scaled weighted Jacobian, largest first.
    pub singular_values: Vec<f64>,
    /// How many exceed the rank tolerance.
    pub rank: usize,
    /// The base set: the unknowns chosen by QR with column pivoting, in pivot order.
    pub base_set: Vec<String>,
    /// Whether each unknown (in `names` order) is in the base set.
    pub in_base: Vec<bool>,
    /// The combinations the data cannot see.
    pub unseen: Vec<Combination>,
    /// The combinations the data see, but worse than the prior knowledge of one `typical`
    /// error (singular value below 1: a standard error above one typical along it); a fit
    /// that frees them extrapolates on noise unless they are fixed or given a prior.
    pub weak: Vec<Combination>,
    /// Standard error of each unknown in its parameter unit, with the others outside the
    /// base set held at their prior value; `None` ("not determined") outside the base set.
    pub standard_errors: Vec<Option<f64>>,
    /// Correlation matrix of the base set (in `base_set` order).
    pub correlation: DMatrix<f64>,
    /// What to measure next, in plain words.
    pub advice: Vec<String>,
}

/// Below this singular value (of the column-scaled weighted Jacobian) a seen combination
/// is weak: the data determine it to worse than one typical error.
pub const WEAK: f64 = 1.0;

/// Analyses a column-scaled weighted Jacobian `jacobian` (rows: residuals/σ; column j: the
/// change of a step of one `typical[j]` in unknown j). `positions` holds, for each command,
/// three rows of the unweighted position change (mm) per column, for the hidden error.
#[must_use]
pub fn analyse(
    jacobian: &DMatrix<f64>,
    names: &[String],
    typical: &[f64],
    positions: Option<&DMatrix<f64>>,
    rank_tolerance: f64,
) -> Identifiability {
    analyse_with(jacobian, names, typical, positions, rank_tolerance, &[])
}

/// As [`analyse`], with the columns `forced` taken first into the base set (as long as
/// the rank allows): the base set a fit has already used, extended by the pivoting.
pub(super) fn analyse_with(
    jacobian: &DMatrix<f64>,
    names: &[String],
    typical: &[f64],
    positions: Option<&DMatrix<f64>>,
    rank_tolerance: f64,
    forced: &[usize],
) -> Identifiability {
    let k = jacobian.ncols();
    let padded = pad_rows(jacobian);
    let svd = padded.svd(false, true);
    let (order, singular_values) = sorted(&svd.singular_values);
    let s_max = singular_values.first().copied().unwrap_or(0.0);
    let rank = singular_values
        .iter()
        .filter(|s| **s > rank_tolerance * s_max)
        .count();
    let v_t = svd.v_t.unwrap_or_else(|| DMatrix::zeros(k, k));
    let make = |&i: &usize| combination(&v_t.row(i).transpose(), svd.singular_values[i], names, positions);
    let unseen = order[rank..].iter().map(make).collect();
    let weak = order[..rank]
        .iter()
        .filter(|&&i| svd.singular_values[i] < WEAK)
        .map(make)
        .collect();
    let base = pivoted_columns(jacobian, rank, forced);
    let (standard_errors, correlation) = covariance(jacobian, &base, typical);
    Identifiability {
        names: names.to_vec(),
        singular_values,
        rank,
        base_set: base.iter().map(|&j| names[j].clone()).collect(),
        in_base: (0..k).map(|j| base.contains(&j)).collect(),
        unseen,
        weak,
        standard_errors,
        correlation,
        advice: Vec::new(),
    }
}

fn pad_rows(j: &DMatrix<f64>) -> DMatrix<f64> {
    if j.nrows() >= j.ncols() {
        return j.clone();
    }
    let mut p = DMatrix::zeros(j.ncols(), j.ncols());
    p.rows_mut(0, j.nrows()).copy_from(j);
    p
}

fn sorted(s: &DVector<f64>) -> (Vec<usize>, Vec<f64>) {
    let mut order: Vec<usize> = (0..s.len()).collect();
    order.sort_by(|a, b| s[*b].total_cmp(&s[*a]));
    let values = order.iter().map(|&i| s[i]).collect();
    (order, values)
}

fn combination(
    v: &DVector<f64>,
    singular_value: f64,
    names: &[String],
    positions: Option<&DMatrix<f64>>,
) -> Combination {
    let (imax, _) = v.iamax_full();
    let sign = if v[imax] < 0.0 { -1.0 } else { 1.0 };
    let mut terms: Vec<(String, f64)> = v
        .iter()
        .zip(names)
        .filter(|(c, _)| c.abs() >= 0.05)
        .map(|(c, n)| (n.clone(), sign * c))
        .collect();
    terms.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
    let text = terms
        .iter()
        .map(|(n, c)| format!("{c:+.2}·{n}"))
        .collect::<Vec<_>>()
        .join(" ");
    let hidden_position_um = positions.map(|p| hidden_um(p, v));
    Combination {
        direction: v * sign,
        terms,
        singular_value,
        hidden_position_um,
        text,
    }
}

fn hidden_um(positions: &DMatrix<f64>, v: &DVector<f64>) -> f64 {
    let change = positions * v;
    let per = if positions.nrows() % 3 == 0 { 3 } else { 1 };
    change
        .as_slice()
        .chunks(per)
        .map(|c| c.iter().map(|x| x * x).sum::<f64>().sqrt())
        .fold(0.0, f64::max)
        * 1000.0
}

/// The first `rank` columns chosen by Gram–Schmidt with column pivoting (QR's pivots):
/// the `forced` columns first, then each time the column with the largest norm left after
/// projecting out those chosen.
fn pivoted_columns(j: &DMatrix<f64>, rank: usize, forced: &[usize]) -> Vec<usize> {
    let mut work = j.clone();
    let mut chosen = Vec::with_capacity(rank);
    for step in 0..rank {
        let best = forced.get(step).copied().or_else(|| {
            (0..work.ncols())
                .filter(|c| !chosen.contains(c))
                .max_by(|a, b| work.column(*a).norm().total_cmp(&work.column(*b).norm()))
        });
        let Some(best) = best else { break };
        let q = work.column(best).normalize();
        for c in 0..work.ncols() {
            let d = q.dot(&work.column(c));
            work.column_mut(c).axpy(-d, &q, 1.0);
        }
        chosen.push(best);
    }
    chosen
}

/// Standard errors (parameter units) and correlations of the base set, from the inverse of
/// Jᵦᵀ·Jᵦ (σ known: no rescaling by the residuals).
fn covariance(j: &DMatrix<f64>, base: &[usize], typical: &[f64]) -> (Vec<Option<f64>>, DMatrix<f64>) {
    let jb = j.select_columns(base);
    let information = jb.transpose() * &jb;
    let cov = match information.clone().cholesky() {
        Some(c) => c.inverse(),
        None => information.clone().pseudo_inverse(0.0).unwrap_or(information),
    };
    let mut se = vec![None; j.ncols()];
    for (a, &col) in base.iter().enumerate() {
        se[col] = Some(cov[(a, a)].max(0.0).sqrt() * typical[col]);
    }
    let n = base.len();
    let corr = DMatrix::from_fn(n, n, |a, b| cov[(a, b)] / (cov[(a, a)] * cov[(b, b)]).sqrt());
    (se, corr)
}
