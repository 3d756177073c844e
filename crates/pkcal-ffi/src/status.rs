//! Status codes and the error record of the C interface: plain values, no allocation to
//! read them. Messages are written into a fixed buffer, truncated on a character boundary
//! and always NUL-terminated.

use core::ffi::{CStr, c_char, c_int};
use core::fmt::{self, Write as _};

/// Bytes in the message buffer of `pkcal_error`, the terminating NUL included.
pub const PKCAL_ERROR_MESSAGE_CAPACITY: usize = 512;

/// What a call of the C interface returns. `PKCAL_STATUS_OK` (0) is success; every other
/// value names one failure. New codes may be added at the end.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PkcalStatus {
    /// Success.
    Ok = 0,
    /// A required pointer is NULL.
    NullPointer = 1,
    /// A buffer's length does not match the machine's dimensions, or `n` poses do not fit
    /// in the buffer the caller says it has.
    BadLength = 2,
    /// An input (or a computed output) is NaN or infinite.
    NotFinite = 3,
    /// A pose or command outside the machine's workspace.
    OutsideWorkspace = 4,
    /// The real machine's links cannot be assembled at this command.
    CannotAssemble = 5,
    /// An iterative solver (Newton, the compensation's fixed point) did not converge.
    NoConvergence = 6,
    /// A machine file or map that cannot be parsed (syntax, unknown key, bad value).
    Parse = 7,
    /// The map belongs to another machine than the one given.
    MapMismatch = 8,
    /// A panic inside pkcal was caught at the boundary: a bug, not reachable by any input
    /// (please report it).
    Panic = 9,
    /// A pose or command outside the domain of a kinematic formula.
    Domain = 10,
    /// A singular configuration (the Jacobian cannot be inverted).
    Singular = 11,
    /// The compensation needs the map outside the region it was measured on (policy
    /// `PKCAL_OUTSIDE_REFUSE`).
    OutsideMap = 12,
    /// An argument with an invalid value: an unknown outside policy, text that is not
    /// UTF-8, a misaligned buffer, input and output buffers that overlap.
    BadArgument = 13,
    /// A map file of a wrong format or version, damaged (its digest does not match) or
    /// whose content does not make a map.
    InvalidMap = 14,
    /// A kinematics failure of a kind this build does not name otherwise: not reachable
    /// today (kept for failures the core may add).
    Kinematics = 15,
    /// The machine's kind does not support this operation yet (maps of a kind that the map
    /// format cannot hold).
    Unsupported = 16,
}

impl PkcalStatus {
    /// Every status, in code order.
    pub(crate) const ALL: [PkcalStatus; 17] = [
        Self::Ok,
        Self::NullPointer,
        Self::BadLength,
        Self::NotFinite,
        Self::OutsideWorkspace,
        Self::CannotAssemble,
        Self::NoConvergence,
        Self::Parse,
        Self::MapMismatch,
        Self::Panic,
        Self::Domain,
        Self::Singular,
        Self::OutsideMap,
        Self::BadArgument,
        Self::InvalidMap,
        Self::Kinematics,
        Self::Unsupported,
    ];

    /// The status of a code, if it is one.
    #[must_use]
    pub fn from_code(code: c_int) -> Option<Self> {
        Self::ALL.iter().copied().find(|s| *s as c_int == code)
    }

    /// A one-line description, as a static C string.
    #[must_use]
    pub fn describe(self) -> &'static CStr {
        match self {
            Self::Ok => c"ok",
            Self::NullPointer => c"a required pointer is NULL",
            Self::BadLength => {
                c"a buffer length does not match the machine's dimensions or the count of poses"
            }
            Self::NotFinite => c"a value is NaN or infinite",
            Self::OutsideWorkspace => c"outside the machine's workspace",
            Self::CannotAssemble => c"the links cannot be assembled at this command",
            Self::NoConvergence => c"an iterative solver did not converge",
            Self::Parse => c"the text cannot be parsed",
            Self::MapMismatch => c"the map belongs to another machine",
            Self::Panic => c"internal error: a panic was caught at the boundary",
            Self::Domain => c"outside the domain of a kinematic formula",
            Self::Singular => c"singular configuration",
            Self::OutsideMap => c"outside the map's measured region",
            Self::BadArgument => c"an argument has an invalid value",
            Self::InvalidMap => c"the map is of a wrong format or version, damaged or inconsistent",
            Self::Kinematics => c"kinematics failure",
            Self::Unsupported => c"not supported for this machine kind",
        }
    }
}

/// The description of a status code (any `int`), as a static C string.
#[must_use]
pub fn describe_code(code: c_int) -> &'static CStr {
    PkcalStatus::from_code(code).map_or(c"unknown status code", PkcalStatus::describe)
}

/// The error record a loading call fills: the status, where in the text (1-based line
/// and column, 0 when unknown) and a NUL-terminated message (UTF-8).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct PkcalError {
    /// The status of the call (`PKCAL_STATUS_OK` on success).
    pub code: PkcalStatus,
    /// The line of the text at fault, from 1; 0 when not from parsing.
    pub line: usize,
    /// The column of the text at fault, from 1; 0 when not from parsing (and, for JSON
    /// that ends right after a newline, 0 at that line's start).
    pub column: usize,
    /// What went wrong and where (file, line, column, key, value), NUL-terminated,
    /// truncated on a character boundary when longer than the buffer.
    pub message: [c_char; PKCAL_ERROR_MESSAGE_CAPACITY],
}

impl PkcalError {
    /// A record of `code` with the message `message` at (`line`, `column`).
    #[must_use]
    pub fn new(code: PkcalStatus, line: usize, column: usize, message: fmt::Arguments<'_>) -> Self {
        let mut out = Self {
            code,
            line,
            column,
            message: [0; PKCAL_ERROR_MESSAGE_CAPACITY],
        };
        let mut writer = Truncating {
            buffer: &mut out.message,
            used: 0,
        };
        // A truncating writer never fails.
        let _ = writer.write_fmt(message);
        out
    }

    /// The success record.
    #[must_use]
    pub fn ok() -> Self {
        Self::new(PkcalStatus::Ok, 0, 0, format_args!(""))
    }

    /// The message as Rust text (for tests and Rust callers).
    #[must_use]
    pub fn message_text(&self) -> String {
        let bytes: Vec<u8> = self
            .message
            .iter()
            .take_while(|c| **c != 0)
            .map(|c| *c as u8)
            .collect();
        String::from_utf8_lossy(&bytes).into_owned()
    }
}

/// A failure to load a machine or a map, on the Rust side (converted to a [`PkcalError`]
/// record at the boundary).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LoadError {
    /// The status.
    pub code: PkcalStatus,
    /// The line of the text at fault, from 1; 0 when not from parsing.
    pub line: usize,
    /// The column of the text at fault, from 1; 0 when not from parsing.
    pub column: usize,
    /// What went wrong and where.
    pub message: String,
}

impl LoadError {
    /// A failure of `code` at (`line`, `column`).
    #[must_use]
    pub fn new(code: PkcalStatus, line: usize, column: usize, message: impl fmt::Display) -> Self {
        Self {
            code,
            line,
            column,
            message: message.to_string(),
        }
    }

    /// The C record of this failure.
    #[must_use]
    pub fn record(&self) -> PkcalError {
        PkcalError::new(
            self.code,
            self.line,
            self.column,
            format_args!("{}", self.message),
        )
    }
}

/// A `fmt::Write` into a fixed C buffer that keeps room for the NUL and cuts on a
/// character boundary.
struct Truncating<'a> {
    buffer: &'a mut [c_char],
    used: usize,
}

impl fmt::Write for Truncating<'_> {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let room = self.buffer.len().saturating_sub(1 + self.used);
        let mut take = s.len().min(room);
        while !s.is_char_boundary(take) {
            take -= 1;
        }
        for (slot, byte) in self.buffer[self.used..].iter_mut().zip(&s.as_bytes()[..take]) {
            *slot = *byte as c_char;
        }
        self.used += take;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_unknown_codes_are_described() {
        for (k, s) in PkcalStatus::ALL.iter().enumerate() {
            assert_eq!(*s as usize, k);
            assert_eq!(PkcalStatus::from_code(k as c_int), Some(*s));
            assert!(!s.describe().to_bytes().is_empty());
        }
        assert_eq!(describe_code(-1), c"unknown status code");
        assert_eq!(
            describe_code(PkcalStatus::ALL.len() as c_int),
            c"unknown status code"
        );
    }

    #[test]
    fn long_messages_are_cut_on_a_character_boundary_and_terminated() {
        let long = "é".repeat(PKCAL_ERROR_MESSAGE_CAPACITY);
        let e = PkcalError::new(PkcalStatus::Parse, 3, 4, format_args!("{long}"));
        assert_eq!(e.message[PKCAL_ERROR_MESSAGE_CAPACITY - 1], 0);
        let text = e.message_text();
        // 511 bytes of room hold 255 two-byte characters.
        assert_eq!(text, "é".repeat(255));
        let short = PkcalError::new(PkcalStatus::Parse, 0, 0, format_args!("x = {}", 1.5));
        assert_eq!(short.message_text(), "x = 1.5");
    }
}
