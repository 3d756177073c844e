//! Selecting some tables of a TOML text, line for line: the machine tables of a scenario
//! or tolerance file are handed to the machine-file reader with every other line blanked,
//! so that its messages keep the file's own line and column numbers.

/// `text` with only the top-level `kind` line and the lines of the tables named in
/// `tables` (`[geometry]`, …) kept, every other line emptied (the line count unchanged).
///
/// A line is a table header when, trimmed, it starts with `[` followed by a letter (the
/// rows of a multi-line array of numbers start with `[` and a digit, sign or `[`).
#[must_use]
pub fn machine_lines(text: &str, tables: &[&str]) -> String {
    let mut keep = false;
    let mut root = true;
    let mut out = String::with_capacity(text.len());
    for line in text.split_inclusive('\n') {
        let t = line.trim_start();
        if let Some(name) = header(t) {
            root = false;
            keep = tables.contains(&name);
        }
        let kind_line = root && t.split('=').next().is_some_and(|k| k.trim() == "kind");
        if keep || kind_line {
            out.push_str(line);
        } else if line.ends_with('\n') {
            out.push('\n');
        }
    }
    out
}

/// The name of a table header line (`[geometry]` → `geometry`; `[[path]]` → `path`).
fn header(line: &str) -> Option<&str> {
    let inner = line.strip_prefix('[')?;
    let inner = inner.strip_prefix('[').unwrap_or(inner);
    if !inner.trim_start().starts_with(|c: char| c.is_ascii_alphabetic()) {
        return None;
    }
    let end = inner.find(']')?;
    Some(inner[..end].trim())
}

#[cfg(test)]
mod tests {
    use super::machine_lines;

    #[test]
    fn only_the_kind_and_the_named_tables_are_kept_line_for_line() {
        let text = "name = \"a\"\nkind = \"stewart\"\n[geometry]\np = [\n  [1, 2],\n  [3, 4],\n]\n[plan]\ngrid = [\n  [5],\n]\n[errors]\ne = 1\n[[path]]\nx = 2\n";
        let kept = machine_lines(text, &["geometry", "errors"]);
        assert_eq!(kept.lines().count(), text.lines().count());
        assert_eq!(
            kept,
            "\nkind = \"stewart\"\n[geometry]\np = [\n  [1, 2],\n  [3, 4],\n]\n\n\n\n\n[errors]\ne = 1\n\n\n"
        );
    }
}
