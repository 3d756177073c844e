//! Identifiability: the singular values of the column-scaled Jacobian, the directions the
//! poses cannot see, and a base set.

use pkcal_core::nalgebra::DMatrix;

use super::FRAME_NAMES;

/// The identifiability of a set of parameters from a set of poses: the singular values of
/// the column-scaled Jacobian and what they imply.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysis {
    /// The parameters analysed, in column order.
    pub names: Vec<String>,
    /// Singular values of the Jacobian with unit-norm columns, largest first.
    pub singular_values: Vec<f64>,
    /// σ_max / σ_min (infinite when rank-deficient).
    pub condition_number: f64,
    /// Number of singular values above the rank tolerance.
    pub rank: usize,
    /// Each direction of parameter space that the poses cannot see, as coefficients per
    /// parameter (in the parameters' own units, largest coefficient ±1).
    pub unidentifiable: Vec<Vec<(String, f64)>>,
    /// Directions that are identifiable in exact arithmetic but so weakly (σ below
    /// [`WEAK_TOLERANCE`]·σ_max) that no real instrument separates them: same form as
    /// `unidentifiable`.
    pub weak: Vec<Vec<(String, f64)>>,
    /// A base (identifiable) set chosen by QR with column pivoting, in pivot order.
    pub base: Vec<String>,
    /// Observability index O1: the product of the singular values (scaled Jacobian).
    pub o1: f64,
    /// O2: σ_min/σ_max, the inverse condition number.
    pub o2: f64,
    /// O3: the smallest singular value.
    pub o3: f64,
}

/// Relative tolerance on singular values for the numerical rank.
pub const RANK_TOLERANCE: f64 = 1e-8;

/// Relative singular value below which a direction is called weakly identifiable: with
/// columns scaled to unit norm, σ/σ_max = 1e-4 amplifies the measurement noise by 10⁴ in
/// that direction.
pub const WEAK_TOLERANCE: f64 = 1e-4;

/// Analyses the identifiability of the Jacobian `j` (m × p) whose columns are `names`.
#[must_use]
pub fn analyze(j: &DMatrix<f64>, names: &[String]) -> Analysis {
    let p = j.ncols();
    let norms: Vec<f64> = (0..p).map(|k| j.column(k).norm()).collect();
    let scaled = DMatrix::from_fn(j.nrows(), p, |r, c| {
        if norms[c] > 0.0 { j[(r, c)] / norms[c] } else { 0.0 }
    });
    let svd = scaled.clone().svd(false, true);
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|a, b| svd.singular_values[*b].total_cmp(&svd.singular_values[*a]));
    let sv: Vec<f64> = order.iter().map(|k| svd.singular_values[*k]).collect();
    let smax = sv.first().copied().unwrap_or(0.0);
    let rank = sv.iter().filter(|s| **s > RANK_TOLERANCE * smax).count();
    let smin = sv.last().copied().unwrap_or(0.0);
    let direction = |k: usize, vt: &DMatrix<f64>| -> Vec<(String, f64)> {
        // The direction in scaled space, back to the parameters' units: d = D⁻¹ v.
        let d: Vec<f64> = (0..p)
            .map(|c| {
                if norms[c] > 0.0 {
                    vt[(k, c)] / norms[c]
                } else {
                    vt[(k, c)]
                }
            })
            .collect();
        let peak = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        d.iter()
            .enumerate()
            .filter(|(_, v)| v.abs() > 1e-6 * peak)
            .map(|(c, v)| (names[c].clone(), v / peak))
            .collect()
    };
    let mut unidentifiable = Vec::new();
    let mut weak = Vec::new();
    if let Some(vt) = &svd.v_t {
        for &k in order.iter().skip(rank) {
            unidentifiable.push(direction(k, vt));
        }
        for &k in order.iter().take(rank) {
            if svd.singular_values[k] < WEAK_TOLERANCE * smax {
                weak.push(direction(k, vt));
            }
        }
        // A parameter with no effect at all has a zero column: its own direction.
        for (c, n) in norms.iter().enumerate() {
            if *n == 0.0 && !unidentifiable.iter().any(|d| d.len() == 1 && d[0].0 == names[c]) {
                unidentifiable.push(vec![(names[c].clone(), 1.0)]);
            }
        }
    }
    // A·P = Q·R: applying P to the row of column indices gives the pivot order.
    let qr = scaled.col_piv_qr();
    let mut idx = DMatrix::from_fn(1, p, |_, c| c as f64);
    qr.p().permute_columns(&mut idx);
    let perm: Vec<usize> = idx.iter().map(|v| *v as usize).collect();
    let base = perm.iter().take(rank).map(|c| names[*c].clone()).collect();
    Analysis {
        names: names.to_vec(),
        condition_number: if rank < p || smin == 0.0 {
            f64::INFINITY
        } else {
            smax / smin
        },
        rank,
        unidentifiable,
        weak,
        base,
        o1: sv.iter().product(),
        o2: if smax > 0.0 { smin / smax } else { 0.0 },
        o3: smin,
        singular_values: sv,
    }
}

/// A base set: the frame's columns first when `frame_first`, then the columns in
/// `pivot_order`, each kept when it raises the numerical rank of the kept columns.
pub(super) fn greedy_base(
    j: &DMatrix<f64>,
    names: &[String],
    pivot_order: &[String],
    frame_first: bool,
) -> Vec<String> {
    let norms: Vec<f64> = (0..j.ncols()).map(|k| j.column(k).norm()).collect();
    let mut order: Vec<usize> = Vec::new();
    if frame_first {
        order.extend(
            names
                .iter()
                .enumerate()
                .filter(|(_, n)| FRAME_NAMES.contains(&n.as_str()))
                .map(|(k, _)| k),
        );
    }
    for name in pivot_order.iter().chain(names) {
        if let Some(k) = names.iter().position(|n| n == name)
            && !order.contains(&k)
        {
            order.push(k);
        }
    }
    // J = Q·R: the columns S of J have the singular values of the columns S of the small
    // R, so each rank test is a p×k SVD instead of an m×k one.
    let scaled = DMatrix::from_fn(j.nrows(), j.ncols(), |r, c| {
        if norms[c] > 0.0 { j[(r, c)] / norms[c] } else { 0.0 }
    });
    let r = scaled.qr().r();
    let mut kept: Vec<usize> = Vec::new();
    for k in order {
        if norms[k] == 0.0 {
            continue;
        }
        let mut trial = kept.clone();
        trial.push(k);
        let m = DMatrix::from_fn(r.nrows(), trial.len(), |row, c| r[(row, trial[c])]);
        let sv = m.singular_values();
        let smax = sv.max();
        if sv.iter().all(|s| *s > RANK_TOLERANCE * smax) {
            kept = trial;
        }
    }
    kept.into_iter().map(|k| names[k].clone()).collect()
}
