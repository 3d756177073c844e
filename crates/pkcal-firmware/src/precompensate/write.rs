//! Writing the pieces of a rewritten move: coordinates in the firmware's frame and the
//! file's units, extrusion shared over the pieces, the original comment on the last.

use core::fmt::Write;

use super::{Line, State};

/// Decimals written: 6 for XYZ (1 nm), 5 for E.
const XYZ_DECIMALS: usize = 6;
const E_DECIMALS: usize = 5;

fn round_to(x: f64, decimals: usize) -> f64 {
    let scale = 10f64.powi(decimals as i32);
    (x * scale).round() / scale
}

/// The firmware coordinate of a told point, rounded as written, in program units.
fn firmware_coordinate(told: [f64; 3], state: &State) -> [f64; 3] {
    core::array::from_fn(|i| round_to((told[i] - state.firmware_offset[i]) / state.unit(), XYZ_DECIMALS))
}

pub(super) fn write_pieces(
    line: &Line<'_>,
    state: &State,
    told: &[[f64; 3]],
    e_delta: Option<f64>,
    out: &mut String,
) {
    let n = told.len() - 1;
    let code = match line.code {
        Some((_, 0)) => "G0",
        _ => "G1",
    };
    for k in 1..=n {
        let at = firmware_coordinate(told[k], state);
        let xyz = if state.absolute {
            at
        } else {
            let before = firmware_coordinate(told[k - 1], state);
            core::array::from_fn(|i| at[i] - before[i])
        };
        out.push_str(code);
        for (letter, value) in [" X", " Y", " Z"].into_iter().zip(xyz) {
            out.push_str(letter);
            push_number(out, value, XYZ_DECIMALS);
        }
        if let Some(de) = e_delta {
            out.push_str(" E");
            write_e(out, line, state, de, k, n);
        }
        for w in line
            .words
            .iter()
            .filter(|w| !matches!(w.letter, 'X' | 'Y' | 'Z' | 'E'))
        {
            // F is modal: written once; other words on every piece.
            if w.letter != 'F' || k == 1 {
                out.push(' ');
                out.push_str(w.text);
            }
        }
        if k == n && !line.comment.is_empty() {
            out.push(' ');
            out.push_str(line.comment.trim_end());
        }
        out.push('\n');
    }
}

/// E of piece k of n: the original word on a single piece and on the last piece in
/// absolute mode; otherwise the share k/n of the move's extrusion, rounded so that the
/// written relative pieces add up to the whole rounded to 5 decimals.
fn write_e(out: &mut String, line: &Line<'_>, state: &State, de: f64, k: usize, n: usize) {
    if n == 1 || (k == n && !state.e_relative()) {
        let original = line
            .words
            .iter()
            .find(|w| w.letter == 'E')
            .map_or("", |w| &w.text[1..]);
        out.push_str(original);
        return;
    }
    let share = |j: usize| round_to(de * j as f64 / n as f64, E_DECIMALS);
    let value = if state.e_relative() {
        share(k) - share(k - 1)
    } else {
        state.e + share(k)
    };
    push_number(out, value, E_DECIMALS);
}

/// Writes a number with at most `decimals` decimals, trailing zeros dropped, never `-0`.
fn push_number(out: &mut String, x: f64, decimals: usize) {
    let start = out.len();
    let _ = write!(out, "{x:.decimals$}");
    if out[start..].contains('.') {
        let kept = out[start..].trim_end_matches('0').trim_end_matches('.').len();
        out.truncate(start + kept);
    }
    if &out[start..] == "-0" {
        out.truncate(start);
        out.push('0');
    }
}
