//! The compensation entry points.

use core::ffi::c_int;

use super::raw::{Need, buffers, guard, guard_batch, handle};
use super::{PkcalMachine, PkcalMap};
use crate::adapter;
use crate::status::PkcalStatus;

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
        let (a, b) = map.inner.target_to_command();
        let (x, y) = (
            (target, target_len, Need::Row(a)),
            (command, command_len, Need::Row(b)),
        );
        // SAFETY: forwarded from this function's contract.
        let (x, y) = unsafe { buffers(x, y) }?;
        let outside = adapter::outside_policy(outside_policy).ok_or(PkcalStatus::BadArgument)?;
        map.inner.compensate(&machine.inner, x, y, outside)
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
        let (a, b) = map.inner.target_to_command();
        let (x, y) = (
            (targets, targets_len, Need::Rows(n, a)),
            (commands, commands_len, Need::Rows(n, b)),
        );
        // SAFETY: forwarded from this function's contract.
        let (x, y) = unsafe { buffers(x, y) }.map_err(at_start)?;
        let outside = adapter::outside_policy(outside_policy).ok_or((PkcalStatus::BadArgument, 0))?;
        map.inner.compensate_batch(&machine.inner, n, x, y, outside)
    })
}
