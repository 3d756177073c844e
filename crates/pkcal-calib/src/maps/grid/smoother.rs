//! The grid smoother and its GCV search: the Whittaker–Henderson smoother along each axis
//! in the eigenbasis of its difference penalty, so that the GCV score of any (λx, λy)
//! costs O(n) ([`GridFitter`], [`GridLambda`]).

use super::spline_slope_operator;
use crate::maps::MapError;
use pkcal_core::BicubicField;
use pkcal_core::nalgebra::{DMatrix, DVector};

/// Order of the difference penalty of the grid smoother: third differences leave
/// quadratics unpenalised, so strong smoothing keeps the field's curvature (its bias is
/// then the cubic and higher part only).
const PENALTY_ORDER: usize = 3;

/// Smoothing parameters of a grid: one per axis, since a machine's error field often
/// varies much faster along one axis than along the other.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridLambda {
    /// λ along x.
    pub x: f64,
    /// λ along y.
    pub y: f64,
}

/// The candidates of the GCV search: 0 and 10^(−6 … 8) in quarter decades.
fn lambda_candidates() -> Vec<f64> {
    std::iter::once(0.0)
        .chain((0..=56).map(|k| 10f64.powf(-6.0 + 0.25 * f64::from(k))))
        .collect()
}

/// Eigen-decomposition DᵀD = U diag(μ) Uᵀ of the difference penalty on n nodes.
fn penalty_eigen(n: usize) -> (DMatrix<f64>, DVector<f64>) {
    let order = PENALTY_ORDER;
    if n <= order {
        return (DMatrix::identity(n, n), DVector::zeros(n));
    }
    // Rows of D: the binomial differences (1, −3, 3, −1) for order 3.
    let mut coeffs = vec![1.0];
    for _ in 0..order {
        let mut next = vec![0.0; coeffs.len() + 1];
        for (k, c) in coeffs.iter().enumerate() {
            next[k] += c;
            next[k + 1] -= c;
        }
        coeffs = next;
    }
    let mut d = DMatrix::zeros(n - order, n);
    for i in 0..n - order {
        for (k, c) in coeffs.iter().enumerate() {
            d[(i, i + k)] = *c;
        }
    }
    let eig = (d.transpose() * d).symmetric_eigen();
    (eig.eigenvectors, eig.eigenvalues.map(|m| m.max(0.0)))
}

/// What a grid fit needs that does not depend on the data, computed once per grid and
/// reused (a Monte Carlo fits thousands of machines on the same grid).
///
/// The smoother along each axis is the Whittaker–Henderson smoother
/// S(λ) = (I + λ DᵀD)⁻¹ = U diag(1/(1 + λμ)) Uᵀ, a discrete smoothing spline; the tensor
/// smoother is S_y ⊗ S_x. In the eigenbases the GCV score of any (λx, λy) costs O(n):
/// with Ẑ = U_yᵀ Z U_x, RSS = Σ (1 − a_i b_j)² Ẑ_ij² and tr S = Σa · Σb, where
/// a = 1/(1 + λy μ_y) and b = 1/(1 + λx μ_x).
#[derive(Debug, Clone)]
pub struct GridFitter {
    xs: Vec<f64>,
    ys: Vec<f64>,
    ux: DMatrix<f64>,
    mux: DVector<f64>,
    uy: DMatrix<f64>,
    muy: DVector<f64>,
    slope_x: DMatrix<f64>,
    slope_y: DMatrix<f64>,
}

impl GridFitter {
    /// The fitter of a grid with nodes `xs` (columns) and `ys` (rows), each increasing.
    ///
    /// # Errors
    /// [`MapError::NotAGrid`] unless each axis has at least 2 finite, strictly increasing
    /// nodes; [`MapError::Singular`] when the spline slopes cannot be solved.
    pub fn new(xs: &[f64], ys: &[f64]) -> Result<Self, MapError> {
        for (axis, v) in [("x", xs), ("y", ys)] {
            let increasing =
                v.len() >= 2 && v.iter().all(|x| x.is_finite()) && v.windows(2).all(|w| w[0] < w[1]);
            if !increasing {
                return Err(MapError::NotAGrid {
                    detail: format!(
                        "the {axis} grid lines {v:?} are not at least 2 finite, increasing positions"
                    ),
                });
            }
        }
        let (ux, mux) = penalty_eigen(xs.len());
        let (uy, muy) = penalty_eigen(ys.len());
        Ok(Self {
            xs: xs.to_vec(),
            ys: ys.to_vec(),
            ux,
            mux,
            uy,
            muy,
            slope_x: spline_slope_operator(xs)?,
            slope_y: spline_slope_operator(ys)?,
        })
    }

    fn weights(mu: &DVector<f64>, lambda: f64) -> DVector<f64> {
        mu.map(|m| 1.0 / (1.0 + lambda * m))
    }

    /// λ per axis minimising the GCV score (RSS/2n)/(1 − tr S/n)² over the candidates,
    /// for grid values `z` (rows: y, columns: x; the error's x and y components).
    #[must_use]
    pub fn choose(&self, z: &[DMatrix<f64>; 2]) -> GridLambda {
        let n = z[0].len() as f64;
        // Ŵ = Ẑx² + Ẑy²: both components share λ.
        let hat = |m: &DMatrix<f64>| self.uy.transpose() * m * &self.ux;
        let (hx, hy) = (hat(&z[0]), hat(&z[1]));
        let w = hx.component_mul(&hx) + hy.component_mul(&hy);
        let total: f64 = w.sum();
        let candidates = lambda_candidates();
        let a: Vec<DVector<f64>> = candidates.iter().map(|l| Self::weights(&self.muy, *l)).collect();
        let mut best = (f64::INFINITY, GridLambda { x: 0.0, y: 0.0 });
        for (bx, lx) in candidates.iter().enumerate() {
            let b = Self::weights(&self.mux, *lx);
            let b2 = b.component_mul(&b);
            let (v1, v2) = (&w * &b, &w * &b2);
            let tb = b.sum();
            for (ay, ly) in candidates.iter().enumerate() {
                let ai = &a[ay];
                let trace = ai.sum() * tb;
                if trace >= n - 0.5 {
                    continue;
                }
                // Σ (1 − a_i b_j)² W_ij = ΣW − 2 Σ a_i (W b)_i + Σ a_i² (W b²)_i.
                let rss = total - 2.0 * ai.dot(&v1) + ai.component_mul(ai).dot(&v2);
                let score = (rss.max(0.0) / (2.0 * n)) / (1.0 - trace / n).powi(2);
                if score < best.0 {
                    best = (
                        score,
                        GridLambda {
                            x: candidates[bx],
                            y: *ly,
                        },
                    );
                }
            }
        }
        best.1
    }

    /// The smoothed grid values and the trace of the smoother.
    #[must_use]
    pub fn smooth(&self, z: &[DMatrix<f64>; 2], lambda: GridLambda) -> ([DMatrix<f64>; 2], f64) {
        if lambda.x == 0.0 && lambda.y == 0.0 {
            return (z.clone(), z[0].len() as f64);
        }
        let a = Self::weights(&self.muy, lambda.y);
        let b = Self::weights(&self.mux, lambda.x);
        let smooth = |m: &DMatrix<f64>| {
            let mut h = self.uy.transpose() * m * &self.ux;
            for j in 0..h.ncols() {
                for i in 0..h.nrows() {
                    h[(i, j)] *= a[i] * b[j];
                }
            }
            &self.uy * h * self.ux.transpose()
        };
        ([smooth(&z[0]), smooth(&z[1])], a.sum() * b.sum())
    }

    /// The bicubic field of (smoothed) grid values: node slopes from not-a-knot splines.
    #[must_use]
    pub fn field(&self, z: &[DMatrix<f64>; 2]) -> BicubicField {
        let d: Vec<[DMatrix<f64>; 3]> = z
            .iter()
            .map(|zc| {
                let fx = zc * self.slope_x.transpose();
                let fy = &self.slope_y * zc;
                let fxy = &self.slope_y * &fx;
                [fx, fy, fxy]
            })
            .collect();
        let (nx, ny) = (self.xs.len(), self.ys.len());
        let mut nodes = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let comp = |c: usize| [z[c][(j, i)], d[c][0][(j, i)], d[c][1][(j, i)], d[c][2][(j, i)]];
                nodes.push([comp(0), comp(1)]);
            }
        }
        BicubicField::new(self.xs.clone(), self.ys.clone(), nodes)
            .unwrap_or_else(|| unreachable!("nodes are increasing"))
    }
}
