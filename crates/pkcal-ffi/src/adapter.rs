//! The one place that calls pkcal's Rust APIs: parsing, loading, the kinematics and the
//! compensation, on slices, with lengths and finiteness checked and every Rust error turned
//! into a [`PkcalStatus`]. When those APIs change, this file changes; the C functions in
//! [`crate::ffi`] do not.
//!
//! Every machine kind goes through [`AnyMachine`] and [`with_machine!`], so a kind added to
//! the registry needs no change here. Maps (version 2 for every kind, version 1 for the
//! scissor) are in [`map`].

use core::fmt;
use core::sync::atomic::{AtomicU64, Ordering};

use pkcal_core::compensation::Outside;
use pkcal_core::nalgebra::SVector;
use pkcal_core::{AnyMachine, KINDS, KinematicsError, Mechanism, with_machine};
use pkcal_io::FormatError;
use pkcal_io::machine_file::parse_any_machine;

use crate::status::{LoadError, PkcalStatus};

mod map;

pub use map::{Map, machine_sha256};

/// The name under which a machine text appears in messages.
pub const MACHINE_TEXT: &str = "(machine text)";
/// The name under which a map text appears in messages.
pub const MAP_TEXT: &str = "(map text)";

/// A loaded machine of any registered kind.
#[derive(Debug, Clone)]
pub struct Machine {
    machine: AnyMachine,
    kind_index: usize,
    // Unique per loading (never reused), so that a map recognises the machine it was loaded
    // with in one comparison; any other machine is compared by value.
    serial: u64,
    // (N, M), kept so that the per-call length checks need no dispatch on the kind.
    dims: (usize, usize),
}

/// The serial number of the next machine loaded.
static NEXT_SERIAL: AtomicU64 = AtomicU64::new(0);

/// The names of a registered kind and of its axes.
#[derive(Debug, Clone)]
pub struct KindNames {
    /// The kind's name (`scissor-2015`).
    pub kind: &'static str,
    /// The command axes, in command order.
    pub commands: Vec<&'static str>,
    /// The pose axes, in pose order.
    pub poses: Vec<&'static str>,
}

/// The names of every registered kind, in registry order (the order of
/// [`Machine::kind_index`]).
#[must_use]
pub fn kind_names() -> Vec<KindNames> {
    KINDS
        .iter()
        .map(|k| KindNames {
            kind: k.name,
            commands: k.command_names().collect(),
            poses: k.pose_names().collect(),
        })
        .collect()
}

fn error(code: PkcalStatus, line: usize, column: usize, message: impl fmt::Display) -> LoadError {
    LoadError::new(code, line, column, message)
}

fn format_error(e: &FormatError) -> LoadError {
    let (line, column) = match e {
        FormatError::Syntax { line, column, .. } | FormatError::Value { line, column, .. } => {
            (*line, *column)
        }
        _ => (e.line(), 0),
    };
    error(PkcalStatus::Parse, line, column, e)
}

/// Text from bytes, or an error naming the first byte that is not UTF-8: its 1-based line
/// and column (in bytes) and its offset.
///
/// # Errors
/// `BadArgument` with the line, column and byte offset (from 0) of the first invalid
/// sequence.
pub fn utf8<'a>(file: &str, bytes: &'a [u8]) -> Result<&'a str, LoadError> {
    core::str::from_utf8(bytes).map_err(|e| {
        let valid = &bytes[..e.valid_up_to()];
        let line = 1 + valid.iter().filter(|b| **b == b'\n').count();
        let column = 1 + valid.iter().rev().take_while(|b| **b != b'\n').count();
        error(
            PkcalStatus::BadArgument,
            line,
            column,
            format_args!(
                "{file}:{line}:{column}: not UTF-8 text (byte {} is invalid)",
                e.valid_up_to()
            ),
        )
    })
}

impl Machine {
    /// Parses a machine file of any registered kind.
    ///
    /// # Errors
    /// `Parse` with the line, column, key and value of the first problem.
    pub fn from_toml(text: &str) -> Result<Self, LoadError> {
        let machine = parse_any_machine(MACHINE_TEXT, text).map_err(|e| format_error(&e))?;
        let name = machine.info().name;
        let kind_index = KINDS.iter().position(|k| k.name == name).unwrap_or(0);
        let serial = NEXT_SERIAL.fetch_add(1, Ordering::Relaxed);
        let dims = with_machine!(&machine, m => dims_of(m));
        Ok(Self {
            machine,
            kind_index,
            serial,
            dims,
        })
    }

    /// The index of the machine's kind in [`kind_names`].
    #[must_use]
    pub fn kind_index(&self) -> usize {
        self.kind_index
    }

    /// (command length N, pose length M).
    #[must_use]
    #[inline]
    pub fn dims(&self) -> (usize, usize) {
        self.dims
    }

    /// The (input, output) widths of a call from a pose to a command: (M, N).
    #[must_use]
    #[inline]
    pub fn pose_to_command(&self) -> (usize, usize) {
        let (n, m) = self.dims();
        (m, n)
    }

    /// The (input, output) widths of a call from a command to a pose: (N, M).
    #[must_use]
    #[inline]
    pub fn command_to_pose(&self) -> (usize, usize) {
        self.dims()
    }

    /// Ideal inverse kinematics of one pose.
    ///
    /// # Errors
    /// `BadLength`, `NotFinite`, or the kinematics failure.
    pub fn ideal_inverse(&self, pose: &[f64], command: &mut [f64]) -> Result<(), PkcalStatus> {
        with_machine!(&self.machine, m => map_one(pose, command, |p| m.ideal_inverse(p).map_err(kinematics)))
    }

    /// Real forward kinematics of one command.
    ///
    /// # Errors
    /// As [`Machine::ideal_inverse`].
    pub fn forward(&self, command: &[f64], pose: &mut [f64]) -> Result<(), PkcalStatus> {
        with_machine!(&self.machine, m => map_one(command, pose, |q| m.forward(q).map_err(kinematics)))
    }

    /// Real inverse kinematics (Newton) of one pose.
    ///
    /// # Errors
    /// As [`Machine::ideal_inverse`].
    pub fn inverse(&self, pose: &[f64], command: &mut [f64]) -> Result<(), PkcalStatus> {
        with_machine!(&self.machine, m => map_one(pose, command, |p| m.inverse(p).map_err(kinematics)))
    }

    /// [`Machine::ideal_inverse`] of `n` rows (the dispatch on the kind done once).
    ///
    /// # Errors
    /// As [`batch`].
    pub fn ideal_inverse_batch(
        &self,
        n: usize,
        poses: &[f64],
        commands: &mut [f64],
    ) -> Result<(), BatchFailure> {
        with_machine!(&self.machine, m => rows(n, poses, commands, |p| m.ideal_inverse(p).map_err(kinematics)))
    }

    /// [`Machine::forward`] of `n` rows.
    ///
    /// # Errors
    /// As [`batch`].
    pub fn forward_batch(&self, n: usize, commands: &[f64], poses: &mut [f64]) -> Result<(), BatchFailure> {
        with_machine!(&self.machine, m => rows(n, commands, poses, |q| m.forward(q).map_err(kinematics)))
    }

    /// [`Machine::inverse`] of `n` rows.
    ///
    /// # Errors
    /// As [`batch`].
    pub fn inverse_batch(&self, n: usize, poses: &[f64], commands: &mut [f64]) -> Result<(), BatchFailure> {
        with_machine!(&self.machine, m => rows(n, poses, commands, |p| m.inverse(p).map_err(kinematics)))
    }

    /// Whether a pose lies in the nominal workspace.
    ///
    /// # Errors
    /// `BadLength`, `NotFinite`, `OutsideWorkspace`.
    pub fn check_pose(&self, pose: &[f64]) -> Result<(), PkcalStatus> {
        with_machine!(&self.machine, m => check_one(pose, |p| m.check_pose(p).map_err(kinematics)))
    }

    /// Whether a command is admissible.
    ///
    /// # Errors
    /// `BadLength`, `NotFinite`, `OutsideWorkspace`.
    pub fn check_command(&self, command: &[f64]) -> Result<(), PkcalStatus> {
        with_machine!(&self.machine, m => check_one(command, |q| m.check_command(q).map_err(kinematics)))
    }
}

fn dims_of<Mech: Mechanism<N, M>, const N: usize, const M: usize>(_: &Mech) -> (usize, usize) {
    (N, M)
}

/// The status of a kinematics failure.
fn kinematics(e: KinematicsError) -> PkcalStatus {
    match e {
        KinematicsError::OutsideWorkspace(_) => PkcalStatus::OutsideWorkspace,
        KinematicsError::CannotAssemble { .. } => PkcalStatus::CannotAssemble,
        KinematicsError::Domain { .. } => PkcalStatus::Domain,
        KinematicsError::NoConvergence { .. } => PkcalStatus::NoConvergence,
        KinematicsError::Singular { .. } => PkcalStatus::Singular,
        _ => PkcalStatus::Kinematics,
    }
}

/// Whether the few values of one row are all finite, in a few instructions without
/// branches: `v - v` is 0 for a finite `v` and NaN for an infinite or NaN one, and a sum
/// with a NaN in it is NaN. (A chain of dependent additions: for a row, not a batch; see
/// [`all_finite`].)
#[inline]
#[allow(clippy::eq_op)] // `v - v` on purpose: 0 or NaN.
fn row_finite(values: &[f64]) -> bool {
    values.iter().fold(0.0, |sum, v| sum + (v - v)) == 0.0
}

#[inline]
fn finite(values: &[f64]) -> Result<(), PkcalStatus> {
    if row_finite(values) {
        Ok(())
    } else {
        Err(PkcalStatus::NotFinite)
    }
}

/// Checks one input vector of length A and passes it to `check`.
fn check_one<const A: usize>(
    input: &[f64],
    check: impl FnOnce(&SVector<f64, A>) -> Result<(), PkcalStatus>,
) -> Result<(), PkcalStatus> {
    if input.len() != A {
        return Err(PkcalStatus::BadLength);
    }
    finite(input)?;
    check(&SVector::<f64, A>::from_column_slice(input))
}

/// Maps one input vector of length A to one output of length B; the output is written
/// only on success.
#[inline]
fn map_one<const A: usize, const B: usize>(
    input: &[f64],
    output: &mut [f64],
    f: impl FnOnce(&SVector<f64, A>) -> Result<SVector<f64, B>, PkcalStatus>,
) -> Result<(), PkcalStatus> {
    if input.len() != A || output.len() != B {
        return Err(PkcalStatus::BadLength);
    }
    finite(input)?;
    let y = f(&SVector::<f64, A>::from_column_slice(input))?;
    finite(y.as_slice())?;
    output.copy_from_slice(y.as_slice());
    Ok(())
}

/// A batch failure: the status and the index of the failing item (from 0).
pub type BatchFailure = (PkcalStatus, usize);

/// The first `n` rows of `input` (A values each) and of `output` (B values each).
///
/// # Errors
/// `BadLength` (index 0) when `n` rows do not fit in a buffer.
#[allow(clippy::type_complexity)]
fn fitted<'a, 'b, const A: usize, const B: usize>(
    n: usize,
    input: &'a [f64],
    output: &'b mut [f64],
) -> Result<(&'a [f64], &'b mut [f64]), BatchFailure> {
    match (n.checked_mul(A), n.checked_mul(B)) {
        (Some(a), Some(b)) if a <= input.len() && b <= output.len() => Ok((&input[..a], &mut output[..b])),
        _ => Err((PkcalStatus::BadLength, 0)),
    }
}

/// Applies `one` to `n` rows of `input` (A values each) into `output` (B values each),
/// row after row; stops at the first failure, with the rows before it written. The widths
/// are constants, so that the row loop compiles to fixed-size rows.
///
/// # Errors
/// `BadLength` (index 0) when `n` rows do not fit in a buffer; else the first failure.
fn batch<const A: usize, const B: usize>(
    n: usize,
    input: &[f64],
    output: &mut [f64],
    mut one: impl FnMut(&[f64], &mut [f64]) -> Result<(), PkcalStatus>,
) -> Result<(), BatchFailure> {
    let (input, output) = fitted::<A, B>(n, input, output)?;
    // Every kind has at least one command and one pose value; `max(1)` only keeps
    // `chunks_exact` total should a width of 0 ever be passed.
    let rows = input
        .chunks_exact(A.max(1))
        .zip(output.chunks_exact_mut(B.max(1)));
    for (index, (x, y)) in rows.take(n).enumerate() {
        one(x, y).map_err(|status| (status, index))?;
    }
    Ok(())
}

/// Whether every value is finite, without an early exit (a loop the compiler vectorises).
#[inline]
fn all_finite(values: &[f64]) -> bool {
    values.iter().fold(true, |ok, v| ok & v.is_finite())
}

/// The index of the first row (A values each) that holds a value that is not finite.
fn first_non_finite_row<const A: usize>(input: &[f64]) -> Option<usize> {
    const BLOCK: usize = 512;
    input
        .chunks(BLOCK)
        .enumerate()
        .find(|(_, block)| !all_finite(block))
        .and_then(|(b, block)| {
            block
                .iter()
                .position(|v| !v.is_finite())
                .map(|i| (b * BLOCK + i) / A.max(1))
        })
}

/// `f` on `n` rows of A values into rows of B values, as [`map_one`] row after row (the
/// same checks, the same results, stopping at the first failure with the rows before it
/// written), but faster: the inputs are checked for finiteness in one vectorised pass
/// first, and each row runs without a per-row length check.
///
/// # Errors
/// `BadLength` (index 0) when `n` rows do not fit in a buffer; else the first failure
/// (`NotFinite` at the first row with a non-finite input or output).
fn rows<const A: usize, const B: usize>(
    n: usize,
    input: &[f64],
    output: &mut [f64],
    f: impl Fn(&SVector<f64, A>) -> Result<SVector<f64, B>, PkcalStatus>,
) -> Result<(), BatchFailure> {
    let (input, output) = fitted::<A, B>(n, input, output)?;
    if A == 0 || B == 0 {
        // No kind has an empty command or pose; refuse rather than loop on nothing.
        return Err((PkcalStatus::BadLength, 0));
    }
    let good = first_non_finite_row::<A>(input).unwrap_or(n);
    let rows = input[..good * A].chunks_exact(A).zip(output.chunks_exact_mut(B));
    for (index, (x, y)) in rows.enumerate() {
        let v = f(&SVector::<f64, A>::from_fn(|k, _| x[k])).map_err(|s| (s, index))?;
        if !row_finite(v.as_slice()) {
            return Err((PkcalStatus::NotFinite, index));
        }
        y.copy_from_slice(v.as_slice());
    }
    if good < n {
        Err((PkcalStatus::NotFinite, good))
    } else {
        Ok(())
    }
}

/// What to do with a target whose solution needs the map outside its region: 0 refuse,
/// 1 clamp, 2 extrapolate.
#[must_use]
#[inline]
pub fn outside_policy(code: i32) -> Option<Outside> {
    match code {
        0 => Some(Outside::Refuse),
        1 => Some(Outside::Clamp),
        2 => Some(Outside::Extrapolate),
        _ => None,
    }
}

fn compensation(e: pkcal_core::CompensationError) -> PkcalStatus {
    use pkcal_core::CompensationError as E;
    match e {
        E::OutsideRegion { .. } => PkcalStatus::OutsideMap,
        E::NoConvergence { .. } => PkcalStatus::NoConvergence,
        E::Kinematics(k) => kinematics(k),
        _ => PkcalStatus::Kinematics,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_that_is_not_utf8_is_refused_at_its_line_and_column() {
        let e = utf8("(t)", b"a = 1\nbc = \xff\n").expect_err("not UTF-8");
        assert_eq!((e.code, e.line, e.column), (PkcalStatus::BadArgument, 2, 6));
        assert_eq!(e.message, "(t):2:6: not UTF-8 text (byte 11 is invalid)");
        let e = utf8("(t)", b"\xc3").expect_err("a cut sequence");
        assert_eq!((e.line, e.column), (1, 1));
        assert_eq!(utf8("(t)", b"ok\n").map_err(|e| e.message), Ok("ok\n"));
    }

    /// A row function that fails on rows whose first value is 13 and makes a non-finite
    /// output on rows whose first value is 17.
    fn f(x: &SVector<f64, 3>) -> Result<SVector<f64, 2>, PkcalStatus> {
        match x[0] {
            13.0 => Err(PkcalStatus::Domain),
            17.0 => Ok(SVector::<f64, 2>::new(f64::INFINITY, 0.0)),
            _ => Ok(SVector::<f64, 2>::new(x[0] + x[1], x[2] * 2.0)),
        }
    }

    /// The arithmetic finiteness test of a row agrees with `f64::is_finite` on every mix of
    /// finite, huge, subnormal, infinite and NaN values.
    #[test]
    fn the_row_finiteness_test_is_is_finite() {
        let values = [
            0.0,
            -0.0,
            1.5,
            f64::MAX,
            -f64::MAX,
            f64::MIN_POSITIVE / 4.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for a in values {
            assert_eq!(row_finite(&[a]), a.is_finite(), "{a}");
            for b in values {
                for c in values {
                    let want = a.is_finite() && b.is_finite() && c.is_finite();
                    assert_eq!(row_finite(&[a, b, c]), want, "{a} {b} {c}");
                }
            }
        }
        assert!(row_finite(&[]));
    }

    /// The fast batch gives what row after row of `map_one` gives (status, index, outputs),
    /// wherever the bad rows are, block boundaries included.
    #[test]
    fn the_fast_rows_equal_row_after_row_single_calls() {
        let n = 700;
        let base: Vec<f64> = (0..3 * n).map(|i| (i % 11) as f64 * 0.5 + 20.0).collect();
        let cases: [&[(usize, usize, f64)]; 7] = [
            &[],
            &[(0, 1, f64::NAN)],
            &[(170, 2, f64::NAN)],
            &[(171, 0, f64::INFINITY), (400, 1, f64::NAN)],
            &[(300, 0, 13.0), (500, 1, f64::NAN)],
            &[(600, 1, f64::NAN), (300, 0, 17.0)],
            &[(n - 1, 2, f64::NEG_INFINITY)],
        ];
        for bad in cases {
            let mut input = base.clone();
            for (row, col, v) in bad {
                input[3 * row + col] = *v;
            }
            let (mut fast, mut slow) = (vec![-1.0; 2 * n], vec![-1.0; 2 * n]);
            let got = rows::<3, 2>(n, &input, &mut fast, f);
            let want = batch::<3, 2>(n, &input, &mut slow, |x, y| map_one(x, y, f));
            assert_eq!(got, want, "{bad:?}");
            assert_eq!(fast, slow, "{bad:?}");
        }
        let mut out = vec![0.0; 2 * n];
        assert_eq!(
            rows::<3, 2>(n + 1, &base, &mut out, f),
            Err((PkcalStatus::BadLength, 0))
        );
        assert_eq!(
            rows::<3, 2>(usize::MAX, &base, &mut out, f),
            Err((PkcalStatus::BadLength, 0))
        );
    }
}
