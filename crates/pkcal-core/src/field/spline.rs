//! The tensor-product cubic spline: B-spline coefficients on clamped knot vectors.
//!
//! Along each axis the knot vector is clamped (the end knots 4-fold) with simple interior
//! knots; a fit through grid nodes x₀ < … < x_{n−1} with not-a-knot ends uses the
//! knots (x₀ ×4, x₂, …, x_{n−3}, x_{n−1} ×4), which give n basis functions. Evaluation
//! needs no more than the knots and the coefficients, whichever fit produced them.

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::SMatrix;

use super::{FieldError, check_finite, check_grid_dimension, check_length};
use crate::Pose;

/// The knots of one axis and how a coordinate finds its knot span.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Axis {
    /// The full knot vector: 4 equal end knots, simple interior knots.
    pub(super) knots: Vec<f64>,
    /// For breakpoints on a uniform lattice: (first breakpoint, 1/lattice step, span of
    /// each lattice cell), so that the span is found by one multiplication.
    pub(super) lattice: Option<(f64, f64, Vec<usize>)>,
    /// Per span the 4 nonzero basis functions as cubics in x = u − (the span's left
    /// breakpoint): pieces[span][r] = [c₀, c₁, c₂, c₃], derived from the knots.
    pieces: Vec<[[f64; 4]; 4]>,
}

impl Axis {
    fn new(axis: usize, knots: Vec<f64>) -> Result<Self, FieldError> {
        validate_knots(axis, &knots)?;
        let lattice = uniform_lattice(&knots[3..knots.len() - 3]);
        let pieces = (0..knots.len() - 7)
            .map(|span| basis_polynomials(&knots, span + 3))
            .collect();
        Ok(Self {
            knots,
            lattice,
            pieces,
        })
    }

    /// Number of knot spans (polynomial pieces).
    fn spans(&self) -> usize {
        self.knots.len() - 7
    }

    /// Number of basis functions (coefficients) along the axis.
    fn functions(&self) -> usize {
        self.knots.len() - 4
    }

    /// The span of `v`: the one that holds it, the first or the last beyond the ends.
    #[inline]
    pub(super) fn span(&self, v: f64) -> usize {
        let last = self.spans() - 1;
        match &self.lattice {
            // The float-to-int cast saturates (NaN gives 0), so the index stays in range.
            Some((origin, inv_step, cells)) => {
                let cell = ((v - origin) * inv_step).floor().max(0.0) as usize;
                cells[cell.min(cells.len() - 1)]
            }
            None => {
                let breaks = &self.knots[3..self.knots.len() - 3];
                breaks.partition_point(|b| *b <= v).saturating_sub(1).min(last)
            }
        }
    }

    fn lower(&self) -> f64 {
        self.knots[0]
    }

    fn upper(&self) -> f64 {
        self.knots[self.knots.len() - 1]
    }
}

/// An error unless `knots` is a clamped cubic knot vector with simple interior knots.
fn validate_knots(axis: usize, knots: &[f64]) -> Result<(), FieldError> {
    let bad = |detail: String| FieldError::Knots { axis, detail };
    if knots.len() < 8 {
        return Err(bad(format!(
            "{} knots; a cubic piece needs at least 8",
            knots.len()
        )));
    }
    if let Some((i, v)) = super::first_non_finite(knots.iter().copied()) {
        return Err(bad(format!("knot {i} is {v}, not a finite number")));
    }
    let n = knots.len();
    if knots[..4].iter().any(|k| *k != knots[0]) || knots[n - 4..].iter().any(|k| *k != knots[n - 1]) {
        return Err(bad(
            "the first 4 and the last 4 knots must each be equal (clamped ends)".into(),
        ));
    }
    match knots[3..n - 3].windows(2).position(|w| !(w[0] < w[1])) {
        Some(i) => Err(bad(format!(
            "knots {} and {} ({} and {}) are not strictly increasing",
            i + 3,
            i + 4,
            knots[i + 3],
            knots[i + 4]
        ))),
        None => Ok(()),
    }
}

/// The lookup table of breakpoints that lie on a uniform lattice (its step the shortest
/// span, at most 4 lattice cells per span on average), or `None`.
fn uniform_lattice(breaks: &[f64]) -> Option<(f64, f64, Vec<usize>)> {
    let step = breaks
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    let origin = breaks[0];
    let steps: Vec<f64> = breaks.iter().map(|b| (b - origin) / step).collect();
    let on_lattice = steps
        .iter()
        .all(|s| (s - s.round()).abs() <= 1e-9 * (1.0 + s.abs()));
    let cells = steps[steps.len() - 1].round() as usize;
    if !on_lattice || cells > 4 * (breaks.len() - 1) {
        return None;
    }
    let mut table = Vec::with_capacity(cells);
    for (span, pair) in steps.windows(2).enumerate() {
        let width = (pair[1].round() - pair[0].round()) as usize;
        table.extend(core::iter::repeat_n(span, width));
    }
    Some((origin, 1.0 / step, table))
}

/// `poly` (coefficients of x⁰ … x³) times (a + b x), truncated to degree 3.
fn times_linear(poly: [f64; 4], a: f64, b: f64) -> [f64; 4] {
    let mut out = [0.0; 4];
    for p in 0..4 {
        out[p] = a * poly[p] + if p > 0 { b * poly[p - 1] } else { 0.0 };
    }
    out
}

/// The 4 cubic B-splines nonzero on the span starting at knot `mu` (basis functions
/// mu − 3 … mu) as cubics in x = u − t_mu: the Cox–de Boor recurrence run on
/// polynomials. Its denominators are lengths of knot intervals that hold the span: > 0.
fn basis_polynomials(t: &[f64], mu: usize) -> [[f64; 4]; 4] {
    let origin = t[mu];
    let mut n = [[1.0, 0.0, 0.0, 0.0], [0.0; 4], [0.0; 4], [0.0; 4]];
    for j in 1..=3 {
        let mut saved = [0.0; 4];
        for r in 0..j {
            let denominator = t[mu + r + 1] - t[mu + 1 + r - j];
            let temp = n[r].map(|c| c / denominator);
            // right = t[mu + r + 1] − u = (t[mu + r + 1] − origin) − x,
            // left = u − t[mu + 1 + r − j] = (origin − t[mu + 1 + r − j]) + x.
            let right = times_linear(temp, t[mu + r + 1] - origin, -1.0);
            n[r] = core::array::from_fn(|p| saved[p] + right[p]);
            saved = times_linear(temp, origin - t[mu + 1 + r - j], 1.0);
        }
        n[j] = saved;
    }
    n
}

/// Values and first derivatives at x (from the span's left breakpoint) of the span's
/// 4 basis cubics. Beyond the ends the edge spans' cubics continue.
#[inline]
fn cubic_basis(pieces: &[[f64; 4]; 4], x: f64) -> ([f64; 4], [f64; 4]) {
    let mut value = [0.0; 4];
    let mut slope = [0.0; 4];
    for (r, c) in pieces.iter().enumerate() {
        value[r] = ((c[3] * x + c[2]) * x + c[1]) * x + c[0];
        slope[r] = (3.0 * c[3] * x + 2.0 * c[2]) * x + c[1];
    }
    (value, slope)
}

/// A tensor-product cubic spline field in M = 1, 2 or 3 dimensions: per axis a clamped
/// knot vector, per basis function one coefficient per error component.
///
/// The region is the knots' box; [`TensorSpline::clamp`] clamps to it, and beyond it
/// [`TensorSpline::error`] extends the edge spans' polynomials.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(try_from = "TensorSplineData", into = "TensorSplineData")
)]
pub struct TensorSpline<const M: usize> {
    pub(super) axes: [Axis; M],
    /// Flat index stride of each axis (axis 0 fastest).
    strides: [usize; M],
    /// coefficients[index * M + component].
    coefficients: Vec<f64>,
}

/// The plain (serialised) form of a [`TensorSpline`].
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct TensorSplineData {
    /// Per pose axis its knot vector, mm: 4 equal end knots each side, simple interior
    /// knots.
    pub knots: Vec<Vec<f64>>,
    /// Per error component the B-spline coefficients, mm, axis 0 fastest: coefficient
    /// (i₀, i₁, …) at i₀ + n₀ (i₁ + n₁ (i₂ …)) with nₐ = `knots[a].len() − 4`.
    pub coefficients: Vec<Vec<f64>>,
}

impl<const M: usize> TensorSpline<M> {
    /// A spline from its knots (one vector per axis, mm) and its coefficients (one vector
    /// per error component, mm, laid out as in [`TensorSplineData::coefficients`]).
    ///
    /// # Errors
    /// [`FieldError`] when M is not 1, 2 or 3, a knot vector is not clamped cubic with
    /// increasing finite knots, or a length or a coefficient is wrong.
    pub fn new(knots: Vec<Vec<f64>>, coefficients: Vec<Vec<f64>>) -> Result<Self, FieldError> {
        check_grid_dimension::<M>()?;
        check_length("knots", M, knots.len())?;
        check_length("coefficients", M, coefficients.len())?;
        let mut parts = knots.into_iter().enumerate().map(|(a, k)| Axis::new(a, k));
        let axes: [Axis; M] = try_array(|_| parts.next().unwrap_or(Err(FieldError::Dimension(M))))?;
        let mut strides = [1usize; M];
        for a in 1..M {
            strides[a] = strides[a - 1] * axes[a - 1].functions();
        }
        let count = strides[M - 1] * axes[M - 1].functions();
        let mut flat = vec![0.0; count * M];
        for (c, values) in coefficients.iter().enumerate() {
            check_length("coefficients of a component", count, values.len())?;
            check_finite("coefficients", values.iter().copied())?;
            for (i, v) in values.iter().enumerate() {
                flat[i * M + c] = *v;
            }
        }
        Ok(Self {
            axes,
            strides,
            coefficients: flat,
        })
    }

    /// The knot vector of `axis` (from 0), mm; `None` beyond the last axis.
    #[must_use]
    pub fn knots(&self, axis: usize) -> Option<&[f64]> {
        self.axes.get(axis).map(|a| a.knots.as_slice())
    }

    /// The plain form (knots and coefficients per component).
    #[must_use]
    pub fn to_data(&self) -> TensorSplineData {
        let count = self.coefficients.len() / M;
        TensorSplineData {
            knots: self.axes.iter().map(|a| a.knots.clone()).collect(),
            coefficients: (0..M)
                .map(|c| (0..count).map(|i| self.coefficients[i * M + c]).collect())
                .collect(),
        }
    }

    /// The error at model pose `u`, mm.
    #[inline]
    #[must_use]
    pub fn error(&self, u: &Pose<M>) -> Pose<M> {
        self.evaluate(u, false).0
    }

    /// ∂e/∂u at `u` (row: error component, column: pose coordinate), dimensionless.
    #[inline]
    #[must_use]
    pub fn jacobian(&self, u: &Pose<M>) -> SMatrix<f64, M, M> {
        self.evaluate(u, true).1
    }

    /// The error and ∂e/∂u at `u` in one pass.
    #[inline]
    #[must_use]
    pub fn error_and_jacobian(&self, u: &Pose<M>) -> (Pose<M>, SMatrix<f64, M, M>) {
        self.evaluate(u, true)
    }

    /// Whether `u` lies in the knots' box.
    #[must_use]
    pub fn contains(&self, u: &Pose<M>) -> bool {
        self.axes
            .iter()
            .zip(u.iter())
            .all(|(a, v)| *v >= a.lower() && *v <= a.upper())
    }

    /// The point of the knots' box nearest to `u`.
    #[must_use]
    pub fn clamp(&self, u: &Pose<M>) -> Pose<M> {
        Pose::<M>::from_fn(|d, _| u[d].clamp(self.axes[d].lower(), self.axes[d].upper()))
    }

    /// [`TensorSpline::clamp`] and its derivative (diagonal: 1 along the axes where `u` is
    /// strictly inside the knots' range, else 0).
    #[must_use]
    pub fn clamp_and_jacobian(&self, u: &Pose<M>) -> (Pose<M>, SMatrix<f64, M, M>) {
        super::region::box_clamp(u, |d| (self.axes[d].lower(), self.axes[d].upper()))
    }

    /// Per axis the first basis function that is nonzero at `u` and the values and
    /// slopes of the 4 nonzero ones.
    #[inline]
    fn bases(&self, u: &Pose<M>) -> Bases<M> {
        let mut bases = Bases {
            first: [0; M],
            value: [[0.0; 4]; M],
            slope: [[0.0; 4]; M],
        };
        for d in 0..M {
            let axis = &self.axes[d];
            let span = axis.span(u[d]);
            (bases.value[d], bases.slope[d]) = cubic_basis(&axis.pieces[span], u[d] - axis.knots[span + 3]);
            bases.first[d] = span;
        }
        bases
    }

    /// e(u) and, when asked, ∂e/∂u, by sum factorisation: along axis 0 the 4 nonzero
    /// coefficients are contiguous, contracted first; axes beyond M count as one basis
    /// function of value 1 and slope 0.
    #[inline]
    fn evaluate(&self, u: &Pose<M>, with_jacobian: bool) -> (Pose<M>, SMatrix<f64, M, M>) {
        let b = self.bases(u);
        let (value, slope) = (&b.value, &b.slope);
        let count = |d: usize| if d < M { 4 } else { 1 };
        let weight = |d: usize, i: usize| if d < M { value[d][i] } else { 1.0 };
        let weight_slope = |d: usize, i: usize| if d < M { slope[d][i] } else { 0.0 };
        let offset = |d: usize, i: usize| {
            if d < M {
                (b.first[d] + i) * self.strides[d]
            } else {
                0
            }
        };
        let mut e = Pose::<M>::zeros();
        let mut jac = SMatrix::<f64, M, M>::zeros();
        for k in 0..count(2) {
            for j in 0..count(1) {
                let start = (b.first[0] + offset(1, j) + offset(2, k)) * M;
                let row = &self.coefficients[start..start + 4 * M];
                let (mut along, mut along_slope) = (Pose::<M>::zeros(), Pose::<M>::zeros());
                for i in 0..4 {
                    for c in 0..M {
                        along[c] += value[0][i] * row[i * M + c];
                        along_slope[c] += slope[0][i] * row[i * M + c];
                    }
                }
                let (wj, wk) = (weight(1, j), weight(2, k));
                e += along * (wj * wk);
                if with_jacobian {
                    jac.set_column(0, &(jac.column(0) + along_slope * (wj * wk)));
                    if M > 1 {
                        jac.set_column(1, &(jac.column(1) + along * (weight_slope(1, j) * wk)));
                    }
                    if M > 2 {
                        jac.set_column(2, &(jac.column(2) + along * (wj * weight_slope(2, k))));
                    }
                }
            }
        }
        (e, jac)
    }
}

/// The nonzero basis functions along each axis at a pose.
struct Bases<const M: usize> {
    first: [usize; M],
    value: [[f64; 4]; M],
    slope: [[f64; 4]; M],
}

/// An array from a fallible function of the index.
fn try_array<T, const M: usize>(
    mut f: impl FnMut(usize) -> Result<T, FieldError>,
) -> Result<[T; M], FieldError> {
    let mut items = Vec::with_capacity(M);
    for i in 0..M {
        items.push(f(i)?);
    }
    items.try_into().map_err(|_| FieldError::Dimension(M))
}

impl<const M: usize> TryFrom<TensorSplineData> for TensorSpline<M> {
    type Error = FieldError;
    fn try_from(data: TensorSplineData) -> Result<Self, FieldError> {
        Self::new(data.knots, data.coefficients)
    }
}

impl<const M: usize> From<TensorSpline<M>> for TensorSplineData {
    fn from(spline: TensorSpline<M>) -> Self {
        spline.to_data()
    }
}
