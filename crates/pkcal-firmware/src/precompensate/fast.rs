//! The hot path of plain moves: a line that is exactly `G0` or `G1`, then words of one
//! upper-case letter among X, Y, Z, E, F and a plain decimal number (`-?d*(.d+)?`, at
//! most 15 significant digits), separated by spaces, then optionally a `;` comment, is
//! read here without the `gcode` crate, which stays the parser of record for every other
//! line (anything this does not recognise falls through to it). The result is the same
//! [`Line`] the crate's path gives; a test compares the two on generated lines.
//!
//! Numbers: the digits as an integer m < 10¹⁵ < 2⁵³ and k decimals give m / 10ᵏ in one
//! correctly rounded division of two exact doubles (Clinger's fast path), which is the
//! value `str::parse::<f64>` returns.

use super::{Line, Word};

/// 10^k, exact in f64 for k ≤ 22.
const POW10: [f64; 16] = [
    1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
];

/// Most significant digits taken on the fast path (m < 10¹⁵ is exact in f64).
const MAX_DIGITS: usize = 15;

/// The line as a plain move, its words pushed onto `words`; `None` (words left possibly
/// partly filled: the caller clears them) when the line is anything else.
pub(super) fn plain_move<'a>(raw: &'a str, mut words: Vec<Word<'a>>) -> Result<Line<'a>, Vec<Word<'a>>> {
    let bytes = raw.as_bytes();
    let code = match bytes {
        [b'G', b'0', ..] => 0,
        [b'G', b'1', ..] => 1,
        _ => return Err(words),
    };
    let mut pos = 2;
    let mut comment = "";
    loop {
        match bytes.get(pos) {
            None => break,
            Some(b' ') => pos += 1,
            Some(b';') if pos > 2 && bytes[pos - 1] == b' ' => {
                comment = &raw[pos..];
                break;
            }
            Some(&letter @ (b'X' | b'Y' | b'Z' | b'E' | b'F')) if bytes[pos - 1] == b' ' => {
                let Some((value, end)) = number(bytes, pos + 1) else {
                    return Err(words);
                };
                words.push(Word {
                    letter: char::from(letter),
                    value,
                    text: &raw[pos..end],
                });
                pos = end;
            }
            Some(_) => return Err(words),
        }
    }
    Ok(Line {
        code: Some(('G', code)),
        words,
        comment: comment.into(),
        compound: false,
        later_move: false,
    })
}

/// A plain decimal starting at `start`: its value and the end offset; it must end the
/// line or be followed by a space.
fn number(bytes: &[u8], start: usize) -> Option<(f64, usize)> {
    let mut pos = start;
    let negative = bytes.get(pos) == Some(&b'-');
    if negative {
        pos += 1;
    }
    let (mut mantissa, mut digits, mut decimals) = (0u64, 0usize, 0usize);
    let mut point = false;
    while let Some(&c) = bytes.get(pos) {
        match c {
            b'0'..=b'9' => {
                mantissa = mantissa * 10 + u64::from(c - b'0');
                if mantissa != 0 {
                    digits += 1;
                }
                decimals += usize::from(point);
            }
            b'.' if !point => point = true,
            b' ' => break,
            _ => return None,
        }
        pos += 1;
        if digits > MAX_DIGITS || decimals > MAX_DIGITS {
            return None;
        }
    }
    let integer_digits = pos - start - usize::from(negative) - usize::from(point) - decimals;
    if (point && decimals == 0) || integer_digits + decimals == 0 {
        return None;
    }
    // Both exact doubles: one correctly rounded division.
    let magnitude = mantissa as f64 / POW10[decimals];
    Some((if negative { -magnitude } else { magnitude }, pos))
}

#[cfg(test)]
mod tests {
    use super::super::parse::parse_line_gcode;
    use super::super::{Line, Scan};
    use super::plain_move;

    /// What a parsed line says, comparable: code, words (letter, value bits, text),
    /// comment, compound.
    type Summary = (Option<(char, u32)>, Vec<(char, u64, String)>, String, bool);

    fn summary(line: &Line<'_>) -> Summary {
        let words = line
            .words
            .iter()
            .map(|w| (w.letter, w.value.to_bits(), w.text.to_string()))
            .collect();
        (line.code, words, line.comment.to_string(), line.compound)
    }

    const NUMBERS: [&str; 18] = [
        "1",
        "-1",
        "1.5",
        "-0.25",
        ".5",
        "-.5",
        "0",
        "-0",
        "00012.3400",
        "123.456789",
        "-98.76543210987",
        "123456789012345",
        "1234567890123456",
        "0.1000000000000001",
        "5.",
        "1e3",
        "+1",
        "9.999999999999999",
    ];
    const LETTERS: [&str; 8] = ["X", "Y", "Z", "E", "F", "x", "S", "I"];
    const HEADS: [&str; 6] = ["G1", "G0", "G01", "G2", "g1", " G1"];
    const TAILS: [&str; 6] = ["", " ; comment", " ;", ";x", "  ; two spaces", " (paren)"];

    /// Every line the fast path accepts is read exactly as the `gcode` crate's path reads
    /// it; the common slicer forms are accepted.
    #[test]
    fn the_fast_path_agrees_with_the_gcode_crate() {
        let mut state = 0x853c_49e6_748f_ea9b_u64;
        let mut next = |n: usize| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % n as u64) as usize
        };
        let (mut accepted, mut scan) = (0, Scan::default());
        for _ in 0..100_000 {
            let mut raw = HEADS[next(HEADS.len())].to_string();
            for _ in 0..next(5) {
                raw.push_str(if next(8) == 0 { "  " } else { " " });
                raw.push_str(LETTERS[next(LETTERS.len())]);
                raw.push_str(NUMBERS[next(NUMBERS.len())]);
            }
            raw.push_str(TAILS[next(TAILS.len())]);
            let Ok(fast) = plain_move(&raw, Vec::new()) else {
                continue;
            };
            accepted += 1;
            let reference = parse_line_gcode(&raw, &mut scan, Vec::new()).expect("the crate reads it");
            assert_eq!(summary(&fast), summary(&reference), "`{raw}`");
        }
        assert!(accepted > 3_000, "{accepted} lines took the fast path");
        for raw in [
            "G1 X12.345 Y-6.789 E1.23456 F1800",
            "G0 F9000 X90 Y0 Z0.2",
            "G1 Z5 F5000 ; lift nozzle",
            "G1 E-0.8 F2100",
        ] {
            assert!(plain_move(raw, Vec::new()).is_ok(), "`{raw}`");
        }
    }
}
