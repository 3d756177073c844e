//! A bed mesh evaluated as Klipper evaluates it (`klippy/extras/bed_mesh.py`, `ZMesh`):
//! the probed table is first upsampled to `pps` extra points per segment on each axis
//! (the profiles pkcal writes: 2, Klipper's default), rows then columns, by Klipper's
//! cardinal spline of tension 0.2 (`bicubic`, at least 4 probes per axis) or by Lagrange
//! polynomials through all probes of the row or column (`lagrange`, 3 on either axis);
//! the height at (x, y) is then the bilinear interpolation of the upsampled table,
//! coordinates clamped to the mesh's rectangle (outside it, the edge's value).

use crate::{BedMesh, MeshError};

/// Klipper's default points added per mesh segment (`mesh_pps`).
pub const KLIPPER_PPS: usize = 2;
/// Klipper's default bicubic tension.
pub const KLIPPER_TENSION: f64 = 0.2;

/// The upsampled table of a [`BedMesh`] and its rectangle.
#[derive(Debug, Clone, PartialEq)]
pub struct ZMesh {
    min: [f64; 2],
    step: [f64; 2],
    /// Heights, mm: `table[row][column]`.
    table: Vec<Vec<f64>>,
}

/// The four control points and the parameter t of the segment around upsampled index
/// `k` of a line of `n` points (every `mult`-th probed): Klipper's `_get_x_ctl_pts`, the
/// first and last segments repeating their end point.
fn control(line: &[f64], k: usize, mult: usize) -> ([f64; 4], f64) {
    let seg = (k / mult).min((line.len() - 1) / mult - 1);
    let i = seg * mult;
    let last = line.len() - 1;
    let at = |j: isize| line[j.clamp(0, last as isize) as usize];
    let i = i as isize;
    let m = mult as isize;
    let t = (k as isize - i) as f64 / mult as f64;
    ([at(i - m), at(i), at(i + m), at(i + 2 * m)], t)
}

/// Klipper's cardinal spline (`_cardinal_spline`): Hermite between p1 and p2 with tangents
/// tension × (p2 − p0) and tension × (p3 − p1).
fn cardinal(p: [f64; 4], t: f64, tension: f64) -> f64 {
    let (t2, t3) = (t * t, t * t * t);
    let (m1, m2) = (tension * (p[2] - p[0]), tension * (p[3] - p[1]));
    p[1] * (2.0 * t3 - 3.0 * t2 + 1.0)
        + p[2] * (-2.0 * t3 + 3.0 * t2)
        + m1 * (t3 - 2.0 * t2 + t)
        + m2 * (t3 - t2)
}

/// The Lagrange polynomial through the probed points of `line` (every `mult`-th), at
/// upsampled index `k`.
fn lagrange(line: &[f64], k: usize, mult: usize) -> f64 {
    let nodes: Vec<usize> = (0..line.len()).step_by(mult).collect();
    nodes
        .iter()
        .map(|&i| {
            let w: f64 = nodes
                .iter()
                .filter(|&&j| j != i)
                .map(|&j| (k as f64 - j as f64) / (i as f64 - j as f64))
                .product();
            line[i] * w
        })
        .sum()
}

/// Fills the non-probed points of one line of the upsampled table.
fn fill(line: &mut [f64], mult: usize, bicubic: bool) {
    let probed = line.to_vec();
    for k in (0..line.len()).filter(|k| k % mult != 0) {
        line[k] = if bicubic {
            let (p, t) = control(&probed, k, mult);
            cardinal(p, t, KLIPPER_TENSION)
        } else {
            lagrange(&probed, k, mult)
        };
    }
}

impl ZMesh {
    /// Upsamples `mesh` as Klipper does with its default `mesh_pps` 2 and tension 0.2;
    /// `bicubic` when both axes have at least 4 probes, else `lagrange` (the algorithm
    /// [`crate::klipper_profile`] writes).
    ///
    /// # Errors
    /// [`MeshError::TooFew`] when the mesh has fewer than 3 rows or 3 columns (its
    /// shortest row counts), as Klipper requires.
    pub fn new(mesh: &BedMesh) -> Result<Self, MeshError> {
        let rows = mesh.points.len();
        let columns = mesh.points.iter().map(Vec::len).min().unwrap_or(0);
        if rows < 3 || columns < 3 {
            return Err(MeshError::TooFew {
                columns,
                rows,
                tolerance_mm: 0.0,
            });
        }
        let mult = KLIPPER_PPS + 1;
        let bicubic = rows.min(columns) >= 4;
        let (nx, ny) = ((columns - 1) * mult + 1, (rows - 1) * mult + 1);
        let mut table = vec![vec![0.0; nx]; ny];
        for (j, row) in mesh.points.iter().enumerate() {
            for (i, z) in row.iter().take(columns).enumerate() {
                table[j * mult][i * mult] = *z;
            }
            fill(&mut table[j * mult], mult, bicubic);
        }
        for x in 0..nx {
            let mut column: Vec<f64> = table.iter().map(|r| r[x]).collect();
            fill(&mut column, mult, bicubic);
            for (r, z) in table.iter_mut().zip(column) {
                r[x] = z;
            }
        }
        let step = [
            (mesh.max[0] - mesh.min[0]) / (nx - 1) as f64,
            (mesh.max[1] - mesh.min[1]) / (ny - 1) as f64,
        ];
        Ok(Self {
            min: mesh.min,
            step,
            table,
        })
    }

    /// The upsampled heights, mm: `[row][column]`, row 0 at the mesh's min y.
    #[must_use]
    pub fn table(&self) -> &[Vec<f64>] {
        &self.table
    }

    /// The mesh's height at (x, y), mm (Klipper's `calc_z`): bilinear in the upsampled
    /// table, clamped to its rectangle.
    #[must_use]
    pub fn z_at(&self, x: f64, y: f64) -> f64 {
        let (tx, i) = self.index(x, 0, self.table[0].len());
        let (ty, j) = self.index(y, 1, self.table.len());
        let t = &self.table;
        let lerp = |t: f64, a: f64, b: f64| (1.0 - t) * a + t * b;
        lerp(
            ty,
            lerp(tx, t[j][i], t[j][i + 1]),
            lerp(tx, t[j + 1][i], t[j + 1][i + 1]),
        )
    }

    /// Klipper's `_get_linear_index`: the cell (clamped to the table) and t in it (clamped
    /// to [0, 1]).
    fn index(&self, coord: f64, axis: usize, count: usize) -> (f64, usize) {
        let u = (coord - self.min[axis]) / self.step[axis];
        let i = (u.floor().max(0.0) as usize).min(count - 2);
        ((u - i as f64).clamp(0.0, 1.0), i)
    }
}
