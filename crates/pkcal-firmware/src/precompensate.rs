//! G-code pre-compensation: rewrite every G0/G1 move so that a machine whose firmware
//! computes with its own model reaches the intended XYZ.
//!
//! A closure maps an intended point (mm, machine frame) to the point the firmware must be
//! told. Each move's end point is replaced by its image; a move is split into 2ᵏ equal
//! pieces (of the intended segment) until, on every piece, the image of the intended
//! midpoint lies within the tolerance of the midpoint of the told chord: the firmware
//! moves straight between told points, so this bounds how far the machine strays from the
//! intended straight line (to first order in the map's curvature). Extrusion is shared
//! over the pieces in proportion to their length.
//!
//! Handled: G90/G91, M82/M83 (E is relative in G91 as in Klipper and Marlin), G92 (with
//! no axes: all zero, as Klipper), G20/G21 (values converted for the map, written back in
//! the file's units), G28 (the position becomes the given home, or unknown), comments
//! (kept on the move's last piece), every other line passed through unchanged (Klipper
//! extended commands included). G2/G3 arcs in the XY plane are cut into chords and
//! pre-compensated as lines (see `arc`). Refused with the line: arcs in G18/G19, arcs
//! whose end is off their circle or whose form is incomplete, a move on a line with an N
//! number or other commands, a move whose position is unknown, a malformed move.

use core::convert::Infallible;
use core::fmt::Display;

use crate::{GcodeError, GcodeErrorKind};

/// Where the machine is after G28, in both frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Home {
    /// The intended (real machine) position after homing, mm.
    pub intended: [f64; 3],
    /// The position the firmware believes after homing, mm.
    pub told: [f64; 3],
}

/// Options of [`precompensate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// The largest admissible distance between a piece's told chord midpoint and the image
    /// of its intended midpoint, mm.
    pub tolerance: f64,
    /// The position after G28; `None`: unknown until an absolute move sets X, Y and Z.
    pub home: Option<Home>,
    /// The most pieces one move may be split into (a power of two is reached first).
    pub max_pieces: usize,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            tolerance: 1e-3,
            home: None,
            max_pieces: 1 << 12,
        }
    }
}

/// The rewritten program and what was done.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Rewrite {
    /// The new G-code text.
    pub text: String,
    /// Moves (G0/G1 with X, Y or Z) rewritten.
    pub moves: usize,
    /// Move lines written for them.
    pub pieces: usize,
    /// The most pieces one move needed.
    pub most_pieces: usize,
}

/// What a rewrite did: moves rewritten and the move lines written for them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counts {
    /// Moves (G0/G1 with X, Y or Z, G2/G3) rewritten.
    pub moves: usize,
    /// Move lines written for them.
    pub pieces: usize,
    /// The most pieces one move needed.
    pub most_pieces: usize,
}

impl Counts {
    fn add(&mut self, pieces: usize) {
        self.moves += 1;
        self.pieces += pieces;
        self.most_pieces = self.most_pieces.max(pieces);
    }
}

/// Rewrites `input` so that the firmware, told the image of every intended point under
/// `map`, reaches the intended path within `options.tolerance`: a [`Rewriter`] fed the
/// whole text at once.
///
/// # Errors
/// [`GcodeError`] with the 1-based line: an arc, a compound or malformed move, a move
/// whose start or end is unknown, a point the map refuses, a move that `max_pieces`
/// pieces do not bring within tolerance.
pub fn precompensate<F, E>(input: &str, options: &Options, map: F) -> Result<Rewrite, GcodeError>
where
    F: FnMut([f64; 3]) -> Result<[f64; 3], E>,
    E: Display,
{
    let mut rewriter = Rewriter::new(options, map);
    let mut text = Vec::with_capacity(input.len() + input.len() / 4);
    rewriter.rewrite(input, &mut text)?;
    let counts = rewriter.counts();
    Ok(Rewrite {
        // Every byte written is ASCII or copied whole lines of `input`: valid UTF-8.
        text: String::from_utf8(text).unwrap_or_else(|e| String::from_utf8_lossy(e.as_bytes()).into_owned()),
        moves: counts.moves,
        pieces: counts.pieces,
        most_pieces: counts.most_pieces,
    })
}

/// The streaming form of [`precompensate`]: the program fed in pieces of whole lines
/// (of any size: the output does not depend on where the text is cut), each rewritten
/// into the caller's buffer, which the caller writes out and clears as it likes. The
/// modal state, the position and the line count carry over from piece to piece.
///
/// With [`Rewriter::with_check`], a limit check (the workspace, say) is applied to every
/// point the firmware is sent to: each move's end first, then the other ends of its
/// pieces; the midpoints that only measure a piece's deviation are mapped, not checked.
///
/// ```
/// use pkcal_firmware::precompensate::{Options, Rewriter};
/// let mut rewriter = Rewriter::new(&Options::default(), Ok::<_, String>);
/// let mut out = Vec::new();
/// rewriter.rewrite("G90\nG1 X1 Y2 Z3 F600\n", &mut out)?;
/// rewriter.rewrite("G1 X2.5 ; next\n", &mut out)?;
/// assert_eq!(out, b"G90\nG1 X1 Y2 Z3 F600\nG1 X2.5 Y2 Z3 ; next\n");
/// assert_eq!((rewriter.counts().moves, rewriter.lines()), (2, 3));
/// # Ok::<(), pkcal_firmware::GcodeError>(())
/// ```
pub struct Rewriter<F, C = NoCheck> {
    options: Options,
    route: Maps<F, C>,
    state: State,
    scan: Scan,
    bufs: Buffers,
    counts: Counts,
    lines: usize,
}

/// No limit check: the check of [`Rewriter::new`].
pub type NoCheck = fn([f64; 3]) -> Result<(), Infallible>;

fn no_check(_: [f64; 3]) -> Result<(), Infallible> {
    Ok(())
}

impl<F, E> Rewriter<F>
where
    F: FnMut([f64; 3]) -> Result<[f64; 3], E>,
    E: Display,
{
    /// A rewrite at the start of a program (G90, M82, mm, position as `options.home`
    /// says after G28, unknown before), mapping intended points through `map`.
    pub fn new(options: &Options, map: F) -> Self {
        Rewriter::with_check(options, map, no_check as NoCheck)
    }
}

impl<F, C, E, K> Rewriter<F, C>
where
    F: FnMut([f64; 3]) -> Result<[f64; 3], E>,
    E: Display,
    C: FnMut([f64; 3]) -> Result<(), K>,
    K: Display,
{
    /// [`Rewriter::new`] with `check` refusing the points the firmware must not be sent
    /// to (see the type's doc for which points are checked).
    pub fn with_check(options: &Options, map: F, check: C) -> Self {
        Self {
            options: *options,
            route: Maps { map, check },
            state: State::new(),
            scan: Scan::default(),
            bufs: Buffers::default(),
            counts: Counts::default(),
            lines: 0,
        }
    }

    /// Rewrites the lines of `text` (whole lines: it ends with a line break, or the
    /// program does), appending them to `out`.
    ///
    /// # Errors
    /// As [`precompensate`], with the line counted from the program's start. After an
    /// error the rewrite is not to be continued (`out` holds the lines before it).
    pub fn rewrite(&mut self, text: &str, out: &mut Vec<u8>) -> Result<(), GcodeError> {
        // The move writers append to `bufs.text`: the caller's buffer, for this call.
        core::mem::swap(&mut self.bufs.text, out);
        let result = self.rewrite_lines(text);
        core::mem::swap(&mut self.bufs.text, out);
        result
    }

    fn rewrite_lines(&mut self, text: &str) -> Result<(), GcodeError> {
        let mut spare_words = Vec::new();
        for raw in text.lines() {
            self.lines += 1;
            let fail = |kind| GcodeError {
                line: self.lines,
                kind,
            };
            let line = parse_line(raw, &mut self.scan, core::mem::take(&mut spare_words)).map_err(fail)?;
            let moved = handle_line(
                &line,
                raw,
                &mut self.state,
                &self.options,
                &mut self.route,
                &mut self.bufs,
                &mut self.counts,
            )
            .map_err(fail)?;
            if !moved {
                self.bufs.text.extend_from_slice(raw.as_bytes());
                self.bufs.text.push(b'\n');
            }
            spare_words = line.words;
            spare_words.clear();
        }
        Ok(())
    }

    /// Moves and pieces so far.
    #[must_use]
    pub fn counts(&self) -> Counts {
        self.counts
    }

    /// Lines read so far.
    #[must_use]
    pub fn lines(&self) -> usize {
        self.lines
    }
}

/// Where intended points go: the point the firmware is told, and the limit check of the
/// points it is sent to.
trait Route {
    fn told(&mut self, p: [f64; 3]) -> Result<[f64; 3], GcodeErrorKind>;
    fn check(&mut self, p: [f64; 3]) -> Result<(), GcodeErrorKind>;
}

/// The caller's map and check.
struct Maps<F, C> {
    map: F,
    check: C,
}

impl<F, C, E, K> Route for Maps<F, C>
where
    F: FnMut([f64; 3]) -> Result<[f64; 3], E>,
    E: Display,
    C: FnMut([f64; 3]) -> Result<(), K>,
    K: Display,
{
    fn told(&mut self, p: [f64; 3]) -> Result<[f64; 3], GcodeErrorKind> {
        (self.map)(p).map_err(|e| refused(p, &e))
    }
    fn check(&mut self, p: [f64; 3]) -> Result<(), GcodeErrorKind> {
        (self.check)(p).map_err(|e| refused(p, &e))
    }
}

fn refused(p: [f64; 3], reason: &impl Display) -> GcodeErrorKind {
    GcodeErrorKind::Map {
        x: p[0],
        y: p[1],
        z: p[2],
        reason: reason.to_string(),
    }
}

/// Rewrites a move (true) or applies a line's modal effect (false: the line passes
/// through).
fn handle_line(
    line: &Line<'_>,
    raw: &str,
    state: &mut State,
    options: &Options,
    route: &mut impl Route,
    bufs: &mut Buffers,
    counts: &mut Counts,
) -> Result<bool, GcodeErrorKind> {
    // A move after another code (`G17 G2 ...`): firmwares differ on whether it runs. After
    // an M code (`M117 G1 X5`, a message) it is the M code's text.
    if line.later_move && !matches!(line.code, Some(('M', _))) {
        return Err(GcodeErrorKind::Compound(raw.trim().to_string()));
    }
    if let (Some(('G', 0..=3)), Some(letter)) = (line.code, repeated_letter(&line.words)) {
        return Err(GcodeErrorKind::Repeated { letter });
    }
    match line.code {
        Some(('G', 0 | 1)) if line.words.iter().any(|w| matches!(w.letter, 'X' | 'Y' | 'Z')) => {
            if line.compound {
                return Err(GcodeErrorKind::Compound(raw.trim().to_string()));
            }
            counts.add(rewrite_move(line, state, options, route, bufs)?);
            return Ok(true);
        }
        Some(('G', code @ (2 | 3))) => {
            if line.compound {
                return Err(GcodeErrorKind::Compound(raw.trim().to_string()));
            }
            counts.add(arc::rewrite_arc(line, code, state, options, route, bufs)?);
            return Ok(true);
        }
        Some(code) => apply_modal(code, line, state, options)?,
        None => {}
    }
    Ok(false)
}

/// A letter given twice among a move's words (`G1 X5 X6`), which firmwares resolve
/// differently (the first or the last value).
fn repeated_letter(words: &[Word<'_>]) -> Option<char> {
    words
        .iter()
        .enumerate()
        .find(|(k, w)| words[..*k].iter().any(|v| v.letter == w.letter))
        .map(|(_, w)| w.letter)
}

/// Buffers reused from move to move: the told points of the pieces, the images of their
/// intended midpoints, the next level's told points; and the output (the caller's buffer
/// during [`Rewriter::rewrite`]).
#[derive(Default)]
struct Buffers {
    text: Vec<u8>,
    told: Vec<[f64; 3]>,
    mids: Vec<[f64; 3]>,
    next: Vec<[f64; 3]>,
    /// An arc's told points and their fractions of its intended length.
    arc_told: Vec<[f64; 3]>,
    arc_along: Vec<f64>,
}

mod arc;
mod fast;
mod modal;
mod moves;
mod parse;
mod scan;
mod split;
mod write;
use modal::{State, apply_modal};
use moves::{finish_move, known, rewrite_move, target};
use parse::{Line, Word, parse_line};
use scan::Scan;
use split::{distance, split};
use write::write_pieces;
