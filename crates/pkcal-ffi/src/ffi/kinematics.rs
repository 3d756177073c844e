//! The kinematics entry points: single rows and batches of rows.

use super::PkcalMachine;
use super::raw::{Need, buffers, guard, guard_batch, handle, input};
use crate::adapter::{self, Machine};
use crate::status::PkcalStatus;

/// A machine method on one input row into one output row.
type RowFn = fn(&Machine, &[f64], &mut [f64]) -> Result<(), PkcalStatus>;

/// The (input, output) widths of a direction: [`Machine::pose_to_command`] or
/// [`Machine::command_to_pose`].
type Widths = fn(&Machine) -> (usize, usize);

/// One row through `f`, every pointer checked.
///
/// # Safety
/// As the single-pose entry points: `machine` NULL or live; `x` NULL or valid for
/// `x_len` reads, `y` NULL or valid for `y_len` writes.
unsafe fn single(
    machine: *const PkcalMachine,
    x: *const f64,
    x_len: usize,
    y: *mut f64,
    y_len: usize,
    (f, widths): (RowFn, Widths),
) -> PkcalStatus {
    guard(|| {
        // SAFETY: forwarded from this function's contract.
        let m = unsafe { handle(machine) }?;
        let (a, b) = widths(&m.inner);
        // SAFETY: forwarded from this function's contract.
        let (x, y) = unsafe { buffers((x, x_len, Need::Row(a)), (y, y_len, Need::Row(b))) }?;
        f(&m.inner, x, y)
    })
}

/// A machine method on `n` rows of input into `n` rows of output.
type BatchFn = fn(&Machine, usize, &[f64], &mut [f64]) -> Result<(), adapter::BatchFailure>;

/// `n` rows through `f`, every pointer checked.
///
/// # Safety
/// As [`single`], and `done` NULL or a writable `size_t`.
unsafe fn many(
    machine: *const PkcalMachine,
    n: usize,
    (x, x_len): (*const f64, usize),
    (y, y_len): (*mut f64, usize),
    done: *mut usize,
    (f, widths): (BatchFn, Widths),
) -> PkcalStatus {
    guard_batch(n, done, || {
        // SAFETY: forwarded from this function's contract.
        let m = unsafe { handle(machine) }.map_err(|s| (s, 0))?;
        let (a, b) = widths(&m.inner);
        let (x, y) = ((x, x_len, Need::Rows(n, a)), (y, y_len, Need::Rows(n, b)));
        // SAFETY: forwarded from this function's contract.
        let (x, y) = unsafe { buffers(x, y) }.map_err(|s| (s, 0))?;
        f(&m.inner, n, x, y)
    })
}

/// Ideal inverse kinematics: the command (`command_len` = N values, mm) that puts the
/// nominal machine at `pose` (`pose_len` = M values). Checks the formula's domain, not the
/// workspace (see `pkcal_check_pose`).
///
/// Returns `PKCAL_STATUS_OK` and writes the command, or an error code and leaves it
/// untouched. Does not allocate, lock or panic.
///
/// # Safety
/// `machine` is NULL or a live machine handle; `pose` is NULL or valid for `pose_len`
/// reads, `command` NULL or valid for `command_len` writes; they do not overlap (overlap
/// is refused with `PKCAL_STATUS_BAD_ARGUMENT`).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_ideal_inverse(
    machine: *const PkcalMachine,
    pose: *const f64,
    pose_len: usize,
    command: *mut f64,
    command_len: usize,
) -> PkcalStatus {
    // SAFETY: forwarded from this function's contract.
    unsafe {
        single(
            machine,
            pose,
            pose_len,
            command,
            command_len,
            (Machine::ideal_inverse, Machine::pose_to_command),
        )
    }
}

/// Forward kinematics of the real machine (with its error parameters): the pose
/// (`pose_len` = M values, mm) at `command` (`command_len` = N values, mm).
///
/// Returns as `pkcal_ideal_inverse`. Does not allocate, lock or panic.
///
/// # Safety
/// As `pkcal_ideal_inverse`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_forward(
    machine: *const PkcalMachine,
    command: *const f64,
    command_len: usize,
    pose: *mut f64,
    pose_len: usize,
) -> PkcalStatus {
    // SAFETY: forwarded from this function's contract.
    unsafe {
        single(
            machine,
            command,
            command_len,
            pose,
            pose_len,
            (Machine::forward, Machine::command_to_pose),
        )
    }
}

/// Inverse kinematics of the real machine (Newton's method from the ideal inverse, to
/// 1e-11 mm): the command (N values) that puts the real machine at `pose` (M values).
///
/// Returns as `pkcal_ideal_inverse`. Does not allocate, lock or panic.
///
/// # Safety
/// As `pkcal_ideal_inverse`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_inverse(
    machine: *const PkcalMachine,
    pose: *const f64,
    pose_len: usize,
    command: *mut f64,
    command_len: usize,
) -> PkcalStatus {
    // SAFETY: forwarded from this function's contract.
    unsafe {
        single(
            machine,
            pose,
            pose_len,
            command,
            command_len,
            (Machine::inverse, Machine::pose_to_command),
        )
    }
}

/// `pkcal_ideal_inverse` of `n` poses, row after row: `poses` holds at least `n * M`
/// values (`poses_len`, the buffer's length), `commands` room for `n * N`
/// (`commands_len`). Stops at the first failure; `*done` (when `done` is not NULL) is
/// then the index of the failing pose, the rows before it written; `n` on success.
///
/// Does not allocate, lock or panic.
///
/// # Safety
/// `machine` NULL or a live handle; `poses` NULL or valid for `poses_len` reads,
/// `commands` NULL or valid for `commands_len` writes, not overlapping; `done` NULL or a
/// writable `size_t`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_ideal_inverse_batch(
    machine: *const PkcalMachine,
    n: usize,
    poses: *const f64,
    poses_len: usize,
    commands: *mut f64,
    commands_len: usize,
    done: *mut usize,
) -> PkcalStatus {
    let (x, y) = ((poses, poses_len), (commands, commands_len));
    // SAFETY: forwarded from this function's contract.
    unsafe {
        many(
            machine,
            n,
            x,
            y,
            done,
            (Machine::ideal_inverse_batch, Machine::pose_to_command),
        )
    }
}

/// `pkcal_forward` of `n` commands, row after row (`commands`: `n * N` values at least,
/// `poses`: room for `n * M`); failures and `done` as `pkcal_ideal_inverse_batch`.
///
/// Does not allocate, lock or panic.
///
/// # Safety
/// As `pkcal_ideal_inverse_batch`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_forward_batch(
    machine: *const PkcalMachine,
    n: usize,
    commands: *const f64,
    commands_len: usize,
    poses: *mut f64,
    poses_len: usize,
    done: *mut usize,
) -> PkcalStatus {
    let (x, y) = ((commands, commands_len), (poses, poses_len));
    // SAFETY: forwarded from this function's contract.
    unsafe {
        many(
            machine,
            n,
            x,
            y,
            done,
            (Machine::forward_batch, Machine::command_to_pose),
        )
    }
}

/// `pkcal_inverse` of `n` poses, row after row; buffers, failures and `done` as
/// `pkcal_ideal_inverse_batch`.
///
/// Does not allocate, lock or panic.
///
/// # Safety
/// As `pkcal_ideal_inverse_batch`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_inverse_batch(
    machine: *const PkcalMachine,
    n: usize,
    poses: *const f64,
    poses_len: usize,
    commands: *mut f64,
    commands_len: usize,
    done: *mut usize,
) -> PkcalStatus {
    let (x, y) = ((poses, poses_len), (commands, commands_len));
    // SAFETY: forwarded from this function's contract.
    unsafe {
        many(
            machine,
            n,
            x,
            y,
            done,
            (Machine::inverse_batch, Machine::pose_to_command),
        )
    }
}

/// Whether `pose` (M values) lies in the machine's nominal workspace:
/// `PKCAL_STATUS_OK` or `PKCAL_STATUS_OUTSIDE_WORKSPACE`. Does not allocate, lock or panic.
///
/// # Safety
/// `machine` NULL or a live handle; `pose` NULL or valid for `pose_len` reads.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_check_pose(
    machine: *const PkcalMachine,
    pose: *const f64,
    pose_len: usize,
) -> PkcalStatus {
    guard(|| {
        // SAFETY: forwarded from this function's contract.
        let m = unsafe { handle(machine) }?;
        // SAFETY: forwarded from this function's contract.
        let pose = unsafe { input(pose, pose_len, m.inner.pose_to_command().0) }?;
        m.inner.check_pose(pose)
    })
}

/// Whether `command` (N values) is admissible (strokes, collisions, singularity margins):
/// `PKCAL_STATUS_OK` or `PKCAL_STATUS_OUTSIDE_WORKSPACE`. Does not allocate, lock or panic.
///
/// # Safety
/// `machine` NULL or a live handle; `command` NULL or valid for `command_len` reads.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_check_command(
    machine: *const PkcalMachine,
    command: *const f64,
    command_len: usize,
) -> PkcalStatus {
    guard(|| {
        // SAFETY: forwarded from this function's contract.
        let m = unsafe { handle(machine) }?;
        // SAFETY: forwarded from this function's contract.
        let command = unsafe { input(command, command_len, m.inner.command_to_pose().0) }?;
        m.inner.check_command(command)
    })
}
