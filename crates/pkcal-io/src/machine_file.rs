//! The machine file of any registered kind, read and written through the kind's own schema
//! ([`KindInfo::geometry`] and [`KindInfo::params`]): the schema lives with the mechanism,
//! this module only maps TOML to it with line and column in every message.
//!
//! ```toml
//! kind = "scissor-2015"      # optional: a file without `kind` is a scissor-2015 file
//! [geometry]                 # the kind's keys (pkcal machine --kind K prints them)
//! link_length = 200.0
//! [errors]                   # optional, every key optional, default 0
//! e1 = 3.73
//! ```

use std::collections::BTreeMap;
use std::fmt::Write as _;

use pkcal_core::kind::{Field, Shape};
use pkcal_core::{AnyMachine, KindInfo, find_kind};
use serde::Deserialize;
use toml::{Spanned, Value};

use crate::FormatError;
use crate::spans::{toml_error, value_error};

/// The kind of a file without a `kind` key.
pub const DEFAULT_KIND: &str = "scissor-2015";

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMachine {
    kind: Option<Spanned<String>>,
    /// Optional to serde only, so that an unknown `kind` is named before a missing table.
    geometry: Option<Spanned<BTreeMap<String, Spanned<Value>>>>,
    #[serde(default)]
    errors: BTreeMap<String, Spanned<f64>>,
}

/// Where a machine's text is: the file's name and text, and the table prefix (`machine.`
/// inside a scenario).
struct Source<'a> {
    file: &'a str,
    text: &'a str,
    prefix: &'a str,
}

impl Source<'_> {
    fn error(
        &self,
        span: core::ops::Range<usize>,
        key: &str,
        value: impl ToString,
        reason: impl Into<String>,
    ) -> FormatError {
        value_error(
            self.file,
            self.text,
            span,
            format!("{}{key}", self.prefix),
            value,
            reason,
        )
    }
}

/// Reads a machine file of any registered kind. `file` names it in messages.
///
/// # Errors
/// [`FormatError`] naming the line, column, key and value of the first problem: TOML
/// syntax, an unknown kind, an unknown or missing key, a wrong shape, a non-physical value.
pub fn parse_any_machine(file: &str, text: &str) -> Result<AnyMachine, FormatError> {
    let raw: RawMachine = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
    build(
        &raw,
        &Source {
            file,
            text,
            prefix: "",
        },
    )
}

fn build(raw: &RawMachine, src: &Source<'_>) -> Result<AnyMachine, FormatError> {
    let info = kind_of(raw, src)?;
    let Some(table) = &raw.geometry else {
        return Err(src.error(
            0..0,
            "geometry",
            "(missing)",
            format!(
                "a {} machine file needs a [geometry] table (pkcal machine --kind {} prints one)",
                info.name, info.name
            ),
        ));
    };
    let geometry = geometry_values(info, table, src)?;
    let params = param_values(info, &raw.errors, src)?;
    AnyMachine::from_values(info, &geometry, &params).map_err(|e| {
        let span = table
            .get_ref()
            .get(e.key)
            .map(Spanned::span)
            .or_else(|| raw.errors.get(e.key).map(Spanned::span))
            .unwrap_or_else(|| table.span());
        let table = if info.param_index(e.key).is_some() {
            "errors"
        } else {
            "geometry"
        };
        src.error(span, &format!("{table}.{}", e.key), e.value, e.reason)
    })
}

fn kind_of(raw: &RawMachine, src: &Source<'_>) -> Result<&'static KindInfo, FormatError> {
    let Some(kind) = &raw.kind else {
        return find_kind(DEFAULT_KIND).map_err(|e| src.error(0..0, "kind", DEFAULT_KIND, e.to_string()));
    };
    find_kind(kind.get_ref()).map_err(|e| {
        src.error(
            kind.span(),
            "kind",
            format!("\"{}\"", kind.get_ref()),
            format!("unknown kind; the known kinds are {}", e.known),
        )
    })
}

fn geometry_values(
    info: &KindInfo,
    table: &Spanned<BTreeMap<String, Spanned<Value>>>,
    src: &Source<'_>,
) -> Result<Vec<Vec<f64>>, FormatError> {
    if let Some((key, value)) = table
        .get_ref()
        .iter()
        .find(|(k, _)| !info.geometry.iter().any(|f| f.name == *k))
    {
        let known: Vec<_> = info.geometry.iter().map(|f| f.name).collect();
        return Err(src.error(
            value.span(),
            &format!("geometry.{key}"),
            short(value.get_ref()),
            format!(
                "unknown key for a {} machine; the keys are {}",
                info.name,
                known.join(", ")
            ),
        ));
    }
    info.geometry
        .iter()
        .map(|field| field_value(field, table, src))
        .collect()
}

fn field_value(
    field: &Field,
    table: &Spanned<BTreeMap<String, Spanned<Value>>>,
    src: &Source<'_>,
) -> Result<Vec<f64>, FormatError> {
    let key = format!("geometry.{}", field.name);
    let Some(value) = table.get_ref().get(field.name) else {
        return field.default.map(<[f64]>::to_vec).ok_or_else(|| {
            src.error(
                table.span(),
                &key,
                "(missing)",
                format!("required: {} ({})", field.description, shape_text(field.shape)),
            )
        });
    };
    let bad = |reason: String| src.error(value.span(), &key, short(value.get_ref()), reason);
    let numbers = expand(field.shape, value.get_ref())
        .ok_or_else(|| bad(format!("must be {}", shape_text(field.shape))))?;
    match numbers.iter().find(|v| !v.is_finite()) {
        Some(v) => Err(bad(format!("{v} is not a finite number"))),
        None => Ok(numbers),
    }
}

/// The numbers of `value` in `shape`, or `None` when it has another shape.
fn expand(shape: Shape, value: &Value) -> Option<Vec<f64>> {
    match (shape, value) {
        (Shape::Scalar, v) => Some(vec![number(v)?]),
        (Shape::PerItem(n), v) if number(v).is_some() => Some(vec![number(v)?; n]),
        (Shape::Array(n) | Shape::PerItem(n), Value::Array(items)) if items.len() == n => {
            items.iter().map(number).collect()
        }
        (Shape::Points(n), Value::Array(points)) if points.len() == n => points
            .iter()
            .map(|p| expand(Shape::Array(3), p))
            .collect::<Option<Vec<_>>>()
            .map(|v| v.concat()),
        _ => None,
    }
}

fn number(value: &Value) -> Option<f64> {
    match value {
        Value::Float(v) => Some(*v),
        // Integers in machine files are millimetres or degrees: exact in an f64 up to 2⁵³.
        #[allow(clippy::cast_precision_loss)]
        Value::Integer(v) => Some(*v as f64),
        _ => None,
    }
}

fn shape_text(shape: Shape) -> String {
    match shape {
        Shape::Scalar => "a number".into(),
        Shape::Array(n) => format!("an array of {n} numbers"),
        Shape::PerItem(n) => format!("a number, or an array of {n} numbers (one each)"),
        Shape::Points(n) => format!("an array of {n} points [x, y, z]"),
    }
}

/// A value as echoed in a message: its TOML text, cut to 60 characters.
fn short(value: &Value) -> String {
    let text = value.to_string();
    match text.char_indices().nth(60) {
        Some((at, _)) => format!("{}…", &text[..at]),
        None => text,
    }
}

fn param_values(
    info: &KindInfo,
    errors: &BTreeMap<String, Spanned<f64>>,
    src: &Source<'_>,
) -> Result<Vec<f64>, FormatError> {
    let mut values = vec![0.0; info.params.len()];
    for (key, value) in errors {
        let Some(index) = info.param_index(key) else {
            let known: Vec<_> = info.params.iter().map(|p| p.name).collect();
            return Err(src.error(
                value.span(),
                &format!("errors.{key}"),
                value.get_ref(),
                format!(
                    "unknown error parameter of a {} machine; the known ones are {}",
                    info.name,
                    known.join(", ")
                ),
            ));
        };
        values[index] = *value.get_ref();
    }
    Ok(values)
}

/// Writes a machine as a commented machine file that [`parse_any_machine`] reads back
/// exactly (every number in the shortest form that round-trips an f64).
#[must_use]
pub fn any_machine_to_toml(machine: &AnyMachine) -> String {
    let info = machine.info();
    let mut out = String::new();
    // Writing to a String cannot fail.
    let _ = writeln!(out, "# {}", info.title);
    for note in info.notes {
        let _ = writeln!(out, "# {note}");
    }
    let _ = writeln!(out, "kind = \"{}\"\n\n[geometry]", info.name);
    for (field, values) in info.geometry.iter().zip(machine.geometry_values()) {
        let _ = writeln!(
            out,
            "# {} ({})",
            field.description,
            unit_text(field.unit.symbol())
        );
        let _ = writeln!(out, "{} = {}", field.name, value_text(field.shape, &values));
    }
    let _ = writeln!(
        out,
        "\n[errors]   # the real machine's error parameters; 0 for the nominal machine"
    );
    for (param, value) in info.params.iter().zip(machine.params()) {
        let _ = writeln!(
            out,
            "{} = {value:?}   # {} ({})",
            param.name,
            param.description,
            unit_text(param.unit.symbol())
        );
    }
    out
}

fn unit_text(symbol: &str) -> &str {
    if symbol.is_empty() {
        "dimensionless"
    } else {
        symbol
    }
}

fn value_text(shape: Shape, values: &[f64]) -> String {
    let list = |v: &[f64]| {
        format!(
            "[{}]",
            v.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(", ")
        )
    };
    match shape {
        Shape::Scalar => format!("{:?}", values[0]),
        Shape::PerItem(_) if values.iter().all(|v| *v == values[0]) => format!("{:?}", values[0]),
        Shape::Array(_) | Shape::PerItem(_) => list(values),
        Shape::Points(_) => format!("[{}]", values.chunks(3).map(list).collect::<Vec<_>>().join(", ")),
    }
}

/// A kind's description as data (for `pkcal kinds --json` and reports).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct KindSummary {
    /// The kind's name.
    pub kind: &'static str,
    /// Other accepted names.
    pub aliases: &'static [&'static str],
    /// A one-line description.
    pub title: &'static str,
    /// Command axes as `name` (unit).
    pub command_axes: Vec<Named>,
    /// Pose axes as `name` (unit).
    pub pose_axes: Vec<Named>,
    /// Error parameters as `name` (unit) with their description.
    pub params: Vec<Named>,
    /// The keys of the `[geometry]` table.
    pub geometry: Vec<Named>,
}

/// A named quantity with its unit symbol and, where there is one, a description.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Named {
    /// Its name.
    pub name: &'static str,
    /// Its unit symbol (empty when dimensionless).
    pub unit: &'static str,
    /// What it is (empty for axes).
    pub description: &'static str,
}

/// The summary of a kind.
#[must_use]
pub fn kind_summary(info: &KindInfo) -> KindSummary {
    let axes = |axes: &[pkcal_core::kind::Axis]| {
        axes.iter()
            .map(|a| Named {
                name: a.name,
                unit: a.unit.symbol(),
                description: "",
            })
            .collect()
    };
    KindSummary {
        kind: info.name,
        aliases: info.aliases,
        title: info.title,
        command_axes: axes(info.command_axes),
        pose_axes: axes(info.pose_axes),
        params: info
            .params
            .iter()
            .map(|p| Named {
                name: p.name,
                unit: p.unit.symbol(),
                description: p.description,
            })
            .collect(),
        geometry: info
            .geometry
            .iter()
            .map(|f| Named {
                name: f.name,
                unit: f.unit.symbol(),
                description: f.description,
            })
            .collect(),
    }
}

impl KindSummary {
    /// The summary as text: a header line and one line each for axes and parameters.
    #[must_use]
    pub fn to_text(&self) -> String {
        let list = |v: &[Named]| {
            v.iter()
                .map(|n| {
                    if n.unit.is_empty() {
                        n.name.to_owned()
                    } else {
                        format!("{} ({})", n.name, n.unit)
                    }
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        let aliases = if self.aliases.is_empty() {
            String::new()
        } else {
            format!(" (also: {})", self.aliases.join(", "))
        };
        format!(
            "{}{aliases}: {}\n  commands: {}\n  pose: {}\n  error parameters ({}): {}\n",
            self.kind,
            self.title,
            list(&self.command_axes),
            list(&self.pose_axes),
            self.params.len(),
            list(&self.params)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pkcal_core::KINDS;

    #[test]
    fn every_kind_round_trips_its_default_file() {
        for info in KINDS {
            let m = AnyMachine::default_of(info).expect("registered");
            let text = any_machine_to_toml(&m);
            assert_eq!(
                parse_any_machine("d.toml", &text).expect("reads back"),
                m,
                "{text}"
            );
        }
    }

    #[test]
    fn a_file_without_kind_is_a_scissor() {
        let text = "[geometry]\nlink_length = 200\nstroke = [0, 600]\nmin_gap = 40\nmin_link_angle_deg = 5\n[errors]\ne1 = 3.73\n";
        let m = parse_any_machine("m.toml", text).expect("valid");
        assert_eq!(m.info().name, "scissor-2015");
        assert_eq!(m.params()[2], 3.73);
        let with_kind = format!("kind = \"scissor\"\n{text}");
        assert_eq!(parse_any_machine("m.toml", &with_kind).expect("alias"), m);
    }

    fn refusal(text: &str) -> FormatError {
        parse_any_machine("bad.toml", text).expect_err("must be refused")
    }

    #[test]
    fn refusals_name_line_key_and_value() {
        let good = "kind = \"scissor-2015\"\n[geometry]\nlink_length = 200\nstroke = [0, 600]\nmin_gap = 40\nmin_link_angle_deg = 5\n";
        let e = refusal(&good.replace("scissor-2015", "hexapod-9"));
        assert!(
            matches!(&e, FormatError::Value { key, line: 1, .. } if key == "kind"),
            "{e}"
        );
        // A misspelt kind is named as such, even in a file with no [geometry] yet.
        let e = refusal("kind = \"stewrt\"\n");
        assert!(
            matches!(&e, FormatError::Value { key, line: 1, .. } if key == "kind"),
            "{e}"
        );
        assert!(
            e.to_string().contains("unknown kind") && e.to_string().contains("stewart"),
            "{e}"
        );
        let e = refusal("kind = \"stewart\"\n");
        assert!(
            e.to_string().contains("`geometry` = (missing)") && e.to_string().contains("--kind stewart"),
            "{e}"
        );
        let e = refusal(&good.replace("stroke = [0, 600]", "stroke = [0, 600, 9]"));
        assert!(
            matches!(&e, FormatError::Value { key, line: 4, .. } if key == "geometry.stroke"),
            "{e}"
        );
        let e = refusal(&good.replace("min_gap = 40\n", ""));
        assert!(
            e.to_string().contains("geometry.min_gap") && e.to_string().contains("required"),
            "{e}"
        );
        let e = refusal(&good.replace("min_gap = 40", "min_gap = 40\ncolour = 3"));
        assert!(
            matches!(&e, FormatError::Value { key, line: 6, .. } if key == "geometry.colour"),
            "{e}"
        );
        let e = refusal(&good.replace("link_length = 200", "link_length = -2"));
        assert!(
            matches!(&e, FormatError::Value { key, line: 3, .. } if key == "geometry.link_length"),
            "{e}"
        );
        let e = refusal(&format!("{good}[errors]\nh9 = 1\n"));
        assert!(
            matches!(&e, FormatError::Value { key, line: 8, .. } if key == "errors.h9"),
            "{e}"
        );
        let e = refusal(&format!("{good}[errors]\ndl_ac = -500\n"));
        assert!(
            matches!(&e, FormatError::Value { key, line: 8, .. } if key == "errors.dl_ac"),
            "{e}"
        );
        let e = refusal(&good.replace("link_length = 200", "link_length = \"long\""));
        assert!(
            matches!(&e, FormatError::Value { key, line: 3, .. } if key == "geometry.link_length"),
            "{e}"
        );
    }
}

#[cfg(test)]
mod example_files {
    use super::*;

    #[test]
    fn the_genhexkins_example_loads_as_a_stewart_platform() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../examples/stewart-genhexkins.toml"
        );
        let text = std::fs::read_to_string(path).expect("examples/stewart-genhexkins.toml");
        let machine = parse_any_machine("stewart-genhexkins.toml", &text).expect("valid");
        assert_eq!(machine.info().name, "stewart");
        assert_eq!(
            machine,
            AnyMachine::Stewart(pkcal_core::stewart::Stewart::genhexkins())
        );
    }
}
