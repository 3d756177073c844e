//! Numeric CSV tables with a header: the pose, command and measurement files.
//!
//! Lines starting with `#` are comments; a byte-order mark and CRLF line ends are
//! accepted. Every refusal names the file, the line, the column and the value.

use crate::FormatError;

/// One data row: its line in the file (from 1) and the values of the requested columns,
/// required ones first, then the optional ones (`None` when the file lacks the column).
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Line in the file, from 1.
    pub line: usize,
    /// Values in the order of `required` then `optional`.
    pub values: Vec<Option<f64>>,
}

impl Row {
    /// The value of required column `k` (always present).
    #[must_use]
    pub fn get(&self, k: usize) -> f64 {
        self.values[k].unwrap_or(f64::NAN)
    }
}

fn syntax(file: &str, line: usize, column: usize, message: String) -> FormatError {
    FormatError::Syntax {
        file: file.to_owned(),
        line,
        column,
        message,
    }
}

/// Reads a CSV table whose header names exactly the `required` columns plus any of the
/// `optional` ones, in any order. Values must be finite numbers.
///
/// # Errors
/// [`FormatError`] for an empty file, a file with a header only, a missing, unknown or
/// repeated column, a row with the wrong number of fields, a value that is not a finite
/// number.
pub fn read_table(
    file: &str,
    text: &str,
    required: &[&str],
    optional: &[&str],
) -> Result<Vec<Row>, FormatError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let expected = if optional.is_empty() {
        required.join(",")
    } else {
        format!("{}[,{}]", required.join(","), optional.join(","))
    };
    // Plain numeric CSV (no quoting), read line by line: the csv crate does not count
    // comment lines in its record positions, and every message here needs the true line.
    let mut lines = text
        .split('\n')
        .enumerate()
        .map(|(k, l)| (k + 1, l.strip_suffix('\r').unwrap_or(l).trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((header_line, header)) = lines.next() else {
        return Err(syntax(
            file,
            1,
            1,
            format!("the file is empty: expected a header line `{expected}`"),
        ));
    };
    let header: Vec<&str> = header.split(',').map(str::trim).collect();
    let columns = Columns {
        wanted: required.iter().chain(optional).copied().collect(),
        index: Vec::new(),
        width: header.len(),
    };
    let columns = columns.of_header(file, header_line, &header, required.len(), &expected)?;
    let rows = lines
        .map(|(line, text)| columns.row(file, line, text))
        .collect::<Result<Vec<Row>, FormatError>>()?;
    if rows.is_empty() {
        return Err(syntax(
            file,
            header_line + 1,
            1,
            "the file has a header but no data rows".into(),
        ));
    }
    Ok(rows)
}

/// The columns a table is read for, and where the header put them.
struct Columns<'a> {
    /// The required columns, then the optional ones.
    wanted: Vec<&'a str>,
    /// Per wanted column, its position in the header (`None`: an optional one left out).
    index: Vec<Option<usize>>,
    /// Fields per line, as in the header.
    width: usize,
}

impl Columns<'_> {
    /// Places the wanted columns in `header` (line `header_line`): every name known and
    /// once, the first `required` present.
    fn of_header(
        mut self,
        file: &str,
        header_line: usize,
        header: &[&str],
        required: usize,
        expected: &str,
    ) -> Result<Self, FormatError> {
        self.index = vec![None; self.wanted.len()];
        for (col, name) in header.iter().enumerate() {
            let Some(k) = self.wanted.iter().position(|w| w == name) else {
                return Err(syntax(
                    file,
                    header_line,
                    col + 1,
                    format!(
                        "unknown column `{}` in the header; expected `{expected}`",
                        crate::excerpt(name)
                    ),
                ));
            };
            if self.index[k].is_some() {
                return Err(syntax(
                    file,
                    header_line,
                    col + 1,
                    format!("column `{}` appears twice in the header", crate::excerpt(name)),
                ));
            }
            self.index[k] = Some(col);
        }
        if let Some(k) = (0..required).find(|k| self.index[*k].is_none()) {
            return Err(syntax(
                file,
                header_line,
                1,
                format!(
                    "missing column `{}` in the header; expected `{expected}`",
                    self.wanted[k]
                ),
            ));
        }
        Ok(self)
    }

    /// The values of data line `line` (its `text`), in the wanted columns' order.
    fn row(&self, file: &str, line: usize, text: &str) -> Result<Row, FormatError> {
        let fields: Vec<&str> = text.split(',').map(str::trim).collect();
        if fields.len() != self.width {
            return Err(syntax(
                file,
                line,
                1,
                format!("{} fields, the header has {}", fields.len(), self.width),
            ));
        }
        let values = self
            .index
            .iter()
            .zip(&self.wanted)
            .map(|(col, name)| match *col {
                None => Ok(None),
                Some(col) => number(file, line, col, name, fields[col]).map(Some),
            })
            .collect::<Result<_, _>>()?;
        Ok(Row { line, values })
    }
}

/// The finite number `raw` of column `name` (0-based `col`) on line `line`.
fn number(file: &str, line: usize, col: usize, name: &str, raw: &str) -> Result<f64, FormatError> {
    let shown = crate::excerpt(raw);
    let value: f64 = raw.parse().map_err(|_| {
        syntax(
            file,
            line,
            col + 1,
            format!("`{name}` = `{shown}` is not a number"),
        )
    })?;
    if !value.is_finite() {
        return Err(syntax(
            file,
            line,
            col + 1,
            format!("`{name}` = {shown} is not a finite number"),
        ));
    }
    Ok(value)
}

/// A number that is not finite at an output boundary: nothing is written.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("internal error: row {row}, column `{column}` would be written as {value}; nothing was written")]
pub struct NonFinite {
    /// The data row, from 1.
    pub row: usize,
    /// The column's name.
    pub column: String,
    /// The value.
    pub value: f64,
}

/// A CSV table as text: the header, then one line per row, each number in the shortest
/// form that round-trips an f64.
///
/// # Errors
/// [`NonFinite`] for a NaN or an infinity: a file never carries one.
pub fn write_table(header: &[&str], rows: impl IntoIterator<Item = Vec<f64>>) -> Result<String, NonFinite> {
    use std::fmt::Write as _;
    let mut out = header.join(",");
    out.push('\n');
    for (r, row) in rows.into_iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            if !v.is_finite() {
                return Err(NonFinite {
                    row: r + 1,
                    column: header.get(c).map_or_else(|| c.to_string(), |h| (*h).to_owned()),
                    value: *v,
                });
            }
            if c > 0 {
                out.push(',');
            }
            // Writing to a String cannot fail.
            let _ = write!(out, "{v}");
        }
        out.push('\n');
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> FormatError {
        read_table("t.csv", text, &["x", "y"], &["z"]).expect_err("refused")
    }

    fn at(e: &FormatError) -> (usize, usize) {
        match e {
            FormatError::Syntax { line, column, .. } | FormatError::Value { line, column, .. } => {
                (*line, *column)
            }
        }
    }

    #[test]
    fn reads_with_comments_bom_crlf_and_optional_columns() {
        let rows = read_table(
            "t.csv",
            "\u{feff}# poses\r\ny,x\r\n1,2\r\n# more\r\n3.5,-4e-3\r\n",
            &["x", "y"],
            &["z"],
        )
        .expect("valid");
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].values, vec![Some(2.0), Some(1.0), None]);
        assert_eq!(rows[1].line, 5);
        assert_eq!(rows[1].get(0), -4e-3);
    }

    #[test]
    fn refusals_name_line_and_column() {
        assert_eq!(at(&err("")), (1, 1));
        assert!(err("x,y\n").to_string().contains("no data rows"));
        assert!(err("x\n1\n").to_string().contains("missing column `y`"));
        let e = err("x,y,w\n1,2,3\n");
        assert_eq!(at(&e), (1, 3));
        assert!(e.to_string().contains("unknown column `w`"));
        let e = err("x,y\n1,2\n3,abc\n");
        assert_eq!(at(&e), (3, 2));
        assert!(e.to_string().contains("abc"));
        assert_eq!(at(&err("x,y\n1,NaN\n")), (2, 2));
        assert_eq!(at(&err("x,y\ninf,1\n")), (2, 1));
        assert_eq!(at(&err("x,y\n1,2,3\n")), (2, 1));
        assert!(err("x,x\n1,2\n").to_string().contains("twice"));
        let long = format!("x,y\n1,{}\n", "9".repeat(10_000_000));
        let e = err(&long);
        assert_eq!(at(&e), (2, 2));
        assert!(e.to_string().len() < 200, "{}", &e.to_string()[..200]);
        assert!(e.to_string().contains("(10000000 characters)"), "{e}");
    }

    proptest::proptest! {
        #[test]
        fn any_text_is_read_or_refused_at_a_line_of_the_file(
            lines in proptest::collection::vec("[ -~\t\r\u{feff}\u{0}é]{0,12}", 0..20),
        ) {
            let text = lines.join("\n");
            match read_table("t.csv", &text, &["x", "y"], &["z"]) {
                Ok(rows) => {
                    for row in &rows {
                        proptest::prop_assert!(row.line >= 1 && row.line <= lines.len());
                        proptest::prop_assert!(row.values.iter().flatten().all(|v| v.is_finite()));
                    }
                }
                Err(e) => proptest::prop_assert!(e.line() >= 1 && e.line() <= lines.len() + 1, "{e}"),
            }
        }

        #[test]
        fn a_bad_value_is_named_at_its_line_and_column(
            n in 1usize..30,
            row in 0usize..30,
            col in 0usize..2,
            junk in proptest::sample::select(vec!["NaN", "inf", "-inf", "1,5", "0x10", "abc", "", "1e309", "\"1\""]),
        ) {
            let row = row % n;
            let body: Vec<String> = (0..n)
                .map(|k| {
                    let mut v = ["1.5".to_owned(), "-2e-3".to_owned()];
                    if k == row {
                        v[col] = junk.to_owned();
                    }
                    v.join(",")
                })
                .collect();
            let text = format!("# a comment\r\ny,x\r\n{}\r\n", body.join("\r\n"));
            let e = read_table("t.csv", &text, &["x", "y"], &[]).expect_err("refused");
            let column = if junk.contains(',') { 1 } else { col + 1 };
            proptest::prop_assert_eq!(at(&e), (row + 3, column), "{}", e);
        }
    }

    #[test]
    fn written_tables_read_back_exactly() {
        let text =
            write_table(&["x", "y"], [vec![0.1 + 0.2, 1e-300], vec![-5.0, 123456.789]]).expect("finite");
        let bad = write_table(&["x", "y"], [vec![1.0, 2.0], vec![f64::NAN, 1.0]]).expect_err("NaN refused");
        assert_eq!((bad.row, bad.column.as_str()), (2, "x"));
        let rows = read_table("t", &text, &["x", "y"], &[]).expect("valid");
        assert_eq!(rows[0].values, vec![Some(0.1 + 0.2), Some(1e-300)]);
        assert_eq!(rows[1].values, vec![Some(-5.0), Some(123456.789)]);
    }
}
