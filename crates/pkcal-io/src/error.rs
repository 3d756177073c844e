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

/// An error and its causes on one line, joined by ": ", as the CLI prints it and the
/// Python module raises it. A cause whose text the line already ends with is left out: an
/// error that quotes its source (thiserror's `"…: {source}"`) would otherwise say it twice.
#[must_use]
pub fn error_line(chain: impl IntoIterator<Item = String>) -> String {
    let mut line = String::new();
    for cause in chain {
        if !line.is_empty() && line.ends_with(cause.as_str()) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&cause);
    }
    line
}

fn shown(text: &str) -> String {
    escape_controls(text)
}

#[cfg(test)]
mod tests {

    fn line(parts: &[&str]) -> String {
        error_line(parts.iter().map(|p| (*p).to_owned()))
    }

    #[test]
    fn a_quoted_source_is_said_once_and_distinct_causes_all() {
        assert_eq!(
            line(&["path `y`, point 3: too far", "too far"]),
            "path `y`, point 3: too far"
        );
        assert_eq!(
            line(&["reading a.csv", "line 4: not a number"]),
            "reading a.csv: line 4: not a number"
        );
        assert_eq!(line(&["a: b: c", "b: c", "c"]), "a: b: c");
        assert_eq!(line(&["only"]), "only");
        assert_eq!(line(&[]), "");
    }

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
