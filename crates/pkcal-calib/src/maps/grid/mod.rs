//! The bicubic map on a grid of measured poses: the measurements are placed on their grid,
//! smoothed by the eigenbasis smoother (`smoother`, λ per axis by GCV), and the field is
//! built from node values and the slopes of not-a-knot splines (`slopes`). The report's
//! leave-out estimate refits on every other grid line.

mod slopes;
mod smoother;

pub use slopes::spline_slope_operator;
pub use smoother::{GridFitter, GridLambda};

use super::report::noise_estimate;
use super::{FitReport, FittedField, Gap, MapError, Method, Smoothing, rms_um};
use pkcal_core::nalgebra::DMatrix;
use pkcal_core::{ErrorField, Pose};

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

/// The bicubic fit of the forward errors `data` (model pose, error) on their grid.
pub(super) fn fit_bicubic(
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
    let grid = Grid::of(data)?;
    let (xs, ys, z) = (&grid.xs, &grid.ys, &grid.z);
    let fitter = GridFitter::new(xs, ys)?;
    let lambda = match smoothing {
        Smoothing::Off => GridLambda { x: 0.0, y: 0.0 },
        Smoothing::Value(v) => GridLambda { x: v, y: v },
        Smoothing::Axes([x, y]) => GridLambda { x, y },
        Smoothing::Auto => fitter.choose(z),
    };
    let (smoothed, trace) = fitter.smooth(z, lambda);
    let rss = (&smoothed[0] - &z[0]).norm_squared() + (&smoothed[1] - &z[1]).norm_squared();
    let field = fitter.field(&smoothed);
    let residual_rms_um = rms_um(data.iter().map(|(u, e)| field.error(u) - e));
    let lambda_xy = [lambda.x, lambda.y];
    if !diagnostics {
        let report = FitReport::without_diagnostics(Method::Bicubic, lambda_xy, data.len(), residual_rms_um);
        return Ok((FittedField::Bicubic(field), report));
    }
    let (leave_out_rms_um, leave_out) = grid.leave_out(data, lambda)?;
    let report = FitReport {
        method: Method::Bicubic,
        lambda: lambda_xy,
        samples: data.len(),
        residual_rms_um,
        leave_out_rms_um,
        leave_out,
        noise_um: noise_estimate(rss, data.len(), trace),
        gaps: uneven_spacing(xs, ys),
    };
    Ok((FittedField::Bicubic(field), report))
}

/// Measurements placed on their grid: the grid lines, the error components at the nodes
/// (rows: y, columns: x) and the measurement at each node (row-major, x fastest).
struct Grid {
    xs: Vec<f64>,
    ys: Vec<f64>,
    z: [DMatrix<f64>; 2],
    owner: Vec<usize>,
}

impl Grid {
    /// Positions closer than this are one grid line, mm.
    const TOL: f64 = 1e-6;

    /// The grid of `data`, refused unless every node of at least 4 × 4 lines is measured
    /// exactly once.
    fn of(data: &[(Pose<2>, Pose<2>)]) -> Result<Self, MapError> {
        let tol = Self::TOL;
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
        Ok(Self { xs, ys, z, owner })
    }

    /// Leave-out: refit on every other grid column (x) and row (y), keeping the edges, and
    /// compare with the measurements left out. The RMS (µm) and how it was made.
    fn leave_out(&self, data: &[(Pose<2>, Pose<2>)], lambda: GridLambda) -> Result<(f64, String), MapError> {
        let (xs, ys, z, owner) = (&self.xs, &self.ys, &self.z, &self.owner);
        let (nx, ny) = (xs.len(), ys.len());
        let keep = |n: usize| -> Vec<usize> { (0..n).filter(|i| i % 2 == 0 || *i == n - 1).collect() };
        let (kx, ky) = (keep(nx), keep(ny));
        if kx.len() < 4 || ky.len() < 4 {
            return Ok((f64::NAN, "grid too small to leave lines out".to_owned()));
        }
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
        Ok((
            rms_um(left_out.map(|(_, (u, e))| sub_field.error(u) - e)),
            format!(
                "refit on every other grid line ({} × {} of {nx} × {ny}), error at the poses left out",
                kx.len(),
                ky.len()
            ),
        ))
    }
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
