//! Typed errors of the firmware crate. Lines are 1-based.

use pkcal_core::InvalidModel;

/// What is wrong with a Klipper config text.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// A line that is neither a header, an option, a continuation nor a comment.
    #[error("line {line}: `{text}` is neither a [section], a `key: value` option nor a comment")]
    Syntax {
        /// The line.
        line: usize,
        /// Its text.
        text: String,
    },
    /// An `[include ...]` line: the included file cannot be read by a pure function.
    #[error(
        "line {line}: [include {file}] cannot be followed here: pass the config with its includes merged"
    )]
    Include {
        /// The line.
        line: usize,
        /// The file named.
        file: String,
    },
    /// A line of the body after the SAVE_CONFIG block has begun: Klipper would ignore the
    /// whole block ("autosave state corrupted"), and its options would join the block's
    /// last section here.
    #[error(
        "line {line}: `{text}` follows the SAVE_CONFIG block (`#*#` lines from line {block_line}): Klipper then ignores the whole block; move it above the block"
    )]
    AfterSaveConfig {
        /// The line.
        line: usize,
        /// The block's first line.
        block_line: usize,
        /// Its text.
        text: String,
    },
    /// `[printer] kinematics` is not `delta`.
    #[error("line {line}: kinematics: {value} is not a linear delta (expected `delta`)")]
    NotADelta {
        /// The line of the `kinematics` option.
        line: usize,
        /// Its value.
        value: String,
    },
    /// A value that does not parse or is out of its range.
    #[error("line {line}: [{section}] {key}: `{value}` {expected}")]
    Malformed {
        /// The line.
        line: usize,
        /// The section.
        section: String,
        /// The option.
        key: String,
        /// The value given.
        value: String,
        /// What it must be.
        expected: String,
    },
    /// A required option (or section) that is absent.
    #[error("[{section}] {key} is missing{}", at_line(*.section_line))]
    Missing {
        /// The section.
        section: String,
        /// The option.
        key: String,
        /// The line of the section's header, when the section exists.
        section_line: Option<usize>,
    },
    /// A delta geometry that Klipper would refuse or that has no workspace.
    #[error("line {line}: [{section}] {key}: {source}")]
    Invalid {
        /// The line of the offending option (or of its section when defaulted).
        line: usize,
        /// The section.
        section: String,
        /// The option.
        key: String,
        /// Why the geometry is refused.
        source: InvalidModel,
    },
}

fn at_line(line: Option<usize>) -> String {
    line.map_or_else(
        || " (no such section)".to_string(),
        |l| format!(" (section at line {l})"),
    )
}

/// What stops a G-code rewrite.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("line {line}: {kind}")]
pub struct GcodeError {
    /// The 1-based line of the input.
    pub line: usize,
    /// What is wrong.
    pub kind: GcodeErrorKind,
}

/// The reasons a G-code line is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GcodeErrorKind {
    /// An arc (G2/G3) outside the XY plane: G18 (ZX) and G19 (YZ) arcs are not linearised.
    #[error(
        "arc move G{code} in the {plane} plane (G{plane_code}) cannot be pre-compensated: only G17 (XY) arcs are linearised"
    )]
    ArcPlane {
        /// 2 or 3.
        code: u32,
        /// The plane's G code: 18 or 19.
        plane_code: u32,
        /// Its name, `ZX` or `YZ`.
        plane: &'static str,
    },
    /// An arc whose end does not lie on the circle through its start about its centre.
    #[error(
        "arc move G{code}: the start is {start_mm:.4} mm from the centre and the end {end_mm:.4} mm; they may differ by at most {limit_mm:.4} mm"
    )]
    ArcRadius {
        /// 2 or 3.
        code: u32,
        /// The start's distance from the centre, mm.
        start_mm: f64,
        /// The end's distance from the centre, mm.
        end_mm: f64,
        /// The largest difference accepted, mm.
        limit_mm: f64,
    },
    /// An arc given neither as I/J nor as R, or in a form that has no unique circle.
    #[error("arc move G{code}: {reason}")]
    ArcForm {
        /// 2 or 3.
        code: u32,
        /// What is wrong.
        reason: String,
    },
    /// A move that does not parse.
    #[error("malformed move `{0}`")]
    Malformed(String),
    /// A word whose value is not a finite number.
    #[error("`{word}` is not a finite number")]
    BadNumber {
        /// The word as written.
        word: String,
    },
    /// A move whose start or end is unknown (after G28, before any absolute move).
    #[error(
        "the {axis} position is unknown here (after homing, before an absolute move): give the home position"
    )]
    UnknownPosition {
        /// The axis.
        axis: char,
    },
    /// A move with a letter given twice (`G1 X5 X6`): firmwares differ on which value
    /// they take.
    #[error(
        "`{letter}` is given twice in this move: firmwares differ on which value they take; give it once"
    )]
    Repeated {
        /// The letter.
        letter: char,
    },
    /// A move combined with other commands or a line number on one line.
    #[error("`{0}`: a move must stand alone on its line (no N numbers, no other commands)")]
    Compound(String),
    /// The intended-to-firmware map refused a point.
    #[error("cannot pre-compensate ({x:.4}, {y:.4}, {z:.4}) mm: {reason}")]
    Map {
        /// The point's x, mm.
        x: f64,
        /// The point's y, mm.
        y: f64,
        /// The point's z, mm.
        z: f64,
        /// The map's error.
        reason: String,
    },
    /// A move that even 2^k pieces do not bring within tolerance.
    #[error(
        "the move still deviates {deviation_um:.3e} µm from its path in {pieces} pieces, above the tolerance of {tolerance_um:.3e} µm (give a larger --tolerance-um)"
    )]
    Tolerance {
        /// Pieces tried.
        pieces: usize,
        /// Largest deviation left, µm.
        deviation_um: f64,
        /// The tolerance, µm.
        tolerance_um: f64,
    },
}

/// What stops an export.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// The firmware places its towers only at trims of 210°, 330° and 90°: a tower trimmed
    /// by more than ±90° would be a different machine.
    #[error(
        "tower {tower} at {angle_deg}° is {trim_deg}° from the firmware's default; {firmware} takes trims within ±90°"
    )]
    TowerOrder {
        /// The firmware.
        firmware: &'static str,
        /// The tower (a, b, c).
        tower: &'static str,
        /// Its angle, degrees.
        angle_deg: f64,
        /// Its trim from the default, degrees.
        trim_deg: f64,
    },
    /// The firmware model could not be fitted to the real machine.
    #[error("cannot fit the firmware model: {reason}")]
    Fit {
        /// Why.
        reason: String,
    },
}
