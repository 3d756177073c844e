//! Vectorised kinematics over rows of an (n, width) array, written straight into the
//! caller's row-major output: the real forward kinematics through the mechanism's batch
//! kernel on rows (`Mechanism::forward_rows`, lane-parallel for the scissor), the other
//! per-pose kernels (`ideal_inverse`, … — what `pkcal_core::batch` loops over, column by
//! column) row by row; over rayon's threads in the batch kernels' chunks of [`CHUNK`] rows.
//! Every row equals the scalar call bit for bit, and a failure names the lowest failing
//! row.

use numpy::ndarray::{ArrayView2, Axis, Slice};
use pkcal_core::batch::CHUNK;
use pkcal_core::nalgebra::SVector;
use pkcal_core::{KinematicsError, Mechanism};
use rayon::prelude::*;

use super::{Failure, Machine, chain, with_mechanism};

/// The computation to run on every row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    /// Poses (n, M) → commands (n, N), nominal model.
    IdealInverse,
    /// Poses (n, M) → commands (n, N), real machine (Newton).
    Inverse,
    /// Commands (n, N) → poses (n, M), nominal model.
    IdealForward,
    /// Commands (n, N) → poses (n, M), real machine.
    Forward,
    /// Commands (n, N) → ∂pose/∂command (n, M, N), nominal model.
    IdealJacobian,
    /// Commands (n, N) → ∂pose/∂command (n, M, N), real machine.
    Jacobian,
    /// Commands (n, N) → ∂pose/∂params (n, M, P), real machine.
    ParamJacobian,
}

impl Op {
    /// Whether the rows are poses (otherwise commands).
    #[must_use]
    pub fn takes_poses(self) -> bool {
        matches!(self, Op::IdealInverse | Op::Inverse)
    }
}

/// The options of a batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Options {
    /// Check every input (and every inverse's command) against the workspace, as the CLI
    /// does.
    pub check: bool,
    /// Give failing rows NaN values (and `ok = false`) instead of failing.
    pub nan: bool,
}

/// The values of a batch, row-major, with `ok` per row under [`Options::nan`].
#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    /// Values, `width` per row, row-major.
    pub values: Vec<f64>,
    /// Whether each row succeeded (`None` when failures raise).
    pub ok: Option<Vec<bool>>,
}

/// The number of values per output row of `op`: N, M, M·N or M·P.
#[must_use]
pub fn output_width(machine: &Machine, op: Op) -> (usize, Vec<usize>) {
    let n = machine.command_axes().len();
    let m = machine.pose_axes().len();
    let p = machine.param_names().len();
    let shape = match op {
        Op::IdealInverse | Op::Inverse => vec![n],
        Op::IdealForward | Op::Forward => vec![m],
        Op::IdealJacobian | Op::Jacobian => vec![m, n],
        Op::ParamJacobian => vec![m, p],
    };
    (shape.iter().product(), shape)
}

/// Runs `op` on every row of `input` (whose width the caller has checked) into `out`, row
/// after row (`input.nrows()` × [`output_width`] values, row-major): the results are
/// written straight into the caller's buffer (the NumPy output array), in parallel chunks
/// of [`CHUNK`] rows, so that no intermediate copy is made and the pages of a fresh array
/// are first touched on every core. Returns `ok` per row under [`Options::nan`].
///
/// On an error, `out` holds the rows computed before it (and unspecified values after).
///
/// # Errors
/// [`Failure::Kinematics`] naming the lowest failing row (unless `options.nan`), or
/// [`Failure::Argument`] when `out` has another length (a programming error).
pub fn run_into(
    machine: &Machine,
    op: Op,
    input: ArrayView2<'_, f64>,
    options: Options,
    out: &mut [f64],
) -> Result<Option<Vec<bool>>, Failure> {
    let (width, _) = output_width(machine, op);
    if out.len() != input.nrows() * width {
        return Err(Failure::Argument(format!(
            "internal error: an output of {} values for {} rows of {width}",
            out.len(),
            input.nrows()
        )));
    }
    with_mechanism!(machine, m => run_on(m, machine, op, input, options, out))
}

fn run_on<Mech: RealInverse<N, M>, const N: usize, const M: usize>(
    mech: &Mech,
    machine: &Machine,
    op: Op,
    input: ArrayView2<'_, f64>,
    options: Options,
    out: &mut [f64],
) -> Result<Option<Vec<bool>>, Failure> {
    let names = Names {
        pose: machine.pose_axes(),
        command: machine.command_axes(),
    };
    if !options.nan && kernel_path(mech, op, &input, options.check, out) {
        return Ok(None);
    }
    let (width, _) = output_width(machine, op);
    let row = |k: usize, o: &mut [f64]| one_row(mech, &names, op, options.check, input, k, o);
    if !options.nan {
        return rows(out, width, row);
    }
    // errors="nan": each chunk through the same kernel first; only a chunk where a row
    // fails goes row by row (the same values either way, bit for bit).
    let chunk_kernel = |c: usize, o: &mut [f64]| {
        let first = c * CHUNK;
        let sub = input.slice_axis(Axis(0), Slice::from(first..first + o.len() / width));
        kernel_path(mech, op, &sub, options.check, o)
    };
    nan_rows(out, width, chunk_kernel, row).map(Some)
}

/// The fast path of `forward` (the mechanism's batch kernel on rows, after the CLI's checks
/// of the chunk, `Mechanism::admits_command_rows`) and `ideal_inverse` (the batch kernels'
/// loop, one pose after the other, with the CLI's checks fused in): each row's result
/// written straight into `out`. `false`
/// for another op and when a row fails: the row path then computes every row again and
/// words the lowest failure (the values are the same either way).
fn kernel_path<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    mech: &Mech,
    op: Op,
    input: &ArrayView2<'_, f64>,
    check: bool,
    out: &mut [f64],
) -> bool {
    // One loop with the checks and one without: no test of `check` per pose.
    match (op, check) {
        (Op::Forward, check) => forward_rows::<Mech, N, M>(mech, input, out, check),
        (Op::IdealInverse, false) => fill::<M, N>(input, out, |p| mech.ideal_inverse(p).ok()),
        (Op::IdealInverse, true) => fill::<M, N>(input, out, |p| {
            mech.check_pose(p).ok()?;
            let q = mech.ideal_inverse(p).ok()?;
            mech.check_command(&q).ok().map(|()| q)
        }),
        _ => false,
    }
}

/// The real forward kinematics of every row into `out` with the mechanism's batch kernel,
/// [`Mechanism::forward_rows`] (the scissor's computes several rows at once, bit-identical
/// to [`Mechanism::forward`]), over rayon's threads in chunks of [`CHUNK`] rows, with
/// `check` once [`Mechanism::admits_command_rows`] has accepted every row of the chunk;
/// `false` where a row is refused or fails. A non-contiguous input goes row by row
/// through [`Mechanism::check_command`] and [`Mechanism::forward`].
fn forward_rows<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    mech: &Mech,
    input: &ArrayView2<'_, f64>,
    out: &mut [f64],
    check: bool,
) -> bool {
    let Some(rows) = input.as_slice() else {
        return fill::<N, M>(input, out, |q| {
            if check {
                mech.check_command(q).ok()?;
            }
            mech.forward(q).ok()
        });
    };
    rows.par_chunks(CHUNK * N)
        .zip(out.par_chunks_mut(CHUNK * M))
        .all(|(ins, outs)| {
            (!check || mech.admits_command_rows(ins))
                && mech.forward_rows(ins, outs).is_ok()
                && outs.iter().all(|x| x.is_finite())
        })
}

/// `f` on every row of `input` (I values) into `out` (O values a row), over rayon's
/// threads in chunks of [`CHUNK`] rows; `false` (and stops) at a row where it gives `None`.
fn fill<const I: usize, const O: usize>(
    input: &ArrayView2<'_, f64>,
    out: &mut [f64],
    f: impl Fn(&SVector<f64, I>) -> Option<SVector<f64, O>> + Sync,
) -> bool {
    let one = |v: &SVector<f64, I>, o: &mut [f64]| {
        f(v).filter(|w| w.iter().all(|x| x.is_finite()))
            .map(|w| o.copy_from_slice(w.as_slice()))
            .is_some()
    };
    if let Some(rows) = input.as_slice() {
        return rows
            .par_chunks(CHUNK * I.max(1))
            .zip(out.par_chunks_mut(CHUNK * O.max(1)))
            .all(|(ins, outs)| {
                ins.chunks_exact(I.max(1))
                    .zip(outs.chunks_exact_mut(O.max(1)))
                    .all(|(v, o)| one(&SVector::<f64, I>::from_column_slice(v), o))
            });
    }
    out.par_chunks_mut(CHUNK * O.max(1)).enumerate().all(|(c, outs)| {
        outs.chunks_exact_mut(O.max(1))
            .enumerate()
            .all(|(i, o)| one(&row_vector::<I>(input, c * CHUNK + i), o))
    })
}

/// The real inverse kinematics of `pkcal ik --real`, where a kind has its own.
pub trait RealInverse<const N: usize, const M: usize>: Mechanism<N, M> {
    /// `None` where the kind has none (the binding then checks the pose against the nominal
    /// workspace, runs [`Mechanism::inverse`] and checks its command); otherwise the
    /// command, or the CLI's message why there is none.
    fn cli_real_inverse(&self, _pose: &SVector<f64, M>) -> Option<Result<SVector<f64, N>, String>> {
        None
    }
}

impl RealInverse<2, 2> for pkcal_core::Scissor {
    /// As `pkcal ik --real`: every admissible command (within the command limits, not the
    /// nominal workspace) that reaches the target, the nearest to the ideal command first.
    fn cli_real_inverse(&self, pose: &SVector<f64, 2>) -> Option<Result<SVector<f64, 2>, String>> {
        let found = self.real_inverse_solutions(pose);
        Some(found.commands.first().copied().ok_or_else(|| {
            let nominal = self
                .check_pose(pose)
                .err()
                .map_or(String::new(), |e| format!(" (the nominal workspace: {e})"));
            format!(
                "no command within the command limits puts the real machine there{nominal}; searched by damped Newton from the ideal command and from a grid over the admissible commands"
            )
        }))
    }
}

impl RealInverse<3, 3> for pkcal_core::LinearDelta {}

impl RealInverse<6, 6> for pkcal_core::Stewart {}

/// Axis names, for messages.
struct Names {
    pose: Vec<&'static str>,
    command: Vec<&'static str>,
}

impl Names {
    fn describe(&self, poses: bool, values: &[f64]) -> String {
        let (what, axes) = if poses {
            ("target", &self.pose)
        } else {
            ("command", &self.command)
        };
        format!("{what} ({}) = ({})", axes.join(", "), numbers(values))
    }
}

/// A number for a message: as Rust prints it (the shortest text that reads back the same
/// value) where that is short, in exponent form below 1e-4 and from 1e16 on (1e308 is
/// `1e308`, not 309 digits; 1e-320 is `1e-320`, not 320 zeros).
#[must_use]
pub fn number(v: f64) -> String {
    let size = v.abs();
    if v == 0.0 || !v.is_finite() || (1e-4..1e16).contains(&size) {
        v.to_string()
    } else {
        format!("{v:e}")
    }
}

fn numbers(values: &[f64]) -> String {
    values.iter().map(|v| number(*v)).collect::<Vec<_>>().join(", ")
}

/// Refuses a row whose result is not finite (a bare formula, `check=False`, far outside
/// the workspace): never an inf or NaN returned as a value.
fn finite_result(names: &Names, op: Op, out: &[f64]) -> Result<(), String> {
    if out.iter().all(|v| v.is_finite()) {
        return Ok(());
    }
    let what = match op {
        Op::IdealInverse | Op::Inverse => names.describe(false, out),
        Op::IdealForward | Op::Forward => {
            let axes = names.pose.join(", ");
            format!("pose ({axes}) = ({})", numbers(out))
        }
        Op::IdealJacobian | Op::Jacobian | Op::ParamJacobian => "Jacobian".to_owned(),
    };
    Err(format!(
        "the {what} is not finite: the formula has no usable result there (check=True refuses such inputs by the workspace limits)"
    ))
}

fn row_vector<const K: usize>(input: &ArrayView2<'_, f64>, k: usize) -> SVector<f64, K> {
    SVector::<f64, K>::from_fn(|j, _| input[[k, j]])
}

fn fail(row: usize, message: String) -> Failure {
    Failure::Kinematics {
        row: Some(row),
        message: format!("row {row}: {message}"),
    }
}

/// Computes one row into `out` (width values), with the CLI's checks when `check`, and
/// refuses a result that is not finite.
fn one_row<Mech: RealInverse<N, M>, const N: usize, const M: usize>(
    mech: &Mech,
    names: &Names,
    op: Op,
    check: bool,
    input: ArrayView2<'_, f64>,
    k: usize,
    out: &mut [f64],
) -> Result<(), Failure> {
    compute_row(mech, names, op, check, input, k, out)?;
    finite_result(names, op, out).map_err(|m| {
        let poses = op.takes_poses();
        fail(
            k,
            format!("{}: {m}", names.describe(poses, &input.row(k).to_vec())),
        )
    })
}

/// Computes one row into `out` (width values), with the CLI's checks when `check`.
fn compute_row<Mech: RealInverse<N, M>, const N: usize, const M: usize>(
    mech: &Mech,
    names: &Names,
    op: Op,
    check: bool,
    input: ArrayView2<'_, f64>,
    k: usize,
    out: &mut [f64],
) -> Result<(), Failure> {
    let poses = op.takes_poses();
    let context = || names.describe(poses, &input.row(k).to_vec());
    let at = |e: KinematicsError| fail(k, format!("{}: {}", context(), chain(&e)));
    if poses {
        let p = row_vector::<M>(&input, k);
        if check
            && op == Op::Inverse
            && let Some(found) = mech.cli_real_inverse(&p)
        {
            let q = found.map_err(|m| fail(k, format!("{}: {m}", context())))?;
            out.copy_from_slice(q.as_slice());
            return Ok(());
        }
        if check {
            mech.check_pose(&p).map_err(at)?;
        }
        let q = if op == Op::Inverse {
            mech.inverse(&p)
        } else {
            mech.ideal_inverse(&p)
        }
        .map_err(at)?;
        if check {
            mech.check_command(&q).map_err(|e| {
                fail(
                    k,
                    format!(
                        "the {} for {}: {}",
                        names.describe(false, q.as_slice()),
                        context(),
                        chain(&e)
                    ),
                )
            })?;
        }
        out.copy_from_slice(q.as_slice());
        return Ok(());
    }
    let q = row_vector::<N>(&input, k);
    if check {
        mech.check_command(&q).map_err(at)?;
    }
    command_row(mech, op, &q, out).map_err(at)
}

/// Writes the result of a command-input `op` at `q` into `out`, row-major.
fn command_row<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    mech: &Mech,
    op: Op,
    q: &SVector<f64, N>,
    out: &mut [f64],
) -> Result<(), KinematicsError> {
    match op {
        Op::IdealForward => out.copy_from_slice(mech.ideal_forward(q)?.as_slice()),
        Op::Forward => out.copy_from_slice(mech.forward(q)?.as_slice()),
        Op::IdealJacobian => row_major(&mech.ideal_jacobian(q)?, out),
        Op::Jacobian => row_major(&mech.jacobian(q)?, out),
        Op::ParamJacobian => row_major(&mech.param_jacobian(q)?, out),
        Op::IdealInverse | Op::Inverse => unreachable!("pose inputs are handled by one_row"),
    }
    Ok(())
}

fn row_major<R: pkcal_core::nalgebra::Dim, C: pkcal_core::nalgebra::Dim, S>(
    j: &pkcal_core::nalgebra::Matrix<f64, R, C, S>,
    out: &mut [f64],
) where
    S: pkcal_core::nalgebra::RawStorage<f64, R, C>,
{
    let cols = j.ncols();
    for (r, row) in out.chunks_mut(cols).enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = j[(r, c)];
        }
    }
}

/// Computes every row with `f` into `values` (over rayon's threads in chunks of [`CHUNK`]
/// rows); the lowest failing row.
fn rows(
    values: &mut [f64],
    width: usize,
    f: impl Fn(usize, &mut [f64]) -> Result<(), Failure> + Sync,
) -> Result<Option<Vec<bool>>, Failure> {
    let step = CHUNK * width.max(1);
    let results: Vec<Result<(), Failure>> = values
        .par_chunks_mut(step)
        .enumerate()
        .map(|(c, chunk)| {
            chunk
                .chunks_mut(width)
                .enumerate()
                .try_for_each(|(i, out)| f(c * CHUNK + i, out))
        })
        .collect();
    results.into_iter().collect::<Result<(), _>>().map(|()| None)
}

/// errors="nan": every chunk of [`CHUNK`] rows through `kernel` (chunk index, its output;
/// `false` where a row fails), and a chunk it refuses row by row with `f`: NaN rows and
/// the mask.
fn nan_rows(
    values: &mut [f64],
    width: usize,
    kernel: impl Fn(usize, &mut [f64]) -> bool + Sync,
    f: impl Fn(usize, &mut [f64]) -> Result<(), Failure> + Sync,
) -> Result<Vec<bool>, Failure> {
    let step = CHUNK * width.max(1);
    let mut ok = vec![true; values.len() / width.max(1)];
    values
        .par_chunks_mut(step)
        .zip(ok.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, (chunk, flags))| {
            if kernel(c, chunk) {
                return;
            }
            for (i, (out, flag)) in chunk.chunks_mut(width).zip(flags.iter_mut()).enumerate() {
                if f(c * CHUNK + i, out).is_err() {
                    out.fill(f64::NAN);
                    *flag = false;
                }
            }
        });
    Ok(ok)
}
