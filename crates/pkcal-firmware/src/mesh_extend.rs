//! A bed mesh continued beyond its nodes, so that Klipper's mesh covers the print area
//! and not only the probed rectangle.
//!
//! Klipper evaluates a mesh inside its rectangle and clamps outside it (`ZMesh.calc_z`:
//! the edge's value), so where the probes stop short of the print area the bed's slope
//! and curvature there are lost. A saved profile may span any rectangle
//! (`klippy/extras/bed_mesh.py`, `ProfileManager.load_profile` builds the `ZMesh` from the
//! profile's own `min_x` … `y_count`, without reference to the probing configuration), so
//! the mesh can be given whole node rows and columns beyond its edges, at the same
//! spacing, until it covers a rectangle (the print disc's bounding square).
//!
//! The added nodes are a *minimum-energy continuation* of the mesh: with the mesh's own
//! nodes held, they minimise a discrete roughness energy of the enlarged grid (the linear
//! system P_uu z_u = −P_uf z_f over the added (u) and held (f) nodes), of one of two orders
//! ([`Continuation`]):
//!
//! ```text
//! linear:    Σ [ (δ²ₓz/hₓ²)² + 2 (δₓδ_y z/hₓh_y)² + (δ²_y z/h_y²)² ]                 (thin plate)
//! quadratic: Σ [ (δ³ₓz/hₓ³)² + 3 (δ²ₓδ_y z/hₓ²h_y)² + 3 (δₓδ²_y z/hₓh_y²)² + (δ³_y z/h_y³)² ]
//! ```
//!
//! (differences along rows and columns and their products over each cell, hₓ, h_y the node
//! spacing, mm). The null space of the first is the planes, of the second the polynomials of
//! degree ≤ 2: those are continued exactly. A surface that varies along one axis only is
//! continued along it by the line through its last two nodes (linear) or the parabola
//! through its last three (quadratic), whose errors for a quadratic (cubic) bed are the
//! closed forms c·d·(d + h) (c·d·(d + h)·(d + 2h)) at d beyond the last node. The quadratic
//! continuation carries the bed's curvature outwards, the linear one does not; the
//! quadratic's noise gain is about twice the linear's (at 1.24 spacings beyond the edge, 5.6
//! against 2.6 for independent node errors), so it suits smoothed nodes
//! ([`crate::smooth_mesh`]) and the linear one nodes through raw probes. The mesh inside its
//! original rectangle is unchanged, node for node.
//!
//! **The risk.** Beyond the probes the mesh is an extrapolation: a bed that bends within a
//! node spacing of the edge (a clip, a raised rim) is not seen, and the error of a linear
//! continuation grows with the square of the distance from the last probe. The reach is
//! therefore limited to half the probed span on each axis ([`MeshError::Extent`]).

use pkcal_core::nalgebra::{DMatrix, DVector};

use crate::mesh_smooth::roughness;
use crate::{BedMesh, MeshError};

/// A mesh continued to cover a rectangle.
#[derive(Debug, Clone, PartialEq)]
pub struct ExtendedMesh {
    /// The mesh: the original nodes, then the continuation.
    pub mesh: BedMesh,
    /// Nodes added `[[before min x, after max x], [before min y, after max y]]`.
    pub added: [[usize; 2]; 2],
    /// How far the covered rectangle reaches beyond the original mesh's rectangle along x
    /// and y (the larger side), mm: the distance over which Klipper would otherwise clamp.
    pub reach_mm: [f64; 2],
}

/// How the added nodes continue the mesh (the module docs give the energies).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Continuation {
    /// Minimum thin-plate energy: planes exact, no curvature carried outwards.
    Linear,
    /// Minimum third-order energy: quadratics exact, curvature carried outwards.
    Quadratic,
}

/// The order of the differences of `how`'s energy.
fn continuation_order(how: Continuation) -> usize {
    match how {
        Continuation::Linear => 2,
        Continuation::Quadratic => 3,
    }
}

/// The rectangle a mesh is to cover, mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cover {
    /// Its min x and min y, mm.
    pub min: [f64; 2],
    /// Its max x and max y, mm.
    pub max: [f64; 2],
}

impl Cover {
    /// The bounding square of the disc of `radius_mm` about the origin (a delta's print
    /// disc, `print_radius`).
    #[must_use]
    pub fn disc(radius_mm: f64) -> Self {
        Self {
            min: [-radius_mm; 2],
            max: [radius_mm; 2],
        }
    }
}

/// Nodes to add below and above `[lo, hi]` (spacing `h`) to reach `[want_lo, want_hi]`, and
/// the larger reach, mm.
fn pads(lo: f64, hi: f64, h: f64, want_lo: f64, want_hi: f64) -> ([usize; 2], f64) {
    let count = |d: f64| (d / h - 1e-9).ceil().max(0.0) as usize;
    let (below, above) = ((lo - want_lo).max(0.0), (want_hi - hi).max(0.0));
    ([count(below), count(above)], below.max(above))
}

/// `mesh` continued by whole node rows and columns until it covers `cover` (unchanged when
/// it already does), the added nodes by `how`.
///
/// # Errors
/// [`MeshError::Extent`] when `cover` is not a finite rectangle, or reaches beyond the
/// mesh by more than half the mesh's span on an axis (an extrapolation too far to trust);
/// [`MeshError::TooFew`] when the mesh has fewer than 3 rows or columns, or rows of
/// unequal length (its first row's length counts as the columns).
pub fn extend_mesh(mesh: &BedMesh, cover: Cover, how: Continuation) -> Result<ExtendedMesh, MeshError> {
    let (nx, ny) = (mesh.points.first().map_or(0, Vec::len), mesh.points.len());
    if nx < 3 || ny < 3 || mesh.points.iter().any(|r| r.len() != nx) {
        return Err(MeshError::TooFew {
            columns: nx,
            rows: ny,
            tolerance_mm: 0.0,
        });
    }
    let h = [0, 1].map(|a| (mesh.max[a] - mesh.min[a]) / ([nx, ny][a] - 1) as f64);
    let mut added = [[0; 2]; 2];
    let mut reach_mm = [0.0; 2];
    for a in 0..2 {
        check_cover(mesh, cover, a)?;
        let (p, reach) = pads(mesh.min[a], mesh.max[a], h[a], cover.min[a], cover.max[a]);
        let limit_mm = 0.5 * (mesh.max[a] - mesh.min[a]);
        if reach > limit_mm {
            return Err(MeshError::Extent {
                axis: ["x", "y"][a],
                reach_mm: reach,
                limit_mm,
            });
        }
        (added[a], reach_mm[a]) = (p, reach);
    }
    let points = continuation(&mesh.points, added, h, continuation_order(how));
    let min = [0, 1].map(|a| mesh.min[a] - h[a] * added[a][0] as f64);
    let max = [0, 1].map(|a| mesh.max[a] + h[a] * added[a][1] as f64);
    Ok(ExtendedMesh {
        mesh: BedMesh { min, max, points },
        added,
        reach_mm,
    })
}

/// A finite, non-empty cover along `axis`.
fn check_cover(mesh: &BedMesh, cover: Cover, axis: usize) -> Result<(), MeshError> {
    let (lo, hi) = (cover.min[axis], cover.max[axis]);
    if lo.is_finite() && hi.is_finite() && lo < hi {
        return Ok(());
    }
    Err(MeshError::Extent {
        axis: ["x", "y"][axis],
        reach_mm: if lo.is_finite() && hi.is_finite() {
            (mesh.min[axis] - lo).max(hi - mesh.max[axis])
        } else {
            f64::INFINITY
        },
        limit_mm: 0.5 * (mesh.max[axis] - mesh.min[axis]),
    })
}

/// The enlarged grid's heights: `points` held at their place, the added nodes the
/// minimiser of the thin-plate energy.
fn continuation(points: &[Vec<f64>], added: [[usize; 2]; 2], h: [f64; 2], order: usize) -> Vec<Vec<f64>> {
    let (nx, ny) = (points[0].len(), points.len());
    let (mx, my) = (nx + added[0][0] + added[0][1], ny + added[1][0] + added[1][1]);
    let held = |i: usize, j: usize| {
        let (i, j) = (i.checked_sub(added[0][0])?, j.checked_sub(added[1][0])?);
        points.get(j)?.get(i).copied()
    };
    let nodes: Vec<Option<f64>> = (0..my)
        .flat_map(|j| (0..mx).map(move |i| (i, j)))
        .map(|(i, j)| held(i, j))
        .collect();
    let free: Vec<usize> = (0..nodes.len()).filter(|&k| nodes[k].is_none()).collect();
    let mut z: Vec<f64> = nodes.iter().map(|v| v.unwrap_or(0.0)).collect();
    if !free.is_empty() {
        for (&k, v) in free
            .iter()
            .zip(solve_free(&roughness(mx, my, h, order), &z, &free).iter())
        {
            z[k] = *v;
        }
    }
    z.chunks(mx).map(<[f64]>::to_vec).collect()
}

/// z_u from P_uu z_u = −P_uf z_f (z holding 0 at the free nodes). P_uu is positive
/// definite as long as the held nodes determine the energy's null space (3 × 3 of them
/// at least for either order); should
/// Cholesky fail, a pseudo-inverse gives the minimum-norm minimiser.
fn solve_free(p: &DMatrix<f64>, z: &[f64], free: &[usize]) -> DVector<f64> {
    let zv = DVector::from_column_slice(z);
    let rhs = -(p * &zv);
    let b = DVector::from_iterator(free.len(), free.iter().map(|&k| rhs[k]));
    let puu = DMatrix::from_fn(free.len(), free.len(), |r, c| p[(free[r], free[c])]);
    match puu.clone().cholesky() {
        Some(chol) => chol.solve(&b),
        None => puu
            .svd(true, true)
            .solve(&b, 1e-12)
            .unwrap_or_else(|_| DVector::zeros(free.len())),
    }
}
