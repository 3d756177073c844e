//! The machine file (TOML): the nominal geometry and, optionally, the errors of the real
//! machine.
//!
//! ```toml
//! [geometry]
//! link_length = 200.0        # l, mm
//! stroke = [0.0, 600.0]      # travel of both sliders, mm
//! min_gap = 40.0             # smallest d2 - d1, mm
//! min_link_angle_deg = 5.0   # theta_min
//! [errors]                   # optional, every key optional, default 0
//! h1 = -0.05
//! ```

use std::collections::BTreeMap;
use std::fmt::Write as _;

use pkcal_core::scissor::PARAM_NAMES;
use pkcal_core::{ErrorParams, Geometry, Scissor};
use serde::Deserialize;
use toml::Spanned;

use crate::FormatError;
use crate::limits::{Pair, check_geometry, error_limit};
use crate::spans::{toml_error, value_error};

/// The `[geometry]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct GeometryToml {
    link_length: Spanned<f64>,
    stroke: Spanned<Pair>,
    min_gap: Spanned<f64>,
    min_link_angle_deg: Spanned<f64>,
}

/// A machine: `[geometry]` and `[errors]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct MachineToml {
    geometry: GeometryToml,
    #[serde(default)]
    errors: BTreeMap<String, Spanned<f64>>,
}

impl GeometryToml {
    /// Validates the geometry; `prefix` is the table path in the file.
    pub(crate) fn build(&self, file: &str, text: &str, prefix: &str) -> Result<Geometry, FormatError> {
        let span_of = |key: &str| match key {
            "link_length" => self.link_length.span(),
            "stroke" => self.stroke.span(),
            "min_gap" => self.min_gap.span(),
            _ => self.min_link_angle_deg.span(),
        };
        let error = |key: &str, value: String, reason: String| {
            value_error(
                file,
                text,
                span_of(key),
                format!("{prefix}geometry.{key}"),
                value,
                reason,
            )
        };
        let (l, stroke, angle) = (
            *self.link_length.get_ref(),
            self.stroke.get_ref().0,
            *self.min_link_angle_deg.get_ref(),
        );
        let geometry = Geometry::new(l, stroke, *self.min_gap.get_ref(), angle.to_radians())
            .map_err(|e| error(e.key, e.value.to_string(), e.reason))?;
        check_geometry(l, stroke, angle).map_err(|(key, limit)| {
            let value = match key {
                "link_length" => l.to_string(),
                "stroke" => format!("[{}, {}]", stroke[0], stroke[1]),
                _ => angle.to_string(),
            };
            error(key, value, limit)
        })?;
        Ok(geometry)
    }
}

impl MachineToml {
    /// Validates the machine; `prefix` is the table path in the file (`machine.` in a
    /// scenario).
    pub(crate) fn build(&self, file: &str, text: &str, prefix: &str) -> Result<Scissor, FormatError> {
        let geometry = self.geometry.build(file, text, prefix)?;

        let mut values = [0.0; 13];
        for (key, value) in &self.errors {
            let Some(index) = PARAM_NAMES.iter().position(|n| n == key) else {
                return Err(value_error(
                    file,
                    text,
                    value.span(),
                    format!("{prefix}errors.{key}"),
                    value.get_ref(),
                    format!(
                        "unknown error parameter; the known ones are {}",
                        PARAM_NAMES.join(", ")
                    ),
                ));
            };
            values[index] = *value.get_ref();
            let (limit, words) = error_limit(key, geometry.link_length());
            if value.get_ref().abs() > limit {
                let key = format!("{prefix}errors.{key}");
                return Err(value_error(file, text, value.span(), key, value.get_ref(), words));
            }
        }
        Scissor::new(geometry, ErrorParams::from_array(values)).map_err(|e| {
            let span = self.errors.get(e.key).map_or(0..0, Spanned::span);
            value_error(
                file,
                text,
                span,
                format!("{prefix}errors.{}", e.key),
                e.value,
                e.reason,
            )
        })
    }
}

/// Reads a machine file. `file` names it in messages.
///
/// # Errors
/// [`FormatError`] naming the line, column, key and value of the first problem: TOML
/// syntax, an unknown or missing key, a wrong type, a non-finite or non-physical value.
pub fn parse_machine(file: &str, text: &str) -> Result<Scissor, FormatError> {
    let raw: MachineToml = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
    raw.build(file, text, "")
}

/// Writes a machine as a machine file that [`parse_machine`] reads back exactly (every
/// number is printed in the shortest form that round-trips an f64).
#[must_use]
pub fn machine_to_toml(machine: &Scissor) -> String {
    let mut out = String::new();
    write_machine_tables(&mut out, machine, "");
    out
}

/// The `[geometry]` and `[errors]` tables under `prefix` (`machine.` in a scenario).
pub(crate) fn write_machine_tables(out: &mut String, machine: &Scissor, prefix: &str) {
    let g = machine.geometry();
    let [s0, s1] = g.stroke();
    // Writing to a String cannot fail.
    let _ = writeln!(out, "[{prefix}geometry]");
    let _ = writeln!(out, "link_length = {:?}        # l, mm", g.link_length());
    let _ = writeln!(out, "stroke = [{s0:?}, {s1:?}]      # travel of both sliders, mm");
    let _ = writeln!(
        out,
        "min_gap = {:?}             # smallest d2 - d1, mm",
        g.min_gap()
    );
    let _ = writeln!(
        out,
        "min_link_angle_deg = {:?}   # theta_min",
        g.min_link_angle().to_degrees()
    );
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "[{prefix}errors]                   # the real machine; mm, except s1 s2 (1) and gamma (rad)"
    );
    for (name, value) in PARAM_NAMES.iter().zip(machine.errors().to_array()) {
        let _ = writeln!(out, "{name} = {value:?}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "[geometry]\nlink_length = 200.0\nstroke = [0.0, 600.0]\nmin_gap = 40\nmin_link_angle_deg = 5.0\n[errors]\nh1 = -0.05\ne1 = 3.73\n";

    #[test]
    fn reads_a_machine_with_some_errors() {
        let m = parse_machine("m.toml", GOOD).expect("valid");
        assert_eq!(m.geometry().link_length(), 200.0);
        assert_eq!(m.errors().h1, -0.05);
        assert_eq!(m.errors().e1, 3.73);
        assert_eq!(m.errors().dl_qe, 0.0);
    }

    #[test]
    fn errors_table_is_optional() {
        let text = GOOD.split("[errors]").next().expect("has geometry");
        let m = parse_machine("m.toml", text).expect("valid");
        assert_eq!(*m.errors(), ErrorParams::default());
    }

    #[test]
    fn round_trip_of_the_paper_machine() {
        let m = Scissor::paper_2015();
        let text = machine_to_toml(&m);
        let back = parse_machine("out.toml", &text).expect("reads back");
        assert_eq!(back, m);
        // Awkward numbers survive too.
        let odd = Scissor::new(
            *m.geometry(),
            ErrorParams {
                h1: 0.1 + 0.2,
                gamma: 1e-7 / 3.0,
                ..ErrorParams::default()
            },
        )
        .expect("valid");
        assert_eq!(parse_machine("o", &machine_to_toml(&odd)).expect("reads"), odd);
    }

    fn error_of(text: &str) -> FormatError {
        parse_machine("bad.toml", text).expect_err("must be refused")
    }

    #[test]
    fn refusals_name_line_key_and_value() {
        let e = error_of(&GOOD.replace("h1 = -0.05", "h3 = -0.05"));
        assert!(
            matches!(&e, FormatError::Value { key, line: 7, .. } if key == "errors.h3"),
            "{e}"
        );
        let e = error_of(&GOOD.replace("min_gap = 40\n", ""));
        assert!(e.to_string().contains("min_gap"), "{e}");
        let e = error_of(&GOOD.replace("link_length = 200.0", "link_length = -3.0"));
        assert!(
            matches!(&e, FormatError::Value { key, line: 2, value, .. } if key == "geometry.link_length" && value == "-3"),
            "{e}"
        );
        let e = error_of(&GOOD.replace("e1 = 3.73", "e1 = nan"));
        assert!(
            matches!(&e, FormatError::Value { key, line: 8, .. } if key == "errors.e1"),
            "{e}"
        );
        let e = error_of(&GOOD.replace("stroke = [0.0, 600.0]", "stroke = [600.0, 0.0]"));
        assert!(
            matches!(&e, FormatError::Value { key, line: 3, .. } if key == "geometry.stroke"),
            "{e}"
        );
        let e = error_of(&GOOD.replace("min_link_angle_deg = 5.0", "min_link_angle_deg = 95.0"));
        assert!(
            matches!(&e, FormatError::Value { key, .. } if key == "geometry.min_link_angle_deg"),
            "{e}"
        );
        let e = error_of(&GOOD.replace("min_gap = 40", "min_gap = 400"));
        assert!(
            matches!(&e, FormatError::Value { key, .. } if key == "geometry.min_gap"),
            "{e}"
        );
        let e = error_of(&GOOD.replace("[geometry]", "[geometry]\ncolour = 1"));
        assert!(
            matches!(&e, FormatError::Syntax { line: 2, message, .. } if message.contains("colour")),
            "{e}"
        );
        let e = error_of(&GOOD.replace("link_length = 200.0", "link_length = \"long\""));
        assert!(matches!(&e, FormatError::Syntax { line: 2, .. }), "{e}");
        let e = error_of("[geometry\n");
        assert!(matches!(&e, FormatError::Syntax { line: 1, .. }), "{e}");
        let e = error_of(&GOOD.replace("link_length = 200.0", "link_length = 1e300"));
        assert!(
            matches!(&e, FormatError::Value { key, line: 2, reason, .. } if key == "geometry.link_length" && reason.contains("10000 mm")),
            "{e}"
        );
        let e = error_of(&GOOD.replace("stroke = [0.0, 600.0]", "stroke = [0.0, 600.0, 7.0]"));
        assert!(
            matches!(&e, FormatError::Syntax { line: 3, message, .. } if message.contains("exactly 2") && message.contains("found 3")),
            "{e}"
        );
        let e = error_of(&GOOD.replace("stroke = [0.0, 600.0]", "stroke = [-1e200, 1e200]"));
        assert!(
            matches!(&e, FormatError::Value { key, line: 3, .. } if key == "geometry.stroke"),
            "{e}"
        );
        let e = error_of(&GOOD.replace("min_link_angle_deg = 5.0", "min_link_angle_deg = 1e-300"));
        assert!(
            matches!(&e, FormatError::Value { key, line: 5, reason, .. } if key == "geometry.min_link_angle_deg" && reason.contains("0.1°")),
            "{e}"
        );
        for (entry, limit) in [
            ("h1 = 1e10", "±20 mm"),
            ("s1 = 0.9", "±0.01"),
            ("gamma = 3", "±0.05 rad"),
            ("e2 = 20.5", "±20 mm"),
        ] {
            let e = error_of(&GOOD.replace("h1 = -0.05", entry));
            let key = format!("errors.{}", &entry[..entry.find(' ').expect("key")]);
            assert!(
                matches!(&e, FormatError::Value { key: k, line: 7, reason, .. } if *k == key && reason.contains(limit)),
                "{entry}: {e}"
            );
        }
        // At the limit itself the value is accepted.
        parse_machine("edge.toml", &GOOD.replace("e1 = 3.73", "e1 = -20.0")).expect("at the limit");
        let e = error_of(&GOOD.replace("e1 = 3.73", "dl_ac = -250.0"));
        assert!(
            matches!(&e, FormatError::Value { key, line: 8, .. } if key == "errors.dl_ac"),
            "{e}"
        );
    }
}
