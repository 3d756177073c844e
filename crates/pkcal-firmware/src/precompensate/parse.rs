//! Reading a line of G-code: its first code, its words with their values re-read as f64
//! from the source text, and its comment; plain G0/G1 lines through a fast path (`fast`),
//! every other line through the `gcode` crate's core parser.

use std::borrow::Cow;

use super::Scan;
use super::fast;
use crate::GcodeErrorKind;

/// One word of a move: its letter, value (program units) and text as written.
pub(super) struct Word<'a> {
    pub(super) letter: char,
    pub(super) value: f64,
    pub(super) text: &'a str,
}

/// A parsed line: its G/M number when it has exactly one code, and its words.
pub(super) struct Line<'a> {
    pub(super) code: Option<(char, u32)>,
    pub(super) words: Vec<Word<'a>>,
    /// The line's comments: its tail from the first comment, or (when words follow a
    /// comment) the comments alone, joined by spaces.
    pub(super) comment: Cow<'a, str>,
    pub(super) compound: bool,
    /// A G0–G3 code after the line's first code.
    pub(super) later_move: bool,
}

/// A line's first code and words: a plain G0/G1 line through [`fast::plain_move`],
/// every other line through [`parse_line_gcode`].
pub(super) fn parse_line<'a>(
    raw: &'a str,
    scan: &mut Scan,
    words: Vec<Word<'a>>,
) -> Result<Line<'a>, GcodeErrorKind> {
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
pub(super) fn parse_line_gcode<'a>(
    raw: &'a str,
    scan: &mut Scan,
    words: Vec<Word<'a>>,
) -> Result<Line<'a>, GcodeErrorKind> {
    scan.line(raw);
    let mut line = Line {
        code: None,
        words,
        comment: comments(raw, scan),
        compound: scan.codes > 1 || scan.extra_words,
        later_move: scan.later_move,
    };
    if scan.trouble {
        return if starts_like_move(raw) || scan.later_move || is_move(scan.first) {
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

/// The comments of a scanned line (see [`Line::comment`]).
fn comments<'a>(raw: &'a str, scan: &Scan) -> Cow<'a, str> {
    let Some(start) = scan.comment_start else {
        return Cow::Borrowed("");
    };
    // The tail from the first comment, when only comments and blanks make it up.
    let mut pos = start;
    let only_comments = scan.comments.iter().all(|span| {
        let blank = span.start >= pos && raw[pos..span.start].trim().is_empty();
        pos = span.end();
        blank
    }) && raw[pos..].trim().is_empty();
    if only_comments {
        return Cow::Borrowed(&raw[start..]);
    }
    let parts: Vec<&str> = scan
        .comments
        .iter()
        .map(|s| raw[s.start..s.end()].trim())
        .collect();
    Cow::Owned(parts.join(" "))
}

fn is_move(code: Option<(char, u32)>) -> bool {
    matches!(code, Some(('G', 0..=3)))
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
