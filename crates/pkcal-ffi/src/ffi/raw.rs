//! Checks of what C passes: handles, buffers and text turned into references and slices,
//! or a status; and the guards that catch panics and write the out-parameters.

use core::ffi::c_char;
use core::ptr;
use std::panic::{AssertUnwindSafe, catch_unwind};

use crate::adapter::{self, BatchFailure};
use crate::status::{LoadError, PkcalError, PkcalStatus};

/// Runs `f`, turning a panic into `Panic`.
#[inline]
pub(super) fn guard(f: impl FnOnce() -> Result<(), PkcalStatus>) -> PkcalStatus {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => PkcalStatus::Ok,
        Ok(Err(status)) => status,
        Err(_) => PkcalStatus::Panic,
    }
}

/// Runs a batch `f`, stores the count of rows done in `done` (when not NULL) and returns
/// the status.
#[inline]
pub(super) fn guard_batch(
    n: usize,
    done: *mut usize,
    f: impl FnOnce() -> Result<(), BatchFailure>,
) -> PkcalStatus {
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
pub(super) fn load<T>(err: *mut PkcalError, f: impl FnOnce() -> Result<T, LoadError>) -> *mut T {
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
#[inline]
pub(super) unsafe fn handle<'a, T>(p: *const T) -> Result<&'a T, PkcalStatus> {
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
#[inline]
pub(super) fn check_buffer(p: *const f64, len: usize) -> Result<(), PkcalStatus> {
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
#[inline]
pub(super) fn overlap(a: *const f64, a_len: usize, b: *const f64, b_len: usize) -> bool {
    let (a0, b0) = (a as usize, b as usize);
    let (a1, b1) = (a0 + a_len * size_of::<f64>(), b0 + b_len * size_of::<f64>());
    a0 < b1 && b0 < a1
}

/// An input slice and an output slice from C buffers, checked.
///
/// # Safety
/// When not NULL, `input` is valid for `input_len` reads and `output` for `output_len`
/// writes of f64, for the duration of the call.
#[inline]
pub(super) unsafe fn buffers<'a>(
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
#[inline]
pub(super) unsafe fn input<'a>(input: *const f64, len: usize) -> Result<&'a [f64], PkcalStatus> {
    check_buffer(input, len)?;
    // SAFETY: non-NULL, aligned, a length that fits, memory promised by the caller.
    Ok(unsafe { core::slice::from_raw_parts(input, len) })
}

/// Text bytes from C, checked and decoded.
///
/// # Safety
/// When not NULL, `text` is valid for `len` reads for the duration of the call.
pub(super) unsafe fn text<'a>(file: &str, text: *const c_char, len: usize) -> Result<&'a str, LoadError> {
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
