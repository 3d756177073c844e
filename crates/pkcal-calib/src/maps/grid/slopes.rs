//! The slope operator of a not-a-knot cubic spline: the linear map from values at the
//! grid's nodes to the spline's slopes there, which the bicubic field stores at its nodes.

use crate::maps::MapError;
use pkcal_core::nalgebra::DMatrix;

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
