//! The tensor-product cubic spline: B-spline coefficients on clamped knot vectors.
//!
//! Along each axis the knot vector is clamped (the end knots 4-fold) with simple interior
//! knots; a fit through grid nodes x₀ < … < x_{n−1} with not-a-knot ends uses the
//! knots (x₀ ×4, x₂, …, x_{n−3}, x_{n−1} ×4), which give n basis functions. Evaluation
//! needs no more than the knots and the coefficients, whichever fit produced them.

use nalgebra::SMatrix;

use super::{FieldError, check_dimension, check_finite, check_length};
use crate::Pose;

/// The knots of one axis and how a coordinate finds its knot span.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Axis {
    /// The full knot vector: 4 equal end knots, simple interior knots.
    pub(super) knots: Vec<f64>,
    /// For breakpoints on a uniform lattice: (first breakpoint, 1/lattice step, span of
    /// each lattice cell), so that the span is found by one multiplication.
    pub(super) lattice: Option<(f64, f64, Vec<usize>)>,
}

impl Axis {
    fn new(axis: usize, knots: Vec<f64>) -> Result<Self, FieldError> {
        validate_knots(axis, &knots)?;
        let lattice = uniform_lattice(&knots[3..knots.len() - 3]);
        Ok(Self { knots, lattice })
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
        table.extend(std::iter::repeat_n(span, width));
    }
    Some((origin, 1.0 / step, table))
}

/// Values and first derivatives at `u` of the 4 cubic B-splines that are nonzero on the
/// span starting at knot `mu` (basis functions mu − 3 … mu). The recurrence is a
/// polynomial identity on the span, so outside it gives the span's own polynomial.
#[inline]
fn cubic_basis(t: &[f64], mu: usize, u: f64) -> ([f64; 4], [f64; 4]) {
    let mut left = [0.0; 4];
    let mut right = [0.0; 4];
    let mut n = [1.0, 0.0, 0.0, 0.0];
    let mut quadratic = [0.0; 3];
    for j in 1..=3 {
        left[j] = u - t[mu + 1 - j];
        right[j] = t[mu + j] - u;
        let mut saved = 0.0;
        for r in 0..j {
            // The denominator is the length of a knot interval that holds the span: > 0.
            let temp = n[r] / (right[r + 1] + left[j - r]);
            n[r] = saved + right[r + 1] * temp;
            saved = left[j - r] * temp;
        }
        n[j] = saved;
        if j == 2 {
            quadratic = [n[0], n[1], n[2]];
        }
    }
    // N′_{i,3} = 3 (N_{i,2}/(t_{i+3} − t_i) − N_{i+1,2}/(t_{i+4} − t_{i+1})), i = mu − 3 + r.
    let mut slope = [0.0; 4];
    for (r, s) in slope.iter_mut().enumerate() {
        let i = mu - 3 + r;
        let a = if r >= 1 {
            quadratic[r - 1] / (t[i + 3] - t[i])
        } else {
            0.0
        };
        let b = if r <= 2 {
            quadratic[r] / (t[i + 4] - t[i + 1])
        } else {
            0.0
        };
        *s = 3.0 * (a - b);
    }
    (n, slope)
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
    /// (i₀, i₁, …) at i₀ + n₀ (i₁ + n₁ (i₂ …)) with nₐ = knots[a].len() − 4.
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
        check_dimension::<M>()?;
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

    /// The knot vector of `axis`, mm.
    ///
    /// # Panics
    /// When `axis` ≥ M.
    #[must_use]
    pub fn knots(&self, axis: usize) -> &[f64] {
        &self.axes[axis].knots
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

    #[inline]
    fn evaluate(&self, u: &Pose<M>, with_jacobian: bool) -> (Pose<M>, SMatrix<f64, M, M>) {
        let mut first = [0usize; M];
        let mut value = [[0.0; 4]; M];
        let mut slope = [[0.0; 4]; M];
        for d in 0..M {
            let axis = &self.axes[d];
            let span = axis.span(u[d]);
            (value[d], slope[d]) = cubic_basis(&axis.knots, span + 3, u[d]);
            first[d] = span;
        }
        let mut e = Pose::<M>::zeros();
        let mut jac = SMatrix::<f64, M, M>::zeros();
        for combo in 0..(1usize << (2 * M)) {
            let mut digit = [0usize; M];
            let mut index = 0;
            for d in 0..M {
                digit[d] = (combo >> (2 * d)) & 3;
                index += (first[d] + digit[d]) * self.strides[d];
            }
            let coef = &self.coefficients[index * M..index * M + M];
            let weight = (0..M).fold(1.0, |w, d| w * value[d][digit[d]]);
            for c in 0..M {
                e[c] += weight * coef[c];
            }
            if with_jacobian {
                for k in 0..M {
                    let wk = (0..M).fold(1.0, |w, d| {
                        w * if d == k {
                            slope[d][digit[d]]
                        } else {
                            value[d][digit[d]]
                        }
                    });
                    for c in 0..M {
                        jac[(c, k)] += wk * coef[c];
                    }
                }
            }
        }
        (e, jac)
    }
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
