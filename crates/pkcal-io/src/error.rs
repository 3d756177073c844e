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
        shown_value(value),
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

/// The most characters of a value echoed from a file into a message: a 10 MB field is
/// named by its start and its length, not printed whole.
const MAX_SHOWN_CHARS: usize = 40;

/// `raw` as a message quotes it: at most [`MAX_SHOWN_CHARS`] characters of it (then `…`
/// and its length in characters), control characters escaped.
#[must_use]
pub fn excerpt(raw: &str) -> String {
    let count = raw.chars().count();
    if count <= MAX_SHOWN_CHARS {
        return escape_controls(raw);
    }
    let start: String = raw.chars().take(MAX_SHOWN_CHARS - 8).collect();
    format!("{}… ({count} characters)", escape_controls(&start))
}

/// A value as a message shows it: a number written out in hundreds of digits (`1e308`
/// as f64's `Display` writes it) in its shortest exponent form, any other long text as an
/// [`excerpt`].
fn shown_value(value: &str) -> String {
    match value.parse::<f64>() {
        Ok(v) if v.is_finite() && value.len() > 24 => format!("{v:e}"),
        _ => excerpt(value),
    }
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
    fn long_values_are_shortened_and_huge_numbers_written_with_an_exponent() {
        let e = |value: String| FormatError::Value {
            file: "m.toml".into(),
            line: 2,
            column: 3,
            key: "k".into(),
            value,
            reason: "too big".into(),
        };
        assert_eq!(
            e(1e308.to_string()).to_string(),
            "m.toml:2:3: `k` = 1e308: too big"
        );
        assert_eq!(
            e(1e-320.to_string()).to_string(),
            "m.toml:2:3: `k` = 1e-320: too big"
        );
        assert_eq!(e("400".into()).to_string(), "m.toml:2:3: `k` = 400: too big");
        assert_eq!(
            e("[480, 330]".into()).to_string(),
            "m.toml:2:3: `k` = [480, 330]: too big"
        );
        let long = "7".repeat(10_000_000);
        let shown = excerpt(&long);
        assert!(shown.len() < 80, "{shown}");
        assert!(shown.ends_with("… (10000000 characters)"), "{shown}");
        assert_eq!(excerpt("a\u{1b}b"), "a\\u{1b}b");
    }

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
