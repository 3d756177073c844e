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

/// Text from bytes, or a `Parse` error naming the first byte that is not UTF-8.
///
/// # Errors
/// `BadArgument` with the byte offset (from 0) of the first invalid sequence.
pub fn utf8<'a>(file: &str, bytes: &'a [u8]) -> Result<&'a str, LoadError> {
    core::str::from_utf8(bytes).map_err(|e| {
        error(
            PkcalStatus::BadArgument,
            0,
            0,
            format_args!("{file}: not UTF-8 text (byte {} is invalid)", e.valid_up_to()),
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
        Ok(Self {
            machine,
            kind_index,
            serial,
        })
    }

    /// The index of the machine's kind in [`kind_names`].
    #[must_use]
    pub fn kind_index(&self) -> usize {
        self.kind_index
    }

    /// (command length N, pose length M).
    #[must_use]
    pub fn dims(&self) -> (usize, usize) {
        with_machine!(&self.machine, m => dims_of(m))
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

fn finite(values: &[f64]) -> Result<(), PkcalStatus> {
    if values.iter().all(|v| v.is_finite()) {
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
    let fits = |len: usize, width: usize| n.checked_mul(width).is_some_and(|need| need <= len);
    if !(fits(input.len(), A) && fits(output.len(), B)) {
        return Err((PkcalStatus::BadLength, 0));
    }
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

/// `f` on `n` rows of A values into rows of B values (see [`batch`]).
fn rows<const A: usize, const B: usize>(
    n: usize,
    input: &[f64],
    output: &mut [f64],
    f: impl Fn(&SVector<f64, A>) -> Result<SVector<f64, B>, PkcalStatus>,
) -> Result<(), BatchFailure> {
    batch::<A, B>(n, input, output, |x, y| map_one(x, y, &f))
}

/// What to do with a target whose solution needs the map outside its region: 0 refuse,
/// 1 clamp, 2 extrapolate.
#[must_use]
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
