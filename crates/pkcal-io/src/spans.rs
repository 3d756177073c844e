//! Byte offsets to line and column, and the conversion of TOML parser errors.

use crate::FormatError;

/// Line and column (both from 1, the column in characters) of a byte offset in `text`.
pub(crate) fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = text.get(..offset).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// A TOML error as a [`FormatError`] at the place the parser reports.
pub(crate) fn toml_error(file: &str, text: &str, err: &toml::de::Error) -> FormatError {
    let (line, column) = err.span().map_or((1, 1), |s| line_column(text, s.start));
    let mut message = err.message().trim().to_owned();
    // Name the key of a value the parser rejects (a wrong type says only what it expected).
    if let Some(key) = text
        .lines()
        .nth(line - 1)
        .and_then(|l| l.split_once('='))
        .map(|(k, _)| k.trim())
        && !key.is_empty()
        && !key.starts_with('[')
        && !message.contains(key)
    {
        message = format!("`{key}`: {message}");
    }
    FormatError::Syntax {
        file: file.to_owned(),
        line,
        column,
        message,
    }
}

/// A value error at `span`.
pub(crate) fn value_error(
    file: &str,
    text: &str,
    span: core::ops::Range<usize>,
    key: impl Into<String>,
    value: impl ToString,
    reason: impl Into<String>,
) -> FormatError {
    let (line, column) = line_column(text, span.start);
    FormatError::Value {
        file: file.to_owned(),
        line,
        column,
        key: key.into(),
        value: value.to_string(),
        reason: reason.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_map_to_lines_and_columns() {
        let t = "ab\ncdé\nf";
        assert_eq!(line_column(t, 0), (1, 1));
        assert_eq!(line_column(t, 3), (2, 1));
        assert_eq!(line_column(t, 5), (2, 3));
        assert_eq!(line_column(t, t.len()), (3, 2));
        assert_eq!(line_column(t, 999), (3, 2));
    }
}
