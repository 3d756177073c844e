//! The modal state of a program (absolute or relative, mm or inches, the arc plane, E)
//! and the position in its frames, with the effect of the lines that change it without
//! moving: G90/G91, G20/G21, G17–G19, M82/M83, G28, G92 and E-only moves.

use super::{Line, Options};
use crate::GcodeErrorKind;

/// The modal state of the program and the position in the three frames.
pub(super) struct State {
    pub(super) absolute: bool,
    pub(super) extrude_absolute: bool,
    pub(super) inches: bool,
    /// Intended (machine) position, mm; `None` where unknown.
    pub(super) intended: [Option<f64>; 3],
    /// Told position: the map's image of `intended`, mm.
    pub(super) told: Option<[f64; 3]>,
    /// Program coordinate = intended − `program_offset` (G92), mm.
    pub(super) program_offset: [f64; 3],
    /// Firmware coordinate = told − `firmware_offset` (the same G92 in the firmware), mm.
    pub(super) firmware_offset: [f64; 3],
    /// E in program units.
    pub(super) e: f64,
    /// The arc plane: 17 (XY), 18 (ZX) or 19 (YZ).
    pub(super) plane: u32,
}

impl State {
    pub(super) fn new() -> Self {
        Self {
            absolute: true,
            extrude_absolute: true,
            inches: false,
            intended: [None; 3],
            told: None,
            program_offset: [0.0; 3],
            firmware_offset: [0.0; 3],
            e: 0.0,
            plane: 17,
        }
    }
    pub(super) fn unit(&self) -> f64 {
        if self.inches { 25.4 } else { 1.0 }
    }
    pub(super) fn e_relative(&self) -> bool {
        !self.absolute || !self.extrude_absolute
    }
}

pub(super) fn apply_modal(
    code: (char, u32),
    line: &Line<'_>,
    state: &mut State,
    options: &Options,
) -> Result<(), GcodeErrorKind> {
    match code {
        ('G', 90) => state.absolute = true,
        ('G', 91) => state.absolute = false,
        ('G', 20) => state.inches = true,
        ('G', 21) => state.inches = false,
        ('G', plane @ 17..=19) => state.plane = plane,
        ('M', 82) => state.extrude_absolute = true,
        ('M', 83) => state.extrude_absolute = false,
        ('G', 28) => {
            state.intended = options.home.map_or([None; 3], |h| h.intended.map(Some));
            state.told = options.home.map(|h| h.told);
        }
        ('G', 92) => set_position(line, state)?,
        ('G', 0 | 1) => update_extrusion(line, state),
        _ => {}
    }
    Ok(())
}

/// G92: the current position gets new program coordinates, in the program and (the same
/// line passed through) in the firmware. Without words: all axes zero.
fn set_position(line: &Line<'_>, state: &mut State) -> Result<(), GcodeErrorKind> {
    let all_zero = [('X', 0.0), ('Y', 0.0), ('Z', 0.0), ('E', 0.0)];
    let words: Vec<(char, f64)> = if line.words.is_empty() {
        all_zero.to_vec()
    } else {
        line.words.iter().map(|w| (w.letter, w.value)).collect()
    };
    for (letter, value) in words {
        let Some(axis) = axis_index(letter) else {
            if letter == 'E' {
                state.e = value;
            }
            continue;
        };
        let intended = state.intended[axis].ok_or(GcodeErrorKind::UnknownPosition { axis: letter })?;
        let told = state
            .told
            .ok_or(GcodeErrorKind::UnknownPosition { axis: letter })?;
        state.program_offset[axis] = intended - value * state.unit();
        state.firmware_offset[axis] = told[axis] - value * state.unit();
    }
    Ok(())
}

/// An E- or F-only G0/G1 passes through; only the program's E changes.
fn update_extrusion(line: &Line<'_>, state: &mut State) {
    if let Some(e) = line.words.iter().find(|w| w.letter == 'E') {
        state.e = if state.e_relative() {
            state.e + e.value
        } else {
            e.value
        };
    }
}

pub(super) fn axis_index(letter: char) -> Option<usize> {
    match letter {
        'X' => Some(0),
        'Y' => Some(1),
        'Z' => Some(2),
        _ => None,
    }
}
