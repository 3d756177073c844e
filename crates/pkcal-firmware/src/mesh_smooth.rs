//! A noise-aware bed mesh: the mesh nodes are a discrete thin-plate smoothing surface of
//! the probe heights, its smoothing chosen by generalised cross-validation (GCV).
//!
//! An interpolating mesh ([`crate::grid_mesh`]) passes through every probe, so the probe
//! noise goes straight into the mesh. Here the node heights z (one per grid node, probed
//! or not) minimise
//!
//! ```text
//! Σ_probed (z_k − y_k)² + λ · Σ [ (δ²ₓz / hₓ²)² + 2 (δₓδ_y z / hₓh_y)² + (δ²_y z / h_y²)² ]
//! ```
//!
//! with y the probe heights (mm), δ²ₓ, δ²_y the second differences along a row and a
//! column and δₓδ_y the mixed difference of each grid cell, hₓ, h_y the node spacing (mm):
//! the discrete thin-plate energy (a 2-D Whittaker smoother, Eilers 2003, "A perfect
//! smoother", Anal. Chem. 75, 3631), whose null space is the planes. λ → 0 interpolates
//! the probes; λ → ∞ leaves the least-squares plane. Nodes without a probe (the corners a
//! round bed's mesh does not reach) get the smooth surface's value: the energy continues
//! it linearly, where Klipper's interpolating mesh copies the row's end value.
//!
//! λ is the minimiser over candidates λ·s = 10^(−4 … 6) in quarter decades (s the mean
//! diagonal of the penalty, so the range does not depend on the spacing) of the GCV score
//! n · RSS / (n − tr H)² (Craven & Wahba 1979), H = (W + λP)⁻¹W the hat matrix restricted
//! to the n probed nodes (W their 0/1 indicator, P the penalty above), tr H the effective
//! number of parameters.

use pkcal_core::nalgebra::{DMatrix, DVector};

use crate::bed_mesh::{Cells, grid_cells};
use crate::{BedMesh, MeshError, MeshProbe};

/// The GCV search: λ·s = 10^(k/4) for k in this range.
const QUARTER_DECADES: core::ops::RangeInclusive<i32> = -16..=24;

/// A smoothed bed mesh and how its smoothing was chosen.
#[derive(Debug, Clone, PartialEq)]
pub struct SmoothMesh {
    /// The mesh: the smooth surface at every node of the probes' grid.
    pub mesh: BedMesh,
    /// The chosen λ, mm⁴ (the penalty's second differences are per mm²).
    pub lambda_mm4: f64,
    /// The effective number of parameters tr H (3 = a plane, the probe count = interpolation).
    pub effective_parameters: f64,
    /// The number of probes.
    pub probes: usize,
    /// The rms of the probes about the surface, mm.
    pub residual_rms_mm: f64,
}

/// One λ's fit.
struct Candidate {
    lambda: f64,
    score: f64,
    trace: f64,
    rss: f64,
    z: DVector<f64>,
}

/// The probes' smoothed mesh on their grid (within `tolerance_mm`, as [`crate::grid_mesh`]
/// finds it), λ chosen by GCV. Unlike the interpolating mesh it fills any missing cell
/// from the surface, so a hole inside a row is not refused.
///
/// # Errors
/// [`MeshError`] naming the probe's line when the probes are not a grid (as
/// [`crate::grid_mesh`]), [`MeshError::Collinear`] when they lie on one line.
pub fn smooth_mesh(probes: &[MeshProbe], tolerance_mm: f64) -> Result<SmoothMesh, MeshError> {
    let grid = grid_cells(probes, tolerance_mm)?;
    if collinear(probes) {
        return Err(MeshError::Collinear { probes: probes.len() });
    }
    let (nx, ny) = (grid.xs.len(), grid.ys.len());
    let h = [
        (grid.max[0] - grid.min[0]) / (nx - 1) as f64,
        (grid.max[1] - grid.min[1]) / (ny - 1) as f64,
    ];
    let penalty = roughness(nx, ny, h, 2);
    let (w, y) = data(&grid);
    let scale = penalty.trace() / (nx * ny) as f64;
    let best = QUARTER_DECADES
        .filter_map(|k| candidate(&penalty, &w, &y, 10f64.powf(f64::from(k) / 4.0) / scale))
        .min_by(|a, b| a.score.total_cmp(&b.score))
        .ok_or(MeshError::Collinear { probes: probes.len() })?;
    let points = (0..ny)
        .map(|j| (0..nx).map(|i| best.z[j * nx + i]).collect())
        .collect();
    Ok(SmoothMesh {
        mesh: BedMesh {
            min: grid.min,
            max: grid.max,
            points,
        },
        lambda_mm4: best.lambda,
        effective_parameters: best.trace,
        probes: probes.len(),
        residual_rms_mm: (best.rss / probes.len() as f64).sqrt(),
    })
}

/// Whether the probes' XY lie on one line (their scatter matrix is singular to 1e-9).
fn collinear(probes: &[MeshProbe]) -> bool {
    let n = probes.len() as f64;
    let (mx, my) = (
        probes.iter().map(|p| p.x).sum::<f64>() / n,
        probes.iter().map(|p| p.y).sum::<f64>() / n,
    );
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in probes {
        let (dx, dy) = (p.x - mx, p.y - my);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    sxx * syy - sxy * sxy <= 1e-9 * (sxx + syy).powi(2)
}

/// The 0/1 indicator of the probed nodes and their heights (0 elsewhere), node
/// `row · nx + column`.
fn data(grid: &Cells<'_>) -> (DVector<f64>, DVector<f64>) {
    let nodes: Vec<Option<f64>> = grid.cells.iter().flatten().map(|c| c.map(|p| p.z)).collect();
    (
        DVector::from_iterator(
            nodes.len(),
            nodes.iter().map(|z| f64::from(u8::from(z.is_some()))),
        ),
        DVector::from_iterator(nodes.len(), nodes.iter().map(|z| z.unwrap_or(0.0))),
    )
}

/// The 1-D difference of `order` (binomial coefficients with alternating signs).
fn difference(order: usize) -> Vec<f64> {
    let mut c = vec![1.0];
    for _ in 0..order {
        let mut next = vec![0.0; c.len() + 1];
        for (k, v) in c.iter().enumerate() {
            next[k] -= v;
            next[k + 1] += v;
        }
        c = next;
    }
    c
}

/// P = DᵀD of the discrete energy of `order`: Σ over a + b = order of C(order, a) times the
/// squared scaled differences δₓᵃ δ_yᵇ z / (hₓᵃ h_yᵇ) at every place they fit (order 2: the
/// thin-plate energy of the module docs; its null space the polynomials of degree < order).
pub(crate) fn roughness(nx: usize, ny: usize, h: [f64; 2], order: usize) -> DMatrix<f64> {
    let mut p = DMatrix::zeros(nx * ny, nx * ny);
    for a in 0..=order {
        let b = order - a;
        let weight = (1..=order).product::<usize>() as f64
            / ((1..=a).product::<usize>() * (1..=b).product::<usize>()) as f64;
        let scale = weight.sqrt() / (h[0].powi(a as i32) * h[1].powi(b as i32));
        let (dx, dy) = (difference(a), difference(b));
        if dx.len() > nx || dy.len() > ny {
            continue;
        }
        for j in 0..=ny - dy.len() {
            for i in 0..=nx - dx.len() {
                let row: Vec<(usize, f64)> = dy
                    .iter()
                    .enumerate()
                    .flat_map(|(q, cy)| {
                        dx.iter()
                            .enumerate()
                            .map(move |(r, cx)| ((j + q) * nx + i + r, scale * cx * cy))
                    })
                    .collect();
                for &(k, u) in &row {
                    for &(l, v) in &row {
                        p[(k, l)] += u * v;
                    }
                }
            }
        }
    }
    p
}

/// The fit and GCV score at `lambda`; `None` when the system is singular or the fit
/// interpolates (n − tr H ≈ 0: GCV undefined).
fn candidate(penalty: &DMatrix<f64>, w: &DVector<f64>, y: &DVector<f64>, lambda: f64) -> Option<Candidate> {
    let a = DMatrix::from_diagonal(w) + penalty * lambda;
    let chol = a.cholesky()?;
    let z = chol.solve(&w.component_mul(y));
    let inverse = chol.inverse();
    let n = w.sum();
    let trace: f64 = (0..w.len()).map(|k| w[k] * inverse[(k, k)]).sum();
    let rss: f64 = (0..w.len()).map(|k| w[k] * (z[k] - y[k]).powi(2)).sum();
    let dof = n - trace;
    (dof > 1e-6 * n && z.iter().all(|v| v.is_finite())).then(|| Candidate {
        lambda,
        score: n * rss / (dof * dof),
        trace,
        rss,
        z,
    })
}
