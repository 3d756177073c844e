//! Filling [`Slice`]s from a machine of any kind whose pose starts with x, y, z (mm): a
//! grid over the kind's pose bounds at one height, the further coordinates (a hexapod's
//! orientation) at the middle of their bounds (its home orientation), admissible cells
//! only, and the admissible region's outline.

use pkcal_core::{Kind, Pose};

use crate::slices::{Layout, Slice};

/// Rays of the outline: one every 3°.
const RAYS: usize = 120;

/// The pose of a slice at (x, y) and height `z`: the further coordinates at the middle of
/// the kind's pose bounds.
#[must_use]
pub fn slice_pose<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    x: f64,
    y: f64,
    z: f64,
) -> Pose<M> {
    let bounds = machine.pose_bounds();
    Pose::<M>::from_fn(|k, _| match k {
        0 => x,
        1 => y,
        2 => z,
        _ => 0.5 * (bounds[k][0] + bounds[k][1]),
    })
}

/// Whether some cell of an n × n grid at height `z` is admissible.
#[must_use]
pub fn slice_is_reachable<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    z: f64,
    n: usize,
) -> bool {
    let (xs, ys) = cell_centres(machine, n);
    ys.iter().any(|y| {
        xs.iter()
            .any(|x| machine.check_pose(&slice_pose(machine, *x, *y, z)).is_ok())
    })
}

fn cell_centres<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    n: usize,
) -> (Vec<f64>, Vec<f64>) {
    let b = machine.pose_bounds();
    (centres(b[0], n), centres(b[1], n))
}

fn centres([lo, hi]: [f64; 2], n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| lo + (hi - lo) * (k as f64 + 0.5) / n as f64)
        .collect()
}

/// The kind's x and y bounds widened to hold `outline` (a hexapod's bounds are a box
/// around home that its reachable slice overflows).
fn frame<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    outline: &[(f64, f64)],
) -> [[f64; 2]; 2] {
    let b = machine.pose_bounds();
    outline.iter().fold([b[0], b[1]], |[x, y], (px, py)| {
        [[x[0].min(*px), x[1].max(*px)], [y[0].min(*py), y[1].max(*py)]]
    })
}

/// An n × n grid over the kind's x and y bounds (widened to the admissible region's
/// outline) at height `z`: `error(pose)` (in the kind's pose-error chart, pose units) at
/// each admissible cell centre, `None` at the others and where `error` gives none; with
/// the outline.
pub fn grid_slice<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    z: f64,
    n: usize,
    mut error: impl FnMut(&Pose<M>) -> Option<Pose<M>>,
) -> Slice {
    let outline = outline(machine, z);
    let [bx, by] = frame(machine, &outline);
    let (xs, ys) = (centres(bx, n), centres(by, n));
    let mut errors = Vec::with_capacity(n * n);
    for y in &ys {
        for x in &xs {
            let p = slice_pose(machine, *x, *y, z);
            let e = if machine.check_pose(&p).is_ok() {
                error(&p)
            } else {
                None
            };
            errors.push(e.map(|e| e.iter().copied().collect()));
        }
    }
    Slice {
        z,
        layout: Layout::Grid { xs, ys },
        errors,
        outline,
    }
}

/// The boundary of the admissible poses of a slice, found along rays from the middle of
/// the bounds by bisection (to 1e-3 of the bounds' width); empty when the middle is not
/// admissible. Exact for a region that is star-shaped about the middle (a delta's disc, a
/// hexapod's slice near home).
#[must_use]
pub fn outline<K: Kind<N, M>, const N: usize, const M: usize>(machine: &K, z: f64) -> Vec<(f64, f64)> {
    let b = machine.pose_bounds();
    let (cx, cy) = (0.5 * (b[0][0] + b[0][1]), 0.5 * (b[1][0] + b[1][1]));
    let ok = |x: f64, y: f64| machine.check_pose(&slice_pose(machine, x, y, z)).is_ok();
    if !ok(cx, cy) {
        return Vec::new();
    }
    let reach = (b[0][1] - b[0][0]).hypot(b[1][1] - b[1][0]);
    (0..RAYS)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / RAYS as f64;
            let (dx, dy) = (t.cos(), t.sin());
            let (mut lo, mut hi) = (0.0, reach);
            while hi - lo > 1e-3 * (b[0][1] - b[0][0]) {
                let mid = 0.5 * (lo + hi);
                if ok(cx + mid * dx, cy + mid * dy) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            (cx + lo * dx, cy + lo * dy)
        })
        .collect()
}

/// Scattered points of a slice: `(pose, error)` pairs whose z lies within `tolerance` of
/// `z` (mm); errors in pose units, NaN for coordinates not measured.
#[must_use]
pub fn scattered_slice(
    z: f64,
    tolerance: f64,
    samples: &[(Vec<f64>, Vec<f64>)],
    outline: Vec<(f64, f64)>,
) -> Slice {
    let near: Vec<&(Vec<f64>, Vec<f64>)> = samples
        .iter()
        .filter(|(p, _)| p.len() >= 3 && (p[2] - z).abs() <= tolerance)
        .collect();
    Slice {
        z,
        layout: Layout::Points(near.iter().map(|(p, _)| (p[0], p[1])).collect()),
        errors: near.iter().map(|(_, e)| Some(e.clone())).collect(),
        outline,
    }
}
