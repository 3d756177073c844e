//! Vectorised kinematics over rows of an (n, width) array: the batch kernels of
//! `pkcal_core::batch` where the mechanism has them, otherwise the scalar trait methods row
//! by row, over rayon's threads in fixed chunks. Either way every row equals the scalar
//! call bit for bit, and a failure names the lowest failing row.

use numpy::ndarray::ArrayView2;
use pkcal_core::batch::{BatchError, CHUNK};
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

/// Runs `op` on every row of `input`, whose width the caller has checked.
///
/// # Errors
/// [`Failure::Kinematics`] naming the lowest failing row (unless `options.nan`).
pub fn run(
    machine: &Machine,
    op: Op,
    input: ArrayView2<'_, f64>,
    options: Options,
) -> Result<Output, Failure> {
    with_mechanism!(machine, m => run_on(m, machine, op, input, options))
}

fn run_on<Mech: Kernels<N, M> + RealInverse<N, M>, const N: usize, const M: usize>(
    mech: &Mech,
    machine: &Machine,
    op: Op,
    input: ArrayView2<'_, f64>,
    options: Options,
) -> Result<Output, Failure> {
    let names = Names {
        pose: machine.pose_axes(),
        command: machine.command_axes(),
    };
    let (width, _) = output_width(machine, op);
    if !options.nan
        && let Some(values) = kernel_path(mech, op, input, options.check)
    {
        return Ok(Output { values, ok: None });
    }
    let row = |k: usize, out: &mut [f64]| one_row(mech, &names, op, options.check, input, k, out);
    rows(input.nrows(), width, options.nan, row)
}

/// The batch kernels of `pkcal_core::batch` (over columns), for every mechanism: `None`
/// when the column counts do not match the mechanism's (a programming error; the rows are
/// then computed one by one, which gives the same values).
pub trait Kernels<const N: usize, const M: usize>: Mechanism<N, M> {
    /// Real forward kinematics of commands in N columns, into M pose columns.
    fn forward_columns(
        &self,
        input: &[Vec<f64>],
        output: &mut [Vec<f64>],
    ) -> Option<Result<(), BatchError<KinematicsError>>> {
        let (commands, poses) = column_arrays::<N, M>(input, output)?;
        Some(pkcal_core::batch::forward(self, commands, poses))
    }
    /// Ideal inverse kinematics of poses in M columns, into N command columns.
    fn ideal_inverse_columns(
        &self,
        input: &[Vec<f64>],
        output: &mut [Vec<f64>],
    ) -> Option<Result<(), BatchError<KinematicsError>>> {
        let (poses, commands) = column_arrays::<M, N>(input, output)?;
        Some(pkcal_core::batch::ideal_inverse(self, poses, commands))
    }
}

impl<T: Mechanism<N, M>, const N: usize, const M: usize> Kernels<N, M> for T {}

/// The columns as the arrays of slices the batch kernels take; `None` for a wrong count.
type Columns<'a, const I: usize, const O: usize> = ([&'a [f64]; I], [&'a mut [f64]; O]);

fn column_arrays<'a, const I: usize, const O: usize>(
    input: &'a [Vec<f64>],
    output: &'a mut [Vec<f64>],
) -> Option<Columns<'a, I, O>> {
    let inputs: [&[f64]; I] = std::array::from_fn(|j| input.get(j).map_or(&[][..], Vec::as_slice));
    let outputs: Vec<&mut [f64]> = output.iter_mut().map(Vec::as_mut_slice).collect();
    let outputs: [&mut [f64]; O] = outputs.try_into().ok()?;
    (input.len() == I).then_some((inputs, outputs))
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
        let numbers: Vec<String> = values.iter().map(ToString::to_string).collect();
        format!("{what} ({}) = ({})", axes.join(", "), numbers.join(", "))
    }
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

/// The batch-kernel path: the kernel over chunks of [`CHUNK`] rows on rayon's threads (as
/// the kernels' `par_` variants split them), each chunk gathered into columns that stay in
/// cache and scattered into the output, with the checks before and after. `None` when the
/// mechanism has no kernel for `op`, and when any row fails: the row path then finds the
/// first failure in row order (check, compute, check of the result) and words it.
fn kernel_path<Mech: Kernels<N, M>, const N: usize, const M: usize>(
    mech: &Mech,
    op: Op,
    input: ArrayView2<'_, f64>,
    check: bool,
) -> Option<Vec<f64>> {
    if !matches!(op, Op::Forward | Op::IdealInverse) || (check && !inputs_pass(mech, op, &input)) {
        return None;
    }
    let (width_in, width_out) = if op.takes_poses() { (M, N) } else { (N, M) };
    let kernel = |columns: &[Vec<f64>], result: &mut [Vec<f64>]| match op {
        Op::Forward => mech.forward_columns(columns, result),
        _ => mech.ideal_inverse_columns(columns, result),
    };
    // Whether the mechanism has this kernel at all: a probe on no rows.
    kernel(&vec![Vec::new(); width_in], &mut vec![Vec::new(); width_out])?.ok()?;
    let mut values = vec![0.0; input.nrows() * width_out];
    let all_ok = values
        .par_chunks_mut(CHUNK * width_out)
        .enumerate()
        .map(|(c, out)| {
            let rows = c * CHUNK..c * CHUNK + out.len() / width_out;
            let columns: Vec<Vec<f64>> = (0..width_in)
                .map(|j| rows.clone().map(|k| input[[k, j]]).collect())
                .collect();
            let mut result = vec![vec![0.0; rows.len()]; width_out];
            let done = kernel(&columns, &mut result);
            for (i, row) in out.chunks_mut(width_out).enumerate() {
                for (j, v) in row.iter_mut().enumerate() {
                    *v = result[j][i];
                }
            }
            done.is_some_and(|r| r.is_ok())
        })
        .reduce(|| true, |a, b| a && b);
    if !all_ok || (check && op.takes_poses() && !commands_pass(mech, &values)) {
        return None;
    }
    Some(values)
}

/// Whether every input row lies in the workspace (checked in parallel).
fn inputs_pass<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    mech: &Mech,
    op: Op,
    input: &ArrayView2<'_, f64>,
) -> bool {
    let poses = op.takes_poses();
    (0..input.nrows()).into_par_iter().with_min_len(CHUNK).all(|k| {
        if poses {
            mech.check_pose(&row_vector::<M>(input, k)).is_ok()
        } else {
            mech.check_command(&row_vector::<N>(input, k)).is_ok()
        }
    })
}

/// Whether every command an inverse kinematics produced is admissible, as `pkcal ik`
/// requires.
fn commands_pass<Mech: Mechanism<N, M>, const N: usize, const M: usize>(mech: &Mech, values: &[f64]) -> bool {
    values.par_chunks(N * CHUNK).all(|chunk| {
        chunk.chunks(N).all(|q| {
            mech.check_command(&SVector::<f64, N>::from_column_slice(q))
                .is_ok()
        })
    })
}

/// Computes one row into `out` (width values), with the CLI's checks when `check`.
fn one_row<Mech: RealInverse<N, M>, const N: usize, const M: usize>(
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

/// Computes every row with `f` (over rayon's threads in chunks of [`CHUNK`] rows): the
/// lowest failing row, or with `nan` NaN rows and a mask.
fn rows(
    n: usize,
    width: usize,
    nan: bool,
    f: impl Fn(usize, &mut [f64]) -> Result<(), Failure> + Sync,
) -> Result<Output, Failure> {
    let mut values = vec![0.0; n * width];
    let step = CHUNK * width.max(1);
    if !nan {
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
        return results
            .into_iter()
            .collect::<Result<(), _>>()
            .map(|()| Output { values, ok: None });
    }
    let mut ok = vec![true; n];
    values
        .par_chunks_mut(step)
        .zip(ok.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, (chunk, flags))| {
            for (i, (out, flag)) in chunk.chunks_mut(width).zip(flags.iter_mut()).enumerate() {
                if f(c * CHUNK + i, out).is_err() {
                    out.fill(f64::NAN);
                    *flag = false;
                }
            }
        });
    Ok(Output { values, ok: Some(ok) })
}
