//! Standard errors of identified parameters from the SVD of the column-scaled Jacobian:
//! cov = s² D⁻¹ V Σ⁻² Vᵀ D⁻¹ over the directions the data determine. A parameter with a
//! component along a direction they do not determine has no
//! standard error: it is "not determined", and that direction is named. A direction is
//! not determined when its singular value is below [`RANK_TOLERANCE`]·σ_max, or when the
//! objective along it is not the quadratic the standard error assumes: a step of
//! [`PROBE_STEPS`] standard errors each way must raise the residual sum of squares by
//! (PROBE_STEPS·s)² within a factor 2 (measured at σ = 5 µm: link combinations with
//! σ ≈ 1e-8 σ_max, where the estimate stops short of the optimum, covered the truth in
//! 80–87 % of seeds instead of 95 %). (Inverting JᵀJ
//! instead squares the condition number and, near singular, gives negative variances
//! that read as a standard error of 0.)

use pkcal_core::nalgebra::DMatrix;

use super::RANK_TOLERANCE;

/// How far, in standard errors, each direction is probed for linearity.
pub const PROBE_STEPS: f64 = 2.0;

/// The smallest residual scale s the probe uses, mm (1 nm).
pub const PROBE_FLOOR: f64 = 1e-6;

/// A parameter is determined when its unit vector has less than this share (in norm) along
/// the undetermined directions (1e-4: the numerical null vectors of an exactly invisible
/// combination carry components of ~1e-6 on parameters that are not in it).
const DETERMINED: f64 = 1e-4;

/// The uncertainty of a least-squares estimate.
pub(super) struct Uncertainty {
    /// Standard error per parameter; `None` when not determined.
    pub std_errors: Vec<Option<f64>>,
    /// Correlations among the determined parameters (0 off the diagonal for the others).
    pub correlation: DMatrix<f64>,
    /// The directions the data do not determine, per parameter in its own units, largest
    /// coefficient ±1.
    pub undetermined: Vec<Vec<(String, f64)>>,
}

impl Uncertainty {
    /// The uncertainty of the parameters `chosen` among `names` (the combinations kept
    /// whole).
    pub fn select(self, names: &[String], chosen: &[String]) -> Uncertainty {
        let at: Vec<usize> = chosen
            .iter()
            .filter_map(|c| names.iter().position(|n| n == c))
            .collect();
        Uncertainty {
            std_errors: at.iter().map(|&k| self.std_errors[k]).collect(),
            correlation: DMatrix::from_fn(at.len(), at.len(), |a, b| self.correlation[(at[a], at[b])]),
            undetermined: self.undetermined,
        }
    }
}

/// Covariance s²(JᵀJ)⁺ of the parameters of `j` (columns `names`), over the determined
/// directions only.
/// `rise(d)`: the increase of the residual sum of squares for the parameter step `d` (in
/// the parameters' units), `None` where the model fails.
pub(super) fn uncertainty(
    j: &DMatrix<f64>,
    s2: f64,
    names: &[String],
    rise: impl Fn(&[f64]) -> Option<f64>,
) -> Uncertainty {
    let p = j.ncols();
    let norms: Vec<f64> = (0..p).map(|k| j.column(k).norm()).collect();
    let unit = |c: usize| if norms[c] > 0.0 { norms[c] } else { 1.0 };
    let scaled = DMatrix::from_fn(j.nrows(), p, |r, c| j[(r, c)] / unit(c));
    let svd = scaled.svd(false, true);
    let Some(v_t) = svd.v_t else {
        return nothing_determined(names);
    };
    let sv = &svd.singular_values;
    let smax = sv.max();
    // Probed with s of 1 nm at least: below that, rounding dominates the residual sum.
    let s_probe = s2.sqrt().max(PROBE_FLOOR);
    let quadratic = |k: usize| {
        let delta = PROBE_STEPS * s_probe / sv[k];
        let expected = (PROBE_STEPS * s_probe).powi(2);
        [1.0, -1.0].iter().all(|sign| {
            let d: Vec<f64> = (0..p).map(|c| sign * delta * v_t[(k, c)] / unit(c)).collect();
            rise(&d).is_some_and(|r| r > 0.5 * expected && r < 2.0 * expected)
        })
    };
    let kept: Vec<usize> = (0..sv.len())
        .filter(|&k| sv[k] > RANK_TOLERANCE * smax && quadratic(k))
        .collect();
    let null: Vec<usize> = (0..sv.len()).filter(|k| !kept.contains(k)).collect();
    let along_null = |c: usize| null.iter().map(|&k| v_t[(k, c)].powi(2)).sum::<f64>().sqrt();
    let determined: Vec<bool> = (0..p)
        .map(|c| norms[c] > 0.0 && along_null(c) < DETERMINED)
        .collect();
    let cov = DMatrix::from_fn(p, p, |a, b| {
        kept.iter()
            .map(|&k| v_t[(k, a)] * v_t[(k, b)] / (sv[k] * sv[k]))
            .sum::<f64>()
            * s2
            / (unit(a) * unit(b))
    });
    let std_errors: Vec<Option<f64>> = (0..p)
        .map(|c| determined[c].then(|| cov[(c, c)].max(0.0).sqrt()))
        .collect();
    let correlation = DMatrix::from_fn(p, p, |a, b| match (std_errors[a], std_errors[b]) {
        _ if a == b => 1.0,
        (Some(sa), Some(sb)) if sa * sb > 0.0 => cov[(a, b)] / (sa * sb),
        _ => 0.0,
    });
    let mut undetermined: Vec<Vec<(String, f64)>> = null
        .iter()
        .map(|&k| direction(&v_t, k, null.len(), &norms, names))
        .collect();
    for c in (0..p).filter(|c| norms[*c] == 0.0) {
        undetermined.push(vec![(names[c].clone(), 1.0)]);
    }
    Uncertainty {
        std_errors,
        correlation,
        undetermined,
    }
}

/// Direction `k` (of `nulls`) of `v_t` (scaled space) in the parameters' units, largest
/// coefficient ±1. It names every parameter with a component of at least
/// [`DETERMINED`]/√nulls in it, so that each parameter not determined (a share of at least
/// [`DETERMINED`] over all `nulls` directions) is named in one at least.
fn direction(
    v_t: &DMatrix<f64>,
    k: usize,
    nulls: usize,
    norms: &[f64],
    names: &[String],
) -> Vec<(String, f64)> {
    let named = DETERMINED / (nulls.max(1) as f64).sqrt();
    let d: Vec<f64> = (0..norms.len())
        .map(|c| {
            if norms[c] > 0.0 {
                v_t[(k, c)] / norms[c]
            } else {
                0.0
            }
        })
        .collect();
    let peak = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    // Named: every parameter that this direction leaves undetermined.
    d.iter()
        .enumerate()
        .filter(|(c, _)| peak > 0.0 && v_t[(k, *c)].abs() >= named)
        .map(|(c, v)| (names[c].clone(), v / peak))
        .collect()
}

fn nothing_determined(names: &[String]) -> Uncertainty {
    Uncertainty {
        std_errors: vec![None; names.len()],
        correlation: DMatrix::identity(names.len(), names.len()),
        undetermined: vec![names.iter().map(|n| (n.clone(), 1.0)).collect()],
    }
}

/// The residual variance per coordinate that scales (JᵀJ)⁻¹ into the covariance, from the
/// Euclidean residuals of the `n` poses and `p` parameters.
///
/// Least squares: RSS/(2n − p). Huber's loss with threshold `k` (mm): Huber's asymptotic
/// formula [Σ|ψ(r)|²/(2n − p)] / (m/n)², ψ(r) = r clipped to length k, m the poses within k.
pub(super) fn residual_variance(norms: &[f64], p: usize, huber: Option<f64>) -> f64 {
    let dof = (2.0 * norms.len() as f64 - p as f64).max(1.0);
    match huber {
        None => norms.iter().map(|r| r * r).sum::<f64>() / dof,
        Some(k) => {
            let psi2: f64 = norms.iter().map(|r| r.min(k).powi(2)).sum();
            let inside = norms.iter().filter(|r| **r <= k).count().max(1) as f64;
            psi2 / dof / (inside / norms.len() as f64).powi(2)
        }
    }
}
