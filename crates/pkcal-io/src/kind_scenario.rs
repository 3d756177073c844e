//! The scenario file of any registered kind (TOML): a scenario with `kind = "…"` carries
//! that kind's machine tables (`[geometry]`, `[errors]`, read by the kind's own schema
//! through [`crate::machine_file`]), then the simulation's tables. A scenario without
//! `kind` is the scissor's ([`crate::scenario`]).
//!
//! ```toml
//! name = "delta-xyz"
//! kind = "linear-delta"
//! [geometry]                     # the kind's keys (pkcal machine --kind K)
//! [errors]                       # the real machine
//! [instrument]
//! sigma = [0.01, 0.01, 0.01]     # σ per pose axis, in the axes' units (mm, deg)
//! measure = ["x", "y", "z"]      # the axes read (a bed probe: ["z"])
//! repeats = 1
//! seed = 1
//! [plan]
//! grid = [7, 7, 4]               # or random = 60 (and seed = 2)
//! region = [[-80, 80], [-80, 80], [0, 200]]   # optional
//! [calibration]
//! method = "map"                 # map | identify | hybrid
//! map = "bicubic"                # bicubic | rbf
//! [targets]
//! count = 200
//! seed = 3
//! [[path]]
//! name = "x"
//! from = [-80.0, 0.0, 50.0]
//! to = [80.0, 0.0, 50.0]
//! points = 41
//! ```

use pkcal_core::KindInfo;
use pkcal_sim::Scenario;
use pkcal_sim::generic::{
    DistancePlan, KindScenario, Layout, MapKind, Method, Plan, PosePath, default_setup,
};
use serde::Deserialize;
use toml::Spanned;

use crate::FormatError;
use crate::machine_file::{DEFAULT_KIND, parse_any_machine};
use crate::spans::{toml_error, value_error};
mod bed;
mod tables;
mod text;

pub(crate) use tables::machine_lines;
pub use text::kind_scenario_to_toml;

/// A scenario of any kind.
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum AnyScenario {
    /// The scissor's (a file without `kind`).
    Scissor(Scenario),
    /// Another kind's (a file with `kind`).
    Kind(KindScenario),
}

/// The value of a scenario's top-level `kind` key, if the text is TOML and has one.
#[must_use]
pub fn scenario_kind(text: &str) -> Option<String> {
    let table: toml::Table = toml::from_str(text).ok()?;
    table.get("kind")?.as_str().map(str::to_owned)
}

/// Reads a scenario of any kind: with a `kind` key, [`parse_kind_scenario`]; without,
/// the scissor's [`crate::parse_scenario`].
///
/// # Errors
/// [`FormatError`] naming the line, column, key and value of the first problem.
pub fn parse_any_scenario(file: &str, text: &str) -> Result<AnyScenario, FormatError> {
    match scenario_kind(text) {
        None => crate::parse_scenario(file, text).map(AnyScenario::Scissor),
        Some(_) => parse_kind_scenario(file, text).map(AnyScenario::Kind),
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    name: Option<String>,
    #[allow(dead_code)]
    kind: String,
    #[allow(dead_code)]
    geometry: toml::Value,
    #[allow(dead_code)]
    errors: Option<toml::Value>,
    instrument: Option<InstrumentToml>,
    plan: Option<PlanToml>,
    calibration: Option<CalibrationToml>,
    targets: Option<TargetsToml>,
    distances: Option<DistancesToml>,
    bed: Option<Spanned<bed::BedToml>>,
    #[serde(default)]
    path: Vec<PathToml>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DistancesToml {
    count: Spanned<i64>,
    sigma: Spanned<f64>,
    seed: Option<Spanned<i64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct InstrumentToml {
    sigma: Option<Spanned<Vec<f64>>>,
    measure: Option<Spanned<Vec<String>>>,
    repeats: Option<Spanned<i64>>,
    seed: Option<Spanned<i64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanToml {
    grid: Option<Spanned<Vec<i64>>>,
    random: Option<Spanned<i64>>,
    seed: Option<Spanned<i64>>,
    region: Option<Spanned<Vec<[f64; 2]>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CalibrationToml {
    method: Option<Spanned<String>>,
    map: Option<Spanned<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetsToml {
    count: Option<Spanned<i64>>,
    seed: Option<Spanned<i64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PathToml {
    name: Spanned<String>,
    from: Spanned<Vec<f64>>,
    to: Spanned<Vec<f64>>,
    points: Spanned<i64>,
}

/// The most poses of a plan, held-out set or path.
pub const MAX_POINTS: i64 = 10_000_000;

/// Where a value is refused: the file, its text and the error's constructor.
struct Src<'a> {
    file: &'a str,
    text: &'a str,
}

impl Src<'_> {
    fn bad<T>(
        &self,
        span: core::ops::Range<usize>,
        key: &str,
        value: impl ToString,
        reason: impl Into<String>,
    ) -> Result<T, FormatError> {
        Err(value_error(self.file, self.text, span, key, value, reason))
    }

    fn count(&self, v: &Spanned<i64>, key: &str, min: i64, max: i64) -> Result<usize, FormatError> {
        let n = *v.get_ref();
        if (min..=max).contains(&n) {
            // In range, so it fits a usize.
            Ok(usize::try_from(n).unwrap_or(0))
        } else {
            self.bad(
                v.span(),
                key,
                n,
                format!("must be a whole number from {min} to {max}"),
            )
        }
    }

    fn seed(&self, v: &Option<Spanned<i64>>, key: &str, default: u64) -> Result<u64, FormatError> {
        match v {
            None => Ok(default),
            Some(s) => u64::try_from(*s.get_ref())
                .or_else(|_| self.bad(s.span(), key, s.get_ref(), "must be a whole number ≥ 0")),
        }
    }

    fn pose(&self, v: &Spanned<Vec<f64>>, key: &str, info: &KindInfo) -> Result<Vec<f64>, FormatError> {
        let m = info.pose_axes.len();
        let p = v.get_ref();
        if p.len() != m || p.iter().any(|x| !x.is_finite()) {
            let axes: Vec<&str> = info.pose_names().collect();
            return self.bad(
                v.span(),
                key,
                format!("{p:?}"),
                format!("must be {m} finite numbers ({})", axes.join(", ")),
            );
        }
        Ok(p.clone())
    }
}

/// Reads a scenario with a `kind` key. `file` names it in messages.
///
/// # Errors
/// [`FormatError`] naming the line, column, key and value of the first problem: the
/// machine tables as a machine file of the kind reports them, then the simulation's.
pub fn parse_kind_scenario(file: &str, text: &str) -> Result<KindScenario, FormatError> {
    let machine = parse_any_machine(file, &machine_lines(text, &["geometry", "errors"]))?;
    let raw: Raw = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
    let info = machine.info();
    let src = Src { file, text };
    let (mut sensor, mut plan, mut method) = default_setup(info);
    if let Some(i) = &raw.instrument {
        instrument(&src, i, info, &mut sensor)?;
    }
    if let Some(p) = &raw.plan {
        plan = plan_of(&src, p, info, plan)?;
    }
    if let Some(c) = &raw.calibration {
        method = method_of(&src, c, method)?;
    }
    let (mut targets, mut target_seed) = (200, 3);
    if let Some(t) = &raw.targets {
        if let Some(c) = &t.count {
            targets = src.count(c, "targets.count", 1, MAX_POINTS)?;
        }
        target_seed = src.seed(&t.seed, "targets.seed", 3)?;
    }
    let paths = raw
        .path
        .iter()
        .map(|p| path_of(&src, p, info))
        .collect::<Result<Vec<_>, _>>()?;
    let distances = raw
        .distances
        .as_ref()
        .map(|d| distances_of(&src, d))
        .transpose()?;
    let bed = raw
        .bed
        .as_ref()
        .map(|b| bed::bed_of(&src, b.span(), b.get_ref(), info))
        .transpose()?;
    Ok(KindScenario {
        name: raw.name.unwrap_or_else(|| format!("{}-scenario", info.name)),
        machine,
        sensor,
        plan,
        method,
        targets,
        target_seed,
        paths,
        distances,
        bed,
    })
}

/// Most distances a scenario measures.
const MAX_DISTANCES: i64 = 10_000;

fn distances_of(src: &Src<'_>, d: &DistancesToml) -> Result<DistancePlan, FormatError> {
    let count = src.count(&d.count, "distances.count", 1, MAX_DISTANCES)?;
    let sigma_mm = *d.sigma.get_ref();
    let most = crate::limits::MAX_SIGMA_MM;
    if !(sigma_mm > 0.0 && sigma_mm <= most) {
        return src.bad(
            d.sigma.span(),
            "distances.sigma",
            sigma_mm,
            format!("must be a finite σ > 0 and ≤ {most} mm"),
        );
    }
    let seed = src.seed(&d.seed, "distances.seed", 5)?;
    Ok(DistancePlan {
        count,
        sigma_mm,
        seed,
    })
}

fn instrument(
    src: &Src<'_>,
    i: &InstrumentToml,
    info: &KindInfo,
    sensor: &mut pkcal_sim::generic::PoseSensor,
) -> Result<(), FormatError> {
    if let Some(s) = &i.sigma {
        let v = s.get_ref();
        if let Some(problem) = crate::limits::sigma_problem(info.pose_axes, v) {
            return src.bad(s.span(), "instrument.sigma", format!("{v:?}"), problem);
        }
        sensor.sigma.clone_from(v);
    }
    if let Some(names) = &i.measure {
        let mut measured = vec![false; info.pose_axes.len()];
        for n in names.get_ref() {
            let Some(k) = info.pose_names().position(|a| a == n) else {
                let axes: Vec<&str> = info.pose_names().collect();
                return src.bad(
                    names.span(),
                    "instrument.measure",
                    format!("\"{n}\""),
                    format!(
                        "not a pose axis of a {}; the axes are {}",
                        info.name,
                        axes.join(", ")
                    ),
                );
            };
            measured[k] = true;
        }
        if !measured.contains(&true) {
            return src.bad(
                names.span(),
                "instrument.measure",
                "[]",
                "at least one pose axis must be measured",
            );
        }
        sensor.measured = measured;
    }
    if let Some(r) = &i.repeats {
        sensor.repeats = u32::try_from(src.count(r, "instrument.repeats", 1, 1000)?).unwrap_or(1);
    }
    sensor.seed = src.seed(&i.seed, "instrument.seed", sensor.seed)?;
    Ok(())
}

fn plan_of(src: &Src<'_>, p: &PlanToml, info: &KindInfo, default: Plan) -> Result<Plan, FormatError> {
    let m = info.pose_axes.len();
    let layout = match (&p.grid, &p.random) {
        (Some(g), None) => {
            let counts = g.get_ref();
            let ok = !counts.is_empty()
                && counts.len() <= m.min(3)
                && counts.iter().all(|c| (2..=1000).contains(c));
            let total: i64 = counts.iter().product();
            if !ok || total > MAX_POINTS {
                return src.bad(g.span(), "plan.grid", format!("{counts:?}"), format!("must be 1 to {} counts from 2 to 1000 (the first pose axes; at most {MAX_POINTS} poses)", m.min(3)));
            }
            Layout::Grid(counts.iter().map(|c| usize::try_from(*c).unwrap_or(2)).collect())
        }
        (None, Some(n)) => Layout::Random {
            count: src.count(n, "plan.random", 1, MAX_POINTS)?,
            seed: src.seed(&p.seed, "plan.seed", 2)?,
        },
        (Some(g), Some(_)) => {
            return src.bad(g.span(), "plan.grid", "…", "give `grid` or `random`, not both");
        }
        (None, None) => default.layout,
    };
    let region = match &p.region {
        None => None,
        Some(r) => {
            let v = r.get_ref();
            if v.len() != m
                || v.iter()
                    .any(|[lo, hi]| !(lo.is_finite() && hi.is_finite() && lo < hi))
            {
                return src.bad(
                    r.span(),
                    "plan.region",
                    format!("{v:?}"),
                    format!("must be {m} pairs [min, max] with min < max, one per pose axis"),
                );
            }
            Some(v.clone())
        }
    };
    Ok(Plan { layout, region })
}

fn method_of(src: &Src<'_>, c: &CalibrationToml, default: Method) -> Result<Method, FormatError> {
    let map = match &c.map {
        None => MapKind::Bicubic,
        Some(k) => match k.get_ref().as_str() {
            "bicubic" => MapKind::Bicubic,
            "rbf" => MapKind::Rbf,
            other => {
                return src.bad(
                    k.span(),
                    "calibration.map",
                    format!("\"{other}\""),
                    "must be \"bicubic\" or \"rbf\"",
                );
            }
        },
    };
    let Some(m) = &c.method else {
        return Ok(match default {
            Method::Map(_) => Method::Map(map),
            Method::Hybrid(_) => Method::Hybrid(map),
            Method::Identify => Method::Identify,
        });
    };
    Ok(match m.get_ref().as_str() {
        "map" => Method::Map(map),
        "identify" => Method::Identify,
        "hybrid" => Method::Hybrid(map),
        other => {
            return src.bad(
                m.span(),
                "calibration.method",
                format!("\"{other}\""),
                "must be \"map\", \"identify\" or \"hybrid\"",
            );
        }
    })
}

fn path_of(src: &Src<'_>, p: &PathToml, info: &KindInfo) -> Result<PosePath, FormatError> {
    Ok(PosePath {
        name: p.name.get_ref().clone(),
        from: src.pose(&p.from, "path.from", info)?,
        to: src.pose(&p.to, "path.to", info)?,
        points: src.count(&p.points, "path.points", 2, MAX_POINTS)?,
    })
}

/// Whether `kind` names the kind a scenario without `kind` has.
#[must_use]
pub fn is_default_kind(kind: &str) -> bool {
    pkcal_core::find_kind(kind).is_ok_and(|k| k.name == DEFAULT_KIND)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_of(kind: &str) -> KindScenario {
        KindScenario::default_of(pkcal_core::find_kind(kind).expect("kind")).expect("default")
    }

    #[test]
    fn every_default_scenario_round_trips_through_its_file() {
        for kind in ["linear-delta", "stewart", "scissor-2015"] {
            let s = default_of(kind);
            let text = kind_scenario_to_toml(&s);
            assert_eq!(scenario_kind(&text).as_deref(), Some(s.machine.info().name));
            match parse_any_scenario("s.toml", &text) {
                Ok(AnyScenario::Kind(back)) => assert_eq!(back, s, "{kind}:\n{text}"),
                other => panic!("{kind}: {other:?}\n{text}"),
            }
        }
    }

    #[test]
    fn a_bad_value_is_refused_with_its_line_and_key() {
        let text = kind_scenario_to_toml(&default_of("linear-delta"));
        let line = |t: &str, needle: &str| t.lines().position(|l| l.starts_with(needle)).expect("line") + 1;
        for (from, to, key) in [
            ("sigma = [", "sigma = [0.01, -1.0, 0.01] #", "instrument.sigma"),
            // σ = 1e308 mm made every reading infinite and the map fail.
            ("sigma = [", "sigma = [1e308, 0.01, 0.01] #", "instrument.sigma"),
            ("sigma = [", "sigma = [10.5, 0.01, 0.01] #", "instrument.sigma"),
            ("measure = [", "measure = [\"q\"] #", "instrument.measure"),
            ("grid = [", "grid = [7, 1, 4] #", "plan.grid"),
            ("method = ", "method = \"magic\" #", "calibration.method"),
            (
                "delta_radius = ",
                "delta_radius = -5.0 #",
                "geometry.delta_radius",
            ),
        ] {
            let n = line(&text, from);
            let bad: String = text
                .lines()
                .enumerate()
                .map(|(i, l)| {
                    if i + 1 == n {
                        format!("{to}{l}\n")
                    } else {
                        format!("{l}\n")
                    }
                })
                .collect();
            let e = parse_kind_scenario("bad.toml", &bad).expect_err(key);
            assert_eq!(e.line(), n, "{key}: {e}");
            let shown = e.to_string();
            assert!(
                shown.starts_with(&format!("bad.toml:{n}:")) && shown.contains(key),
                "{shown}"
            );
        }
    }
}
