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

/// A handle type: `repr(C)` with a `u64` tag first, so that the first 8 bytes of any live
/// handle say which type it is. A handle of the other type (a `pkcal_map` cast to a
/// `pkcal_machine` in C) is refused instead of being read as this one.
pub(crate) trait Tagged {
    /// The tag of a live handle of this type.
    const TAG: u64;
}

/// The tag a handle holds from the start of its freeing on.
const FREED: u64 = u64::from_be_bytes(*b"pkcalDEL");

/// A shared reference to a handle, or `NullPointer` / `BadArgument` (misaligned, or a
/// live handle of the other type).
///
/// # Safety
/// `p` is NULL or a live handle of either type (returned by a `..._from_...` call and not
/// freed).
#[inline]
pub(super) unsafe fn handle<'a, T: Tagged>(p: *const T) -> Result<&'a T, PkcalStatus> {
    if p.is_null() {
        return Err(PkcalStatus::NullPointer);
    }
    if !p.is_aligned() {
        return Err(PkcalStatus::BadArgument);
    }
    // SAFETY: not NULL, aligned, and by the caller's contract a live handle of one of the
    // two types, both `repr(C)` with an initialised u64 first (and 8-byte aligned).
    if unsafe { p.cast::<u64>().read() } != T::TAG {
        return Err(PkcalStatus::BadArgument);
    }
    // SAFETY: a live handle of type T, which nothing mutates (handles are immutable after
    // loading).
    Ok(unsafe { &*p })
}

/// Frees a handle made by [`load`]: NULL and handles of the other type are ignored (a leak
/// rather than a crash); the tag is overwritten first, so that a later call with the same
/// pointer that finds the memory unchanged refuses it (a diagnosis only: a freed handle
/// is undefined behaviour to use).
///
/// # Safety
/// `p` is NULL or a live handle of either type, not used by any other thread during or
/// after the call.
pub(super) unsafe fn free<T: Tagged>(p: *mut T) {
    // SAFETY: forwarded from this function's contract.
    if unsafe { handle(p.cast_const()) }.is_err() {
        return;
    }
    // SAFETY: a live handle of type T (checked above), made by `Box::into_raw` in `load`;
    // the volatile write keeps the store to memory about to be freed.
    unsafe { p.cast::<u64>().write_volatile(FREED) };
    // SAFETY: as above, and the last use of it: ownership returns to the Box, which drops it.
    let _ = catch_unwind(AssertUnwindSafe(|| drop(unsafe { Box::from_raw(p) })));
}

/// How many values of a buffer a call uses, given its length: all of exactly `width`
/// values (one row), or the first `rows` rows of `width` values (a batch; the buffer may be
/// longer).
#[derive(Debug, Clone, Copy)]
pub(super) enum Need {
    /// One row: the length must be `width`.
    Row(usize),
    /// `rows` rows of `width` values: the length must be at least `rows * width`.
    Rows(usize, usize),
}

impl Need {
    /// The count of values used from a buffer of `len` values, or `BadLength`: a length
    /// that is not the row's, `rows * width` that overflows or exceeds `len`, or more
    /// bytes than the largest object.
    #[inline]
    fn used(self, len: usize) -> Result<usize, PkcalStatus> {
        const MOST: usize = isize::MAX as usize / size_of::<f64>();
        let used = match self {
            // A row's width is a kind's dimension (1 to 6), far below MOST.
            Self::Row(width) => (len == width).then_some(width),
            Self::Rows(rows, width) => rows.checked_mul(width).filter(|u| *u <= len && *u <= MOST),
        };
        used.ok_or(PkcalStatus::BadLength)
    }
}

/// Checks a buffer pointer: not NULL, aligned.
#[inline]
pub(super) fn check_pointer(p: *const f64) -> Result<(), PkcalStatus> {
    if p.is_null() {
        return Err(PkcalStatus::NullPointer);
    }
    if !p.is_aligned() {
        return Err(PkcalStatus::BadArgument);
    }
    Ok(())
}

/// Whether two buffers share memory (then `&` and `&mut` slices of them may not coexist).
/// The lengths are those of slices that fit in memory (at most `isize::MAX` bytes).
#[inline]
pub(super) fn overlap(a: *const f64, a_len: usize, b: *const f64, b_len: usize) -> bool {
    let (a0, b0) = (a as usize, b as usize);
    // The lengths are at most isize::MAX bytes: only the additions can overflow (for
    // addresses in the top half, which no user-space pointer has), and they saturate.
    let a1 = a0.saturating_add(a_len * size_of::<f64>());
    let b1 = b0.saturating_add(b_len * size_of::<f64>());
    a0 < b1 && b0 < a1
}

/// An input slice and an output slice of the values a call uses from two C buffers: the
/// pointers checked (NULL, alignment), then the lengths against what the call needs
/// (nothing is read or written when they do not match, so a wrong length never reaches
/// memory the caller does not have), then the used parts for overlap.
///
/// # Safety
/// When not NULL, `input` is valid for reads and `output` for writes of the values the
/// call uses (`Need`), for the duration of the call.
#[inline]
pub(super) unsafe fn buffers<'a>(
    (input, input_len, input_need): (*const f64, usize, Need),
    (output, output_len, output_need): (*mut f64, usize, Need),
) -> Result<(&'a [f64], &'a mut [f64]), PkcalStatus> {
    check_pointer(input)?;
    check_pointer(output)?;
    let (a, b) = (input_need.used(input_len)?, output_need.used(output_len)?);
    if overlap(input, a, output, b) {
        return Err(PkcalStatus::BadArgument);
    }
    // SAFETY: both pointers are non-NULL and aligned, the used lengths fit in isize, the
    // caller promises the memory behind them, and the two ranges do not overlap, so the
    // shared and the mutable slice do not alias.
    Ok(unsafe {
        (
            core::slice::from_raw_parts(input, a),
            core::slice::from_raw_parts_mut(output, b),
        )
    })
}

/// An input slice of exactly one row of `width` values, checked.
///
/// # Safety
/// When not NULL, `input` is valid for `width` reads of f64 for the duration of the call.
#[inline]
pub(super) unsafe fn input<'a>(
    input: *const f64,
    len: usize,
    width: usize,
) -> Result<&'a [f64], PkcalStatus> {
    check_pointer(input)?;
    let len = Need::Row(width).used(len)?;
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
        // Lengths up to the largest, at the top of the address space: no overflow.
        let top = ((usize::MAX & !7) - 8) as *const f64;
        let most = isize::MAX as usize / 8;
        assert!(overlap(top, most, top.wrapping_add(1), 1));
        assert!(!overlap(top, most, p, 1));
    }

    #[test]
    fn a_call_uses_exactly_a_row_or_the_first_rows() {
        assert_eq!(Need::Row(3).used(3), Ok(3));
        for len in [0, 2, 4, usize::MAX] {
            assert_eq!(Need::Row(3).used(len), Err(PkcalStatus::BadLength), "{len}");
        }
        assert_eq!(Need::Rows(2, 3).used(7), Ok(6));
        assert_eq!(Need::Rows(0, 3).used(0), Ok(0));
        assert_eq!(Need::Rows(3, 3).used(8), Err(PkcalStatus::BadLength));
        // n * width overflowing (wrapping to 2) and more bytes than an object may have.
        assert_eq!(
            Need::Rows(usize::MAX / 2 + 1, 2).used(4),
            Err(PkcalStatus::BadLength)
        );
        let most = isize::MAX as usize / 8;
        assert_eq!(Need::Rows(1, most).used(usize::MAX), Ok(most));
        assert_eq!(
            Need::Rows(1, most + 1).used(usize::MAX),
            Err(PkcalStatus::BadLength)
        );
    }
}
