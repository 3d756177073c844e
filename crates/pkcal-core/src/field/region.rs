//! The region of a scattered field: a box in any dimension, or a convex polygon in 2-D.

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::SMatrix;

use super::{FieldError, check_finite, check_length};
use crate::Pose;

/// Points within this distance of a convex polygon's edge count as inside it, mm (1 nm:
/// measured poses on the hull stay inside despite rounding).
pub const HULL_TOLERANCE: f64 = 1e-6;

/// Where a scattered field interpolates its measurements.
#[derive(Debug, Clone, PartialEq)]
pub enum Region<const M: usize> {
    /// An axis-aligned box, mm.
    Box {
        /// The lower corner, mm.
        lower: Pose<M>,
        /// The upper corner, mm.
        upper: Pose<M>,
    },
    /// A convex polygon, counter-clockwise (2-D fields only), mm.
    Hull(Vec<[f64; 2]>),
}

/// The plain (serialised) form of a [`Region`].
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)
)]
pub enum RegionData {
    /// An axis-aligned box: its lower and upper corners, mm.
    Box {
        /// The lower corner, mm.
        lower: Vec<f64>,
        /// The upper corner, mm.
        upper: Vec<f64>,
    },
    /// A convex polygon, counter-clockwise (2-D only): its vertices, mm.
    Hull {
        /// The vertices, mm.
        vertices: Vec<[f64; 2]>,
    },
}

/// Twice the signed area of the triangle (o, a, b): > 0 when b is left of o → a.
fn cross(o: &[f64; 2], a: &[f64; 2], b: &[f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Whether `u` is left of (or within the tolerance of) every edge of `hull`.
fn in_hull(hull: &[[f64; 2]], u: [f64; 2]) -> bool {
    let n = hull.len();
    (0..n).all(|k| {
        let (a, b) = (&hull[k], &hull[(k + 1) % n]);
        cross(a, b, &u) >= -HULL_TOLERANCE * (b[0] - a[0]).hypot(b[1] - a[1])
    })
}

/// The point of the polygon's boundary nearest to `u`.
fn nearest_on_hull(hull: &[[f64; 2]], u: [f64; 2]) -> [f64; 2] {
    nearest_on_hull_with_slope(hull, u).0
}

/// [`nearest_on_hull`] and the derivative of that projection (row: output coordinate,
/// column: input coordinate): along an edge d dᵀ/|d|² (d the edge), zero at a vertex.
fn nearest_on_hull_with_slope(hull: &[[f64; 2]], u: [f64; 2]) -> ([f64; 2], [[f64; 2]; 2]) {
    let n = hull.len();
    let mut best = (f64::INFINITY, hull[0], [[0.0; 2]; 2]);
    for k in 0..n {
        let (a, b) = (hull[k], hull[(k + 1) % n]);
        let ab = [b[0] - a[0], b[1] - a[1]];
        let length_sq = ab[0] * ab[0] + ab[1] * ab[1];
        let raw = ((u[0] - a[0]) * ab[0] + (u[1] - a[1]) * ab[1]) / length_sq;
        let t = raw.clamp(0.0, 1.0);
        let p = [a[0] + t * ab[0], a[1] + t * ab[1]];
        let d = (u[0] - p[0]).powi(2) + (u[1] - p[1]).powi(2);
        if d < best.0 {
            let slope = if raw > 0.0 && raw < 1.0 {
                core::array::from_fn(|r| core::array::from_fn(|c| ab[r] * ab[c] / length_sq))
            } else {
                [[0.0; 2]; 2]
            };
            best = (d, p, slope);
        }
    }
    (best.1, best.2)
}

/// An error unless `vertices` is a convex counter-clockwise polygon of positive area
/// (collinear vertices allowed: every vertex is left of or on every edge).
fn validate_hull(vertices: &[[f64; 2]]) -> Result<(), FieldError> {
    if vertices.len() < 3 {
        return Err(FieldError::Invalid(format!(
            "a hull needs at least 3 vertices, got {}",
            vertices.len()
        )));
    }
    check_finite("hull", vertices.iter().flatten().copied())?;
    let n = vertices.len();
    let area: f64 = (1..n - 1)
        .map(|k| cross(&vertices[0], &vertices[k], &vertices[k + 1]))
        .sum();
    if !(area > 0.0) {
        return Err(FieldError::Invalid(format!(
            "the hull is not a convex counter-clockwise polygon: its signed area is {}",
            0.5 * area
        )));
    }
    for k in 0..n {
        let (a, b) = (&vertices[k], &vertices[(k + 1) % n]);
        if let Some(j) = (0..n).find(|j| cross(a, b, &vertices[*j]) < 0.0) {
            return Err(FieldError::Invalid(format!(
                "the hull is not a convex counter-clockwise polygon: vertex {j} (from 0) is right of edge {k}"
            )));
        }
    }
    Ok(())
}

impl<const M: usize> Region<M> {
    /// A region from its plain form.
    ///
    /// # Errors
    /// [`FieldError`] when a box's corners have the wrong length, are not finite or are not
    /// ordered, or a hull is given for M ≠ 2 or is not a convex counter-clockwise polygon
    /// of positive area.
    pub fn new(data: RegionData) -> Result<Self, FieldError> {
        match data {
            RegionData::Box { lower, upper } => {
                check_length("region lower corner", M, lower.len())?;
                check_length("region upper corner", M, upper.len())?;
                check_finite("region corners", lower.iter().chain(&upper).copied())?;
                if let Some(d) = (0..M).find(|d| !(lower[*d] <= upper[*d])) {
                    return Err(FieldError::Invalid(format!(
                        "the region's lower corner exceeds its upper corner along axis {d} (from 0): {} > {}",
                        lower[d], upper[d]
                    )));
                }
                Ok(Region::Box {
                    lower: Pose::<M>::from_column_slice(&lower),
                    upper: Pose::<M>::from_column_slice(&upper),
                })
            }
            RegionData::Hull { vertices } => {
                if M != 2 {
                    return Err(FieldError::Invalid(format!(
                        "a hull region is for 2-D fields, this one has {M} dimensions"
                    )));
                }
                validate_hull(&vertices)?;
                Ok(Region::Hull(vertices))
            }
        }
    }

    /// The plain form.
    #[must_use]
    pub fn to_data(&self) -> RegionData {
        match self {
            Region::Box { lower, upper } => RegionData::Box {
                lower: lower.iter().copied().collect(),
                upper: upper.iter().copied().collect(),
            },
            Region::Hull(v) => RegionData::Hull { vertices: v.clone() },
        }
    }

    /// Whether `u` lies in the region (a hull: within [`HULL_TOLERANCE`] of it).
    #[must_use]
    pub fn contains(&self, u: &Pose<M>) -> bool {
        match self {
            Region::Box { lower, upper } => (0..M).all(|d| u[d] >= lower[d] && u[d] <= upper[d]),
            Region::Hull(v) => in_hull(v, [u[0], u[M - 1]]),
        }
    }

    /// The point of the region nearest to `u` (itself when inside), mm.
    #[must_use]
    pub fn clamp(&self, u: &Pose<M>) -> Pose<M> {
        match self {
            Region::Box { lower, upper } => Pose::<M>::from_fn(|d, _| u[d].clamp(lower[d], upper[d])),
            Region::Hull(v) => {
                if in_hull(v, [u[0], u[M - 1]]) {
                    return *u;
                }
                let p = nearest_on_hull(v, [u[0], u[M - 1]]);
                Pose::<M>::from_fn(|d, _| p[d.min(1)])
            }
        }
    }

    /// [`Region::clamp`] and its derivative ∂clamp/∂u (M×M, dimensionless): the identity
    /// inside; for a box 1 on the diagonal along the axes strictly inside their bounds, else
    /// 0; for a hull the projection onto the edge `u` is clamped to, zero at a vertex.
    #[must_use]
    pub fn clamp_and_jacobian(&self, u: &Pose<M>) -> (Pose<M>, SMatrix<f64, M, M>) {
        match self {
            Region::Box { lower, upper } => box_clamp(u, |d| (lower[d], upper[d])),
            Region::Hull(v) => {
                if in_hull(v, [u[0], u[M - 1]]) {
                    return (*u, SMatrix::<f64, M, M>::identity());
                }
                // A hull is 2-D (checked by `Region::new`): coordinates 0 and M − 1 = 1.
                let (p, s) = nearest_on_hull_with_slope(v, [u[0], u[M - 1]]);
                (
                    Pose::<M>::from_fn(|d, _| p[d.min(1)]),
                    SMatrix::<f64, M, M>::from_fn(|r, c| s[r.min(1)][c.min(1)]),
                )
            }
        }
    }
}

/// The clamp of `u` to the box whose bounds along axis d are `bounds(d)`, and its
/// derivative: diagonal, 1 along the axes where `u` is strictly inside, else 0.
pub(super) fn box_clamp<const M: usize>(
    u: &Pose<M>,
    bounds: impl Fn(usize) -> (f64, f64),
) -> (Pose<M>, SMatrix<f64, M, M>) {
    let mut clamped = *u;
    let mut slope = SMatrix::<f64, M, M>::zeros();
    for d in 0..M {
        let (lo, hi) = bounds(d);
        clamped[d] = u[d].clamp(lo, hi);
        if u[d] > lo && u[d] < hi {
            slope[(d, d)] = 1.0;
        }
    }
    (clamped, slope)
}
