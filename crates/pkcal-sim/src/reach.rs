//! The reachable region of a machine on a section of its pose space: some pose axes vary
//! over a box, the others are held at a fixed pose (a Stewart platform's positions at one
//! orientation, or its orientations at one position). Which cells of a grid over the box
//! the nominal model admits (every limit of the kind: leg or carriage travel, joint
//! angles, singularity margin), the region's volume by the midpoint rule, its extent, and
//! the band of cells its boundary passes through, which bounds the estimate's error.

use pkcal_core::{Kind, Pose};
use rayon::prelude::*;

/// Cells per axis that a section may have at most (200³ = 8·10⁶ cells).
pub const MAX_CELLS_PER_AXIS: usize = 200;

/// A section of pose space: `axes` vary over `ranges` in `cells` equal cells each, every
/// other coordinate is held at `fixed`'s.
#[derive(Debug, Clone, PartialEq)]
pub struct Section<const M: usize> {
    /// The varied pose axes (indices into the pose), each at most once.
    pub axes: Vec<usize>,
    /// `[min, max]` of each varied axis (the axis' unit), min < max.
    pub ranges: Vec<[f64; 2]>,
    /// Cells per varied axis, 1 ..= [`MAX_CELLS_PER_AXIS`].
    pub cells: usize,
    /// The pose whose other coordinates are held.
    pub fixed: Pose<M>,
}

/// What is wrong with a section.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SectionError {
    /// No axis, or more than three, or an axis twice or out of the pose.
    #[error("a section varies 1 to 3 distinct pose axes of the {m}; got {axes:?}")]
    Axes {
        /// The axes given.
        axes: Vec<usize>,
        /// The pose's dimension.
        m: usize,
    },
    /// A range that is not finite or not increasing.
    #[error("the range of pose axis {axis} is [{min}, {max}]: it must be finite with min < max")]
    Range {
        /// The axis.
        axis: usize,
        /// Its minimum.
        min: f64,
        /// Its maximum.
        max: f64,
    },
    /// Too few or too many cells.
    #[error("{cells} cells per axis: a section has 1 to {MAX_CELLS_PER_AXIS}")]
    Cells {
        /// The cells per axis given.
        cells: usize,
    },
}

/// The admissible part of a section.
#[derive(Debug, Clone, PartialEq)]
pub struct Reach {
    /// Cells per varied axis.
    pub cells: usize,
    /// Each varied axis' cell width (its unit).
    pub cell_size: Vec<f64>,
    /// Cells in the section.
    pub total: usize,
    /// Cells whose centre the machine admits.
    pub admissible: usize,
    /// The region's volume (length, area or volume in the varied axes' units): admissible
    /// cells × the cell's volume.
    pub volume: f64,
    /// The volume of the cells that have a face neighbour of the other kind (admissible
    /// beside inadmissible): the region's boundary passes through them, so for a boundary
    /// smoother than a cell the estimate is within about half of this of the true volume.
    pub boundary_band: f64,
    /// Whether an admissible cell lies on the section's edge: then the region may extend
    /// beyond the box and `volume` is that of its part inside.
    pub touches_box: bool,
    /// Per varied axis, the smallest and largest admissible cell centre (`None`: empty).
    pub extent: Vec<Option<[f64; 2]>>,
}

impl<const M: usize> Section<M> {
    /// Checks the section's axes, ranges and cell count.
    ///
    /// # Errors
    /// The first thing that is wrong.
    pub fn validate(&self) -> Result<(), SectionError> {
        let distinct = self
            .axes
            .iter()
            .enumerate()
            .all(|(i, a)| !self.axes[..i].contains(a));
        if self.axes.is_empty() || self.axes.len() > 3 || !distinct || self.axes.iter().any(|&a| a >= M) {
            return Err(SectionError::Axes {
                axes: self.axes.clone(),
                m: M,
            });
        }
        if self.ranges.len() != self.axes.len() {
            return Err(SectionError::Axes {
                axes: self.axes.clone(),
                m: M,
            });
        }
        for (&axis, &[min, max]) in self.axes.iter().zip(&self.ranges) {
            if !(min.is_finite() && max.is_finite() && min < max) {
                return Err(SectionError::Range { axis, min, max });
            }
        }
        if self.cells == 0 || self.cells > MAX_CELLS_PER_AXIS {
            return Err(SectionError::Cells { cells: self.cells });
        }
        Ok(())
    }

    /// Cells in the section.
    #[must_use]
    pub fn len(&self) -> usize {
        self.cells.pow(self.axes.len() as u32)
    }

    /// Whether the section has no cell (never, once validated).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Each varied axis' cell width.
    #[must_use]
    pub fn cell_size(&self) -> Vec<f64> {
        self.ranges
            .iter()
            .map(|[a, b]| (b - a) / self.cells as f64)
            .collect()
    }

    /// The grid index of cell `flat` along each varied axis (the first varies fastest).
    #[must_use]
    pub fn index(&self, flat: usize) -> Vec<usize> {
        let mut rest = flat;
        (0..self.axes.len())
            .map(|_| {
                let i = rest % self.cells;
                rest /= self.cells;
                i
            })
            .collect()
    }

    /// The pose at the centre of cell `flat`.
    #[must_use]
    pub fn centre(&self, flat: usize) -> Pose<M> {
        let mut pose = self.fixed;
        for (k, i) in self.index(flat).into_iter().enumerate() {
            let [min, max] = self.ranges[k];
            pose[self.axes[k]] = min + (max - min) * (i as f64 + 0.5) / self.cells as f64;
        }
        pose
    }

    /// The cells that share a face with cell `flat`.
    fn neighbours(&self, flat: usize) -> impl Iterator<Item = usize> + '_ {
        let index = self.index(flat);
        (0..self.axes.len()).flat_map(move |k| {
            let stride = self.cells.pow(k as u32);
            let i = index[k];
            let down = (i > 0).then(|| flat - stride);
            let up = (i + 1 < self.cells).then(|| flat + stride);
            down.into_iter().chain(up)
        })
    }
}

/// Which cells of `section` `machine` admits (its `check_pose`), in cell order.
///
/// # Errors
/// The section's fault, if it has one.
pub fn admissible_cells<K, const N: usize, const M: usize>(
    machine: &K,
    section: &Section<M>,
) -> Result<Vec<bool>, SectionError>
where
    K: Kind<N, M> + Sync,
{
    section.validate()?;
    Ok((0..section.len())
        .into_par_iter()
        .map(|flat| machine.check_pose(&section.centre(flat)).is_ok())
        .collect())
}

/// The admissible region of `section` for `machine`.
///
/// # Errors
/// The section's fault, if it has one.
pub fn reach<K, const N: usize, const M: usize>(
    machine: &K,
    section: &Section<M>,
) -> Result<Reach, SectionError>
where
    K: Kind<N, M> + Sync,
{
    let inside = admissible_cells(machine, section)?;
    Ok(summarise(section, &inside))
}

/// Which faces of the section's box an admissible cell touches: `[lower, upper]` per
/// varied axis.
#[must_use]
pub fn touched_faces<const M: usize>(section: &Section<M>, inside: &[bool]) -> Vec<[bool; 2]> {
    let mut faces = vec![[false; 2]; section.axes.len()];
    for c in (0..inside.len()).filter(|&c| inside[c]) {
        for (k, i) in section.index(c).into_iter().enumerate() {
            faces[k][0] |= i == 0;
            faces[k][1] |= i + 1 == section.cells;
        }
    }
    faces
}

/// The admissible region of `section` with its box widened until it holds the region:
/// each face that an admissible cell touches moves out by half its axis' width (never
/// beyond `limits`, `[min, max]` per varied axis), for at most `rounds` rounds. The cell
/// count stays, so the cells grow with the box. Returns the final section and its region;
/// the region's `touches_box` says whether it still reaches a face (at a limit, or after
/// the last round).
///
/// # Errors
/// The section's fault, if it has one.
pub fn reach_enclosed<K, const N: usize, const M: usize>(
    machine: &K,
    section: &Section<M>,
    limits: &[[f64; 2]],
    rounds: usize,
) -> Result<(Section<M>, Reach), SectionError>
where
    K: Kind<N, M> + Sync,
{
    let mut section = section.clone();
    for _ in 0..rounds {
        let inside = admissible_cells(machine, &section)?;
        let widened = widen(&section, &touched_faces(&section, &inside), limits);
        if widened == section.ranges {
            let wide_reach = summarise(&section, &inside);
            return tighten(machine, section, wide_reach);
        }
        section.ranges = widened;
    }
    let result = reach(machine, &section)?;
    Ok((section, result))
}

/// A region that touches no face, re-estimated on the box of its extent plus a margin of
/// one and a half cells: the same cells, finer. Kept only if the region still touches no
/// face of the tighter box (else the wider estimate stands).
fn tighten<K, const N: usize, const M: usize>(
    machine: &K,
    wide: Section<M>,
    wide_reach: Reach,
) -> Result<(Section<M>, Reach), SectionError>
where
    K: Kind<N, M> + Sync,
{
    let ranges: Option<Vec<[f64; 2]>> = wide_reach
        .extent
        .iter()
        .zip(&wide_reach.cell_size)
        .zip(&wide.ranges)
        .map(|((e, cell), &[min, max])| {
            e.map(|[lo, hi]| [(lo - 1.5 * cell).max(min), (hi + 1.5 * cell).min(max)])
        })
        .collect();
    let Some(ranges) = ranges else {
        return Ok((wide, wide_reach));
    };
    let tight = Section {
        ranges,
        ..wide.clone()
    };
    let tight_reach = reach(machine, &tight)?;
    if tight_reach.touches_box {
        return Ok((wide, wide_reach));
    }
    Ok((tight, tight_reach))
}

/// The section's ranges with each touched face moved out by half the axis' width, within
/// `limits`.
fn widen<const M: usize>(section: &Section<M>, faces: &[[bool; 2]], limits: &[[f64; 2]]) -> Vec<[f64; 2]> {
    section
        .ranges
        .iter()
        .zip(faces)
        .enumerate()
        .map(|(k, (&[min, max], &[low, high]))| {
            let step = 0.5 * (max - min);
            let [lo_limit, hi_limit] = limits
                .get(k)
                .copied()
                .unwrap_or([f64::NEG_INFINITY, f64::INFINITY]);
            let lo = if low {
                (min - step).max(lo_limit).min(min)
            } else {
                min
            };
            let hi = if high {
                (max + step).min(hi_limit).max(max)
            } else {
                max
            };
            [lo, hi]
        })
        .collect()
}

/// The region's figures from the admissibility of each cell.
#[must_use]
pub fn summarise<const M: usize>(section: &Section<M>, inside: &[bool]) -> Reach {
    let cell_size = section.cell_size();
    let cell_volume: f64 = cell_size.iter().product();
    let admissible = inside.iter().filter(|&&a| a).count();
    let boundary = (0..inside.len())
        .filter(|&c| section.neighbours(c).any(|n| inside[n] != inside[c]))
        .count();
    let touches_box = touched_faces(section, inside).iter().flatten().any(|&t| t);
    Reach {
        cells: section.cells,
        cell_size,
        total: inside.len(),
        admissible,
        volume: admissible as f64 * cell_volume,
        boundary_band: boundary as f64 * cell_volume,
        touches_box,
        extent: extent(section, inside),
    }
}

/// Per varied axis, the smallest and largest admissible cell centre.
fn extent<const M: usize>(section: &Section<M>, inside: &[bool]) -> Vec<Option<[f64; 2]>> {
    let mut out: Vec<Option<[f64; 2]>> = vec![None; section.axes.len()];
    for c in (0..inside.len()).filter(|&c| inside[c]) {
        let pose = section.centre(c);
        for (k, &axis) in section.axes.iter().enumerate() {
            let v = pose[axis];
            out[k] = Some(out[k].map_or([v, v], |[a, b]| [a.min(v), b.max(v)]));
        }
    }
    out
}

#[cfg(test)]
mod tests;
