//! The circle-intersection construction used by closed-loop linkages, with its exact
//! derivatives (by implicit differentiation of the two distance constraints).

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::{Matrix2, SMatrix, Vector2};

use crate::KinematicsError;

/// The point at `r1` from `u` and `r2` from `v` on the +x side of the directed line
/// u → v (spec section 3): with L = |v − u|, e = (v − u)/L, n = (e_y, −e_x),
/// a = (r1² − r2² + L²)/(2L), h = sqrt(r1² − a²), the point is u + a·e + h·n.
///
/// `r1² − a²` is computed as `(r1 − a)(r1 + a)`, which does not cancel catastrophically
/// when the circles are nearly tangent.
///
/// # Errors
/// [`KinematicsError::CannotAssemble`] when the circles do not meet (or `u = v`).
#[inline]
pub fn intersect(
    u: Vector2<f64>,
    v: Vector2<f64>,
    r1: f64,
    r2: f64,
    joint: &'static str,
) -> Result<Vector2<f64>, KinematicsError> {
    let d = v - u;
    let len_sq = d.norm_squared();
    let len = len_sq.sqrt();
    if !(len > 0.0) {
        return Err(KinematicsError::CannotAssemble { joint, gap: r1 + r2 });
    }
    let a = (r1 * r1 - r2 * r2 + len_sq) / (2.0 * len);
    let h_sq = (r1 - a) * (r1 + a);
    if !(h_sq >= 0.0) {
        // Distance between the circles, for the message: how far apart they are.
        let gap = (len - (r1 + r2)).max((r1 - r2).abs() - len).max(0.0);
        return Err(KinematicsError::CannotAssemble { joint, gap });
    }
    let h = h_sq.sqrt();
    let inv = 1.0 / len;
    Ok(Vector2::new(
        u.x + (a * d.x + h * d.y) * inv,
        u.y + (a * d.y - h * d.x) * inv,
    ))
}

/// [`intersect`] on `L` independent pairs of centres with the same radii: lane `i` gives
/// `intersect((u[0][i], u[1][i]), (v[0][i], v[1][i]), r1, r2)`. Each lane runs the same
/// IEEE operations in the same order as [`intersect`] (no fused multiply-add), so a lane
/// whose circles meet is bit-identical to it; the lanes are plain loops over arrays, which
/// the compiler turns into vector instructions (two lanes to an SSE2 register).
///
/// The flag is whether every lane passes [`intersect`]'s two tests (L > 0, h² ≥ 0), i.e.
/// whether [`intersect`] succeeds on every lane; where it is `false` the failing lanes'
/// values are meaningless (NaN or not) and the caller must run [`intersect`] for the
/// error.
#[inline(always)]
#[must_use]
pub fn intersect_lanes<const L: usize>(
    u: &[[f64; L]; 2],
    v: &[[f64; L]; 2],
    r1: f64,
    r2: f64,
) -> ([[f64; L]; 2], bool) {
    // (r1² − r2²) + L², as `intersect` evaluates r1 * r1 - r2 * r2 + len_sq.
    let radii = r1 * r1 - r2 * r2;
    let mut out = [[0.0; L]; 2];
    let mut ok = true;
    for i in 0..L {
        let (dx, dy) = (v[0][i] - u[0][i], v[1][i] - u[1][i]);
        // nalgebra's norm_squared of a 2-vector: dx·dx + dy·dy.
        let len_sq = dx * dx + dy * dy;
        let len = len_sq.sqrt();
        let a = (radii + len_sq) / (2.0 * len);
        let h_sq = (r1 - a) * (r1 + a);
        let h = h_sq.sqrt();
        let inv = 1.0 / len;
        out[0][i] = u[0][i] + (a * dx + h * dy) * inv;
        out[1][i] = u[1][i] + (a * dy - h * dx) * inv;
        // `&`, not `&&`: no branch per lane.
        ok &= (len > 0.0) & (h_sq >= 0.0);
    }
    (out, ok)
}

/// Tangent of the intersection point `x = intersect(u, v, r1, r2)`: from
/// |x − u|² = r1² and |x − v|² = r2², (x − u)ᵀ(dx − du) = r1 dr1 and
/// (x − v)ᵀ(dx − dv) = r2 dr2, a 2×2 linear system for dx.
///
/// `du`, `dv` are the 2×K tangents of the centres and `dr1`, `dr2` the 1×K tangents of the
/// radii with respect to the same K variables.
///
/// # Errors
/// [`KinematicsError::Singular`] when x − u and x − v are parallel (the circles touch).
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn intersect_tangent<const K: usize>(
    x: Vector2<f64>,
    u: Vector2<f64>,
    v: Vector2<f64>,
    r1: f64,
    r2: f64,
    du: &SMatrix<f64, 2, K>,
    dv: &SMatrix<f64, 2, K>,
    dr1: &SMatrix<f64, 1, K>,
    dr2: &SMatrix<f64, 1, K>,
) -> Result<SMatrix<f64, 2, K>, KinematicsError> {
    let xu = x - u;
    let xv = x - v;
    let g = Matrix2::new(xu.x, xu.y, xv.x, xv.y);
    let det = g.determinant();
    // Relative to the size of the two arms: a tangency, not a small linkage, is singular.
    if !(det.abs() > 1e-12 * r1 * r2) {
        return Err(KinematicsError::Singular { determinant: det });
    }
    let mut rhs = SMatrix::<f64, 2, K>::zeros();
    rhs.set_row(0, &(xu.transpose() * du + dr1 * r1));
    rhs.set_row(1, &(xv.transpose() * dv + dr2 * r2));
    let inv = Matrix2::new(g.m22, -g.m12, -g.m21, g.m11) / det;
    Ok(inv * rhs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_lies_on_both_circles_on_the_right_side() {
        let u = Vector2::new(0.1, 10.0);
        let v = Vector2::new(-0.2, 180.0);
        let x = intersect(u, v, 120.0, 110.0, "C").expect("circles meet");
        assert!(((x - u).norm() - 120.0).abs() < 1e-12);
        assert!(((x - v).norm() - 110.0).abs() < 1e-12);
        // +x side of u -> v: cross(v - u, x - u) < 0 (clockwise).
        let d = v - u;
        let w = x - u;
        assert!(d.x * w.y - d.y * w.x < 0.0);
        assert!(x.x > 0.0);
    }

    #[test]
    fn circles_that_miss_are_an_error_with_the_gap() {
        let err = intersect(Vector2::zeros(), Vector2::new(0.0, 100.0), 30.0, 40.0, "E")
            .expect_err("no intersection");
        match err {
            KinematicsError::CannotAssemble { joint, gap } => {
                assert_eq!(joint, "E");
                assert!((gap - 30.0).abs() < 1e-12);
            }
            other => panic!("unexpected {other:?}"),
        }
        assert!(intersect(Vector2::zeros(), Vector2::zeros(), 1.0, 1.0, "C").is_err());
    }

    #[test]
    fn tangent_matches_finite_differences() {
        let u = Vector2::new(0.3, 5.0);
        let v = Vector2::new(-0.1, 150.0);
        let (r1, r2) = (100.0, 95.0);
        let x = intersect(u, v, r1, r2, "C").expect("meet");
        // Variables: u.x, u.y, v.x, v.y, r1, r2.
        let mut du = SMatrix::<f64, 2, 6>::zeros();
        du[(0, 0)] = 1.0;
        du[(1, 1)] = 1.0;
        let mut dv = SMatrix::<f64, 2, 6>::zeros();
        dv[(0, 2)] = 1.0;
        dv[(1, 3)] = 1.0;
        let mut dr1 = SMatrix::<f64, 1, 6>::zeros();
        dr1[4] = 1.0;
        let mut dr2 = SMatrix::<f64, 1, 6>::zeros();
        dr2[5] = 1.0;
        let t = intersect_tangent(x, u, v, r1, r2, &du, &dv, &dr1, &dr2).expect("regular");
        let h = 1e-6;
        for k in 0..6 {
            let mut p = [u.x, u.y, v.x, v.y, r1, r2];
            let mut m = p;
            p[k] += h;
            m[k] -= h;
            let f = |z: [f64; 6]| {
                intersect(
                    Vector2::new(z[0], z[1]),
                    Vector2::new(z[2], z[3]),
                    z[4],
                    z[5],
                    "C",
                )
                .expect("meet")
            };
            let fd = (f(p) - f(m)) / (2.0 * h);
            assert!(
                (fd - t.column(k)).norm() < 1e-7,
                "column {k}: {fd} vs {}",
                t.column(k)
            );
        }
    }
}
