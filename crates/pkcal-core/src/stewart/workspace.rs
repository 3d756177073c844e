//! The Stewart platform's workspace, estimated on grids: the reachable positions at a fixed
//! orientation (by z slices, with their areas and the volume), and the reachable
//! orientations at a fixed position. "Reachable" is [`Mechanism::check_pose`] of the nominal
//! machine: every leg in its range, every joint within its cone, the condition number
//! within the singularity margin.
//!
//! The estimates are midpoint rules: each grid cell counts as reachable when its centre is,
//! so their error shrinks with the cell size (the boundary cells); refine the grid to check.

use super::Stewart;
use crate::mechanism::{Mechanism, Pose};
#[cfg(not(feature = "std"))]
use crate::prelude::*;

/// A grid over one coordinate: `count` cells of equal width over [min, max], evaluated at
/// their centres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    /// The lower end, mm or degrees.
    pub min: f64,
    /// The upper end, mm or degrees.
    pub max: f64,
    /// The number of cells, ≥ 1.
    pub count: usize,
}

impl Axis {
    /// The width of one cell (mm or degrees).
    #[must_use]
    pub fn step(&self) -> f64 {
        (self.max - self.min) / self.count.max(1) as f64
    }

    /// The centre of cell k.
    #[must_use]
    pub fn centre(&self, k: usize) -> f64 {
        self.min + (k as f64 + 0.5) * self.step()
    }

    fn centres(&self) -> impl Iterator<Item = f64> + '_ {
        (0..self.count).map(|k| self.centre(k))
    }
}

/// One z slice of the reachable positions at a fixed orientation.
#[derive(Debug, Clone, PartialEq)]
pub struct Slice {
    /// The height of the slice, mm.
    pub z: f64,
    /// Whether each (x, y) cell centre is reachable, row-major: `reachable[j * nx + i]` for
    /// x cell i and y cell j.
    pub reachable: Vec<bool>,
    /// The reachable area of the slice, mm² (reachable cells × cell area).
    pub area: f64,
}

/// The reachable positions at a fixed orientation, slice by slice.
#[derive(Debug, Clone, PartialEq)]
pub struct PositionWorkspace {
    /// The orientation [a, b, c], degrees (R = Rz(c)·Ry(b)·Rx(a)).
    pub orientation_deg: [f64; 3],
    /// One slice per z cell, in increasing z.
    pub slices: Vec<Slice>,
    /// The reachable volume, mm³ (the slices' areas × the z cell height).
    pub volume: f64,
}

/// The reachable positions of the nominal machine at a fixed orientation over the grid
/// `x × y × z` (mm): each z cell's centre is one slice.
#[must_use]
pub fn positions_at_orientation(
    machine: &Stewart,
    orientation_deg: [f64; 3],
    x: Axis,
    y: Axis,
    z: Axis,
) -> PositionWorkspace {
    let slices: Vec<Slice> = z
        .centres()
        .map(|zc| slice_at(machine, orientation_deg, x, y, zc))
        .collect();
    let volume = slices.iter().map(|s| s.area).sum::<f64>() * z.step();
    PositionWorkspace {
        orientation_deg,
        slices,
        volume,
    }
}

/// One slice at height z (mm) over the grid `x × y` (mm), at a fixed orientation (degrees).
#[must_use]
pub fn slice_at(machine: &Stewart, orientation_deg: [f64; 3], x: Axis, y: Axis, z: f64) -> Slice {
    let [a, b, c] = orientation_deg;
    let reachable: Vec<bool> = y
        .centres()
        .flat_map(|yc| x.centres().map(move |xc| Pose::<6>::new(xc, yc, z, a, b, c)))
        .map(|pose| machine.check_pose(&pose).is_ok())
        .collect();
    let cells = reachable.iter().filter(|r| **r).count();
    Slice {
        z,
        area: cells as f64 * x.step() * y.step(),
        reachable,
    }
}

/// The reachable orientations at a fixed position.
#[derive(Debug, Clone, PartialEq)]
pub struct OrientationWorkspace {
    /// The position [x, y, z], mm.
    pub position: [f64; 3],
    /// The reachable cell centres [a, b, c], degrees.
    pub reachable: Vec<[f64; 3]>,
    /// The number of cells of the grid.
    pub cells: usize,
    /// The reachable fraction of the grid's cells.
    pub fraction: f64,
    /// The reachable volume in angle space, degree³ (reachable cells × cell size); a
    /// measure of the RPY box, not of rotations (it is not the Haar measure).
    pub volume_deg3: f64,
}

/// The reachable orientations of the nominal machine at a fixed position (mm) over the
/// grid `a × b × c` (degrees).
#[must_use]
pub fn orientations_at_position(
    machine: &Stewart,
    position: [f64; 3],
    a: Axis,
    b: Axis,
    c: Axis,
) -> OrientationWorkspace {
    let [x, y, z] = position;
    let mut reachable = Vec::new();
    for ac in a.centres() {
        for bc in b.centres() {
            for cc in c.centres() {
                if machine.check_pose(&Pose::<6>::new(x, y, z, ac, bc, cc)).is_ok() {
                    reachable.push([ac, bc, cc]);
                }
            }
        }
    }
    let cells = a.count * b.count * c.count;
    OrientationWorkspace {
        position,
        fraction: reachable.len() as f64 / cells.max(1) as f64,
        volume_deg3: reachable.len() as f64 * a.step() * b.step() * c.step(),
        cells,
        reachable,
    }
}
