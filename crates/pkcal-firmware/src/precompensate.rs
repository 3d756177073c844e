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

/// The modal state of the program and the position in the three frames.
struct State {
    absolute: bool,
    extrude_absolute: bool,
    inches: bool,
    /// Intended (machine) position, mm; `None` where unknown.
    intended: [Option<f64>; 3],
    /// Told position: the map's image of `intended`, mm.
    told: Option<[f64; 3]>,
    /// Program coordinate = intended − `program_offset` (G92), mm.
    program_offset: [f64; 3],
    /// Firmware coordinate = told − `firmware_offset` (the same G92 in the firmware), mm.
    firmware_offset: [f64; 3],
    /// E in program units.
    e: f64,
    /// The arc plane: 17 (XY), 18 (ZX) or 19 (YZ).
    plane: u32,
}

impl State {
    fn new() -> Self {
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
    fn unit(&self) -> f64 {
        if self.inches { 25.4 } else { 1.0 }
    }
    fn e_relative(&self) -> bool {
        !self.absolute || !self.extrude_absolute
    }
}

/// One word of a move: its letter, value (program units) and text as written.
struct Word<'a> {
    letter: char,
    value: f64,
    text: &'a str,
}

/// A parsed line: its G/M number when it has exactly one code, and its words.
struct Line<'a> {
    code: Option<(char, u32)>,
    words: Vec<Word<'a>>,
    comment: &'a str,
    compound: bool,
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

/// A line's first code and words: a plain G0/G1 line through [`fast::plain_move`],
/// every other line through [`parse_line_gcode`].
fn parse_line<'a>(raw: &'a str, scan: &mut Scan, words: Vec<Word<'a>>) -> Result<Line<'a>, GcodeErrorKind> {
    match fast::plain_move(raw, words) {
        Ok(line) => Ok(line),
        Err(mut words) => {
            words.clear();
            parse_line_gcode(raw, scan, words)
        }
    }
}

/// A line's first code and words, through the `gcode` crate's core parser; numbers are
/// re-read as f64 from the source text (the crate stores f32). A line the parser reports
/// on is a pass-through (a Klipper extended command, say) unless it starts like a move.
fn parse_line_gcode<'a>(
    raw: &'a str,
    scan: &mut Scan,
    words: Vec<Word<'a>>,
) -> Result<Line<'a>, GcodeErrorKind> {
    scan.line(raw);
    let comment = scan.comment_start.map_or("", |start| &raw[start..]);
    let mut line = Line {
        code: None,
        words,
        comment,
        compound: scan.codes > 1 || scan.extra_words,
    };
    if scan.trouble {
        return if starts_like_move(raw) {
            Err(GcodeErrorKind::Malformed(raw.trim().to_string()))
        } else {
            Ok(line)
        };
    }
    line.code = scan.first.filter(|(letter, _)| *letter != 'T');
    if line.code.is_some() {
        for (letter, span) in &scan.args {
            line.words.push(word(raw, *letter, *span)?);
        }
    }
    Ok(line)
}

fn starts_like_move(raw: &str) -> bool {
    let t = raw.trim_start().as_bytes();
    t.len() >= 2
        && t[0].eq_ignore_ascii_case(&b'G')
        && matches!(t[1], b'0'..=b'3')
        && t.get(2).is_none_or(|c| !c.is_ascii_digit())
}

fn word(raw: &str, letter: char, span: gcode::core::Span) -> Result<Word<'_>, GcodeErrorKind> {
    let text = raw[span.start..span.end()].trim();
    let number = text.get(1..).unwrap_or("").trim();
    match number.parse::<f64>() {
        Ok(value) if value.is_finite() => Ok(Word {
            letter: letter.to_ascii_uppercase(),
            value,
            text,
        }),
        _ => Err(GcodeErrorKind::BadNumber {
            word: text.to_string(),
        }),
    }
}

fn apply_modal(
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

fn axis_index(letter: char) -> Option<usize> {
    match letter {
        'X' => Some(0),
        'Y' => Some(1),
        'Z' => Some(2),
        _ => None,
    }
}

/// The intended end point of a move, mm.
fn target(line: &Line<'_>, state: &State) -> Result<[f64; 3], GcodeErrorKind> {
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

fn rewrite_move(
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
fn finish_move(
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

fn known(p: [Option<f64>; 3]) -> Option<[f64; 3]> {
    Some([p[0]?, p[1]?, p[2]?])
}

mod arc;
mod fast;
mod scan;
mod split;
mod write;
use scan::Scan;
use split::{distance, split};
use write::write_pieces;
