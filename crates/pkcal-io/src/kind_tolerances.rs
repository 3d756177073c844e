//! The tolerance file of a Monte Carlo run of any kind (TOML): tolerances by parameter
//! name, and optionally the kind's nominal geometry.
//!
//! ```toml
//! kind = "linear-delta"          # optional when the command names the kind
//! [geometry]                     # optional: the kind's keys; default its default machine
//! delta_radius = 140.0
//! [tolerances]                   # per error parameter, in its unit
//! radius_a = { normal = 0.3 }    # normal, standard deviation
//! endstop_a = { uniform = 2.0 }  # uniform within ±
//! ```

use std::collections::BTreeMap;

use pkcal_core::{AnyMachine, KindInfo, find_kind};
use pkcal_sim::generic::KindTolerances;
use pkcal_sim::montecarlo::Tolerance;
use serde::Deserialize;
use toml::Spanned;

use crate::FormatError;
use crate::kind_scenario::machine_lines;
use crate::machine_file::parse_any_machine;
use crate::spans::{toml_error, value_error};
use crate::tolerances::{DistToml, tolerance_of};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    kind: Option<Spanned<String>>,
    #[allow(dead_code)]
    geometry: Option<toml::Value>,
    tolerances: BTreeMap<String, Spanned<DistToml>>,
}

/// Reads a tolerance file for kind `kind` (its name or alias; the file's `kind`, if any,
/// must agree).
///
/// # Errors
/// [`FormatError`] naming the line, key and value: another kind, an unknown parameter, a
/// distribution that is not exactly one of `normal = σ ≥ 0` or `uniform = h ≥ 0`.
pub fn parse_kind_tolerances(file: &str, text: &str, kind: &KindInfo) -> Result<KindTolerances, FormatError> {
    let raw: Raw = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
    if let Some(k) = &raw.kind
        && find_kind(k.get_ref()).map_or(true, |i| i.name != kind.name)
    {
        return Err(value_error(
            file,
            text,
            k.span(),
            "kind",
            format!("\"{}\"", k.get_ref()),
            format!("the command is for {}", kind.name),
        ));
    }
    let nominal = if raw.geometry.is_some() {
        if raw.kind.is_none() {
            let at = text.find("[geometry]").unwrap_or(0);
            return Err(value_error(
                file,
                text,
                at..at,
                "geometry",
                "[geometry]",
                format!(
                    "a geometry needs its kind: put `kind = \"{}\"` at the top of the file",
                    kind.name
                ),
            ));
        }
        parse_any_machine(file, &machine_lines(text, &["geometry"]))?
    } else {
        AnyMachine::default_of(kind)
            .ok_or_else(|| value_error(file, text, 0..0, "kind", kind.name, "not registered"))?
    };
    let mut params = vec![Tolerance::Exact; kind.params.len()];
    for (key, dist) in &raw.tolerances {
        let full = format!("tolerances.{key}");
        let Some(k) = kind.param_index(key) else {
            let known: Vec<&str> = kind.params.iter().map(|p| p.name).collect();
            return Err(value_error(
                file,
                text,
                dist.span(),
                full,
                "…",
                format!(
                    "unknown error parameter of a {}; the known ones are {}",
                    kind.name,
                    known.join(", ")
                ),
            ));
        };
        params[k] = tolerance_of(file, text, dist, &full)?;
    }
    Ok(KindTolerances { nominal, params })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn delta() -> &'static KindInfo {
        find_kind("linear-delta").expect("registered")
    }

    #[test]
    fn tolerances_are_read_by_name_and_bad_ones_refused_at_their_line() {
        let t = parse_kind_tolerances(
            "t.toml",
            "[tolerances]\nradius_a = { normal = 0.3 }\nendstop_c = { uniform = 2.0 }\n",
            delta(),
        )
        .expect("valid");
        assert_eq!(
            t.params[delta().param_index("radius_a").expect("name")],
            Tolerance::Normal(0.3)
        );
        assert_eq!(
            t.params[delta().param_index("endstop_c").expect("name")],
            Tolerance::Uniform(2.0)
        );
        assert_eq!(
            t.params.iter().filter(|p| **p == Tolerance::Exact).count(),
            delta().params.len() - 2
        );
        let e = parse_kind_tolerances(
            "t.toml",
            "[tolerances]\nradius_a = { normal = 0.3 }\nh1 = { normal = 1.0 }\n",
            delta(),
        )
        .expect_err("scissor name");
        assert!(
            matches!(&e, FormatError::Value { key, line: 3, .. } if key == "tolerances.h1"),
            "{e}"
        );
        let e = parse_kind_tolerances("t.toml", "kind = \"stewart\"\n[tolerances]\n", delta())
            .expect_err("other kind");
        assert!(e.to_string().contains("linear-delta"), "{e}");
    }

    #[test]
    fn a_geometry_table_gives_the_nominal_machine_and_its_errors_name_their_line() {
        let machine = AnyMachine::default_of(delta()).expect("default");
        let text = crate::machine_file::any_machine_to_toml(&machine);
        let geometry = text.split("[errors]").next().expect("text");
        let t =
            parse_kind_tolerances("t.toml", &format!("{geometry}[tolerances]\n"), delta()).expect("valid");
        assert_eq!(t.nominal, machine);
        let bad = format!("{geometry}rods = 3\n[tolerances]\n");
        let e = parse_kind_tolerances("t.toml", &bad, delta()).expect_err("unknown key");
        assert_eq!(e.line(), geometry.lines().count() + 1, "{e}");
        assert!(e.to_string().contains("geometry.rods"), "{e}");
        let e = parse_kind_tolerances("t.toml", "[geometry]\n[tolerances]\n", delta()).expect_err("no kind");
        assert!(e.to_string().contains("kind = \"linear-delta\""), "{e}");
    }
}
