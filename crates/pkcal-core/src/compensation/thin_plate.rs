//! The thin-plate field of a scattered map: r² ln r kernels, an affine part, and the
//! convex hull of the centres as the region.

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::Vector2;

use super::{ErrorField, PoseJacobian};
use crate::Pose;

/// A thin-plate spline field, f(u) = a0 + a1 ξ + a2 η + Σ w_i φ(|ξ − ξ_i|) with
/// φ(r) = r² ln r, in scaled coordinates ξ = (u − centre)/scale, over the convex hull of
/// its centres.
#[derive(Debug, Clone, PartialEq)]
pub struct ThinPlateField {
    centre: Pose<2>,
    scale: f64,
    // Scaled centres, their weights per component, the affine part per component.
    points: Vec<Pose<2>>,
    weights: Vec<[f64; 2]>,
    affine: [[f64; 3]; 2],
    // The region: convex hull, counter-clockwise, in model poses (mm).
    hull: Vec<Pose<2>>,
}

/// The thin-plate kernel r² ln r, written with r² to avoid a square root: ½ r² ln r².
#[inline]
#[must_use]
pub fn thin_plate_kernel(r_sq: f64) -> f64 {
    if r_sq > 0.0 { 0.5 * r_sq * r_sq.ln() } else { 0.0 }
}

impl ThinPlateField {
    /// A field from its parts: `points` are the scaled centres ((u − centre)/scale),
    /// `weights` their kernel weights per component, `affine` [a0, a1, a2] per component,
    /// `hull` the region (a convex polygon, counter-clockwise, mm).
    ///
    /// Returns `None` when the lengths differ, the scale is not positive or the hull has
    /// fewer than 3 vertices.
    #[must_use]
    pub fn new(
        centre: Pose<2>,
        scale: f64,
        points: Vec<Pose<2>>,
        weights: Vec<[f64; 2]>,
        affine: [[f64; 3]; 2],
        hull: Vec<Pose<2>>,
    ) -> Option<Self> {
        (points.len() == weights.len() && scale > 0.0 && hull.len() >= 3).then_some(Self {
            centre,
            scale,
            points,
            weights,
            affine,
            hull,
        })
    }

    /// The region's convex hull, counter-clockwise, mm.
    #[must_use]
    pub fn hull(&self) -> &[Pose<2>] {
        &self.hull
    }
}

/// The gradient of the thin-plate kernel with respect to ξ, for d = ξ − ξ_i with
/// |d|² = `r_sq`: (ln r² + 1)·d, zero at the centre (where the kernel is flat).
#[inline]
fn kernel_slope(r_sq: f64) -> f64 {
    if r_sq > 0.0 { r_sq.ln() + 1.0 } else { 0.0 }
}

impl ThinPlateField {
    fn affine_at(&self, xi: &Pose<2>) -> Vector2<f64> {
        Vector2::new(
            self.affine[0][0] + self.affine[0][1] * xi.x + self.affine[0][2] * xi.y,
            self.affine[1][0] + self.affine[1][1] * xi.x + self.affine[1][2] * xi.y,
        )
    }

    /// The nearest point of the hull's boundary to `u` and the derivative of that
    /// projection: along an edge d dᵀ/|d|², zero at a vertex.
    fn project_on_hull(&self, u: &Pose<2>) -> (Pose<2>, PoseJacobian<2>) {
        let n = self.hull.len();
        let mut best = (self.hull[0], PoseJacobian::<2>::zeros());
        let mut best_d = f64::INFINITY;
        for k in 0..n {
            let a = self.hull[k];
            let ab = self.hull[(k + 1) % n] - a;
            let raw = (u - a).dot(&ab) / ab.norm_squared();
            let t = raw.clamp(0.0, 1.0);
            let p = a + ab * t;
            let d = (u - p).norm_squared();
            if d < best_d {
                let slope = if raw > 0.0 && raw < 1.0 {
                    ab * ab.transpose() / ab.norm_squared()
                } else {
                    PoseJacobian::<2>::zeros()
                };
                (best, best_d) = ((p, slope), d);
            }
        }
        best
    }
}

impl ErrorField<2> for ThinPlateField {
    fn error(&self, u: &Pose<2>) -> Pose<2> {
        let xi = (u - self.centre) / self.scale;
        let mut out = self.affine_at(&xi);
        for (p, w) in self.points.iter().zip(&self.weights) {
            let k = thin_plate_kernel((xi - p).norm_squared());
            out.x += w[0] * k;
            out.y += w[1] * k;
        }
        out
    }

    fn error_and_jacobian(&self, u: &Pose<2>) -> (Pose<2>, PoseJacobian<2>) {
        let xi = (u - self.centre) / self.scale;
        let mut out = self.affine_at(&xi);
        // ∂e/∂ξ, then ∂ξ/∂u = 1/scale.
        let mut jac = PoseJacobian::<2>::new(
            self.affine[0][1],
            self.affine[0][2],
            self.affine[1][1],
            self.affine[1][2],
        );
        for (p, w) in self.points.iter().zip(&self.weights) {
            let d = xi - p;
            let r_sq = d.norm_squared();
            let k = thin_plate_kernel(r_sq);
            let g = d * kernel_slope(r_sq);
            out.x += w[0] * k;
            out.y += w[1] * k;
            jac[(0, 0)] += w[0] * g.x;
            jac[(0, 1)] += w[0] * g.y;
            jac[(1, 0)] += w[1] * g.x;
            jac[(1, 1)] += w[1] * g.y;
        }
        (out, jac / self.scale)
    }

    fn contains(&self, u: &Pose<2>) -> bool {
        let n = self.hull.len();
        (0..n).all(|k| {
            let a = self.hull[k];
            let b = self.hull[(k + 1) % n];
            // Left of (or on) each counter-clockwise edge, to 1 nm.
            (b.x - a.x) * (u.y - a.y) - (b.y - a.y) * (u.x - a.x) >= -1e-6 * (b - a).norm()
        })
    }

    fn clamp(&self, u: &Pose<2>) -> Pose<2> {
        self.clamp_and_jacobian(u).0
    }

    fn clamp_and_jacobian(&self, u: &Pose<2>) -> (Pose<2>, PoseJacobian<2>) {
        if self.contains(u) {
            (*u, PoseJacobian::<2>::identity())
        } else {
            self.project_on_hull(u)
        }
    }
}
