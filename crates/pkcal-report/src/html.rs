//! The self-contained HTML report: one file with inline SVG figures and CSS, no script and
//! no font or style fetched from anywhere, readable offline and printable.

use std::fmt::Write as _;

use crate::figure::Figure;
use crate::render::{RenderError, to_svg};

/// A piece of a section.
#[derive(Debug, Clone, PartialEq)]
pub enum Block {
    /// A figure with a caption.
    Figure(Box<Figure>, String),
    /// A table: header and rows of cells.
    Table(Vec<String>, Vec<Vec<String>>),
    /// Preformatted text (an input file).
    Pre(String),
    /// A paragraph.
    Text(String),
    /// A bulleted list.
    List(Vec<String>),
}

/// A titled section.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    /// The heading.
    pub heading: String,
    /// The blocks, in order.
    pub blocks: Vec<Block>,
}

/// A report: a title, facts about the run, sections.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Report {
    /// The title.
    pub title: String,
    /// Facts shown under the title (label, value): version, date, command line.
    pub meta: Vec<(String, String)>,
    /// The sections.
    pub sections: Vec<Section>,
}

/// Escapes text for HTML.
#[must_use]
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            _ => out.push(c),
        }
    }
    out
}

const CSS: &str = "body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,'DejaVu Sans',sans-serif;max-width:1000px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}\
h1{font-size:1.7em;margin-bottom:.2em}h2{font-size:1.25em;border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}\
table{border-collapse:collapse;margin:1em 0;font-variant-numeric:tabular-nums}td,th{border:1px solid #bbb;padding:.3em .6em;text-align:right}th{background:#f0f0f0}td:first-child,th:first-child{text-align:left}\
figure{margin:1em 0;page-break-inside:avoid}figure svg{width:100%;height:auto;border:1px solid #eee}figcaption{font-size:.9em;color:#555}\
pre{background:#f7f7f7;padding:.6em;overflow-x:auto;font-size:.85em}dl.meta{display:grid;grid-template-columns:max-content auto;gap:.1em 1em}dl.meta dt{font-weight:600}\
@media print{body{max-width:none;margin:0}h2{page-break-after:avoid}}";

impl Report {
    /// The report as one HTML document.
    ///
    /// # Errors
    /// [`RenderError`] when a figure cannot be drawn.
    pub fn to_html(&self) -> Result<String, RenderError> {
        let mut out = String::new();
        // Writing to a String cannot fail.
        let _ = write!(
            out,
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<h1>{}</h1>\n<dl class=\"meta\">\n",
            escape(&self.title),
            escape(&self.title)
        );
        for (k, v) in &self.meta {
            let _ = writeln!(out, "<dt>{}</dt><dd>{}</dd>", escape(k), escape(v));
        }
        out.push_str("</dl>\n");
        let mut figure_no = 0;
        for s in &self.sections {
            let _ = writeln!(out, "<section>\n<h2>{}</h2>", escape(&s.heading));
            for b in &s.blocks {
                match b {
                    Block::Figure(f, caption) => {
                        figure_no += 1;
                        let svg = to_svg(f, (900, 560))?;
                        let note = f
                            .arrow_note
                            .as_ref()
                            .map(|n| format!(" {}.", escape(n)))
                            .unwrap_or_default();
                        let _ = writeln!(
                            out,
                            "<figure class=\"plot\" id=\"figure-{figure_no}\">\n{svg}\n<figcaption>Figure {figure_no}. {}{note}</figcaption>\n</figure>",
                            escape(caption)
                        );
                    }
                    Block::Table(head, rows) => {
                        out.push_str("<table>\n<tr>");
                        for h in head {
                            let _ = write!(out, "<th>{}</th>", escape(h));
                        }
                        out.push_str("</tr>\n");
                        for r in rows {
                            out.push_str("<tr>");
                            for c in r {
                                let _ = write!(out, "<td>{}</td>", escape(c));
                            }
                            out.push_str("</tr>\n");
                        }
                        out.push_str("</table>\n");
                    }
                    Block::Pre(t) => {
                        let _ = writeln!(out, "<pre>{}</pre>", escape(t));
                    }
                    Block::Text(t) => {
                        let _ = writeln!(out, "<p>{}</p>", escape(t));
                    }
                    Block::List(items) => {
                        out.push_str("<ul>\n");
                        for i in items {
                            let _ = writeln!(out, "<li>{}</li>", escape(i));
                        }
                        out.push_str("</ul>\n");
                    }
                }
            }
            out.push_str("</section>\n");
        }
        out.push_str("</body>\n</html>\n");
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::figure::{Series, SeriesStyle};

    #[test]
    fn a_report_is_self_contained() {
        let mut f = Figure::new("fig <1>", "x (mm)", "y (mm)");
        f.series.push(Series {
            name: "s".into(),
            points: vec![(0.0, 0.0), (1.0, 1.0)],
            style: SeriesStyle::Line,
            color: (0, 0, 0),
        });
        let r = Report {
            title: "T & t".into(),
            meta: vec![("version".into(), "0.1".into())],
            sections: vec![Section {
                heading: "S".into(),
                blocks: vec![
                    Block::Figure(Box::new(f.fit()), "cap".into()),
                    Block::Table(vec!["a".into()], vec![vec!["1".into()]]),
                    Block::Pre("<x>".into()),
                ],
            }],
        };
        let html = r.to_html().expect("renders");
        assert!(html.contains("<title>T &amp; t</title>"));
        assert!(html.contains("&lt;x&gt;"));
        assert_eq!(html.matches("<svg").count(), 1);
        for banned in ["<script", "http://", "https://", "@import", "<link"] {
            let svg_ns_free = html.replace("http://www.w3.org/2000/svg", "");
            assert!(!svg_ns_free.contains(banned), "{banned}");
        }
    }
}
