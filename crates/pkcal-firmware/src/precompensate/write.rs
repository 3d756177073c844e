//! Writing the pieces of a rewritten move: coordinates in the firmware's frame and the
//! file's units, extrusion shared over the pieces, the original comment on the last.

use super::{Line, State};

/// Decimals written: 6 for XYZ (1 nm), 5 for E.
const XYZ_DECIMALS: usize = 6;
const E_DECIMALS: usize = 5;

/// 10^k for the decimals written.
const POW10: [f64; 7] = [1.0, 10.0, 100.0, 1e3, 1e4, 1e5, 1e6];
const POW10_INT: [u64; 7] = [1, 10, 100, 1_000, 10_000, 100_000, 1_000_000];

#[inline(always)]
fn round_to(x: f64, decimals: usize) -> f64 {
    let scale = POW10[decimals];
    round_half_away(x * scale) / scale
}

/// `f64::round` (half away from zero) exactly, without the library call it compiles to
/// on baseline x86-64: below 2^52 the integer part is exact as an i64 and the fraction
/// `|x| − trunc|x|` is computed exactly.
#[inline(always)]
fn round_half_away(x: f64) -> f64 {
    let a = x.abs();
    if !(a < 4_503_599_627_370_496.0) {
        return x.round();
    }
    let int = a as i64 as f64;
    let rounded = if a - int >= 0.5 { int + 1.0 } else { int };
    rounded.copysign(x)
}

/// The firmware coordinate of a told point, rounded as written, in program units.
fn firmware_coordinate(told: [f64; 3], state: &State) -> [f64; 3] {
    core::array::from_fn(|i| round_to((told[i] - state.firmware_offset[i]) / state.unit(), XYZ_DECIMALS))
}

/// Longest line start a piece needs: a code, three coordinates and E, each at most
/// [`NUMBER_MAX`] bytes with its letter and space.
const HEAD_MAX: usize = 2 + 4 * (2 + NUMBER_MAX);

/// Longest number [`put_number`] writes: a sign and 15 digits with a point; longer ones go
/// through [`push_number_slow`].
const NUMBER_MAX: usize = 17;

/// A line being written on the stack: the code, coordinates and E of one piece, copied
/// to the output in one go.
struct Head {
    bytes: [u8; HEAD_MAX],
    len: usize,
}

impl Head {
    fn new(code: &[u8; 2]) -> Self {
        let mut bytes = [0; HEAD_MAX];
        bytes[..2].copy_from_slice(code);
        Self { bytes, len: 2 }
    }

    /// Appends ` L` and the number with at most `D` decimals (the slow path, rare,
    /// through `out` directly after what is written so far).
    #[inline(always)]
    fn word<const D: usize>(&mut self, letter: u8, x: f64, out: &mut Vec<u8>) {
        self.bytes[self.len] = b' ';
        self.bytes[self.len + 1] = letter;
        self.len += 2;
        match put_number::<D, HEAD_MAX>(&mut self.bytes, self.len, x) {
            Some(end) => self.len = end,
            None => {
                self.flush(out);
                push_number_slow(out, x, D);
            }
        }
    }

    fn flush(&mut self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.bytes[..self.len]);
        self.len = 0;
    }
}

pub(super) fn write_pieces(
    line: &Line<'_>,
    state: &State,
    told: &[[f64; 3]],
    along: Option<&[f64]>,
    e_delta: Option<f64>,
    out: &mut Vec<u8>,
) {
    let n = told.len() - 1;
    let arc = matches!(line.code, Some(('G', 2 | 3)));
    let code = match line.code {
        Some((_, 0)) => b"G0",
        _ => b"G1",
    };
    let mut before = firmware_coordinate(told[0], state);
    for (k, &point) in told.iter().enumerate().skip(1) {
        let at = firmware_coordinate(point, state);
        let xyz = if state.absolute {
            at
        } else {
            core::array::from_fn(|i| at[i] - before[i])
        };
        before = at;
        let mut head = Head::new(code);
        for (letter, value) in [b'X', b'Y', b'Z'].into_iter().zip(xyz) {
            head.word::<XYZ_DECIMALS>(letter, value, out);
        }
        if let Some(de) = e_delta {
            write_e(&mut head, out, line, state, de, (k, n), along);
        }
        head.flush(out);
        for w in line
            .words
            .iter()
            .filter(|w| !matches!(w.letter, 'X' | 'Y' | 'Z' | 'E'))
            .filter(|w| !(arc && matches!(w.letter, 'I' | 'J' | 'R')))
        {
            // F is modal: written once; other words on every piece.
            if w.letter != 'F' || k == 1 {
                out.push(b' ');
                out.extend_from_slice(w.text.as_bytes());
            }
        }
        if k == n && !line.comment.is_empty() {
            out.push(b' ');
            out.extend_from_slice(line.comment.trim_end().as_bytes());
        }
        out.push(b'\n');
    }
}

/// E of piece k of n: the original word on a single piece and on the last piece in
/// absolute mode; otherwise the share k/n (or `along[k]`) of the move's extrusion,
/// rounded so that the written relative pieces add up to the whole rounded to 5 decimals.
fn write_e(
    head: &mut Head,
    out: &mut Vec<u8>,
    line: &Line<'_>,
    state: &State,
    de: f64,
    (k, n): (usize, usize),
    along: Option<&[f64]>,
) {
    if n == 1 || (k == n && !state.e_relative()) {
        let original = line
            .words
            .iter()
            .find(|w| w.letter == 'E')
            .map_or("", |w| &w.text[1..]);
        head.flush(out);
        out.extend_from_slice(b" E");
        out.extend_from_slice(original.as_bytes());
        return;
    }
    let share = |j: usize| match along {
        None => round_to(de * j as f64 / n as f64, E_DECIMALS),
        Some(along) => round_to(de * along[j], E_DECIMALS),
    };
    let value = if state.e_relative() {
        share(k) - share(k - 1)
    } else {
        state.e + share(k)
    };
    head.word::<E_DECIMALS>(b'E', value, out);
}

/// Writes a number with at most `decimals` (5 or 6) decimals, trailing zeros dropped,
/// never `-0` (as [`put_number`], or [`push_number_slow`] for numbers too long for it).
#[cfg(test)]
fn push_number(out: &mut Vec<u8>, x: f64, decimals: usize) {
    let mut buf = [0u8; NUMBER_MAX];
    let end = if decimals == 5 {
        put_number::<5, NUMBER_MAX>(&mut buf, 0, x)
    } else {
        put_number::<6, NUMBER_MAX>(&mut buf, 0, x)
    };
    match end {
        Some(end) => out.extend_from_slice(&buf[..end]),
        None => push_number_slow(out, x, decimals),
    }
}

/// Writes a number with at most `D` decimals, trailing zeros dropped, never `-0`, into
/// `buf` at `pos`; returns the end, or `None` (nothing written) when |x|·10^D ≥ 10¹⁵.
/// The integer round(x·10^D) (half away from zero) is written with a decimal point, no
/// float formatting (the values written are already rounded to these decimals, so this
/// is the shortest decimal of the rounded value): the sign, the integer part, then all D
/// decimals, and the trailing zeros taken back.
#[inline(always)]
fn put_number<const D: usize, const N: usize>(buf: &mut [u8; N], pos: usize, x: f64) -> Option<usize> {
    let scaled = round_half_away(x * POW10[D]);
    if !(scaled.abs() < 1e15) || pos + NUMBER_MAX > N {
        return None;
    }
    // |scaled| < 1e15 < 2^63: the cast is exact.
    let k = scaled as i64;
    let n = k.unsigned_abs();
    let (int, fraction) = (n / POW10_INT[D], n % POW10_INT[D]);
    let mut at = pos;
    if k < 0 {
        buf[at] = b'-';
        at += 1;
    }
    let digits = digit_count(int);
    at = write_digits(buf, at + digits, int, digits) + digits;
    if fraction != 0 {
        buf[at] = b'.';
        at += 1 + D;
        write_digits(buf, at, fraction, D);
        // A nonzero fraction has a nonzero digit: the point stays.
        while buf[at - 1] == b'0' {
            at -= 1;
        }
    }
    Some(at)
}

/// Decimal digits of `n` (1 for 0).
#[inline(always)]
fn digit_count(n: u64) -> usize {
    if n < 10 {
        return 1;
    }
    if n < 100 {
        return 2;
    }
    if n < 1000 {
        return 3;
    }
    let mut digits = 4;
    let mut bound = 10_000;
    while digits < 20 && n >= bound {
        digits += 1;
        bound = bound.saturating_mul(10);
    }
    digits
}

/// Two decimal digits of 0..=99.
const PAIRS: &[u8; 200] = b"0001020304050607080910111213141516171819\
2021222324252627282930313233343536373839\
4041424344454647484950515253545556575859\
6061626364656667686970717273747576777879\
8081828384858687888990919293949596979899";

/// Writes exactly `digits` digits of `value` (leading zeros kept) ending before `pos`,
/// two at a time; returns the new start.
#[inline(always)]
fn write_digits<const N: usize>(
    buf: &mut [u8; N],
    mut pos: usize,
    mut value: u64,
    mut digits: usize,
) -> usize {
    while digits >= 2 {
        let pair = (value % 100) as usize * 2;
        value /= 100;
        pos -= 2;
        buf[pos..pos + 2].copy_from_slice(&PAIRS[pair..pair + 2]);
        digits -= 2;
    }
    if digits == 1 {
        pos -= 1;
        buf[pos] = b'0' + (value % 10) as u8;
    }
    pos
}

fn push_number_slow(out: &mut Vec<u8>, x: f64, decimals: usize) {
    let text = format!("{x:.decimals$}");
    let kept = if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.')
    } else {
        &text
    };
    out.extend_from_slice(if kept == "-0" { b"0" } else { kept.as_bytes() });
}

#[cfg(test)]
mod tests {
    use super::{push_number, push_number_slow};

    /// The formatting before this module wrote digits itself: `{:.d$}`, zeros trimmed.
    fn format_reference(x: f64, decimals: usize) -> String {
        let text = format!("{x:.decimals$}");
        let t = if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            text
        };
        if t == "-0" { "0".into() } else { t }
    }

    #[test]
    fn rounding_is_f64_round() {
        let edge = [
            0.5,
            1.5,
            2.5,
            -0.5,
            -2.5,
            0.499_999_999_999_999_94,
            4_503_599_627_370_495.5,
            1e300,
            -0.0,
            7.0,
        ];
        for x in edge {
            assert_eq!(super::round_half_away(x).to_bits(), x.round().to_bits(), "{x:e}");
        }
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        for _ in 0..200_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let x = f64::from_bits(state) % 1e9;
            if x.is_finite() {
                assert_eq!(super::round_half_away(x).to_bits(), x.round().to_bits(), "{x:e}");
            }
        }
    }

    #[test]
    fn integer_formatting_matches_float_formatting_on_rounded_values() {
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for k in 0..200_000 {
            let decimals = if k % 2 == 0 { 6 } else { 5 };
            let magnitude = 10f64.powi((next() % 9) as i32 - 4);
            let raw = (next() as f64 / u64::MAX as f64 - 0.5) * magnitude;
            let x = super::round_to(raw, decimals);
            let (mut fast, mut slow) = (Vec::new(), Vec::new());
            push_number(&mut fast, x, decimals);
            push_number_slow(&mut slow, x, decimals);
            assert_eq!(fast, slow, "{x:e} at {decimals} decimals");
            assert_eq!(fast, format_reference(x, decimals).as_bytes(), "{x:e}");
        }
        for (x, want) in [
            (0.0, "0"),
            (-0.0, "0"),
            (-4e-7, "0"),
            (1.5, "1.5"),
            (-0.25, "-0.25"),
            (100.0, "100"),
        ] {
            let mut s = Vec::new();
            push_number(&mut s, x, 6);
            assert_eq!(s, want.as_bytes());
        }
    }
}
