//! The error of every parser in this crate: where (file, line, column, key) and what.

/// A file that cannot be used, with the place and the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FormatError {
    /// The file is not valid in its syntax or structure (TOML syntax, an unknown or missing
    /// key, a wrong type).
    #[error("{file}:{line}:{column}: {message}")]
    Syntax {
        /// The file's name as given.
        file: String,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// A value that is well formed but not acceptable (not finite, not physical).
    #[error("{file}:{line}:{column}: `{key}` = {value}: {reason}")]
    Value {
        /// The file's name as given.
        file: String,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        column: usize,
        /// The full key (`geometry.link_length`).
        key: String,
        /// The value as read.
        value: String,
        /// What it must satisfy.
        reason: String,
    },
}

impl FormatError {
    /// The line the error points at, from 1.
    #[must_use]
    pub fn line(&self) -> usize {
        match self {
            FormatError::Syntax { line, .. } | FormatError::Value { line, .. } => *line,
        }
    }
}
