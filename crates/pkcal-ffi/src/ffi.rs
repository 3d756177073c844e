//! The `extern "C"` functions: raw pointers checked and turned into slices and references,
//! the work done by [`crate::adapter`], every call wrapped in `catch_unwind`.
//!
//! This is the only module of the workspace that uses `unsafe`; each block says why it is
//! sound. What the caller must guarantee (and what cannot be checked: a dangling pointer,
//! a length longer than the memory behind it, a handle freed twice) is documented on each
//! function and in the header.
#![allow(unsafe_code)]

use core::ffi::{c_char, c_int};
use core::ptr;
use std::panic::{AssertUnwindSafe, catch_unwind};

use crate::adapter::{self, BatchFailure, Machine, Map};
use crate::names;
use crate::status::{LoadError, PkcalError, PkcalStatus, describe_code};

/// A machine of any registered kind, loaded from its machine file. Immutable: it may be
/// shared between threads and used by several at once.
#[derive(Debug)]
pub struct PkcalMachine(Machine);

/// A compensation map loaded for one machine. Immutable: it may be shared between threads
/// and used by several at once.
#[derive(Debug)]
pub struct PkcalMap(Map);

/// Runs `f`, turning a panic into `Panic`.
fn guard(f: impl FnOnce() -> Result<(), PkcalStatus>) -> PkcalStatus {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => PkcalStatus::Ok,
        Ok(Err(status)) => status,
        Err(_) => PkcalStatus::Panic,
    }
}

/// Runs a batch `f`, stores the count of rows done in `done` (when not NULL) and returns
/// the status.
fn guard_batch(n: usize, done: *mut usize, f: impl FnOnce() -> Result<(), BatchFailure>) -> PkcalStatus {
    let (status, count) = match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => (PkcalStatus::Ok, n),
        Ok(Err((status, index))) => (status, index),
        Err(_) => (PkcalStatus::Panic, 0),
    };
    if !done.is_null() && done.is_aligned() {
        // SAFETY: `done` is not NULL and aligned; the caller promises it points to a
        // writable size_t (header: "done may be NULL, else points to a size_t").
        unsafe { done.write(count) };
    }
    status
}

/// Runs a loading `f`; on success boxes the value and returns it, on failure NULL; fills
/// `err` (when not NULL) either way.
fn load<T>(err: *mut PkcalError, f: impl FnOnce() -> Result<T, LoadError>) -> *mut T {
    let (handle, record) = match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(value)) => (Box::into_raw(Box::new(value)), PkcalError::ok()),
        Ok(Err(e)) => (ptr::null_mut(), e.record()),
        Err(_) => (
            ptr::null_mut(),
            PkcalError::new(
                PkcalStatus::Panic,
                0,
                0,
                format_args!("internal error: a panic was caught at the boundary"),
            ),
        ),
    };
    if !err.is_null() && err.is_aligned() {
        // SAFETY: `err` is not NULL and aligned; the caller promises it points to a
        // writable pkcal_error. `write` does not read the old (maybe uninitialised) value.
        unsafe { err.write(record) };
    }
    handle
}

/// A shared reference to a handle, or `NullPointer` / `BadArgument` (misaligned).
///
/// # Safety
/// `p` is NULL or was returned by the matching `..._from_...` call and not freed.
unsafe fn handle<'a, T>(p: *const T) -> Result<&'a T, PkcalStatus> {
    if p.is_null() {
        return Err(PkcalStatus::NullPointer);
    }
    if !p.is_aligned() {
        return Err(PkcalStatus::BadArgument);
    }
    // SAFETY: not NULL, aligned, and by the caller's contract a live handle that nothing
    // mutates (handles are immutable after loading).
    Ok(unsafe { &*p })
}

/// Checks a buffer pointer: not NULL, aligned, a length that fits in memory.
fn check_buffer(p: *const f64, len: usize) -> Result<(), PkcalStatus> {
    if p.is_null() {
        return Err(PkcalStatus::NullPointer);
    }
    if !p.is_aligned() {
        return Err(PkcalStatus::BadArgument);
    }
    if len > isize::MAX as usize / size_of::<f64>() {
        return Err(PkcalStatus::BadLength);
    }
    Ok(())
}

/// Whether two buffers share memory (then `&` and `&mut` slices of them may not coexist).
fn overlap(a: *const f64, a_len: usize, b: *const f64, b_len: usize) -> bool {
    let (a0, b0) = (a as usize, b as usize);
    let (a1, b1) = (a0 + a_len * size_of::<f64>(), b0 + b_len * size_of::<f64>());
    a0 < b1 && b0 < a1
}

/// An input slice and an output slice from C buffers, checked.
///
/// # Safety
/// When not NULL, `input` is valid for `input_len` reads and `output` for `output_len`
/// writes of f64, for the duration of the call.
unsafe fn buffers<'a>(
    input: *const f64,
    input_len: usize,
    output: *mut f64,
    output_len: usize,
) -> Result<(&'a [f64], &'a mut [f64]), PkcalStatus> {
    check_buffer(input, input_len)?;
    check_buffer(output, output_len)?;
    if overlap(input, input_len, output, output_len) {
        return Err(PkcalStatus::BadArgument);
    }
    // SAFETY: both pointers are non-NULL and aligned, the lengths fit in isize, the
    // caller promises the memory behind them, and the two ranges do not overlap, so the
    // shared and the mutable slice do not alias.
    Ok(unsafe {
        (
            core::slice::from_raw_parts(input, input_len),
            core::slice::from_raw_parts_mut(output, output_len),
        )
    })
}

/// An input slice from a C buffer, checked.
///
/// # Safety
/// When not NULL, `input` is valid for `len` reads of f64 for the duration of the call.
unsafe fn input<'a>(input: *const f64, len: usize) -> Result<&'a [f64], PkcalStatus> {
    check_buffer(input, len)?;
    // SAFETY: non-NULL, aligned, a length that fits, memory promised by the caller.
    Ok(unsafe { core::slice::from_raw_parts(input, len) })
}

/// Text bytes from C, checked and decoded.
///
/// # Safety
/// When not NULL, `text` is valid for `len` reads for the duration of the call.
unsafe fn text<'a>(file: &str, text: *const c_char, len: usize) -> Result<&'a str, LoadError> {
    if text.is_null() {
        return Err(LoadError::new(
            PkcalStatus::NullPointer,
            0,
            0,
            format_args!("{file}: the text pointer is NULL"),
        ));
    }
    if len > isize::MAX as usize {
        return Err(LoadError::new(
            PkcalStatus::BadLength,
            0,
            0,
            format_args!("{file}: length {len} exceeds the largest object"),
        ));
    }
    // SAFETY: non-NULL (bytes need no alignment), a length that fits, memory promised by
    // the caller.
    let bytes = unsafe { core::slice::from_raw_parts(text.cast::<u8>(), len) };
    adapter::utf8(file, bytes)
}

/// Loads a machine from the text of its machine file (TOML, as `pkcal machine` prints it;
/// `kind = "..."` selects the mechanism). `text` need not be NUL-terminated: `len` bytes
/// are read.
///
/// Returns a handle to free with `pkcal_machine_free`, or NULL on failure. `err` may be
/// NULL; else it is filled in either case (`PKCAL_STATUS_PARSE` with line, column, key
/// and value in the message).
///
/// # Safety
/// `text` is NULL or valid for `len` reads; `err` is NULL or points to a writable
/// `pkcal_error`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_machine_from_toml(
    text: *const c_char,
    len: usize,
    err: *mut PkcalError,
) -> *mut PkcalMachine {
    load(err, || {
        names::table();
        // SAFETY: forwarded from this function's contract.
        let text = unsafe { self::text(adapter::MACHINE_TEXT, text, len) }?;
        Machine::from_toml(text).map(PkcalMachine)
    })
}

/// Frees a machine. NULL is ignored. Free maps loaded for it first, or keep the machine
/// alive as long as they are used with it.
///
/// # Safety
/// `machine` is NULL or a handle from `pkcal_machine_from_toml` not yet freed; no other
/// thread uses it during or after the call.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_machine_free(machine: *mut PkcalMachine) {
    if machine.is_null() {
        return;
    }
    // SAFETY: by the contract, a live handle made by `Box::into_raw` in `load`, and the
    // last use of it: ownership returns to the Box, which drops it.
    let _ = catch_unwind(AssertUnwindSafe(|| drop(unsafe { Box::from_raw(machine) })));
}

/// Loads a compensation map (JSON, as `pkcal calibrate` writes it) for `machine`: the map
/// must have been built for that machine (same machine file), else
/// `PKCAL_STATUS_MAP_MISMATCH`. A truncated or edited file is refused
/// (`PKCAL_STATUS_PARSE` with line and column, or `PKCAL_STATUS_INVALID_MAP`).
///
/// Loading allocates and, with today's map format, refits the field from the stored
/// measurements (milliseconds); evaluating it does not allocate.
///
/// Returns a handle to free with `pkcal_map_free`, or NULL on failure; `err` as for
/// `pkcal_machine_from_toml`.
///
/// # Safety
/// `text` is NULL or valid for `len` reads; `machine` is NULL or a live machine handle;
/// `err` is NULL or points to a writable `pkcal_error`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_map_from_json(
    text: *const c_char,
    len: usize,
    machine: *const PkcalMachine,
    err: *mut PkcalError,
) -> *mut PkcalMap {
    load(err, || {
        // SAFETY: forwarded from this function's contract.
        let machine = unsafe { handle(machine) }.map_err(|s| {
            LoadError::new(
                s,
                0,
                0,
                format_args!("{}: the machine handle is NULL or misaligned", adapter::MAP_TEXT),
            )
        })?;
        // SAFETY: forwarded from this function's contract.
        let text = unsafe { self::text(adapter::MAP_TEXT, text, len) }?;
        Map::from_json(text, &machine.0).map(PkcalMap)
    })
}

/// Frees a map. NULL is ignored.
///
/// # Safety
/// `map` is NULL or a handle from `pkcal_map_from_json` not yet freed; no other thread
/// uses it during or after the call.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_map_free(map: *mut PkcalMap) {
    if map.is_null() {
        return;
    }
    // SAFETY: by the contract, a live handle made by `Box::into_raw` in `load`, and the
    // last use of it.
    let _ = catch_unwind(AssertUnwindSafe(|| drop(unsafe { Box::from_raw(map) })));
}

/// The machine's kind (`"scissor-2015"`), a static NUL-terminated string (never freed);
/// NULL when `machine` is NULL.
///
/// # Safety
/// `machine` is NULL or a live machine handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_machine_kind(machine: *const PkcalMachine) -> *const c_char {
    // SAFETY: forwarded from this function's contract.
    let Ok(m) = (unsafe { handle(machine) }) else {
        return ptr::null();
    };
    names::pointer(names::of_kind(m.0.kind_index()).map(|n| &n.kind))
}

/// The name of command axis `index` (from 0; `"d1"`), a static string; NULL when
/// `machine` is NULL or `index` is not below the command length.
///
/// # Safety
/// `machine` is NULL or a live machine handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_machine_command_axis(
    machine: *const PkcalMachine,
    index: usize,
) -> *const c_char {
    // SAFETY: forwarded from this function's contract.
    let Ok(m) = (unsafe { handle(machine) }) else {
        return ptr::null();
    };
    names::pointer(names::of_kind(m.0.kind_index()).and_then(|n| n.commands.get(index)))
}

/// The name of pose axis `index` (from 0; `"x"`), a static string; NULL when `machine` is
/// NULL or `index` is not below the pose length.
///
/// # Safety
/// `machine` is NULL or a live machine handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_machine_pose_axis(
    machine: *const PkcalMachine,
    index: usize,
) -> *const c_char {
    // SAFETY: forwarded from this function's contract.
    let Ok(m) = (unsafe { handle(machine) }) else {
        return ptr::null();
    };
    names::pointer(names::of_kind(m.0.kind_index()).and_then(|n| n.poses.get(index)))
}

/// The machine's dimensions: `*n_commands` actuators (N), `*n_pose` pose coordinates (M).
/// Every buffer of a single call has exactly that length; a batch of `n` rows needs
/// `n * N` and `n * M` values, row after row.
///
/// # Safety
/// `machine` is NULL or a live machine handle; the two outputs are NULL or point to
/// writable `size_t`s.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_machine_dims(
    machine: *const PkcalMachine,
    n_commands: *mut usize,
    n_pose: *mut usize,
) -> PkcalStatus {
    guard(|| {
        // SAFETY: forwarded from this function's contract.
        let m = unsafe { handle(machine) }?;
        if n_commands.is_null() || n_pose.is_null() {
            return Err(PkcalStatus::NullPointer);
        }
        if !(n_commands.is_aligned() && n_pose.is_aligned()) {
            return Err(PkcalStatus::BadArgument);
        }
        let (n, m) = m.0.dims();
        // SAFETY: both non-NULL, aligned, writable by the caller's contract.
        unsafe {
            n_commands.write(n);
            n_pose.write(m);
        }
        Ok(())
    })
}

/// A machine method on one input row into one output row.
type RowFn = fn(&Machine, &[f64], &mut [f64]) -> Result<(), PkcalStatus>;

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
    f: RowFn,
) -> PkcalStatus {
    guard(|| {
        // SAFETY: forwarded from this function's contract.
        let m = unsafe { handle(machine) }?;
        // SAFETY: forwarded from this function's contract.
        let (x, y) = unsafe { buffers(x, x_len, y, y_len) }?;
        f(&m.0, x, y)
    })
}

/// `n` rows through `f`, every pointer checked; rows of the machine's widths.
///
/// # Safety
/// As [`single`], and `done` NULL or a writable `size_t`.
#[allow(clippy::too_many_arguments)]
unsafe fn many(
    machine: *const PkcalMachine,
    n: usize,
    (x, x_len): (*const f64, usize),
    (y, y_len): (*mut f64, usize),
    done: *mut usize,
    f: RowFn,
    input_is_pose: bool,
) -> PkcalStatus {
    guard_batch(n, done, || {
        // SAFETY: forwarded from this function's contract.
        let m = unsafe { handle(machine) }.map_err(|s| (s, 0))?;
        // SAFETY: forwarded from this function's contract.
        let (x, y) = unsafe { buffers(x, x_len, y, y_len) }.map_err(|s| (s, 0))?;
        let (commands, poses) = m.0.dims();
        let (a, b) = if input_is_pose {
            (poses, commands)
        } else {
            (commands, poses)
        };
        adapter::batch(n, (x, a), (y, b), |row, out| f(&m.0, row, out))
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
            Machine::ideal_inverse,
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
    unsafe { single(machine, command, command_len, pose, pose_len, Machine::forward) }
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
    unsafe { single(machine, pose, pose_len, command, command_len, Machine::inverse) }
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
    unsafe { many(machine, n, x, y, done, Machine::ideal_inverse, true) }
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
    unsafe { many(machine, n, x, y, done, Machine::forward, false) }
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
    unsafe { many(machine, n, x, y, done, Machine::inverse, true) }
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
        let (m, pose) = unsafe { (handle(machine)?, input(pose, pose_len)?) };
        m.0.check_pose(pose)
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
        let (m, command) = unsafe { (handle(machine)?, input(command, command_len)?) };
        m.0.check_command(command)
    })
}

/// The compensated command (`command_len` = N values, mm) that puts the real machine on
/// `target` (`target_len` = M values, mm) according to `map`, exactly as `pkcal
/// compensate` computes it: the target is checked against the workspace
/// (`PKCAL_STATUS_OUTSIDE_WORKSPACE`), the map's fixed point solved, the command checked.
///
/// `outside_policy` says what to do when the solution needs the map outside its measured
/// region: `PKCAL_OUTSIDE_REFUSE` (0, `PKCAL_STATUS_OUTSIDE_MAP`), `PKCAL_OUTSIDE_CLAMP`
/// (1), `PKCAL_OUTSIDE_EXTRAPOLATE` (2); any other value is `PKCAL_STATUS_BAD_ARGUMENT`.
/// `machine` must be the machine the map was loaded for (the same machine file), else
/// `PKCAL_STATUS_MAP_MISMATCH`.
///
/// Does not allocate, lock or panic. Writes the command only on success.
///
/// # Safety
/// `map` and `machine` NULL or live handles; `target` NULL or valid for `target_len`
/// reads, `command` NULL or valid for `command_len` writes, not overlapping.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_compensate(
    map: *const PkcalMap,
    machine: *const PkcalMachine,
    target: *const f64,
    target_len: usize,
    command: *mut f64,
    command_len: usize,
    outside_policy: c_int,
) -> PkcalStatus {
    guard(|| {
        // SAFETY: forwarded from this function's contract.
        let (map, machine) = unsafe { (handle(map)?, handle(machine)?) };
        // SAFETY: forwarded from this function's contract.
        let (x, y) = unsafe { buffers(target, target_len, command, command_len) }?;
        let outside = adapter::outside_policy(outside_policy).ok_or(PkcalStatus::BadArgument)?;
        map.0.compensate(&machine.0, x, y, outside)
    })
}

/// `pkcal_compensate` of `n` targets, row after row (`targets`: `n * M` values at least,
/// `commands`: room for `n * N`); failures and `done` as `pkcal_ideal_inverse_batch`.
///
/// Does not allocate, lock or panic.
///
/// # Safety
/// As `pkcal_compensate`, and `done` NULL or a writable `size_t`.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn pkcal_compensate_batch(
    map: *const PkcalMap,
    machine: *const PkcalMachine,
    n: usize,
    targets: *const f64,
    targets_len: usize,
    commands: *mut f64,
    commands_len: usize,
    outside_policy: c_int,
    done: *mut usize,
) -> PkcalStatus {
    guard_batch(n, done, || {
        let at_start = |s| (s, 0);
        // SAFETY: forwarded from this function's contract.
        let (map, machine) = unsafe { (handle(map), handle(machine)) };
        let (map, machine) = (map.map_err(at_start)?, machine.map_err(at_start)?);
        // SAFETY: forwarded from this function's contract.
        let (x, y) = unsafe { buffers(targets, targets_len, commands, commands_len) }.map_err(at_start)?;
        let outside = adapter::outside_policy(outside_policy).ok_or((PkcalStatus::BadArgument, 0))?;
        let (b, a) = map.0.dims();
        adapter::batch(n, (x, a), (y, b), |row, out| {
            map.0.compensate(&machine.0, row, out, outside)
        })
    })
}

/// A one-line description of a status code (any value; unknown codes are described as
/// such), a static NUL-terminated string.
#[unsafe(no_mangle)]
pub extern "C" fn pkcal_status_str(code: c_int) -> *const c_char {
    describe_code(code).as_ptr()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_inside_becomes_the_panic_status() {
        assert_eq!(guard(|| panic!("boom")), PkcalStatus::Panic);
        let mut done = 7usize;
        assert_eq!(guard_batch(3, &mut done, || panic!("boom")), PkcalStatus::Panic);
        assert_eq!(done, 0);
        let mut err = PkcalError::ok();
        let p: *mut u8 = load(&mut err, || -> Result<u8, LoadError> { panic!("boom") });
        assert!(p.is_null());
        assert_eq!(err.code, PkcalStatus::Panic);
        assert!(err.message_text().contains("panic"), "{}", err.message_text());
    }

    #[test]
    fn overlapping_buffers_are_detected() {
        let v = [0.0f64; 8];
        let p = v.as_ptr();
        assert!(overlap(p, 2, p.wrapping_add(1), 2));
        assert!(!overlap(p, 2, p.wrapping_add(2), 2));
        assert!(!overlap(p, 0, p, 2));
    }
}
