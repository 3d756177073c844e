//! Applying a compensation map: the part of calibration that runs in a controller.
//!
//! A map is a forward error field e(ν): where the real machine ends up, minus where the
//! controller's model puts it, e = p − FK_model(q), as a function of the nominal pose
//! ν = FK_ideal(q) of the command (the planned grid, whatever the model). To reach a
//! target p the controller solves FK_model(q) + e(ν) = p for ν by fixed-point iteration,
//! ν ← p − e(ν) − d(ν) with d(ν) = FK_model(IK_ideal(ν)) − ν the model's own deviation
//! from the ideal one (zero for the nominal model), and commands q = IK_ideal(ν). This
//! removes the second-order residual that the paper's one-step formula leaves, without any
//! further measurement.

use nalgebra::Vector2;

use crate::{Command, KinematicsError, Mechanism, Pose};

/// A planar error field over a region of the model's poses, mm.
pub trait ErrorField: Send + Sync {
    /// The error at model pose `u`, mm. Outside the region the field extends smoothly
    /// (the edge polynomial or the spline's own extension).
    fn error(&self, u: &Pose<2>) -> Pose<2>;
    /// Whether `u` lies in the region where the field interpolates measurements.
    fn contains(&self, u: &Pose<2>) -> bool;
    /// The point of the region nearest to `u` (itself when inside).
    fn clamp(&self, u: &Pose<2>) -> Pose<2>;
}

/// What to do with a target whose solution falls outside the map's region.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Outside {
    /// Refuse it (the default).
    #[default]
    Refuse,
    /// Use the error at the nearest point of the region.
    Clamp,
    /// Use the field's smooth extension.
    Extrapolate,
}

/// Iterations of the fixed point u ← p − e(u) at most. The map's slope |∂e/∂u| is of the
/// order of the machine's relative errors (1e-3), so each step gains about three digits
/// and 8 steps reach the rounding floor from any start.
pub const MAX_FIXED_POINT_ITERATIONS: usize = 8;

/// Why a target could not be compensated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CompensationError {
    /// The target needs the map outside the region it was measured on.
    #[error("outside the map's region (the model pose ({ux:.6}, {uy:.6}) it needs was not measured around)")]
    OutsideRegion {
        /// The model pose the solution needs, mm.
        ux: f64,
        /// The model pose the solution needs, mm.
        uy: f64,
    },
    /// The fixed point did not settle.
    #[error("the compensation did not converge in {iterations} iterations (last step {step:.3e} mm)")]
    NoConvergence {
        /// Iterations done.
        iterations: usize,
        /// The last step's length, mm.
        step: f64,
    },
    /// A kinematics failure.
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
}

/// The nominal pose ν whose command q = IK_ideal(ν) puts the machine on `target`
/// according to `model` and the map: FK_model(q) + e(ν) = target.
///
/// # Errors
/// [`CompensationError::OutsideRegion`] under [`Outside::Refuse`] when ν lies outside the
/// field's region; [`CompensationError::NoConvergence`] if the fixed point does not
/// settle (a field far steeper than any machine's); a kinematics failure of the model.
#[inline]
pub fn solve_model_pose<Mech: Mechanism<2, 2>, F: ErrorField + ?Sized>(
    model: &Mech,
    field: &F,
    target: &Pose<2>,
    outside: Outside,
) -> Result<Pose<2>, CompensationError> {
    let nominal = model.is_nominal();
    let eval = |u: &Pose<2>| match outside {
        Outside::Clamp => field.error(&field.clamp(u)),
        Outside::Refuse | Outside::Extrapolate => field.error(u),
    };
    let mut u = *target;
    let mut step_sq = f64::INFINITY;
    // 1e-12 mm relative: the rounding floor of coordinates of a few hundred mm. Compared
    // squared, so that no square root is taken per step.
    let tolerance = 1e-12 * (1.0 + target.norm());
    let tolerance_sq = tolerance * tolerance;
    for _ in 0..MAX_FIXED_POINT_ITERATIONS {
        let deviation = if nominal {
            Pose::<2>::zeros()
        } else {
            model.forward(&model.ideal_inverse(&u)?)? - u
        };
        let next = target - eval(&u) - deviation;
        let previous_sq = step_sq;
        step_sq = (next - u).norm_squared();
        u = next;
        // A contraction of rate ρ leaves |u − u*| ≤ ρ/(1 − ρ)·|step|; with ρ from the last two
        // steps (trusted when ρ ≤ 1/2, as for any machine's map), stop once that is in
        // tolerance, one step before the step itself is.
        let rho_sq = step_sq / previous_sq;
        let bound_sq = if previous_sq.is_finite() && rho_sq <= 0.25 {
            step_sq * rho_sq / (1.0 - rho_sq.sqrt()).powi(2)
        } else {
            step_sq
        };
        if step_sq <= tolerance_sq || bound_sq <= tolerance_sq {
            if outside == Outside::Refuse && !field.contains(&u) {
                return Err(CompensationError::OutsideRegion { ux: u.x, uy: u.y });
            }
            return Ok(u);
        }
    }
    Err(CompensationError::NoConvergence {
        iterations: MAX_FIXED_POINT_ITERATIONS,
        step: step_sq.sqrt(),
    })
}

/// The command that puts the real machine on `target` according to the map (see the
/// module documentation). `model` is the controller's model: the nominal machine, or an
/// identified one in a hybrid calibration.
///
/// # Errors
/// As [`solve_model_pose`].
#[inline]
pub fn compensate<Mech: Mechanism<2, 2>, F: ErrorField + ?Sized>(
    model: &Mech,
    field: &F,
    target: &Pose<2>,
    outside: Outside,
) -> Result<Command<2>, CompensationError> {
    let u = solve_model_pose(model, field, target, outside)?;
    Ok(model.ideal_inverse(&u)?)
}

/// Where the real machine is at `command` according to the model and the map:
/// FK_model(q) + e(FK_ideal(q)).
///
/// # Errors
/// A kinematics failure of the model.
pub fn predict<Mech: Mechanism<2, 2>, F: ErrorField + ?Sized>(
    model: &Mech,
    field: &F,
    command: &Command<2>,
) -> Result<Pose<2>, KinematicsError> {
    Ok(model.forward(command)? + field.error(&model.ideal_forward(command)?))
}

/// A tensor-product bicubic field on a rectilinear grid: per node the value and the
/// derivatives ∂/∂x, ∂/∂y, ∂²/∂x∂y of each component; between nodes the bicubic Hermite
/// patch they define (a tensor-product cubic spline when the derivatives come from one).
#[derive(Debug, Clone, PartialEq)]
pub struct BicubicField {
    xs: Vec<f64>,
    ys: Vec<f64>,
    // For evenly spaced nodes (what a planned grid gives): first node and 1/spacing, so
    // that the cell is found by one multiplication instead of a binary search.
    uniform_x: Option<(f64, f64)>,
    uniform_y: Option<(f64, f64)>,
    // nodes[j * nx + i] = [component][f, fx, fy, fxy] at (xs[i], ys[j]).
    nodes: Vec<[[f64; 4]; 2]>,
}

impl BicubicField {
    /// A field from node data, x fastest: `nodes[j * xs.len() + i]` holds, for the x and y
    /// components of the error, [f, ∂f/∂x, ∂f/∂y, ∂²f/∂x∂y] at (xs[i], ys[j]).
    ///
    /// Returns `None` unless both axes have at least 2 strictly increasing finite nodes and
    /// `nodes` has one entry per node.
    #[must_use]
    pub fn new(xs: Vec<f64>, ys: Vec<f64>, nodes: Vec<[[f64; 4]; 2]>) -> Option<Self> {
        let increasing =
            |v: &[f64]| v.len() >= 2 && v.iter().all(|x| x.is_finite()) && v.windows(2).all(|w| w[0] < w[1]);
        if !(increasing(&xs) && increasing(&ys) && nodes.len() == xs.len() * ys.len()) {
            return None;
        }
        let uniform = |v: &[f64]| {
            let h = (v[v.len() - 1] - v[0]) / (v.len() - 1) as f64;
            v.iter()
                .enumerate()
                .all(|(k, x)| (x - (v[0] + h * k as f64)).abs() <= 1e-9 * h)
                .then_some((v[0], 1.0 / h))
        };
        Some(Self {
            uniform_x: uniform(&xs),
            uniform_y: uniform(&ys),
            xs,
            ys,
            nodes,
        })
    }

    /// The grid's x nodes, mm.
    #[must_use]
    pub fn xs(&self) -> &[f64] {
        &self.xs
    }

    /// The grid's y nodes, mm.
    #[must_use]
    pub fn ys(&self) -> &[f64] {
        &self.ys
    }
}

/// Index of the cell of `v` among `nodes` (clamped to the edge cells) and the local
/// coordinate t in it (outside [0, 1] beyond the edges).
#[inline]
fn cell(nodes: &[f64], uniform: Option<(f64, f64)>, v: f64) -> (usize, f64, f64) {
    let n = nodes.len();
    let i = match uniform {
        // The float-to-int cast saturates (NaN gives 0), so the index stays in range.
        Some((x0, inv_h)) => (((v - x0) * inv_h).floor().max(0.0) as usize).min(n - 2),
        None => nodes.partition_point(|x| *x <= v).saturating_sub(1).min(n - 2),
    };
    let h = nodes[i + 1] - nodes[i];
    (i, (v - nodes[i]) / h, h)
}

/// Cubic Hermite basis at t: (h00, h10, h01, h11).
#[inline]
fn hermite(t: f64) -> [f64; 4] {
    let t2 = t * t;
    let t3 = t2 * t;
    [
        2.0 * t3 - 3.0 * t2 + 1.0,
        t3 - 2.0 * t2 + t,
        -2.0 * t3 + 3.0 * t2,
        t3 - t2,
    ]
}

impl ErrorField for BicubicField {
    #[inline]
    fn error(&self, u: &Pose<2>) -> Pose<2> {
        let nx = self.xs.len();
        let (i, t, hx) = cell(&self.xs, self.uniform_x, u.x);
        let (j, s, hy) = cell(&self.ys, self.uniform_y, u.y);
        let bt = hermite(t);
        let bs = hermite(s);
        // Value and slope weights of the two corners along each axis.
        let wx = [[bt[0], bt[1] * hx], [bt[2], bt[3] * hx]];
        let wy = [[bs[0], bs[1] * hy], [bs[2], bs[3] * hy]];
        let mut out = Vector2::zeros();
        for (b, wyb) in wy.iter().enumerate() {
            for (a, wxa) in wx.iter().enumerate() {
                let node = &self.nodes[(j + b) * nx + i + a];
                for (k, comp) in node.iter().enumerate() {
                    out[k] += wxa[0] * wyb[0] * comp[0]
                        + wxa[1] * wyb[0] * comp[1]
                        + wxa[0] * wyb[1] * comp[2]
                        + wxa[1] * wyb[1] * comp[3];
                }
            }
        }
        out
    }

    fn contains(&self, u: &Pose<2>) -> bool {
        let (x0, x1) = (self.xs[0], self.xs[self.xs.len() - 1]);
        let (y0, y1) = (self.ys[0], self.ys[self.ys.len() - 1]);
        u.x >= x0 && u.x <= x1 && u.y >= y0 && u.y <= y1
    }

    fn clamp(&self, u: &Pose<2>) -> Pose<2> {
        Pose::<2>::new(
            u.x.clamp(self.xs[0], self.xs[self.xs.len() - 1]),
            u.y.clamp(self.ys[0], self.ys[self.ys.len() - 1]),
        )
    }
}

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

impl ErrorField for ThinPlateField {
    fn error(&self, u: &Pose<2>) -> Pose<2> {
        let xi = (u - self.centre) / self.scale;
        let mut out = Vector2::new(
            self.affine[0][0] + self.affine[0][1] * xi.x + self.affine[0][2] * xi.y,
            self.affine[1][0] + self.affine[1][1] * xi.x + self.affine[1][2] * xi.y,
        );
        for (p, w) in self.points.iter().zip(&self.weights) {
            let k = thin_plate_kernel((xi - p).norm_squared());
            out.x += w[0] * k;
            out.y += w[1] * k;
        }
        out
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
        if self.contains(u) {
            return *u;
        }
        let n = self.hull.len();
        let mut best = self.hull[0];
        let mut best_d = f64::INFINITY;
        for k in 0..n {
            let a = self.hull[k];
            let ab = self.hull[(k + 1) % n] - a;
            let t = ((u - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
            let p = a + ab * t;
            let d = (u - p).norm_squared();
            if d < best_d {
                (best, best_d) = (p, d);
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scissor;

    /// A bicubic field that holds the bicubic polynomial g exactly (its node derivatives).
    fn polynomial_field() -> (BicubicField, impl Fn(f64, f64) -> [f64; 2]) {
        let g = |x: f64, y: f64| {
            [
                1e-3 * (x * x * y - 2.0 * y * y * y) * 1e-4 + 0.01,
                2e-3 + 1e-5 * x * y,
            ]
        };
        let gx = |x: f64, y: f64| [1e-7 * 2.0 * x * y, 1e-5 * y];
        let gy = |x: f64, y: f64| [1e-7 * (x * x - 6.0 * y * y), 1e-5 * x];
        let gxy = |x: f64, _y: f64| [1e-7 * 2.0 * x, 1e-5];
        let xs = vec![100.0, 130.0, 170.0, 200.0];
        let ys = vec![200.0, 250.0, 300.0];
        let mut nodes = Vec::new();
        for &y in &ys {
            for &x in &xs {
                let (f, fx, fy, fxy) = (g(x, y), gx(x, y), gy(x, y), gxy(x, y));
                nodes.push([[f[0], fx[0], fy[0], fxy[0]], [f[1], fx[1], fy[1], fxy[1]]]);
            }
        }
        (BicubicField::new(xs, ys, nodes).expect("valid"), g)
    }

    #[test]
    fn bicubic_patches_reproduce_a_bicubic_polynomial() {
        let (field, g) = polynomial_field();
        for (x, y) in [
            (100.0, 200.0),
            (115.3, 287.0),
            (199.9, 201.0),
            (170.0, 250.0),
            (140.0, 299.0),
        ] {
            let e = field.error(&Pose::<2>::new(x, y));
            let want = g(x, y);
            assert!(
                (e.x - want[0]).abs() < 1e-13 && (e.y - want[1]).abs() < 1e-13,
                "({x}, {y}): {e} vs {want:?}"
            );
        }
        assert!(field.contains(&Pose::<2>::new(150.0, 250.0)));
        assert!(!field.contains(&Pose::<2>::new(99.0, 250.0)));
        assert_eq!(
            field.clamp(&Pose::<2>::new(99.0, 400.0)),
            Pose::<2>::new(100.0, 300.0)
        );
        assert!(BicubicField::new(vec![1.0, 1.0], vec![0.0, 1.0], vec![[[0.0; 4]; 2]; 4]).is_none());
    }

    #[test]
    fn compensation_solves_the_fixed_point_and_refuses_outside() {
        let (field, _) = polynomial_field();
        let target = Pose::<2>::new(150.0, 260.0);
        let model = Scissor::paper_2015().to_nominal();
        let u = solve_model_pose(&model, &field, &target, Outside::Refuse).expect("inside");
        assert!((u + field.error(&u) - target).norm() < 1e-12 * (1.0 + target.norm()));
        let q = compensate(&model, &field, &target, Outside::Refuse).expect("inside");
        assert!((model.ideal_forward(&q).expect("fk") - u).norm() < 1e-9);
        assert!((predict(&model, &field, &q).expect("fk") - target).norm() < 1e-9);
        // With a model that has errors of its own, the prediction still lands on target.
        let real = Scissor::paper_2015();
        let q = compensate(&real, &field, &target, Outside::Refuse).expect("inside");
        assert!((predict(&real, &field, &q).expect("fk") - target).norm() < 1e-9);
        let far = Pose::<2>::new(300.0, 260.0);
        assert!(matches!(
            solve_model_pose(&model, &field, &far, Outside::Refuse),
            Err(CompensationError::OutsideRegion { .. })
        ));
        assert!(solve_model_pose(&model, &field, &far, Outside::Clamp).is_ok());
        assert!(solve_model_pose(&model, &field, &far, Outside::Extrapolate).is_ok());
    }

    #[test]
    fn thin_plate_hull_contains_and_clamps() {
        let hull = vec![
            Pose::<2>::new(0.0, 0.0),
            Pose::<2>::new(10.0, 0.0),
            Pose::<2>::new(10.0, 10.0),
            Pose::<2>::new(0.0, 10.0),
        ];
        let f = ThinPlateField::new(
            Pose::<2>::zeros(),
            1.0,
            vec![Pose::<2>::zeros()],
            vec![[0.0, 0.0]],
            [[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]],
            hull,
        )
        .expect("valid");
        assert!(f.contains(&Pose::<2>::new(5.0, 5.0)));
        assert!(f.contains(&Pose::<2>::new(10.0, 5.0)));
        assert!(!f.contains(&Pose::<2>::new(10.1, 5.0)));
        assert_eq!(f.clamp(&Pose::<2>::new(12.0, 5.0)), Pose::<2>::new(10.0, 5.0));
        assert_eq!(f.error(&Pose::<2>::new(3.0, 4.0)), Pose::<2>::new(0.5, 0.0));
    }
}
