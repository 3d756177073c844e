//! G2 (clockwise) and G3 (counter-clockwise) arcs in the XY plane (G17), seen from +Z:
//! the centre as I/J (offsets from the start, in every distance mode) or as R (R > 0: the
//! arc of at most 180°, R < 0: the longer one), a full circle when an I/J arc ends where
//! it starts, a helix when Z changes (linearly with the angle). An I/J arc whose end is
//! off the start's circle by a little (slicers round coordinates) is a spiral whose radius
//! changes linearly with the angle, so that it ends on the end point.
//!
//! The arc is cut into equal-angle chords within half the tolerance of the circle
//! (sagitta r·(1 − cos(δ/2)) ≤ tolerance/2), and each chord is pre-compensated within the
//! other half, so the machine stays within the tolerance of the intended arc. Extrusion is
//! shared over the pieces in proportion to their intended length.

use core::f64::consts::TAU;

use super::{Buffers, Line, Options, Route, State, distance, finish_move, known, split, target};
use crate::GcodeErrorKind;

/// An I/J arc's start and end may lie at radii that differ by this much, mm, or by this
/// fraction of the radius, whichever is larger (coordinates rounded by a slicer to 1 µm
/// differ by ~1.4 µm; an arc off by more was not meant as this arc).
const RADIUS_SLACK_MM: f64 = 0.01;
const RADIUS_SLACK_RELATIVE: f64 = 1e-3;

/// Start and end closer than this in XY (mm) make an I/J arc a full circle.
const SAME_POINT_MM: f64 = 1e-9;

/// The circle (or spiral) of one arc in XY, mm and radians.
struct Circle {
    centre: [f64; 2],
    r0: f64,
    r1: f64,
    theta0: f64,
    /// Signed angle swept: positive counter-clockwise.
    sweep: f64,
}

impl Circle {
    /// The intended point at fraction `t` of the sweep (Z linear in the angle).
    fn at(&self, t: f64, start: [f64; 3], end: [f64; 3]) -> [f64; 3] {
        let angle = self.theta0 + t * self.sweep;
        let r = self.r0 + t * (self.r1 - self.r0);
        [
            self.centre[0] + r * angle.cos(),
            self.centre[1] + r * angle.sin(),
            start[2] + t * (end[2] - start[2]),
        ]
    }

    /// Equal-angle chords within `tolerance` (mm) of the arc.
    fn chords(&self, tolerance: f64, max_pieces: usize) -> Result<usize, GcodeErrorKind> {
        let r = self.r0.max(self.r1);
        let step = if tolerance < r {
            2.0 * (1.0 - tolerance / r).acos()
        } else {
            core::f64::consts::PI
        };
        let n = (self.sweep.abs() / step).ceil().max(1.0);
        if n > max_pieces as f64 {
            let sagitta = r * (1.0 - (self.sweep.abs() / (2.0 * max_pieces as f64)).cos());
            return Err(GcodeErrorKind::Tolerance {
                pieces: max_pieces,
                deviation_um: sagitta * 1e3,
                tolerance_um: tolerance * 1e3,
            });
        }
        Ok(n as usize)
    }
}

fn value(line: &Line<'_>, letter: char) -> Option<f64> {
    line.words.iter().find(|w| w.letter == letter).map(|w| w.value)
}

fn form_error(code: u32, reason: &str) -> GcodeErrorKind {
    GcodeErrorKind::ArcForm {
        code,
        reason: reason.to_string(),
    }
}

/// The arc's centre from I/J or R (mm), its radii and signed sweep.
fn circle(
    line: &Line<'_>,
    code: u32,
    start: [f64; 3],
    end: [f64; 3],
    unit: f64,
) -> Result<Circle, GcodeErrorKind> {
    for (letter, why) in [
        (
            'P',
            "P (extra full turns) is not supported: write one arc per turn",
        ),
        ('K', "K belongs to G18/G19 arcs; a G17 arc takes I and J"),
    ] {
        if value(line, letter).is_some() {
            return Err(form_error(code, why));
        }
    }
    let clockwise = code == 2;
    let chord = [end[0] - start[0], end[1] - start[1]];
    let d = chord[0].hypot(chord[1]);
    let (i, j, r) = (value(line, 'I'), value(line, 'J'), value(line, 'R'));
    let centre = match (i.is_some() || j.is_some(), r) {
        (true, Some(_)) => return Err(form_error(code, "both I/J and R are given: give one")),
        (false, None) => return Err(form_error(code, "neither I/J nor R is given")),
        (true, None) => [
            start[0] + i.unwrap_or(0.0) * unit,
            start[1] + j.unwrap_or(0.0) * unit,
        ],
        (false, Some(r)) => radius_centre(code, start, chord, d, r * unit, clockwise)?,
    };
    let r0 = (start[0] - centre[0]).hypot(start[1] - centre[1]);
    let r1 = (end[0] - centre[0]).hypot(end[1] - centre[1]);
    let limit = RADIUS_SLACK_MM.max(RADIUS_SLACK_RELATIVE * r0.max(r1));
    if (r0 - r1).abs() > limit {
        return Err(GcodeErrorKind::ArcRadius {
            code,
            start_mm: r0,
            end_mm: r1,
            limit_mm: limit,
        });
    }
    if r0 <= limit {
        return Err(form_error(code, "the centre is at the start: the radius is zero"));
    }
    let theta0 = (start[1] - centre[1]).atan2(start[0] - centre[0]);
    let theta1 = (end[1] - centre[1]).atan2(end[0] - centre[0]);
    let turn = |v: f64| if d <= SAME_POINT_MM || v == 0.0 { TAU } else { v };
    let sweep = if clockwise {
        -turn((theta0 - theta1).rem_euclid(TAU))
    } else {
        turn((theta1 - theta0).rem_euclid(TAU))
    };
    Ok(Circle {
        centre,
        r0,
        r1,
        theta0,
        sweep,
    })
}

/// The centre of an R arc: on the chord's perpendicular bisector, left of the chord for a
/// counter-clockwise arc of at most 180° (R > 0), right for a clockwise one; R < 0 flips.
fn radius_centre(
    code: u32,
    start: [f64; 3],
    chord: [f64; 2],
    d: f64,
    r: f64,
    clockwise: bool,
) -> Result<[f64; 2], GcodeErrorKind> {
    if d <= SAME_POINT_MM {
        return Err(form_error(
            code,
            "an R arc cannot be a full circle (its end is its start): give I and J",
        ));
    }
    let half = d / 2.0;
    let limit = RADIUS_SLACK_MM.max(RADIUS_SLACK_RELATIVE * half);
    if r.abs() < half - limit {
        return Err(GcodeErrorKind::ArcRadius {
            code,
            start_mm: r.abs(),
            end_mm: half,
            limit_mm: limit,
        });
    }
    let h = (r * r - half * half).max(0.0).sqrt();
    let left = [-chord[1] / d, chord[0] / d];
    let side = if clockwise == (r < 0.0) { 1.0 } else { -1.0 };
    Ok([
        start[0] + chord[0] / 2.0 + side * h * left[0],
        start[1] + chord[1] / 2.0 + side * h * left[1],
    ])
}

/// The told start of an arc: both frames must be known.
fn known_start(state: &State) -> Result<([f64; 3], [f64; 3]), GcodeErrorKind> {
    let axis = state.intended.iter().position(Option::is_none).unwrap_or(0);
    let unknown = GcodeErrorKind::UnknownPosition {
        axis: ['X', 'Y', 'Z'][axis],
    };
    match (known(state.intended), state.told) {
        (Some(start), Some(told)) => Ok((start, told)),
        _ => Err(unknown),
    }
}

/// Rewrites an arc as pre-compensated straight pieces; returns their count.
pub(super) fn rewrite_arc(
    line: &Line<'_>,
    code: u32,
    state: &mut State,
    options: &Options,
    route: &mut impl Route,
    bufs: &mut Buffers,
) -> Result<usize, GcodeErrorKind> {
    if state.plane != 17 {
        return Err(GcodeErrorKind::ArcPlane {
            code,
            plane_code: state.plane,
            plane: if state.plane == 18 { "ZX" } else { "YZ" },
        });
    }
    let (start, told_start) = known_start(state)?;
    let end = target(line, state)?;
    let circle = circle(line, code, start, end, state.unit())?;
    let half = Options {
        tolerance: options.tolerance / 2.0,
        ..*options
    };
    let chords = circle.chords(half.tolerance, options.max_pieces)?;
    let mut told = core::mem::take(&mut bufs.arc_told);
    let mut along = core::mem::take(&mut bufs.arc_along);
    told.clear();
    along.clear();
    told.push(told_start);
    along.push(0.0);
    let (mut from, mut told_from) = (start, told_start);
    for k in 1..=chords {
        let to = if k == chords {
            end
        } else {
            circle.at(k as f64 / chords as f64, start, end)
        };
        split(from, to, told_from, &half, route, bufs)?;
        let pieces = bufs.told.len() - 1;
        let length = distance(from, to) / pieces as f64;
        for p in 1..=pieces {
            told.push(bufs.told[p]);
            along.push(along[along.len() - 1] + length);
        }
        (from, told_from) = (to, told[told.len() - 1]);
    }
    let total = along[along.len() - 1];
    for a in &mut along {
        *a = if total > 0.0 { *a / total } else { 1.0 };
    }
    let pieces = finish_move(line, state, &told, Some(&along), end, &mut bufs.text);
    bufs.arc_told = told;
    bufs.arc_along = along;
    Ok(pieces)
}
