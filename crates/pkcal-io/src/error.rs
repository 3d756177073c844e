//! The error of every parser in this crate: where (file, line, column, key) and what.

/// A file that cannot be used, with the place and the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FormatError {
    /// The file is not valid in its syntax or structure (TOML syntax, an unknown or missing
    /// key, a wrong type).
    #[error("{}:{line}:{column}: {}", shown(file), shown(message))]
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
    #[error(
        "{}:{line}:{column}: `{}` = {}: {}",
        shown(file),
        shown(key),
        shown(value),
        shown(reason)
    )]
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

/// `text` with every control character (ANSI escapes, carriage returns, NULs) and every
/// bidirectional override written as a Rust escape (`\u{1b}`), so that a value echoed from
/// a file can neither drive the terminal nor disguise itself. Tabs and printable
/// characters are kept.
#[must_use]
pub fn escape_controls(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        let bidi = matches!(c, '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}' | '\u{200e}' | '\u{200f}');
        if (c.is_control() && c != '\t') || bidi {
            out.extend(c.escape_unicode());
        } else {
            out.push(c);
        }
    }
    out
}

fn shown(text: &str) -> String {
    escape_controls(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_are_escaped_in_every_field() {
        assert_eq!(
            escape_controls("a\u{1b}[31mb\r\u{202e}c\td é"),
            "a\\u{1b}[31mb\\u{d}\\u{202e}c\td é"
        );
        let e = FormatError::Value {
            file: "f\u{1b}.csv".into(),
            line: 3,
            column: 1,
            key: "x\u{7}".into(),
            value: "\u{1b}]0;owned\u{7}".into(),
            reason: "bad".into(),
        };
        let shown = e.to_string();
        assert!(!shown.chars().any(char::is_control), "{shown:?}");
        assert!(shown.contains("\\u{1b}]0;owned\\u{7}"), "{shown}");
    }
}
