//! The `extern "C"` functions: raw pointers checked and turned into slices and references
//! (`raw`), the work done by [`crate::adapter`], every call wrapped in `catch_unwind`.
//!
//! This is the only module of the workspace that uses `unsafe`; each block says why it is
//! sound. What the caller must guarantee (and what cannot be checked: a dangling pointer,
//! a length longer than the memory behind it, a handle freed twice) is documented on each
//! function and in the header.
#![allow(unsafe_code)]

mod kinematics;
// After the kinematics, so that the header lists them in this order.
mod compensate;
mod raw;

pub use compensate::*;
pub use kinematics::*;

use core::ffi::{c_char, c_int};
use core::ptr;

use crate::adapter::{self, Machine, Map};
use crate::names;
use crate::status::{LoadError, PkcalError, PkcalStatus, describe_code};
use raw::{Tagged, free, guard, handle, load};

/// A machine of any registered kind, loaded from its machine file. Immutable: it may be
/// shared between threads and used by several at once.
#[repr(C)]
#[derive(Debug)]
pub struct PkcalMachine {
    // First (`repr(C)`): what a handle is, checked on every call (see [`Tagged`]).
    tag: u64,
    inner: Machine,
}

/// A compensation map loaded for one machine. Immutable: it may be shared between threads
/// and used by several at once.
#[repr(C)]
#[derive(Debug)]
pub struct PkcalMap {
    // First (`repr(C)`): what a handle is, checked on every call (see [`Tagged`]).
    tag: u64,
    inner: Map,
}

impl Tagged for PkcalMachine {
    const TAG: u64 = u64::from_be_bytes(*b"pkcalMCH");
}

impl Tagged for PkcalMap {
    const TAG: u64 = u64::from_be_bytes(*b"pkcalMAP");
}

impl PkcalMachine {
    fn new(inner: Machine) -> Self {
        Self {
            tag: Self::TAG,
            inner,
        }
    }
}

impl PkcalMap {
    fn new(inner: Map) -> Self {
        Self {
            tag: Self::TAG,
            inner,
        }
    }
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
        let text = unsafe { raw::text(adapter::MACHINE_TEXT, text, len) }?;
        Machine::from_toml(text).map(PkcalMachine::new)
    })
}

/// Frees a machine. NULL is ignored, and so is a map handle cast to a machine. Free maps
/// loaded for it first, or keep the machine alive as long as they are used with it.
///
/// # Safety
/// `machine` is NULL or a handle from `pkcal_machine_from_toml` not yet freed; no other
/// thread uses it during or after the call.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_machine_free(machine: *mut PkcalMachine) {
    // SAFETY: forwarded from this function's contract.
    unsafe { free(machine) }
}

/// Loads a compensation map (JSON) for `machine`: the map must have been built for that
/// machine, else `PKCAL_STATUS_MAP_MISMATCH`. A truncated or edited file is refused
/// (`PKCAL_STATUS_PARSE` with line and column, or `PKCAL_STATUS_INVALID_MAP`).
///
/// Two formats load. Version 2 (`"version": 2`, for every kind whose poses have 1 to 6
/// coordinates) stores the fitted coefficients: loading reads them, and the map's `kind`,
/// axes and `machine_sha256` (SHA-256 of the machine's file as pkcal writes it) must be the
/// machine's. Version 1 (`"format_version": 1`, as `pkcal calibrate` writes it today, scissor
/// only) stores the measurements: loading refits the field from them (milliseconds), in a
/// library built with the `v1-maps` feature; without it a version-1 map is
/// `PKCAL_STATUS_UNSUPPORTED`. Loading allocates; evaluating the map does not.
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
        let text = unsafe { raw::text(adapter::MAP_TEXT, text, len) }?;
        Map::from_json(text, &machine.inner).map(PkcalMap::new)
    })
}

/// Frees a map. NULL is ignored, and so is a machine handle cast to a map.
///
/// # Safety
/// `map` is NULL or a handle from `pkcal_map_from_json` not yet freed; no other thread
/// uses it during or after the call.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pkcal_map_free(map: *mut PkcalMap) {
    // SAFETY: forwarded from this function's contract.
    unsafe { free(map) }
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
    names::pointer(names::of_kind(m.inner.kind_index()).map(|n| &n.kind))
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
    names::pointer(names::of_kind(m.inner.kind_index()).and_then(|n| n.commands.get(index)))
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
    names::pointer(names::of_kind(m.inner.kind_index()).and_then(|n| n.poses.get(index)))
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
        let (n, m) = m.inner.dims();
        // SAFETY: both non-NULL, aligned, writable by the caller's contract.
        unsafe {
            n_commands.write(n);
            n_pose.write(m);
        }
        Ok(())
    })
}

/// A one-line description of a status code (any value; unknown codes are described as
/// such), a static NUL-terminated string.
#[unsafe(no_mangle)]
pub extern "C" fn pkcal_status_str(code: c_int) -> *const c_char {
    describe_code(code).as_ptr()
}
