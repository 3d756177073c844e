//! A G0/G1 move: its intended end point, its pieces (through `split`) and the bookkeeping
//! after writing them (E and the position advanced to the end).

use super::modal::axis_index;
use super::{Buffers, Line, Options, Route, State, split, write_pieces};
use crate::GcodeErrorKind;

/// The intended end point of a move, mm.
pub(super) fn target(line: &Line<'_>, state: &State) -> Result<[f64; 3], GcodeErrorKind> {
    let mut end = state.intended;
    for w in &line.words {
        let Some(axis) = axis_index(w.letter) else {
            continue;
        };
        let mm = w.value * state.unit();
        end[axis] = if state.absolute {
            Some(mm + state.program_offset[axis])
        } else {
            let start = state.intended[axis].ok_or(GcodeErrorKind::UnknownPosition { axis: w.letter })?;
            Some(start + mm)
        };
    }
    let mut out = [0.0; 3];
    for (axis, value) in end.iter().enumerate() {
        out[axis] = value.ok_or(GcodeErrorKind::UnknownPosition {
            axis: ['X', 'Y', 'Z'][axis],
        })?;
    }
    Ok(out)
}

pub(super) fn rewrite_move(
    line: &Line<'_>,
    state: &mut State,
    options: &Options,
    route: &mut impl Route,
    bufs: &mut Buffers,
) -> Result<usize, GcodeErrorKind> {
    let end = target(line, state)?;
    match (known(state.intended), state.told) {
        (Some(start), Some(told_start)) => split(start, end, told_start, options, route, bufs)?,
        // Start unknown (no home given): the end point alone, as one piece.
        _ => {
            route.check(end)?;
            let told_end = route.told(end)?;
            bufs.told.clear();
            bufs.told.extend([told_end, told_end]);
        }
    }
    Ok(finish_move(line, state, &bufs.told, None, end, &mut bufs.text))
}

/// Writes the pieces through `told` (with `along`, each told point's fraction of the
/// intended length; `None`: equal pieces), advances E and the position to `end`; returns
/// the pieces written.
pub(super) fn finish_move(
    line: &Line<'_>,
    state: &mut State,
    told: &[[f64; 3]],
    along: Option<&[f64]>,
    end: [f64; 3],
    out: &mut Vec<u8>,
) -> usize {
    let e_delta = line.words.iter().find(|w| w.letter == 'E').map(|w| {
        if state.e_relative() {
            w.value
        } else {
            w.value - state.e
        }
    });
    write_pieces(line, state, told, along, e_delta, out);
    if let Some(de) = e_delta {
        state.e += de;
    }
    state.intended = end.map(Some);
    state.told = told.last().copied();
    told.len() - 1
}

pub(super) fn known(p: [Option<f64>; 3]) -> Option<[f64; 3]> {
    Some([p[0]?, p[1]?, p[2]?])
}
