//! The tensor-product spline on a full rectilinear grid, in 1 to 3 dimensions.
//!
//! Along axis d the smoother is the Whittaker–Henderson smoother
//! S_d(λ) = (I + λ DᵀD)⁻¹ = U_d diag(1/(1 + λμ)) U_dᵀ with D the third differences (they
//! leave quadratics on a uniform grid unsmoothed); the grid smoother is their tensor
//! product. The smoothed node values are then interpolated by the not-a-knot cubic spline
//! along each axis, whose B-spline coefficients are C = ⊗ B_d⁻¹ G with B_d the
//! collocation matrix at the nodes. In the eigenbases, with Ŵ = Σ_c (⊗ U_dᵀ Z_c)², the
//! GCV score of any (λ₀, …) costs one contraction per axis:
//! RSS = Σ (1 − Π_d a_d)² Ŵ, tr S = Π_d Σ a_d with a_d = 1/(1 + λ_d μ_d).

use pkcal_core::Pose;
use pkcal_core::field::TensorSpline;
use pkcal_core::nalgebra::{DMatrix, DVector};

use super::{ErrorSample, FitError, Smoothing, check_inputs, residual_rms};

/// Order of the difference penalty: third differences leave quadratics unpenalised.
const PENALTY_ORDER: usize = 3;

/// Grid coordinates closer than this are the same node, mm.
const NODE_TOLERANCE: f64 = 1e-6;

/// The candidates of the GCV search: 0 and 10^(−6 … 8) in quarter decades.
pub fn lambda_candidates() -> Vec<f64> {
    std::iter::once(0.0)
        .chain((0..=56).map(|k| 10f64.powf(-6.0 + 0.25 * f64::from(k))))
        .collect()
}

/// The not-a-knot knot vector of nodes x₀ < … < x_{n−1} (n ≥ 4):
/// (x₀ ×4, x₂, …, x_{n−3}, x_{n−1} ×4).
#[must_use]
pub fn not_a_knot_knots(nodes: &[f64]) -> Vec<f64> {
    let n = nodes.len();
    let mut knots = vec![nodes[0]; 4];
    knots.extend_from_slice(&nodes[2..n - 2]);
    knots.extend([nodes[n - 1]; 4]);
    knots
}

/// The difference matrix of order [`PENALTY_ORDER`] on n nodes.
fn difference_matrix(n: usize) -> DMatrix<f64> {
    let mut coeffs = vec![1.0];
    for _ in 0..PENALTY_ORDER {
        let mut next = vec![0.0; coeffs.len() + 1];
        for (k, c) in coeffs.iter().enumerate() {
            next[k] += c;
            next[k + 1] -= c;
        }
        coeffs = next;
    }
    DMatrix::from_fn(n - PENALTY_ORDER, n, |i, j| {
        if j >= i && j - i < coeffs.len() {
            coeffs[j - i]
        } else {
            0.0
        }
    })
}

/// Eigen-decomposition DᵀD = U diag(μ) Uᵀ of the penalty on n > 3 nodes. Its null space
/// (the polynomials of degree < 3) has dimension 3 exactly: those eigenvalues, computed as
/// rounding noise of ~1e-15, are set to 0, so that even a large λ leaves quadratics alone.
fn penalty_eigen(n: usize) -> (DMatrix<f64>, DVector<f64>) {
    let d = difference_matrix(n);
    let eig = (d.transpose() * d).symmetric_eigen();
    let mut mu = eig.eigenvalues.map(|m| m.max(0.0));
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|a, b| mu[*a].total_cmp(&mu[*b]));
    for k in &order[..PENALTY_ORDER] {
        mu[*k] = 0.0;
    }
    (eig.eigenvectors, mu)
}

/// The inverse of the collocation matrix B[i][j] = N_j(x_i) of the not-a-knot basis.
fn collocation_inverse(nodes: &[f64]) -> Result<DMatrix<f64>, FitError> {
    let knots = not_a_knot_knots(nodes);
    let n = nodes.len();
    let mut b = DMatrix::zeros(n, n);
    for j in 0..n {
        let mut unit = vec![0.0; n];
        unit[j] = 1.0;
        let basis = TensorSpline::<1>::new(vec![knots.clone()], vec![unit])?;
        for (i, x) in nodes.iter().enumerate() {
            b[(i, j)] = basis.error(&Pose::<1>::new(*x))[0];
        }
    }
    b.try_inverse()
        .ok_or_else(|| FitError::Singular("the collocation matrix of a grid axis".into()))
}

/// Applies `matrix` along `axis` of the tensor `data` of `shape` (axis 0 fastest).
#[must_use]
pub fn apply_along(data: &[f64], shape: &[usize], axis: usize, matrix: &DMatrix<f64>) -> Vec<f64> {
    let stride: usize = shape[..axis].iter().product();
    let n = shape[axis];
    let mut out = vec![0.0; data.len()];
    for outer in 0..data.len() / (stride * n) {
        for inner in 0..stride {
            let base = outer * stride * n + inner;
            for i in 0..n {
                out[base + i * stride] = (0..n).map(|k| matrix[(i, k)] * data[base + k * stride]).sum();
            }
        }
    }
    out
}

/// Contracts the fastest axis of `data` (length `n`) with `weights`.
fn contract_fastest(data: &[f64], weights: &DVector<f64>) -> Vec<f64> {
    let n = weights.len();
    data.chunks_exact(n)
        .map(|c| c.iter().zip(weights.iter()).map(|(x, w)| x * w).sum())
        .collect()
}

/// What a fit on one grid needs that does not depend on the data, computed once.
#[derive(Debug, Clone)]
pub struct TensorFitter<const M: usize> {
    nodes: [Vec<f64>; M],
    eigenvectors: [DMatrix<f64>; M],
    eigenvalues: [DVector<f64>; M],
    collocation_inverse: [DMatrix<f64>; M],
}

/// A fitted grid spline and how it was fitted.
#[derive(Debug, Clone, PartialEq)]
pub struct GridFit<const M: usize> {
    /// The field.
    pub spline: TensorSpline<M>,
    /// λ along each axis.
    pub lambda: [f64; M],
    /// Trace of the smoother (effective number of parameters; the node count when
    /// interpolating).
    pub trace: f64,
    /// RMS of |field − sample| at the samples, mm.
    pub residual_rms: f64,
}

impl<const M: usize> TensorFitter<M> {
    /// The fitter of the grid with the given nodes per axis (each strictly increasing,
    /// at least 4).
    ///
    /// # Errors
    /// [`FitError::NotAGrid`] for an axis with fewer than 4 nodes or nodes not strictly
    /// increasing and finite; [`FitError::Field`] when M is not 1, 2 or 3.
    pub fn new(nodes: [Vec<f64>; M]) -> Result<Self, FitError> {
        for (d, v) in nodes.iter().enumerate() {
            if v.len() < 4 || !v.iter().all(|x| x.is_finite()) || !v.windows(2).all(|w| w[0] < w[1]) {
                return Err(FitError::NotAGrid(format!(
                    "axis {d} (from 0) has {} nodes; at least 4 strictly increasing finite ones are needed",
                    v.len()
                )));
            }
        }
        let eig: Vec<_> = nodes.iter().map(|v| penalty_eigen(v.len())).collect();
        let collocation = nodes
            .iter()
            .map(|v| collocation_inverse(v))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            eigenvectors: std::array::from_fn(|d| eig[d].0.clone()),
            eigenvalues: std::array::from_fn(|d| eig[d].1.clone()),
            collocation_inverse: std::array::from_fn(|d| collocation[d].clone()),
            nodes,
        })
    }

    /// The grid's shape (nodes per axis).
    #[must_use]
    pub fn shape(&self) -> [usize; M] {
        std::array::from_fn(|d| self.nodes[d].len())
    }

    fn weights(&self, axis: usize, lambda: f64) -> DVector<f64> {
        self.eigenvalues[axis].map(|m| 1.0 / (1.0 + lambda * m))
    }

    /// λ per axis minimising the GCV score (RSS/(M N))/(1 − tr S/N)² over
    /// [`lambda_candidates`] on every axis (an exhaustive search, one contraction per axis
    /// and candidate), for the grid values `z` (one tensor per error component, axis 0
    /// fastest). Combinations with tr S ≥ N − ½ (no degrees of freedom left) are skipped.
    #[must_use]
    pub fn choose(&self, z: &[Vec<f64>; M]) -> [f64; M] {
        let shape = self.shape();
        let mut w = vec![0.0; z[0].len()];
        for zc in z {
            let mut hat = zc.clone();
            for d in 0..M {
                hat = apply_along(&hat, &shape, d, &self.eigenvectors[d].transpose());
            }
            w.iter_mut().zip(&hat).for_each(|(w, h)| *w += h * h);
        }
        let mut search = Search {
            fitter: self,
            candidates: lambda_candidates(),
            total: w.iter().sum(),
            count: w.len() as f64,
            chosen: [0.0; M],
            best: (f64::INFINITY, [0.0; M]),
        };
        search.level(0, &w, &w, 1.0);
        search.best.1
    }

    /// The grid values smoothed with λ per axis, and the trace of the smoother.
    #[must_use]
    pub fn smooth(&self, z: &[Vec<f64>; M], lambda: [f64; M]) -> ([Vec<f64>; M], f64) {
        let shape = self.shape();
        let mut trace = 1.0;
        let operators: Vec<DMatrix<f64>> = (0..M)
            .map(|d| {
                let a = self.weights(d, lambda[d]);
                trace *= a.sum();
                let u = &self.eigenvectors[d];
                u * DMatrix::from_diagonal(&a) * u.transpose()
            })
            .collect();
        let smoothed = std::array::from_fn(|c| {
            if lambda.iter().all(|l| *l == 0.0) {
                return z[c].clone();
            }
            (0..M).fold(z[c].clone(), |t, d| apply_along(&t, &shape, d, &operators[d]))
        });
        (smoothed, trace)
    }

    /// The not-a-knot spline that interpolates the grid values `g` at the nodes.
    ///
    /// # Errors
    /// [`FitError::Field`] if the parts do not make a spline (wrong lengths of `g`).
    pub fn interpolate(&self, g: &[Vec<f64>; M]) -> Result<TensorSpline<M>, FitError> {
        let shape = self.shape();
        let coefficients = g
            .iter()
            .map(|gc| {
                (0..M).fold(gc.clone(), |t, d| {
                    apply_along(&t, &shape, d, &self.collocation_inverse[d])
                })
            })
            .collect();
        let knots = self.nodes.iter().map(|v| not_a_knot_knots(v)).collect();
        Ok(TensorSpline::new(knots, coefficients)?)
    }
}

/// The exhaustive GCV search, one axis per level.
struct Search<'a, const M: usize> {
    fitter: &'a TensorFitter<M>,
    candidates: Vec<f64>,
    total: f64,
    count: f64,
    chosen: [f64; M],
    best: (f64, [f64; M]),
}

impl<const M: usize> Search<'_, M> {
    /// `linear` = Σ over the contracted axes of Π a · Ŵ, `squared` the same with a², for
    /// the axes from `axis` on; `trace` the product of the contracted traces.
    fn level(&mut self, axis: usize, linear: &[f64], squared: &[f64], trace: f64) {
        if axis == M {
            let tr = trace;
            if tr >= self.count - 0.5 {
                return;
            }
            let rss = (self.total - 2.0 * linear[0] + squared[0]).max(0.0);
            let score = (rss / (M as f64 * self.count)) / (1.0 - tr / self.count).powi(2);
            if score < self.best.0 {
                self.best = (score, self.chosen);
            }
            return;
        }
        for k in 0..self.candidates.len() {
            let lambda = self.candidates[k];
            let a = self.fitter.weights(axis, lambda);
            let a2 = a.component_mul(&a);
            let next_linear = contract_fastest(linear, &a);
            let next_squared = contract_fastest(squared, &a2);
            self.chosen[axis] = lambda;
            self.level(axis + 1, &next_linear, &next_squared, trace * a.sum());
        }
    }
}

/// Sorted distinct values, merging those closer than [`NODE_TOLERANCE`].
fn distinct(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    let mut out: Vec<f64> = Vec::new();
    for x in v {
        if out.last().is_none_or(|last| x - last > NODE_TOLERANCE) {
            out.push(x);
        }
    }
    out
}

/// One list per axis (nodes) or per error component (grid values).
type PerAxis<const M: usize> = [Vec<f64>; M];

/// The grid nodes of the samples and the values per component at the nodes.
fn grid_values<const M: usize>(samples: &[ErrorSample<M>]) -> Result<(PerAxis<M>, PerAxis<M>), FitError> {
    let nodes: [Vec<f64>; M] =
        std::array::from_fn(|d| distinct(samples.iter().map(|s| s.nominal[d]).collect()));
    let shape: Vec<usize> = nodes.iter().map(Vec::len).collect();
    let count: usize = shape.iter().product();
    if count != samples.len() {
        return Err(FitError::NotAGrid(format!(
            "{} samples for {} nodes ({} distinct values per axis)",
            samples.len(),
            count,
            shape.iter().map(usize::to_string).collect::<Vec<_>>().join(" × ")
        )));
    }
    let mut owner = vec![usize::MAX; count];
    let mut values: [Vec<f64>; M] = std::array::from_fn(|_| vec![0.0; count]);
    for (index, s) in samples.iter().enumerate() {
        let mut flat = 0;
        for d in (0..M).rev() {
            flat = flat * shape[d] + nodes[d].partition_point(|x| *x < s.nominal[d] - NODE_TOLERANCE);
        }
        if owner[flat] != usize::MAX {
            return Err(FitError::Duplicate {
                first: owner[flat],
                second: index,
            });
        }
        owner[flat] = index;
        for (c, v) in values.iter_mut().enumerate() {
            v[flat] = s.error[c];
        }
    }
    Ok((nodes, values))
}

/// Fits a tensor-product cubic spline to samples on a full rectilinear grid (any order,
/// at least 4 nodes per axis).
///
/// # Errors
/// [`FitError`] naming what is wrong: not a grid, a duplicate, a value or λ out of range.
pub fn fit_tensor_spline<const M: usize>(
    samples: &[ErrorSample<M>],
    smoothing: Smoothing<M>,
) -> Result<GridFit<M>, FitError> {
    check_inputs(samples, smoothing)?;
    let (nodes, values) = grid_values(samples)?;
    let fitter = TensorFitter::new(nodes)?;
    let lambda = match smoothing {
        Smoothing::Off => [0.0; M],
        Smoothing::Given(l) => l,
        Smoothing::Auto => fitter.choose(&values),
    };
    let (smoothed, trace) = fitter.smooth(&values, lambda);
    let spline = fitter.interpolate(&smoothed)?;
    let residual_rms = residual_rms(samples, |u| spline.error(u));
    Ok(GridFit {
        spline,
        lambda,
        trace,
        residual_rms,
    })
}
