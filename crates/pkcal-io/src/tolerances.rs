//! The tolerance file (TOML) of a Monte Carlo run:
//!
//! ```toml
//! [geometry]                 # optional; default: the paper-2015 geometry
//! link_length = 200.0
//! stroke = [0.0, 600.0]
//! min_gap = 40.0
//! min_link_angle_deg = 5.0
//! [tolerances]               # per error parameter, in its unit (mm, 1 or rad)
//! h1 = { normal = 0.05 }     # normal, standard deviation
//! e1 = { uniform = 2.0 }     # uniform within ±
//! ```

use std::collections::BTreeMap;

use pkcal_core::Geometry;
use pkcal_core::scissor::PARAM_NAMES;
use pkcal_sim::montecarlo::{Tolerance, Tolerances};
use serde::Deserialize;
use toml::Spanned;

use crate::FormatError;
use crate::machine::GeometryToml;
use crate::spans::{toml_error, value_error};

/// One parameter's distribution as written: `{ normal = σ }` or `{ uniform = half-width }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct DistToml {
    normal: Option<f64>,
    uniform: Option<f64>,
}

/// The tolerance of `dist` (the value of key `full`), checked: exactly one of `normal` and
/// `uniform`, finite and ≥ 0.
pub(crate) fn tolerance_of(
    file: &str,
    text: &str,
    dist: &Spanned<DistToml>,
    full: &str,
) -> Result<Tolerance, FormatError> {
    let d = dist.get_ref();
    match (d.normal, d.uniform) {
        (Some(s), None) if s.is_finite() && s >= 0.0 => Ok(Tolerance::Normal(s)),
        (None, Some(h)) if h.is_finite() && h >= 0.0 => Ok(Tolerance::Uniform(h)),
        (Some(v), None) | (None, Some(v)) => Err(value_error(
            file,
            text,
            dist.span(),
            full,
            v,
            "must be a finite number ≥ 0",
        )),
        _ => Err(value_error(
            file,
            text,
            dist.span(),
            full,
            "{…}",
            "give exactly one of `normal = σ` or `uniform = half-width`",
        )),
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TolerancesToml {
    geometry: Option<GeometryToml>,
    tolerances: BTreeMap<String, Spanned<DistToml>>,
}

/// Reads a tolerance file.
///
/// # Errors
/// [`FormatError`] naming the line, key and value.
pub fn parse_tolerances(file: &str, text: &str) -> Result<Tolerances, FormatError> {
    let raw: TolerancesToml = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
    let geometry = match &raw.geometry {
        None => Geometry::paper_2015(),
        Some(g) => g.build(file, text, "")?,
    };
    let mut params = [Tolerance::Exact; 13];
    for (key, dist) in &raw.tolerances {
        let full = format!("tolerances.{key}");
        let Some(k) = PARAM_NAMES.iter().position(|n| n == key) else {
            return Err(value_error(
                file,
                text,
                dist.span(),
                full,
                "…",
                format!(
                    "unknown error parameter; the known ones are {}",
                    PARAM_NAMES.join(", ")
                ),
            ));
        };
        params[k] = tolerance_of(file, text, dist, &full)?;
    }
    Ok(Tolerances { geometry, params })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_distributions_and_refuses_bad_ones() {
        let t = parse_tolerances(
            "t.toml",
            "[tolerances]\nh1 = { normal = 0.05 }\ne2 = { uniform = 2.0 }\n",
        )
        .expect("valid");
        assert_eq!(t.params[0], Tolerance::Normal(0.05));
        assert_eq!(t.params[3], Tolerance::Uniform(2.0));
        assert_eq!(t.params[1], Tolerance::Exact);
        assert_eq!(t.geometry, Geometry::paper_2015());
        let e = parse_tolerances("t.toml", "[tolerances]\nh1 = { normal = -1.0 }\n").expect_err("bad");
        assert!(
            matches!(&e, FormatError::Value { key, line: 2, .. } if key == "tolerances.h1"),
            "{e}"
        );
        assert!(parse_tolerances("t.toml", "[tolerances]\nh7 = { normal = 1.0 }\n").is_err());
        assert!(parse_tolerances("t.toml", "[tolerances]\nh1 = { normal = 1.0, uniform = 2.0 }\n").is_err());
        assert!(parse_tolerances("t.toml", "[tolerances]\nh1 = { gauss = 1.0 }\n").is_err());
    }
}
