//! What `pkcal identify` takes beyond the data: enforced bounds (`--bounds
//! NAME=MIN:MAX,...`) and a prior σ per parameter from a tolerance file (`--tolerances`,
//! the format of [`crate::kind_tolerances`]), both in each parameter's unit.

use pkcal_calib::ident::{Bound, Prior};
use pkcal_core::KindInfo;
use pkcal_sim::montecarlo::Tolerance;

use crate::kind_tolerances::parse_kind_tolerances;
use crate::{FormatError, escape_controls};

/// The priors a tolerance file gives, and the parameters it holds exactly.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TolerancePriors {
    /// A prior σ per listed parameter: `normal = σ` gives σ, `uniform = h` gives h/√3 (the
    /// standard deviation of that uniform).
    pub priors: Vec<Prior>,
    /// Parameters whose tolerance is 0: held at their start value.
    pub fixed: Vec<String>,
}

/// The prior of each parameter that tolerance file `text` (named `file`) lists for kind
/// `kind`; parameters it does not list get none.
///
/// # Errors
/// [`FormatError`] at the line of the file: another kind, an unknown parameter, a
/// distribution that is not one of `normal = σ ≥ 0` or `uniform = h ≥ 0`.
pub fn tolerance_priors(file: &str, text: &str, kind: &KindInfo) -> Result<TolerancePriors, FormatError> {
    let tolerances = parse_kind_tolerances(file, text, kind)?;
    let listed = listed_names(text, kind);
    let mut out = TolerancePriors::default();
    for (param, tolerance) in kind.params.iter().zip(&tolerances.params) {
        let name = param.name.to_owned();
        match *tolerance {
            Tolerance::Normal(sigma) if sigma > 0.0 => out.priors.push(Prior { name, sigma }),
            Tolerance::Uniform(h) if h > 0.0 => out.priors.push(Prior {
                name,
                sigma: h / 3f64.sqrt(),
            }),
            _ if listed.contains(&param.name) => out.fixed.push(name),
            _ => {}
        }
    }
    Ok(out)
}

/// The kind's parameters that the file's `[tolerances]` table names (an unlisted one is
/// [`Tolerance::Exact`] too, but means "no prior", not "held").
fn listed_names(text: &str, kind: &KindInfo) -> Vec<&'static str> {
    let table = toml::from_str::<toml::Table>(text).ok();
    let listed = table
        .as_ref()
        .and_then(|t| t.get("tolerances"))
        .and_then(toml::Value::as_table);
    kind.params
        .iter()
        .map(|p| p.name)
        .filter(|n| listed.is_some_and(|t| t.contains_key(*n)))
        .collect()
}

/// Reads `--bounds`: `NAME=MIN:MAX` items, comma-separated, for kind `kind`.
///
/// # Errors
/// A message naming the item: not `NAME=MIN:MAX`, an unknown parameter (with the known
/// ones), a bound that is not a finite number, MIN above MAX, a parameter bounded twice.
pub fn parse_bounds(text: &str, kind: &KindInfo) -> Result<Vec<Bound>, String> {
    let mut bounds: Vec<Bound> = Vec::new();
    for item in text.split(',').map(str::trim).filter(|i| !i.is_empty()) {
        let bound = parse_bound(item, kind)?;
        if bounds.iter().any(|b| b.name == bound.name) {
            return Err(format!("--bounds: `{}` is bounded twice", bound.name));
        }
        bounds.push(bound);
    }
    if bounds.is_empty() {
        return Err("--bounds: no bound given (expected NAME=MIN:MAX, comma-separated)".into());
    }
    Ok(bounds)
}

fn parse_bound(item: &str, kind: &KindInfo) -> Result<Bound, String> {
    let shown = escape_controls(item);
    let (name, range) = item
        .split_once('=')
        .ok_or_else(|| format!("--bounds: `{shown}` is not NAME=MIN:MAX"))?;
    let name = name.trim();
    if kind.param_index(name).is_none() {
        let known: Vec<&str> = kind.params.iter().map(|p| p.name).collect();
        return Err(format!(
            "--bounds: `{}` is not an error parameter of a {}; the known ones are {}",
            escape_controls(name),
            kind.name,
            known.join(", ")
        ));
    }
    let (min, max) = range
        .split_once(':')
        .ok_or_else(|| format!("--bounds: `{shown}` has no MIN:MAX"))?;
    let number = |t: &str, what: &str| -> Result<f64, String> {
        t.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| {
                format!(
                    "--bounds: the {what} of `{name}`, `{}`, is not a finite number",
                    escape_controls(t.trim())
                )
            })
    };
    let (min, max) = (number(min, "lower bound")?, number(max, "upper bound")?);
    if min > max {
        return Err(format!(
            "--bounds: `{name}` has its lower bound {min} above its upper bound {max}"
        ));
    }
    Ok(Bound {
        name: name.to_owned(),
        min,
        max,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use pkcal_core::find_kind;

    fn delta() -> &'static KindInfo {
        find_kind("linear-delta").expect("registered")
    }

    #[test]
    fn tolerances_give_priors_and_a_zero_tolerance_holds() {
        let text = "[tolerances]\nradius_a = { normal = 0.3 }\nendstop_b = { uniform = 2.0 }\nscale_c = { normal = 0.0 }\n";
        let p = tolerance_priors("t.toml", text, delta()).expect("valid");
        assert_eq!(
            p.priors,
            vec![
                Prior {
                    name: "radius_a".into(),
                    sigma: 0.3
                },
                Prior {
                    name: "endstop_b".into(),
                    sigma: 2.0 / 3f64.sqrt()
                },
            ]
        );
        assert_eq!(p.fixed, vec!["scale_c".to_owned()]);
    }

    #[test]
    fn a_bad_tolerance_file_is_refused_at_its_line() {
        let e = tolerance_priors(
            "t.toml",
            "[tolerances]\nradius_a = { normal = 0.3 }\nrod_a = { normal = 1 }\n",
            delta(),
        )
        .expect_err("unknown parameter");
        let text = e.to_string();
        assert!(text.starts_with("t.toml:3:") && text.contains("rod_a"), "{text}");
    }

    #[test]
    fn bounds_are_read_by_name_and_bad_ones_named() {
        let b = parse_bounds("arm_a=-0.5:0.5, scale_b = -5e-3:5e-3", delta()).expect("valid");
        assert_eq!(
            b[0],
            Bound {
                name: "arm_a".into(),
                min: -0.5,
                max: 0.5
            }
        );
        assert_eq!(
            b[1],
            Bound {
                name: "scale_b".into(),
                min: -5e-3,
                max: 5e-3
            }
        );
        for (bad, says) in [
            ("arm_a", "is not NAME=MIN:MAX"),
            ("rod_a=0:1", "not an error parameter of a linear-delta"),
            ("arm_a=0", "has no MIN:MAX"),
            ("arm_a=x:1", "lower bound of `arm_a`, `x`, is not a finite number"),
            (
                "arm_a=0:inf",
                "upper bound of `arm_a`, `inf`, is not a finite number",
            ),
            ("arm_a=1:0", "lower bound 1 above its upper bound 0"),
            ("arm_a=0:1,arm_a=0:2", "`arm_a` is bounded twice"),
            (" , ", "no bound given"),
        ] {
            let e = parse_bounds(bad, delta()).expect_err(bad);
            assert!(e.contains(says), "{bad}: {e}");
        }
    }
}
