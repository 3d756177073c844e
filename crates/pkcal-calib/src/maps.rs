//! Compensation maps from measurements: the forward error field
//! e = p_measured − FK_model(q_commanded), fitted over the workspace so that it is valid
//! between measured poses, not only at them.
//!
//! - [`Method::Bicubic`]: measurements on a grid of model poses; a tensor-product cubic
//!   spline with not-a-knot ends (exact for cubics, O(h⁴) everywhere).
//! - [`Method::Scattered`]: any layout; a thin-plate spline.
//!
//! Noisy measurements are smoothed: on a grid by a discrete smoothing spline (the
//! Whittaker–Henderson smoother, a second-difference penalty along each axis), scattered by
//! a regularised thin-plate spline; the parameter λ is chosen by generalised
//! cross-validation under [`Smoothing::Auto`]. Both splines are written here because no
//! well-kept crate offers smoothing tensor splines or regularised thin-plate splines with
//! GCV on nalgebra.

use pkcal_core::compensation::{PoseJacobian, thin_plate_kernel};
use pkcal_core::nalgebra::{DMatrix, DVector, Matrix2};
use pkcal_core::{BicubicField, Command, ErrorField, KinematicsError, Mechanism, Pose, ThinPlateField};

/// One measured pose: the command run and the mean of its readings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The command, mm.
    pub command: Command<2>,
    /// The measured position (mean of the readings), mm.
    pub measured: Pose<2>,
}

/// How a map is fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Tensor-product bicubic spline on a grid of measured poses.
    Bicubic,
    /// Thin-plate spline on any layout.
    Scattered,
}

impl Method {
    /// `"bicubic"` or `"scattered"`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Method::Bicubic => "bicubic",
            Method::Scattered => "scattered",
        }
    }
}

/// The smoothing of a fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Smoothing {
    /// λ chosen by generalised cross-validation.
    Auto,
    /// No smoothing: the map interpolates the measurements.
    Off,
    /// A given λ ≥ 0.
    Value(f64),
    /// Given λ along x and along y (a grid); the thin-plate spline takes the first.
    Axes([f64; 2]),
}

/// A place the measurements leave uncovered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gap {
    /// Centre of the gap (model pose), mm.
    pub at: Pose<2>,
    /// Distance from there to the nearest measured pose, mm.
    pub radius: f64,
    /// The typical distance between neighbouring measured poses, mm.
    pub typical: f64,
}

/// How well a map fits its measurements.
#[derive(Debug, Clone, PartialEq)]
pub struct FitReport {
    /// The method.
    pub method: Method,
    /// The smoothing parameters used, along x and along y (0: interpolation; the
    /// thin-plate spline has one, given twice).
    pub lambda: [f64; 2],
    /// Number of measured poses.
    pub samples: usize,
    /// RMS of the Euclidean difference between the map and the measurements, µm.
    pub residual_rms_um: f64,
    /// RMS of the error at measured poses left out of a refit, µm: an estimate of the
    /// map's error between measured poses (pessimistic, since the refit has fewer poses).
    pub leave_out_rms_um: f64,
    /// How the leave-out estimate was made.
    pub leave_out: String,
    /// The measurement noise per axis estimated from the residuals, σ̂² = RSS/(2(n − tr S)),
    /// µm; `None` for an interpolating fit (no degrees of freedom left).
    pub noise_um: Option<f64>,
    /// Places the measurements leave uncovered.
    pub gaps: Vec<Gap>,
}

/// Why a map cannot be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MapError {
    /// Too few measured poses.
    #[error("{method} needs at least {needed} measured poses, got {got}")]
    TooFew {
        /// The method.
        method: &'static str,
        /// How many it needs.
        needed: usize,
        /// How many there are.
        got: usize,
    },
    /// Measurements that are not a full grid (for `bicubic`).
    #[error("the measured poses are not a full grid ({detail}); use --method scattered for any layout")]
    NotAGrid {
        /// What is missing or extra.
        detail: String,
    },
    /// Two measured poses at the same model pose.
    #[error("measured poses {first} and {second} have the same command")]
    Duplicate {
        /// Index of the first, from 0.
        first: usize,
        /// Index of the second.
        second: usize,
    },
    /// The model cannot be evaluated at a measured command.
    #[error("measured pose {index}: {source}")]
    Kinematics {
        /// Index of the measurement, from 0.
        index: usize,
        /// The failure.
        source: KinematicsError,
    },
    /// A smoothing parameter that is negative or not finite.
    #[error("smoothing {0} must be a finite number ≥ 0")]
    BadSmoothing(f64),
    /// A layout of measured poses that spans no area (on a line, at one point) or holds a
    /// non-finite pose.
    #[error("{detail}")]
    Degenerate {
        /// What is degenerate, with the numbers.
        detail: String,
    },
    /// A linear system that cannot be solved (points on a line, for the thin-plate spline).
    #[error("the fit is singular: {0}")]
    Singular(&'static str),
}

/// A fitted map: one of the two field kinds.
#[derive(Debug, Clone, PartialEq)]
pub enum FittedField {
    /// A bicubic field.
    Bicubic(BicubicField),
    /// A thin-plate field.
    ThinPlate(ThinPlateField),
}

impl FitReport {
    /// The expected error of the map between measured poses, µm: the leave-out RMS with
    /// the measurement noise it contains (2σ̂² for the Euclidean error) taken out.
    #[must_use]
    pub fn expected_accuracy_um(&self) -> f64 {
        let noise_sq = self.noise_um.map_or(0.0, |s| 2.0 * s * s);
        (self.leave_out_rms_um.powi(2) - noise_sq).max(0.0).sqrt()
    }
}

/// σ̂ per axis from the residual sum of squares (both components, mm²) and the trace of the
/// smoother, µm.
fn noise_estimate(rss_mm2: f64, n: usize, trace: f64) -> Option<f64> {
    let dof = n as f64 - trace;
    (dof > 0.5 && trace < n as f64 - 0.5).then(|| (rss_mm2 / (2.0 * dof)).sqrt() * 1e3)
}

impl ErrorField<2> for FittedField {
    fn error(&self, u: &Pose<2>) -> Pose<2> {
        match self {
            FittedField::Bicubic(f) => f.error(u),
            FittedField::ThinPlate(f) => f.error(u),
        }
    }
    fn error_and_jacobian(&self, u: &Pose<2>) -> (Pose<2>, PoseJacobian<2>) {
        match self {
            FittedField::Bicubic(f) => f.error_and_jacobian(u),
            FittedField::ThinPlate(f) => f.error_and_jacobian(u),
        }
    }
    fn contains(&self, u: &Pose<2>) -> bool {
        match self {
            FittedField::Bicubic(f) => f.contains(u),
            FittedField::ThinPlate(f) => f.contains(u),
        }
    }
    fn clamp(&self, u: &Pose<2>) -> Pose<2> {
        match self {
            FittedField::Bicubic(f) => f.clamp(u),
            FittedField::ThinPlate(f) => f.clamp(u),
        }
    }
    fn clamp_and_jacobian(&self, u: &Pose<2>) -> (Pose<2>, PoseJacobian<2>) {
        match self {
            FittedField::Bicubic(f) => f.clamp_and_jacobian(u),
            FittedField::ThinPlate(f) => f.clamp_and_jacobian(u),
        }
    }
}

/// Nominal poses ν = FK_ideal(q) of the samples' commands (the map's coordinates) and
/// their forward errors against the model, e = p_measured − FK_model(q).
fn model_errors<Mech: Mechanism<2, 2>>(
    model: &Mech,
    samples: &[Sample],
) -> Result<Vec<(Pose<2>, Pose<2>)>, MapError> {
    samples
        .iter()
        .enumerate()
        .map(|(index, s)| {
            let fail = |source| MapError::Kinematics { index, source };
            let nu = model.ideal_forward(&s.command).map_err(fail)?;
            let p = model.forward(&s.command).map_err(fail)?;
            Ok((nu, s.measured - p))
        })
        .collect()
}

/// Fits a compensation map to measurements.
///
/// `model` is the controller's model (the nominal machine, or an identified one).
///
/// # Errors
/// [`MapError`] naming what is wrong with the measurements.
pub fn fit_map<Mech: Mechanism<2, 2>>(
    model: &Mech,
    samples: &[Sample],
    method: Method,
    smoothing: Smoothing,
) -> Result<(FittedField, FitReport), MapError> {
    fit(model, samples, method, smoothing, true)
}

/// Rebuilds a map from its stored measurements and smoothing parameters, without the
/// diagnostics of a calibration (leave-out refits, noise estimate, gaps): what loading a
/// map file needs. The report holds the method, λ and the residual RMS only.
///
/// # Errors
/// As [`fit_map`].
pub fn rebuild_map<Mech: Mechanism<2, 2>>(
    model: &Mech,
    samples: &[Sample],
    method: Method,
    lambda: [f64; 2],
) -> Result<(FittedField, FitReport), MapError> {
    fit(model, samples, method, Smoothing::Axes(lambda), false)
}

fn fit<Mech: Mechanism<2, 2>>(
    model: &Mech,
    samples: &[Sample],
    method: Method,
    smoothing: Smoothing,
    diagnostics: bool,
) -> Result<(FittedField, FitReport), MapError> {
    let given = match smoothing {
        Smoothing::Value(v) => vec![v],
        Smoothing::Axes(v) => v.to_vec(),
        Smoothing::Auto | Smoothing::Off => vec![],
    };
    if let Some(v) = given.into_iter().find(|v| !(v.is_finite() && *v >= 0.0)) {
        return Err(MapError::BadSmoothing(v));
    }
    let data = model_errors(model, samples)?;
    match method {
        Method::Bicubic => fit_bicubic(&data, smoothing, diagnostics),
        Method::Scattered => fit_scattered(&data, smoothing, diagnostics),
    }
}

fn rms_um(diffs: impl Iterator<Item = Pose<2>>) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for d in diffs {
        sum += d.norm_squared();
        n += 1;
    }
    if n == 0 {
        0.0
    } else {
        (sum / n as f64).sqrt() * 1e3
    }
}

// ---------------------------------------------------------------- bicubic (grid) ----

/// Sorted distinct values, merging those closer than `tol`.
fn distinct(mut v: Vec<f64>, tol: f64) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    let mut out: Vec<f64> = Vec::new();
    for x in v {
        if out.last().is_none_or(|last| x - last > tol) {
            out.push(x);
        }
    }
    out
}

/// The n×n operator that maps values at `nodes` to the slopes of their not-a-knot cubic
/// spline interpolant (for n = 2 or 3: of the interpolating line or parabola).
///
/// # Errors
/// [`MapError::Singular`] when the spline's system cannot be solved (nodes not distinct
/// and finite), instead of slopes that would silently be wrong.
pub fn spline_slope_operator(nodes: &[f64]) -> Result<DMatrix<f64>, MapError> {
    let n = nodes.len();
    let h: Vec<f64> = nodes.windows(2).map(|w| w[1] - w[0]).collect();
    if n < 4 {
        // The interpolating polynomial of degree n − 1: slopes by Lagrange differentiation.
        let mut op = DMatrix::zeros(n, n);
        for i in 0..n {
            for k in 0..n {
                // d/dx L_k(x_i).
                let mut s = 0.0;
                if i == k {
                    for m in (0..n).filter(|m| *m != k) {
                        s += 1.0 / (nodes[k] - nodes[m]);
                    }
                } else {
                    let mut p = 1.0 / (nodes[k] - nodes[i]);
                    for m in (0..n).filter(|m| *m != k && *m != i) {
                        p *= (nodes[i] - nodes[m]) / (nodes[k] - nodes[m]);
                    }
                    s = p;
                }
                op[(i, k)] = s;
            }
        }
        return finite_operator(op);
    }
    // Second derivatives M from values y: A M = C y.
    let mut a = DMatrix::zeros(n, n);
    let mut c = DMatrix::zeros(n, n);
    a[(0, 0)] = h[1];
    a[(0, 1)] = -(h[0] + h[1]);
    a[(0, 2)] = h[0];
    a[(n - 1, n - 3)] = h[n - 2];
    a[(n - 1, n - 2)] = -(h[n - 3] + h[n - 2]);
    a[(n - 1, n - 1)] = h[n - 3];
    for i in 1..n - 1 {
        a[(i, i - 1)] = h[i - 1];
        a[(i, i)] = 2.0 * (h[i - 1] + h[i]);
        a[(i, i + 1)] = h[i];
        c[(i, i + 1)] = 6.0 / h[i];
        c[(i, i)] = -6.0 / h[i] - 6.0 / h[i - 1];
        c[(i, i - 1)] = 6.0 / h[i - 1];
    }
    let m = a
        .lu()
        .solve(&c)
        .filter(|m| m.iter().all(|v| v.is_finite()))
        .ok_or(MapError::Singular(
            "the grid's spline slopes cannot be solved (grid lines not distinct and finite)",
        ))?;
    // Slopes: s_i = (y_{i+1} − y_i)/h_i − h_i (2 M_i + M_{i+1})/6, and at the last node
    // s = (y_n − y_{n−1})/h + h (M_{n−1} + 2 M_n)/6.
    let mut op = DMatrix::zeros(n, n);
    for i in 0..n {
        let (lo, hi) = if i < n - 1 { (i, i + 1) } else { (n - 2, n - 1) };
        let hh = h[lo];
        op[(i, hi)] += 1.0 / hh;
        op[(i, lo)] -= 1.0 / hh;
        let row = if i < n - 1 {
            (m.row(i) * 2.0 + m.row(i + 1)) * (-hh / 6.0)
        } else {
            (m.row(n - 2) + m.row(n - 1) * 2.0) * (hh / 6.0)
        };
        for k in 0..n {
            op[(i, k)] += row[k];
        }
    }
    finite_operator(op)
}

/// `op` when every entry is finite; the slope solve's error otherwise.
fn finite_operator(op: DMatrix<f64>) -> Result<DMatrix<f64>, MapError> {
    if op.iter().all(|v| v.is_finite()) {
        Ok(op)
    } else {
        Err(MapError::Singular(
            "the grid's spline slopes cannot be solved (grid lines not distinct and finite)",
        ))
    }
}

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

/// λ minimising a GCV score over a log-spaced range.
fn choose_lambda(score: impl Fn(f64) -> f64, lo_exp: f64, hi_exp: f64) -> f64 {
    let mut best = (f64::INFINITY, 0.0);
    let steps = ((hi_exp - lo_exp) * 10.0).round() as i32;
    for k in 0..=steps {
        let lambda = 10f64.powf(lo_exp + f64::from(k) / 10.0);
        let s = score(lambda);
        if s < best.0 {
            best = (s, lambda);
        }
    }
    best.1
}

fn fit_bicubic(
    data: &[(Pose<2>, Pose<2>)],
    smoothing: Smoothing,
    diagnostics: bool,
) -> Result<(FittedField, FitReport), MapError> {
    if data.len() < 16 {
        return Err(MapError::TooFew {
            method: "bicubic",
            needed: 16,
            got: data.len(),
        });
    }
    let tol = 1e-6;
    let xs = distinct(data.iter().map(|(u, _)| u.x).collect(), tol);
    let ys = distinct(data.iter().map(|(u, _)| u.y).collect(), tol);
    let (nx, ny) = (xs.len(), ys.len());
    if nx < 4 || ny < 4 {
        return Err(MapError::NotAGrid {
            detail: format!("{nx} × {ny} distinct positions; at least 4 × 4 are needed"),
        });
    }
    let mut z = [
        DMatrix::from_element(ny, nx, f64::NAN),
        DMatrix::from_element(ny, nx, f64::NAN),
    ];
    let mut owner = vec![usize::MAX; nx * ny];
    for (index, (u, e)) in data.iter().enumerate() {
        let i = xs.partition_point(|x| *x < u.x - tol);
        let j = ys.partition_point(|y| *y < u.y - tol);
        if owner[j * nx + i] != usize::MAX {
            return Err(MapError::Duplicate {
                first: owner[j * nx + i],
                second: index,
            });
        }
        owner[j * nx + i] = index;
        z[0][(j, i)] = e.x;
        z[1][(j, i)] = e.y;
    }
    if let Some(k) = owner.iter().position(|o| *o == usize::MAX) {
        return Err(MapError::NotAGrid {
            detail: format!(
                "{} of the {nx} × {ny} nodes are not measured, the first at x = {}, y = {}",
                owner.iter().filter(|o| **o == usize::MAX).count(),
                xs[k % nx],
                ys[k / nx]
            ),
        });
    }
    let fitter = GridFitter::new(&xs, &ys)?;
    let lambda = match smoothing {
        Smoothing::Off => GridLambda { x: 0.0, y: 0.0 },
        Smoothing::Value(v) => GridLambda { x: v, y: v },
        Smoothing::Axes([x, y]) => GridLambda { x, y },
        Smoothing::Auto => fitter.choose(&z),
    };
    let (smoothed, trace) = fitter.smooth(&z, lambda);
    let rss = (&smoothed[0] - &z[0]).norm_squared() + (&smoothed[1] - &z[1]).norm_squared();
    let field = fitter.field(&smoothed);
    let residual_rms_um = rms_um(data.iter().map(|(u, e)| field.error(u) - e));
    if !diagnostics {
        let report = FitReport {
            method: Method::Bicubic,
            lambda: [lambda.x, lambda.y],
            samples: data.len(),
            residual_rms_um,
            leave_out_rms_um: f64::NAN,
            leave_out: String::new(),
            noise_um: None,
            gaps: Vec::new(),
        };
        return Ok((FittedField::Bicubic(field), report));
    }

    // Leave-out: refit on every other grid column (x) and row (y), keeping the edges, and
    // compare with the measurements left out.
    let keep = |n: usize| -> Vec<usize> { (0..n).filter(|i| i % 2 == 0 || *i == n - 1).collect() };
    let (kx, ky) = (keep(nx), keep(ny));
    let (leave_out_rms_um, leave_out) = if kx.len() >= 4 && ky.len() >= 4 {
        let sub = |m: &DMatrix<f64>| DMatrix::from_fn(ky.len(), kx.len(), |j, i| m[(ky[j], kx[i])]);
        let zs = [sub(&z[0]), sub(&z[1])];
        let sub = GridFitter::new(
            &kx.iter().map(|i| xs[*i]).collect::<Vec<_>>(),
            &ky.iter().map(|j| ys[*j]).collect::<Vec<_>>(),
        )?;
        let sub_field = sub.field(&sub.smooth(&zs, lambda).0);
        let left_out = data.iter().enumerate().filter(|(k, _)| {
            let o = owner.iter().position(|o| o == k).unwrap_or(0);
            !(kx.contains(&(o % nx)) && ky.contains(&(o / nx)))
        });
        (
            rms_um(left_out.map(|(_, (u, e))| sub_field.error(u) - e)),
            format!(
                "refit on every other grid line ({} × {} of {nx} × {ny}), error at the poses left out",
                kx.len(),
                ky.len()
            ),
        )
    } else {
        (f64::NAN, "grid too small to leave lines out".to_owned())
    };
    let report = FitReport {
        method: Method::Bicubic,
        lambda: [lambda.x, lambda.y],
        samples: data.len(),
        residual_rms_um,
        leave_out_rms_um,
        leave_out,
        noise_um: noise_estimate(rss, data.len(), trace),
        gaps: uneven_spacing(&xs, &ys),
    };
    Ok((FittedField::Bicubic(field), report))
}

/// A grid whose spacing varies by more than 2× leaves a gap at its widest cell.
fn uneven_spacing(xs: &[f64], ys: &[f64]) -> Vec<Gap> {
    let widest = |v: &[f64]| {
        let steps: Vec<f64> = v.windows(2).map(|w| w[1] - w[0]).collect();
        let (k, max) = steps
            .iter()
            .enumerate()
            .fold((0, 0.0), |acc, (k, s)| if *s > acc.1 { (k, *s) } else { acc });
        let mut sorted = steps.clone();
        sorted.sort_by(f64::total_cmp);
        (k, max, sorted[sorted.len() / 2])
    };
    let (kx, mx, tx) = widest(xs);
    let (ky, my, ty) = widest(ys);
    let mut gaps = Vec::new();
    if mx > 2.0 * tx {
        gaps.push(Gap {
            at: Pose::<2>::new(0.5 * (xs[kx] + xs[kx + 1]), 0.5 * (ys[0] + ys[ys.len() - 1])),
            radius: 0.5 * mx,
            typical: tx,
        });
    }
    if my > 2.0 * ty {
        gaps.push(Gap {
            at: Pose::<2>::new(0.5 * (xs[0] + xs[xs.len() - 1]), 0.5 * (ys[ky] + ys[ky + 1])),
            radius: 0.5 * my,
            typical: ty,
        });
    }
    gaps
}

// ------------------------------------------------------------ thin plate (scattered) --

/// Scaling of model poses for the thin-plate spline: centre and a length of ~the data's
/// half extent, so the system stays well conditioned.
fn scaling(points: &[Pose<2>]) -> (Pose<2>, f64) {
    let n = points.len() as f64;
    let centre = points.iter().fold(Pose::<2>::zeros(), |a, p| a + p) / n;
    let extent = points.iter().map(|p| (p - centre).norm()).fold(0.0, f64::max);
    (centre, extent.max(1.0))
}

struct TpsSystem {
    k: DMatrix<f64>,
    p: DMatrix<f64>,
}

fn tps_system(xi: &[Pose<2>]) -> TpsSystem {
    let n = xi.len();
    let k = DMatrix::from_fn(n, n, |i, j| thin_plate_kernel((xi[i] - xi[j]).norm_squared()));
    let p = DMatrix::from_fn(n, 3, |i, c| match c {
        0 => 1.0,
        1 => xi[i].x,
        _ => xi[i].y,
    });
    TpsSystem { k, p }
}

/// Solves [K + nλI, P; Pᵀ, 0] [w; a] = [z; 0] for both components.
fn tps_solve(
    sys: &TpsSystem,
    z: &DMatrix<f64>,
    lambda: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), MapError> {
    let n = sys.k.nrows();
    let mut a = DMatrix::zeros(n + 3, n + 3);
    a.view_mut((0, 0), (n, n))
        .copy_from(&(&sys.k + DMatrix::identity(n, n) * (n as f64 * lambda)));
    a.view_mut((0, n), (n, 3)).copy_from(&sys.p);
    a.view_mut((n, 0), (3, n)).copy_from(&sys.p.transpose());
    let mut rhs = DMatrix::zeros(n + 3, z.ncols());
    rhs.view_mut((0, 0), (n, z.ncols())).copy_from(z);
    let sol = a
        .lu()
        .solve(&rhs)
        .ok_or(MapError::Singular("the measured poses lie on a line"))?;
    if sol.iter().any(|v| !v.is_finite()) {
        return Err(MapError::Singular("the measured poses lie on a line"));
    }
    Ok((sol.rows(0, n).into_owned(), sol.rows(n, 3).into_owned()))
}

/// GCV scores of λ for the thin-plate spline, by the eigen-decomposition of Q₂ᵀKQ₂ (Q₂ an
/// orthonormal basis of the complement of P's columns): with c = VᵀQ₂ᵀz,
/// RSS(λ) = Σ (nλ c_k/(Λ_k + nλ))², tr(I − A) = Σ nλ/(Λ_k + nλ).
fn tps_gcv(sys: &TpsSystem, z: &DMatrix<f64>) -> impl Fn(f64) -> f64 {
    let n = sys.k.nrows();
    let mut aug = DMatrix::zeros(n, n + 3);
    aug.view_mut((0, 0), (n, 3)).copy_from(&sys.p);
    aug.view_mut((0, 3), (n, n)).copy_from(&DMatrix::identity(n, n));
    let q = aug.qr().q();
    let q2 = q.columns(3, n - 3).into_owned();
    let b = q2.transpose() * &sys.k * &q2;
    let eig = b.symmetric_eigen();
    let c = eig.eigenvectors.transpose() * q2.transpose() * z;
    let lambdas: DVector<f64> = eig.eigenvalues;
    move |lambda: f64| {
        let nl = n as f64 * lambda;
        let (mut rss, mut tr) = (0.0, 0.0);
        for k in 0..lambdas.len() {
            let f = nl / (lambdas[k] + nl);
            tr += f;
            rss += f * f * (c[(k, 0)].powi(2) + c[(k, 1)].powi(2));
        }
        (rss / (2.0 * n as f64)) / (tr / n as f64).powi(2)
    }
}

fn tps_field(
    centre: Pose<2>,
    scale: f64,
    xi: &[Pose<2>],
    w: &DMatrix<f64>,
    a: &DMatrix<f64>,
    hull: Vec<Pose<2>>,
) -> Result<ThinPlateField, MapError> {
    let weights = (0..xi.len()).map(|i| [w[(i, 0)], w[(i, 1)]]).collect();
    let affine = [
        [a[(0, 0)], a[(1, 0)], a[(2, 0)]],
        [a[(0, 1)], a[(1, 1)], a[(2, 1)]],
    ];
    ThinPlateField::new(centre, scale, xi.to_vec(), weights, affine, hull)
        .ok_or(MapError::Singular("the measured poses span no area"))
}

/// Convex hull, counter-clockwise (Andrew's monotone chain; a dozen lines, not worth a
/// dependency).
pub fn convex_hull(points: &[Pose<2>]) -> Vec<Pose<2>> {
    let mut pts: Vec<Pose<2>> = points.to_vec();
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: &Pose<2>, a: &Pose<2>, b: &Pose<2>| (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
    let mut hull: Vec<Pose<2>> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Pose<2>>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for p in iter {
            while hull.len() >= start + 2 && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(*p);
        }
        hull.pop();
    }
    hull
}

fn fit_scattered(
    data: &[(Pose<2>, Pose<2>)],
    smoothing: Smoothing,
    diagnostics: bool,
) -> Result<(FittedField, FitReport), MapError> {
    if data.len() < 10 {
        return Err(MapError::TooFew {
            method: "scattered",
            needed: 10,
            got: data.len(),
        });
    }
    let us: Vec<Pose<2>> = data.iter().map(|(u, _)| *u).collect();
    for i in 0..us.len() {
        for j in i + 1..us.len() {
            if (us[i] - us[j]).norm() < 1e-9 {
                return Err(MapError::Duplicate { first: i, second: j });
            }
        }
    }
    check_spread(&us)?;
    let (centre, scale) = scaling(&us);
    let xi: Vec<Pose<2>> = us.iter().map(|u| (u - centre) / scale).collect();
    let z = DMatrix::from_fn(data.len(), 2, |i, c| data[i].1[c]);
    let sys = tps_system(&xi);
    let lambda = match smoothing {
        Smoothing::Off => 0.0,
        Smoothing::Value(v) | Smoothing::Axes([v, _]) => v,
        Smoothing::Auto => {
            let score = tps_gcv(&sys, &z);
            choose_lambda(score, -12.0, 0.0)
        }
    };
    let (w, a) = tps_solve(&sys, &z, lambda)?;
    // tr A = n − nλ tr W, with W the kernel weights for the identity as data (the residual
    // of a fit is nλ w).
    let n = data.len();
    let trace = if diagnostics && lambda > 0.0 {
        let (w_id, _) = tps_solve(&sys, &DMatrix::identity(n, n), lambda)?;
        n as f64 - n as f64 * lambda * w_id.trace()
    } else {
        n as f64
    };
    let rss = (&w * (n as f64 * lambda)).norm_squared();
    let hull = convex_hull(&us);
    let field = tps_field(centre, scale, &xi, &w, &a, hull.clone())?;
    let residual_rms_um = rms_um(data.iter().map(|(u, e)| field.error(u) - e));

    if !diagnostics {
        let report = FitReport {
            method: Method::Scattered,
            lambda: [lambda, lambda],
            samples: data.len(),
            residual_rms_um,
            leave_out_rms_um: f64::NAN,
            leave_out: String::new(),
            noise_um: None,
            gaps: Vec::new(),
        };
        return Ok((FittedField::ThinPlate(field), report));
    }
    // Leave-out: 5-fold cross-validation (every fifth pose out), refit with the same λ.
    let folds = 5;
    let mut diffs = Vec::with_capacity(data.len());
    for f in 0..folds {
        let train: Vec<usize> = (0..data.len()).filter(|i| i % folds != f).collect();
        let xi_t: Vec<Pose<2>> = train.iter().map(|i| xi[*i]).collect();
        let z_t = DMatrix::from_fn(train.len(), 2, |r, c| z[(train[r], c)]);
        let (w_t, a_t) = tps_solve(&tps_system(&xi_t), &z_t, lambda)?;
        let fold_field = tps_field(centre, scale, &xi_t, &w_t, &a_t, hull.clone())?;
        diffs.extend(
            (0..data.len())
                .filter(|i| i % folds == f)
                .map(|i| fold_field.error(&data[i].0) - data[i].1),
        );
    }
    let report = FitReport {
        method: Method::Scattered,
        lambda: [lambda, lambda],
        samples: data.len(),
        residual_rms_um,
        leave_out_rms_um: rms_um(diffs.into_iter()),
        leave_out: "5-fold cross-validation: refit without every fifth pose, error at the poses left out"
            .into(),
        noise_um: noise_estimate(rss, n, trace),
        gaps: scattered_gaps(&us, &field),
    };
    Ok((FittedField::ThinPlate(field), report))
}

/// Across the principal direction of the poses, a spread below this fraction of the
/// spread along it is a line: the thin-plate system is then singular or nearly so.
const MIN_RELATIVE_SPREAD: f64 = 1e-3;

/// Refuses model poses that are not finite or span no area: their RMS spread across their
/// principal direction must be at least [`MIN_RELATIVE_SPREAD`] of the spread along it.
fn check_spread(us: &[Pose<2>]) -> Result<(), MapError> {
    if let Some(k) = us.iter().position(|u| !u.iter().all(|v| v.is_finite())) {
        return Err(MapError::Degenerate {
            detail: format!(
                "measured pose {} (1-based) is not finite: {:?}",
                k + 1,
                us[k].as_slice()
            ),
        });
    }
    let n = us.len() as f64;
    let c = us.iter().fold(Pose::<2>::zeros(), |a, p| a + p) / n;
    let second = us
        .iter()
        .fold(Matrix2::zeros(), |a, p| a + (p - c) * (p - c).transpose())
        / n;
    let eig = second.symmetric_eigen();
    let (hi, lo) = if eig.eigenvalues[0] >= eig.eigenvalues[1] {
        (0, 1)
    } else {
        (1, 0)
    };
    let along = eig.eigenvalues[hi].max(0.0).sqrt();
    let across = eig.eigenvalues[lo].max(0.0).sqrt();
    if across >= MIN_RELATIVE_SPREAD * along && along > 0.0 {
        return Ok(());
    }
    let d = eig.eigenvectors.column(hi);
    Err(MapError::Degenerate {
        detail: format!(
            "the {} measured poses lie on a line through ({:.3}, {:.3}) mm in direction ({:.4}, {:.4}): their spread across it is {across:.3e} mm rms against {along:.3e} mm along it (at least {MIN_RELATIVE_SPREAD} of it is needed); a scattered map needs poses that span an area",
            us.len(),
            c.x,
            c.y,
            d[0],
            d[1]
        ),
    })
}

/// The largest empty circle inside the hull, sampled on a 40 × 40 lattice: a gap when its
/// radius exceeds twice the typical neighbour distance.
fn scattered_gaps(us: &[Pose<2>], field: &ThinPlateField) -> Vec<Gap> {
    let nearest = |p: &Pose<2>, skip: Option<usize>| {
        us.iter()
            .enumerate()
            .filter(|(k, _)| Some(*k) != skip)
            .map(|(_, u)| (u - p).norm())
            .fold(f64::INFINITY, f64::min)
    };
    let mut nn: Vec<f64> = us.iter().enumerate().map(|(k, u)| nearest(u, Some(k))).collect();
    nn.sort_by(f64::total_cmp);
    let typical = nn[nn.len() / 2];
    let hull = field.hull();
    let (x0, x1) = hull.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.x), a.1.max(p.x))
    });
    let (y0, y1) = hull.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.y), a.1.max(p.y))
    });
    let mut worst: Option<Gap> = None;
    for i in 0..40 {
        for j in 0..40 {
            let p = Pose::<2>::new(
                x0 + (x1 - x0) * (f64::from(i) + 0.5) / 40.0,
                y0 + (y1 - y0) * (f64::from(j) + 0.5) / 40.0,
            );
            if !field.contains(&p) {
                continue;
            }
            let r = nearest(&p, None);
            if r > 2.0 * typical && worst.is_none_or(|g| r > g.radius) {
                worst = Some(Gap {
                    at: p,
                    radius: r,
                    typical,
                });
            }
        }
    }
    worst.into_iter().collect()
}

#[cfg(test)]
mod tests;

pub use crate::outliers::{Outlier, find_outliers};
