//! A Klipper `[bed_mesh]` profile from probe residuals.
//!
//! Each probe gives where the nozzle was in XY (mm) and the bed's height there (mm): the
//! probe's z after the model minus its measured z, so that Klipper, which adds the mesh
//! height to every commanded z, lifts the nozzle where the bed is high. The probes must
//! lie on a grid: their x values fall into columns and their y values into rows, each
//! within the grid tolerance of its column's (row's) mean, the columns (rows) evenly
//! spaced to that tolerance, at least 3 of each (Klipper's minimum), at most one probe per
//! cell. A row may lack cells at its ends only (a round bed, as Klipper's own round-bed
//! mesh), which are filled with the row's end values as Klipper fills them; a hole inside
//! a row or an empty row is refused.
//!
//! The profile is written as SAVE_CONFIG stores it (Klipper's `klippy/extras/bed_mesh.py`,
//! `ProfileManager.save_profile`, profile version 1): `#*# [bed_mesh NAME]`, `version`,
//! `points` (one line per row from min_y up, x from min_x, `%.6f` separated by `, `),
//! then `min_x`, `max_x`, `min_y`, `max_y`, `x_count`, `y_count`, `mesh_x_pps`,
//! `mesh_y_pps`, `algo`, `tension`. Interpolation: Klipper's defaults (2 points per
//! segment, tension 0.2), `bicubic` with at least 4 probes per axis, `lagrange` with 3
//! (Klipper's bicubic needs 4 and its lagrange at most 6).

use core::fmt::Write as _;

/// One probe: nozzle XY (mm), the bed's height there (mm) and its 1-based file line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshProbe {
    /// x, mm.
    pub x: f64,
    /// y, mm.
    pub y: f64,
    /// The bed's height above the model's bed, mm.
    pub z: f64,
    /// The line of the probe in its file.
    pub line: usize,
}

/// A bed mesh on a regular grid.
#[derive(Debug, Clone, PartialEq)]
pub struct BedMesh {
    /// The first column's and row's coordinates, mm.
    pub min: [f64; 2],
    /// The last column's and row's coordinates, mm.
    pub max: [f64; 2],
    /// Heights, mm: `points[row][column]`, row 0 at `min[1]`, column 0 at `min[0]`.
    pub points: Vec<Vec<f64>>,
}

/// Why the probes are not a grid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    /// Fewer than 3 distinct columns or rows.
    #[error(
        "the probes form {columns} column(s) and {rows} row(s) (grid tolerance {tolerance_mm} mm): a Klipper mesh needs at least 3 of each"
    )]
    TooFew {
        /// Columns found.
        columns: usize,
        /// Rows found.
        rows: usize,
        /// The grid tolerance, mm.
        tolerance_mm: f64,
    },
    /// A probe off its column or row, or columns or rows unevenly spaced.
    #[error(
        "line {line}: the probe at x = {x:.4}, y = {y:.4} mm is {off_mm:.4} mm off the grid's {what} (tolerance {tolerance_mm} mm): the probes are not a grid"
    )]
    OffGrid {
        /// The probe's line.
        line: usize,
        /// Its x, mm.
        x: f64,
        /// Its y, mm.
        y: f64,
        /// `column`, `row`, `evenly spaced columns` or `evenly spaced rows`.
        what: &'static str,
        /// How far off, mm.
        off_mm: f64,
        /// The grid tolerance, mm.
        tolerance_mm: f64,
    },
    /// Two probes in one cell.
    #[error("lines {first} and {second}: two probes in the grid cell at x = {x:.4}, y = {y:.4} mm")]
    Repeated {
        /// The first probe's line.
        first: usize,
        /// The second's.
        second: usize,
        /// The cell's x, mm.
        x: f64,
        /// The cell's y, mm.
        y: f64,
    },
    /// A row with a hole inside it, or without any probe.
    #[error(
        "the grid row at y = {y:.4} mm has no probe at x = {x:.4} mm between probed cells (only a round bed's row ends may be missing)"
    )]
    Hole {
        /// The row's y, mm.
        y: f64,
        /// The missing cell's x, mm.
        x: f64,
    },
    /// Probes on one line: no smooth surface through them is determined.
    #[error(
        "the {probes} probes lie on one line in XY: a smoothed mesh needs probes that span the bed (use --mesh-smoothing none)"
    )]
    Collinear {
        /// The number of probes.
        probes: usize,
    },
    /// The rectangle a mesh is to be continued to is not a finite rectangle, or reaches too
    /// far beyond the mesh.
    #[error(
        "the mesh would be continued {reach_mm:.1} mm beyond its nodes along {axis}, more than the limit of {limit_mm:.1} mm (half the probed span): probe closer to the print area's edge (or give --mesh-extent probes)"
    )]
    Extent {
        /// `x` or `y`.
        axis: &'static str,
        /// How far beyond the mesh's rectangle, mm (infinite for a cover that is not finite).
        reach_mm: f64,
        /// The limit, mm: half the mesh's span on that axis.
        limit_mm: f64,
    },
}

/// Groups sorted coordinates: a new group where the gap exceeds `tolerance`. Returns the
/// group means and sizes.
fn clusters(mut values: Vec<f64>, tolerance: f64) -> Vec<(f64, usize)> {
    values.sort_by(f64::total_cmp);
    let mut groups: Vec<(f64, usize)> = Vec::new();
    let mut last = f64::NEG_INFINITY;
    for v in values {
        match groups.last_mut() {
            Some((sum, n)) if v - last <= tolerance => {
                *sum += v;
                *n += 1;
            }
            _ => groups.push((v, 1)),
        }
        last = v;
    }
    groups.into_iter().map(|(sum, n)| (sum / n as f64, n)).collect()
}

/// Which group to blame for uneven spacing: the smallest when the sizes differ (a stray
/// probe makes its own group), else the first off the even spacing.
fn culprit(groups: &[(f64, usize)], first_off: usize) -> usize {
    let smallest = (0..groups.len())
        .min_by_key(|&i| groups[i].1)
        .unwrap_or(first_off);
    if groups[smallest].1 < groups.iter().map(|g| g.1).max().unwrap_or(0) {
        smallest
    } else {
        first_off
    }
}

/// The index of the nearest centre and the distance to it.
fn nearest(centres: &[f64], v: f64) -> (usize, f64) {
    centres
        .iter()
        .enumerate()
        .map(|(i, c)| (i, (v - c).abs()))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((0, f64::INFINITY))
}

/// Checks that the centres are evenly spaced; returns the first and last.
fn even(centres: &[f64], tolerance: f64) -> Result<(f64, f64), (usize, f64)> {
    let (first, last) = (centres[0], centres[centres.len() - 1]);
    let step = (last - first) / (centres.len() - 1) as f64;
    for (i, c) in centres.iter().enumerate() {
        let off = (c - (first + step * i as f64)).abs();
        if off > tolerance {
            return Err((i, off));
        }
    }
    Ok((first, last))
}

/// The probes sorted into the cells of their grid.
pub(crate) struct Cells<'a> {
    /// The first column's and row's coordinates, mm.
    pub(crate) min: [f64; 2],
    /// The last column's and row's coordinates, mm.
    pub(crate) max: [f64; 2],
    /// The columns' x, mm.
    pub(crate) xs: Vec<f64>,
    /// The rows' y, mm.
    pub(crate) ys: Vec<f64>,
    /// `cells[row][column]`: the probe there, if any.
    pub(crate) cells: Vec<Vec<Option<&'a MeshProbe>>>,
}

/// The probes as a grid, within `tolerance_mm`.
///
/// # Errors
/// [`MeshError`] naming the probe's line: not a grid, too few rows or columns, two probes
/// in a cell, a hole inside a row.
pub fn grid_mesh(probes: &[MeshProbe], tolerance_mm: f64) -> Result<BedMesh, MeshError> {
    let grid = grid_cells(probes, tolerance_mm)?;
    let points = grid
        .cells
        .iter()
        .zip(&grid.ys)
        .map(|(row, &y)| fill_row(row, &grid.xs, y))
        .collect::<Result<_, _>>()?;
    Ok(BedMesh {
        min: grid.min,
        max: grid.max,
        points,
    })
}

/// The probes sorted into grid cells, within `tolerance_mm` (no check for holes).
///
/// # Errors
/// [`MeshError`] naming the probe's line: not a grid, too few rows or columns, two probes
/// in a cell.
pub(crate) fn grid_cells(probes: &[MeshProbe], tolerance_mm: f64) -> Result<Cells<'_>, MeshError> {
    let x_groups = clusters(probes.iter().map(|p| p.x).collect(), tolerance_mm);
    let y_groups = clusters(probes.iter().map(|p| p.y).collect(), tolerance_mm);
    let xs: Vec<f64> = x_groups.iter().map(|g| g.0).collect();
    let ys: Vec<f64> = y_groups.iter().map(|g| g.0).collect();
    if xs.len() < 3 || ys.len() < 3 {
        return Err(MeshError::TooFew {
            columns: xs.len(),
            rows: ys.len(),
            tolerance_mm,
        });
    }
    let off = |p: &MeshProbe, what, off_mm| MeshError::OffGrid {
        line: p.line,
        x: p.x,
        y: p.y,
        what,
        off_mm,
        tolerance_mm,
    };
    let mut cells: Vec<Vec<Option<&MeshProbe>>> = vec![vec![None; xs.len()]; ys.len()];
    for p in probes {
        let (i, dx) = nearest(&xs, p.x);
        let (j, dy) = nearest(&ys, p.y);
        if dx > tolerance_mm {
            return Err(off(p, "column", dx));
        }
        if dy > tolerance_mm {
            return Err(off(p, "row", dy));
        }
        if let Some(q) = cells[j][i] {
            return Err(MeshError::Repeated {
                first: q.line,
                second: p.line,
                x: xs[i],
                y: ys[j],
            });
        }
        cells[j][i] = Some(p);
    }
    let at = |axis: usize, index: usize| {
        let p = cells.iter().flatten().flatten().find(|p| {
            nearest(
                if axis == 0 { &xs } else { &ys },
                if axis == 0 { p.x } else { p.y },
            )
            .0 == index
        });
        p.copied().copied()
    };
    let (min_x, max_x) = even(&xs, tolerance_mm).map_err(|(i, d)| {
        let p = at(0, culprit(&x_groups, i)).unwrap_or(probes[0]);
        off(&p, "evenly spaced columns", d)
    })?;
    let (min_y, max_y) = even(&ys, tolerance_mm).map_err(|(j, d)| {
        let p = at(1, culprit(&y_groups, j)).unwrap_or(probes[0]);
        off(&p, "evenly spaced rows", d)
    })?;
    Ok(Cells {
        min: [min_x, min_y],
        max: [max_x, max_y],
        xs,
        ys,
        cells,
    })
}

/// A row's heights, its missing end cells given the nearest probed value.
fn fill_row(row: &[Option<&MeshProbe>], xs: &[f64], y: f64) -> Result<Vec<f64>, MeshError> {
    let first = row
        .iter()
        .position(Option::is_some)
        .ok_or(MeshError::Hole { y, x: xs[0] })?;
    let last = row.iter().rposition(Option::is_some).unwrap_or(first);
    if let Some(hole) = (first..=last).find(|&i| row[i].is_none()) {
        return Err(MeshError::Hole { y, x: xs[hole] });
    }
    Ok((0..row.len())
        .map(|i| row[i.clamp(first, last)].map_or(0.0, |p| p.z))
        .collect())
}

/// The mesh as a SAVE_CONFIG `[bed_mesh NAME]` block (every line prefixed `#*# `).
pub fn klipper_profile(mesh: &BedMesh, name: &str) -> String {
    let (columns, rows) = (mesh.points[0].len(), mesh.points.len());
    let algo = if columns.min(rows) >= 4 {
        "bicubic"
    } else {
        "lagrange"
    };
    let mut out = format!("#*# [bed_mesh {name}]\n#*# version = 1\n#*# points =\n");
    for row in &mesh.points {
        let values: Vec<String> = row.iter().map(|z| format!("{z:.6}")).collect();
        let _ = writeln!(out, "#*# \t  {}", values.join(", "));
    }
    let _ = write!(
        out,
        "#*# min_x = {:?}\n#*# max_x = {:?}\n#*# min_y = {:?}\n#*# max_y = {:?}\n\
         #*# x_count = {columns}\n#*# y_count = {rows}\n#*# mesh_x_pps = 2\n#*# mesh_y_pps = 2\n\
         #*# algo = {algo}\n#*# tension = 0.2\n",
        micrometres(mesh.min[0]),
        micrometres(mesh.max[0]),
        micrometres(mesh.min[1]),
        micrometres(mesh.max[1])
    );
    out
}

/// A coordinate rounded to 1 µm (written in its shortest form, as Python's `str` would).
fn micrometres(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}
