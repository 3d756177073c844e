//! The bicubic field of a grid map: tensor-product Hermite patches.

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::Vector2;

use super::{ErrorField, PoseJacobian};
use crate::Pose;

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
    // nodes[j * nx + i] = [f, fx, fy, fxy][component] at (xs[i], ys[j]): the two
    // components of each datum side by side, so that a patch sums both in one vector
    // operation per term (the layout `new` takes needed a shuffle for each).
    nodes: Vec<[[f64; 2]; 4]>,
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
            nodes: nodes
                .iter()
                .map(|[x, y]| core::array::from_fn(|m| [x[m], y[m]]))
                .collect(),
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
        // The float-to-int cast truncates towards zero and saturates (NaN gives 0), so with
        // the clamp below 0 it is the floor of the non-negative cell coordinates, the index
        // stays in range, and no `floor` is called (a library call on x86-64 without
        // SSE4.1). Through i64: one conversion instruction, where one to usize takes two
        // and their selection (the index, at most n − 2 < 2⁶³, is the same).
        Some((x0, inv_h)) => ((((v - x0) * inv_h) as i64).max(0) as usize).min(n - 2),
        None => nodes.partition_point(|x| *x <= v).saturating_sub(1).min(n - 2),
    };
    // One bounds check for both ends of the cell.
    let ends = &nodes[i..i + 2];
    let h = ends[1] - ends[0];
    (i, (v - ends[0]) / h, h)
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

/// Derivative of the cubic Hermite basis at t, d/dt: (h00', h10', h01', h11').
#[inline]
fn hermite_slope(t: f64) -> [f64; 4] {
    let t2 = t * t;
    [
        6.0 * t2 - 6.0 * t,
        3.0 * t2 - 4.0 * t + 1.0,
        -6.0 * t2 + 6.0 * t,
        3.0 * t2 - 2.0 * t,
    ]
}

impl BicubicField {
    /// The node data at (xs[i], ys[j]) and (xs[i + 1], ys[j]), with one bounds check.
    #[inline]
    fn corners(&self, i: usize, j: usize) -> &[[[f64; 2]; 4]] {
        let first = j * self.xs.len() + i;
        &self.nodes[first..first + 2]
    }

    /// Σ over the cell's four corners of wx ⊗ wy · node data, for the value weights given
    /// (the basis or its derivative along an axis).
    #[inline]
    fn combine(&self, i: usize, j: usize, wx: &[[f64; 2]; 2], wy: &[[f64; 2]; 2]) -> Vector2<f64> {
        let mut out = Vector2::zeros();
        for (b, wyb) in wy.iter().enumerate() {
            let corners = self.corners(i, j + b);
            for (wxa, node) in wx.iter().zip(corners) {
                let w = [wxa[0] * wyb[0], wxa[1] * wyb[0], wxa[0] * wyb[1], wxa[1] * wyb[1]];
                for k in 0..2 {
                    out[k] += w[0] * node[0][k] + w[1] * node[1][k] + w[2] * node[2][k] + w[3] * node[3][k];
                }
            }
        }
        out
    }
}

/// Value and slope weights of the two corners along one axis, [[h00, h10·h], [h01, h11·h]],
/// and their derivative along the axis (mm⁻¹ for the values).
#[inline]
fn weights(t: f64, h: f64) -> ([[f64; 2]; 2], [[f64; 2]; 2]) {
    let b = hermite(t);
    let d = hermite_slope(t);
    (
        [[b[0], b[1] * h], [b[2], b[3] * h]],
        [[d[0] / h, d[1]], [d[2] / h, d[3]]],
    )
}

impl ErrorField<2> for BicubicField {
    #[inline]
    fn error(&self, u: &Pose<2>) -> Pose<2> {
        let (i, t, hx) = cell(&self.xs, self.uniform_x, u.x);
        let (j, s, hy) = cell(&self.ys, self.uniform_y, u.y);
        let bt = hermite(t);
        let bs = hermite(s);
        let wx = [[bt[0], bt[1] * hx], [bt[2], bt[3] * hx]];
        let wy = [[bs[0], bs[1] * hy], [bs[2], bs[3] * hy]];
        self.combine(i, j, &wx, &wy)
    }

    #[inline]
    fn error_and_jacobian(&self, u: &Pose<2>) -> (Pose<2>, PoseJacobian<2>) {
        let (i, t, hx) = cell(&self.xs, self.uniform_x, u.x);
        let (j, s, hy) = cell(&self.ys, self.uniform_y, u.y);
        let (wx, dwx) = weights(t, hx);
        let (wy, dwy) = weights(s, hy);
        // Value, ∂/∂x and ∂/∂y in one pass over the cell's corners.
        let mut out = [Vector2::zeros(); 3];
        for b in 0..2 {
            let corners = self.corners(i, j + b);
            for (a, node) in corners.iter().enumerate() {
                let tensor =
                    |x: &[f64; 2], y: &[f64; 2]| [x[0] * y[0], x[1] * y[0], x[0] * y[1], x[1] * y[1]];
                let w = [
                    tensor(&wx[a], &wy[b]),
                    tensor(&dwx[a], &wy[b]),
                    tensor(&wx[a], &dwy[b]),
                ];
                for (o, wk) in out.iter_mut().zip(&w) {
                    for k in 0..2 {
                        o[k] +=
                            wk[0] * node[0][k] + wk[1] * node[1][k] + wk[2] * node[2][k] + wk[3] * node[3][k];
                    }
                }
            }
        }
        (out[0], PoseJacobian::<2>::from_columns(&[out[1], out[2]]))
    }

    fn contains(&self, u: &Pose<2>) -> bool {
        let (x0, x1) = (self.xs[0], self.xs[self.xs.len() - 1]);
        let (y0, y1) = (self.ys[0], self.ys[self.ys.len() - 1]);
        u.x >= x0 && u.x <= x1 && u.y >= y0 && u.y <= y1
    }

    fn clamp(&self, u: &Pose<2>) -> Pose<2> {
        self.clamp_and_jacobian(u).0
    }

    fn clamp_and_jacobian(&self, u: &Pose<2>) -> (Pose<2>, PoseJacobian<2>) {
        let (x0, x1) = (self.xs[0], self.xs[self.xs.len() - 1]);
        let (y0, y1) = (self.ys[0], self.ys[self.ys.len() - 1]);
        let inside = |v: f64, lo: f64, hi: f64| if v > lo && v < hi { 1.0 } else { 0.0 };
        (
            Pose::<2>::new(u.x.clamp(x0, x1), u.y.clamp(y0, y1)),
            PoseJacobian::<2>::new(inside(u.x, x0, x1), 0.0, 0.0, inside(u.y, y0, y1)),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::{BicubicField, ErrorField, Pose, cell, hermite, weights};

    /// The patch sums as written before the nodes were stored component by component:
    /// value, ∂/∂x, ∂/∂y from the node data in the layout `new` takes.
    fn reference(xs: &[f64], ys: &[f64], nodes: &[[[f64; 4]; 2]], u: Pose<2>) -> [[f64; 2]; 3] {
        let locate = |v: &[f64], p: f64| {
            let i = cell_by_floor(v, v[0], 1.0 / (v[1] - v[0]), p);
            (i, (p - v[i]) / (v[i + 1] - v[i]), v[i + 1] - v[i])
        };
        let ((i, t, hx), (j, s, hy)) = (locate(xs, u.x), locate(ys, u.y));
        let (bt, bs) = (hermite(t), hermite(s));
        let wx = [[bt[0], bt[1] * hx], [bt[2], bt[3] * hx]];
        let wy = [[bs[0], bs[1] * hy], [bs[2], bs[3] * hy]];
        let ((wxj, dwx), (wyj, dwy)) = (weights(t, hx), weights(s, hy));
        let mut out = [[0.0; 2]; 3];
        for b in 0..2 {
            for a in 0..2 {
                let node = &nodes[(j + b) * xs.len() + i + a];
                for (k, comp) in node.iter().enumerate() {
                    let sum = |x: &[f64; 2], y: &[f64; 2]| {
                        x[0] * y[0] * comp[0]
                            + x[1] * y[0] * comp[1]
                            + x[0] * y[1] * comp[2]
                            + x[1] * y[1] * comp[3]
                    };
                    out[0][k] += sum(&wx[a], &wy[b]);
                    out[1][k] += sum(&dwx[a], &wyj[b]);
                    out[2][k] += sum(&wxj[a], &dwy[b]);
                }
            }
        }
        out
    }

    #[test]
    fn patches_sum_to_the_bits_of_the_node_layout_given() {
        let xs: Vec<f64> = (0..9).map(|k| 150.0 + 45.0 * f64::from(k)).collect();
        let ys: Vec<f64> = (0..7).map(|k| 200.0 + 33.0 * f64::from(k)).collect();
        let datum = |k: usize, m: usize| ((k * 4 + m) as f64 * 0.618_034).sin() * 10f64.powi(-(m as i32) - 2);
        let nodes: Vec<[[f64; 4]; 2]> = (0..xs.len() * ys.len())
            .map(|k| {
                [
                    core::array::from_fn(|m| datum(2 * k, m)),
                    core::array::from_fn(|m| datum(2 * k + 1, m)),
                ]
            })
            .collect();
        let field = BicubicField::new(xs.clone(), ys.clone(), nodes.clone()).expect("valid");
        for k in 0..500 {
            // Inside and up to 60 mm beyond every edge.
            let u = Pose::<2>::new(
                90.0 + 480.0 * ((k as f64 * 0.618_034) % 1.0),
                140.0 + 318.0 * ((k as f64 * 0.414_214) % 1.0),
            );
            let want = reference(&xs, &ys, &nodes, u);
            let (value, jacobian) = field.error_and_jacobian(&u);
            let bits = |v: [f64; 2]| v.map(f64::to_bits);
            assert_eq!(bits([field.error(&u).x, field.error(&u).y]), bits(want[0]), "{u}");
            assert_eq!(bits([value.x, value.y]), bits(want[0]), "{u}");
            for (l, column) in want[1..].iter().enumerate() {
                assert_eq!(
                    bits([jacobian[(0, l)], jacobian[(1, l)]]),
                    bits(*column),
                    "{u}, d/du{l}"
                );
            }
        }
    }

    /// The cell by the formula the cast replaced: floor, then the clamps.
    fn cell_by_floor(nodes: &[f64], x0: f64, inv_h: f64, v: f64) -> usize {
        (((v - x0) * inv_h).floor().max(0.0) as usize).min(nodes.len() - 2)
    }

    #[test]
    fn the_cast_finds_the_cells_that_floor_found() {
        let nodes: Vec<f64> = (0..21).map(|k| 150.0 + 20.0 * f64::from(k)).collect();
        let (x0, inv_h) = (150.0, 1.0 / 20.0);
        let mut values = vec![
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -0.0,
            0.0,
            149.999_999_999,
            1e300,
            -1e300,
        ];
        // Every node, its neighbours one ulp away, and points in between and beyond.
        for &x in &nodes {
            values.extend([
                x,
                f64::from_bits(x.to_bits() - 1),
                f64::from_bits(x.to_bits() + 1),
            ]);
        }
        values.extend((0..2000).map(|k| 100.0 + 0.2537 * f64::from(k)));
        for v in values {
            let (i, t, h) = cell(&nodes, Some((x0, inv_h)), v);
            assert_eq!(i, cell_by_floor(&nodes, x0, inv_h, v), "v = {v}");
            let want_h = nodes[i + 1] - nodes[i];
            assert_eq!(h.to_bits(), want_h.to_bits(), "v = {v}");
            assert_eq!(t.to_bits(), ((v - nodes[i]) / want_h).to_bits(), "v = {v}");
        }
    }
}
