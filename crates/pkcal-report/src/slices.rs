//! Figures of error fields in horizontal slices z = const, for kinds whose pose starts with
//! x, y, z (mm) and may go on with orientation angles (degrees): the linear delta's bed
//! error and XY error vectors, the Stewart platform's position and orientation errors.
//!
//! The builders take generic data ([`Slice`]: points of a slice with an error vector
//! each) and name no mechanism; [`crate::sampling`] fills slices from a machine.

use crate::figure::{Figure, Heat, Series, SeriesStyle};

const GREY: (u8, u8, u8) = (90, 90, 90);
const INK: (u8, u8, u8) = (20, 20, 20);
const KEY: (u8, u8, u8) = (200, 40, 40);

/// Width over height of a figure's plot area (the report's 900 × 560 and `plot`'s
/// 1000 × 620, less the axes, and the colour bar when there is one): the axis ranges are
/// widened to it so that a disc is drawn round.
const ASPECT_HEAT: f64 = 1.5;
const ASPECT_PLAIN: f64 = 1.7;

/// Where the points of a slice are.
#[derive(Debug, Clone, PartialEq)]
pub enum Layout {
    /// A grid of cell centres, mm: row by row, x fastest.
    Grid {
        /// Cell centres along x, mm.
        xs: Vec<f64>,
        /// Cell centres along y, mm.
        ys: Vec<f64>,
    },
    /// Scattered points (x, y), mm (measured poses).
    Points(Vec<(f64, f64)>),
}

/// The errors over one horizontal slice.
#[derive(Debug, Clone, PartialEq)]
pub struct Slice {
    /// The slice's height, mm.
    pub z: f64,
    /// Where the points are.
    pub layout: Layout,
    /// The error vector at each point, in the pose's units (x, y, z in mm, then any angles
    /// in degrees); `None` where there is no value (outside the workspace, a failed
    /// solve), NaN for a coordinate that was not measured.
    pub errors: Vec<Option<Vec<f64>>>,
    /// The admissible region's boundary at this height (a closed polygon, mm); empty when
    /// not known.
    pub outline: Vec<(f64, f64)>,
}

impl Slice {
    /// The (x, y) of each point, mm, in the order of [`Slice::errors`].
    #[must_use]
    pub fn positions(&self) -> Vec<(f64, f64)> {
        match &self.layout {
            Layout::Grid { xs, ys } => ys.iter().flat_map(|y| xs.iter().map(move |x| (*x, *y))).collect(),
            Layout::Points(p) => p.clone(),
        }
    }

    /// The values `value` gives at the points (`None` where it gives none or not finite).
    pub fn values(&self, value: impl Fn(&[f64]) -> Option<f64>) -> Vec<Option<f64>> {
        self.errors
            .iter()
            .map(|e| e.as_deref().and_then(&value).filter(|v| v.is_finite()))
            .collect()
    }
}

/// The z component (index 2) of an error vector, µm.
#[must_use]
pub fn z_error_um(e: &[f64]) -> Option<f64> {
    e.get(2).map(|v| v * 1e3)
}

/// The length of the orientation part (indices 3..6, a rotation vector in degrees) of an
/// error vector: the angle of the rotation error, degrees.
#[must_use]
pub fn orientation_error_deg(e: &[f64]) -> Option<f64> {
    (e.len() >= 6).then(|| e[3..6].iter().map(|v| v * v).sum::<f64>().sqrt())
}

/// The (x, y) components of an error vector, mm, when both are present.
fn xy_of(e: &[f64]) -> Option<(f64, f64)> {
    let (x, y) = (*e.first()?, *e.get(1)?);
    (x.is_finite() && y.is_finite()).then_some((x, y))
}

/// A heat map of `value` over a slice, with the colour bar labelled `label` (with its
/// unit): grid cells on a grid (cells without a value left blank), coloured discs at
/// scattered points; the admissible region's outline over it.
pub fn heat_figure(
    title: &str,
    slice: &Slice,
    label: &str,
    floor: f64,
    value: impl Fn(&[f64]) -> Option<f64>,
) -> Figure {
    let values = slice.values(value);
    let heat = match &slice.layout {
        Layout::Grid { xs, ys } => Heat {
            xs: xs.clone(),
            ys: ys.clone(),
            values,
            label: label.into(),
            points: Vec::new(),
            floor,
        },
        Layout::Points(p) => Heat {
            xs: Vec::new(),
            ys: Vec::new(),
            values: Vec::new(),
            label: label.into(),
            points: p.iter().zip(values).filter_map(|(p, v)| Some((*p, v?))).collect(),
            floor,
        },
    };
    let mut f = Figure::new(title, "x (mm)", "y (mm)");
    f.heat = Some(heat);
    push_outline(&mut f, slice);
    equal_aspect(f.fit(), ASPECT_HEAT)
}

/// The smallest colour-scale span of a z error map, µm.
pub const Z_FLOOR_UM: f64 = 0.01;
/// The smallest colour-scale span of an orientation error map, degrees.
pub const ANGLE_FLOOR_DEG: f64 = 1e-5;
/// XY errors below this (mm, 1 nm) are rounding: no arrows are drawn.
pub const XY_FLOOR_MM: f64 = 1e-6;

/// The bed error (or the z error at any height): z error in µm over the slice, on a colour
/// scale at least [`Z_FLOOR_UM`] wide.
#[must_use]
pub fn z_error_figure(title: &str, slice: &Slice) -> Figure {
    heat_figure(title, slice, "z error (µm)", Z_FLOOR_UM, z_error_um)
}

/// The magnitude of the orientation error (the rotation angle, degrees) over the slice, on
/// a colour scale at least [`ANGLE_FLOOR_DEG`] wide.
#[must_use]
pub fn orientation_error_figure(title: &str, slice: &Slice) -> Figure {
    heat_figure(
        title,
        slice,
        "|orientation error| (°)",
        ANGLE_FLOOR_DEG,
        orientation_error_deg,
    )
}

/// The largest |(ex, ey)| over a slice, mm.
#[must_use]
pub fn longest_xy(slice: &Slice) -> f64 {
    slice
        .errors
        .iter()
        .flatten()
        .filter_map(|e| xy_of(e))
        .map(|(x, y)| x.hypot(y))
        .fold(0.0, f64::max)
}

/// The largest 1-2-5 number (1, 2, 5 × 10ⁿ) not above `v` (> 0).
#[must_use]
pub fn nice_below(v: f64) -> f64 {
    let decade = 10f64.powf(v.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * decade)
        .find(|c| *c <= v * (1.0 + 1e-12))
        .unwrap_or(decade)
}

/// XY error vectors over a slice (a quiver plot): each arrow starts at its point and
/// shows (ex, ey) magnified so that the longest is 0.9 of the grid spacing (8 % of the
/// slice's width for scattered points); none when the longest is below [`XY_FLOOR_MM`]. The scale is stated twice: a key arrow of a round
/// length in the legend, and [`Figure::arrow_note`].
#[must_use]
pub fn xy_error_figure(title: &str, slice: &Slice) -> Figure {
    let mut f = Figure::new(title, "x (mm)", "y (mm)");
    f.arrow_colour = INK;
    let positions = slice.positions();
    let vectors: Vec<((f64, f64), (f64, f64))> = positions
        .iter()
        .zip(&slice.errors)
        .filter_map(|(p, e)| Some((*p, xy_of(e.as_deref()?)?)))
        .collect();
    f.series.push(Series {
        name: format!("{} points", vectors.len()),
        points: vectors.iter().map(|(p, _)| *p).collect(),
        style: SeriesStyle::Points,
        color: (150, 150, 150),
    });
    push_outline(&mut f, slice);
    let longest = longest_xy(slice);
    let drawn_at: Vec<(f64, f64)> = vectors.iter().map(|(p, _)| *p).collect();
    let (x0, x1, y0, _) = extent(&drawn_at, &slice.outline);
    let drawn = match &slice.layout {
        Layout::Grid { xs, .. } if xs.len() > 1 => 0.9 * (xs[1] - xs[0]).abs(),
        _ => 0.08 * (x1 - x0).max(1e-9),
    };
    if longest > XY_FLOOR_MM {
        let scale = drawn / longest;
        f.arrows = vectors
            .iter()
            .map(|(p, (dx, dy))| (*p, (dx * scale, dy * scale)))
            .collect();
        let key_um = nice_below(longest * 1e3);
        let key_len = key_um * 1e-3 * scale;
        let below = y0 - 0.06 * (x1 - x0);
        f.series.push(Series {
            name: format!("key: {} µm of error", trim(key_um)),
            points: vec![(x0, below), (x0 + key_len, below)],
            style: SeriesStyle::Line,
            color: KEY,
        });
        f.arrow_note = Some(format!(
            "arrows: 1 mm on the plot is {} µm of error (magnified {:.0}×); the longest is {} µm",
            trim(1e3 / scale),
            scale,
            trim(longest * 1e3)
        ));
    } else {
        let note = format!(
            "no arrows: no XY error reaches {} µm (the largest is {:.1e} µm)",
            XY_FLOOR_MM * 1e3,
            longest * 1e3
        );
        f.series[0].name = format!("{}; {note}", f.series[0].name);
        f.arrow_note = Some(note);
    }
    equal_aspect(f.fit(), ASPECT_PLAIN)
}

/// A number with 4 significant digits and no trailing zeros.
fn trim(v: f64) -> String {
    let digits = (3 - v.abs().max(1e-300).log10().floor() as i32).clamp(0, 12) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}

fn push_outline(f: &mut Figure, slice: &Slice) {
    if !slice.outline.is_empty() {
        f.series.push(Series {
            name: String::new(),
            points: slice.outline.clone(),
            style: SeriesStyle::Outline,
            color: GREY,
        });
    }
}

/// The bounding box (x0, x1, y0, y1) of points and an outline, mm.
fn extent(points: &[(f64, f64)], outline: &[(f64, f64)]) -> (f64, f64, f64, f64) {
    points.iter().chain(outline).fold(
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY),
        |(a, b, c, d), (x, y)| (a.min(*x), b.max(*x), c.min(*y), d.max(*y)),
    )
}

/// Widens one axis range so that a unit in x and in y are drawn about equally long on a
/// plot area `aspect` times as wide as high.
#[must_use]
pub fn equal_aspect(mut f: Figure, aspect: f64) -> Figure {
    let (x0, x1) = f.x_range;
    let (y0, y1) = f.y_range;
    let (w, h) = (x1 - x0, y1 - y0);
    if !(w > 0.0 && h > 0.0) {
        return f;
    }
    if w / h < aspect {
        let pad = (h * aspect - w) / 2.0;
        f.x_range = (x0 - pad, x1 + pad);
    } else {
        let pad = (w / aspect - h) / 2.0;
        f.y_range = (y0 - pad, y1 + pad);
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize) -> Slice {
        let xs: Vec<f64> = (0..n).map(|k| k as f64 * 10.0).collect();
        let errors = (0..n * n)
            .map(|k| (k % 3 != 0).then(|| vec![1e-3 * (k % n) as f64, 0.0, 2e-3, 0.0, 0.0, 0.5]))
            .collect();
        Slice {
            z: 0.0,
            layout: Layout::Grid {
                xs: xs.clone(),
                ys: xs,
            },
            errors,
            outline: Vec::new(),
        }
    }

    #[test]
    fn heat_maps_leave_cells_without_a_value_blank() {
        let s = grid(4);
        let f = z_error_figure("z", &s);
        let heat = f.heat.as_ref().expect("heat");
        assert_eq!(heat.values.len(), 16);
        assert_eq!(heat.values.iter().flatten().count(), 16 - 6);
        assert!(heat.values.iter().flatten().all(|v| (v - 2.0).abs() < 1e-12));
        // A uniform 0.5° is drawn on a scale of the floor's span about it.
        let o = orientation_error_figure("o", &s);
        let (lo, hi) = o.heat.expect("heat").range();
        assert!((0.5 * (lo + hi) - 0.5).abs() < 1e-12 && (hi - lo - ANGLE_FLOOR_DEG).abs() < 1e-12);
        // Drawn round: the ranges' ratio is the plot area's.
        let ratio = (f.x_range.1 - f.x_range.0) / (f.y_range.1 - f.y_range.0);
        assert!((ratio - ASPECT_HEAT).abs() < 1e-9, "{ratio}");
    }

    #[test]
    fn quiver_arrows_are_scaled_and_keyed() {
        let s = grid(4);
        let f = xy_error_figure("xy", &s);
        // The longest error is 3 µm (column 3); drawn 0.9 × 10 mm = 9 mm long.
        let longest = f
            .arrows
            .iter()
            .map(|(_, (dx, dy))| dx.hypot(*dy))
            .fold(0.0, f64::max);
        assert!((longest - 9.0).abs() < 1e-12, "{longest}");
        let key = f.series.iter().find(|s| s.name.starts_with("key")).expect("key");
        assert_eq!(key.name, "key: 2 µm of error");
        assert!((key.points[1].0 - key.points[0].0 - 6.0).abs() < 1e-12);
        let note = f.arrow_note.expect("note");
        assert!(note.contains("1 mm on the plot is 0.3333 µm"), "{note}");
        assert_eq!(nice_below(7.3), 5.0);
        assert_eq!(nice_below(0.034), 0.02);
        assert_eq!(nice_below(1.0), 1.0);
    }
}
