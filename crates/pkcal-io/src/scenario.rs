//! The scenario file (TOML): a real machine, an instrument and target paths.
//!
//! ```toml
//! name = "paper-2015"
//! [machine.geometry]     # as in a machine file
//! [machine.errors]       # the real machine
//! [instrument]
//! noise_um = 0.0
//! repeats = 1
//! seed = 1
//! [[path]]
//! name = "x"
//! from = [150.0, 300.0]
//! to = [550.0, 300.0]
//! points = 41
//! axis = "x"
//! ```

use std::fmt::Write as _;

use pkcal_core::Pose;
use pkcal_sim::{Axis, Instrument, PathSpec, Scenario, Unmodelled};
use serde::Deserialize;
use toml::Spanned;

use crate::limits::Pair;

use crate::FormatError;
use crate::machine::{MachineToml, write_machine_tables};
use crate::spans::{toml_error, value_error};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct InstrumentToml {
    #[serde(default)]
    noise_um: Option<Spanned<f64>>,
    #[serde(default)]
    repeats: Option<Spanned<i64>>,
    #[serde(default)]
    seed: Option<Spanned<i64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PathToml {
    name: Spanned<String>,
    from: Spanned<Pair>,
    to: Spanned<Pair>,
    points: Spanned<i64>,
    axis: Spanned<String>,
}

/// `[unmodelled]`: errors that no parameter describes (see `pkcal_sim::physical`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct UnmodelledToml {
    backlash_mm: Option<Spanned<Pair>>,
    sag_mm: Option<Spanned<f64>>,
    thermal_delta_t: Option<Spanned<f64>>,
    thermal_alpha: Option<Spanned<f64>>,
    straightness_amplitude_mm: Option<Spanned<f64>>,
    straightness_wavelength_mm: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioToml {
    name: String,
    machine: MachineToml,
    instrument: Option<InstrumentToml>,
    unmodelled: Option<UnmodelledToml>,
    #[serde(default)]
    path: Vec<PathToml>,
}

/// Reads a scenario file. `file` names it in messages.
///
/// # Errors
/// [`FormatError`] naming the line, column, key and value of the first problem.
pub fn parse_scenario(file: &str, text: &str) -> Result<Scenario, FormatError> {
    let raw: ScenarioToml = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
    let machine = raw.machine.build(file, text, "machine.")?;
    let src = Source { file, text };
    let (instrument, seed) = match &raw.instrument {
        Some(i) => src.instrument(i)?,
        None => (Instrument::default(), 1),
    };
    let unmodelled = match &raw.unmodelled {
        Some(u) => src.unmodelled(u)?,
        None => Unmodelled::default(),
    };
    let paths = src.paths(&raw.path)?;
    Ok(Scenario {
        name: raw.name,
        machine,
        unmodelled,
        instrument,
        seed,
        paths,
    })
}

/// The scenario file being read, for errors that name the file, line, column and key.
#[derive(Clone, Copy)]
struct Source<'a> {
    file: &'a str,
    text: &'a str,
}

impl Source<'_> {
    /// The error for `value` of `key` at `span`.
    fn bad<T>(
        self,
        span: core::ops::Range<usize>,
        key: &str,
        value: &dyn ToString,
        reason: &str,
    ) -> Result<T, FormatError> {
        Err(value_error(
            self.file,
            self.text,
            span,
            key,
            value.to_string(),
            reason,
        ))
    }

    /// `[instrument]`: the instrument and the seed of its noise.
    fn instrument(self, i: &InstrumentToml) -> Result<(Instrument, u64), FormatError> {
        let mut instrument = Instrument::default();
        let mut seed = 1u64;
        if let Some(n) = &i.noise_um {
            let v = *n.get_ref();
            let most = crate::limits::MAX_SIGMA_MM * 1e3;
            if !(0.0..=most).contains(&v) {
                return self.bad(
                    n.span(),
                    "instrument.noise_um",
                    &v,
                    &format!("must be a finite number from 0 to {most} µm"),
                );
            }
            instrument.noise_um = v;
        }
        if let Some(r) = &i.repeats {
            let v = *r.get_ref();
            instrument.repeats = match u32::try_from(v) {
                Ok(n) if n >= 1 => n,
                _ => return self.bad(r.span(), "instrument.repeats", &v, "must be a whole number ≥ 1"),
            };
        }
        if let Some(s) = &i.seed {
            let v = *s.get_ref();
            seed = match u64::try_from(v) {
                Ok(n) => n,
                Err(_) => return self.bad(s.span(), "instrument.seed", &v, "must be a whole number ≥ 0"),
            };
        }
        Ok((instrument, seed))
    }

    /// `unmodelled.KEY`, 0 when absent; finite, and ≥ 0 where `non_negative`.
    fn unmodelled_scalar(
        self,
        v: &Option<Spanned<f64>>,
        key: &str,
        non_negative: bool,
    ) -> Result<f64, FormatError> {
        let Some(v) = v else { return Ok(0.0) };
        let x = *v.get_ref();
        if !x.is_finite() || (non_negative && x < 0.0) {
            let what = if non_negative {
                "must be a finite number ≥ 0"
            } else {
                "must be a finite number"
            };
            return self.bad(v.span(), &format!("unmodelled.{key}"), &x, what);
        }
        Ok(x)
    }

    /// `[unmodelled]`: the errors no parameter describes.
    fn unmodelled(self, u: &UnmodelledToml) -> Result<Unmodelled, FormatError> {
        let mut unmodelled = Unmodelled::default();
        if let Some(b) = &u.backlash_mm {
            let v = b.get_ref().0;
            if v.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                return self.bad(
                    b.span(),
                    "unmodelled.backlash_mm",
                    &format!("{v:?}"),
                    "both values must be finite numbers ≥ 0 (mm)",
                );
            }
            unmodelled.backlash_mm = v;
        }
        unmodelled.sag_mm = self.unmodelled_scalar(&u.sag_mm, "sag_mm", true)?;
        unmodelled.thermal_delta_t = self.unmodelled_scalar(&u.thermal_delta_t, "thermal_delta_t", false)?;
        unmodelled.thermal_alpha = self.unmodelled_scalar(&u.thermal_alpha, "thermal_alpha", false)?;
        unmodelled.straightness_amplitude_mm =
            self.unmodelled_scalar(&u.straightness_amplitude_mm, "straightness_amplitude_mm", true)?;
        unmodelled.straightness_wavelength_mm =
            self.unmodelled_scalar(&u.straightness_wavelength_mm, "straightness_wavelength_mm", true)?;
        if unmodelled.straightness_amplitude_mm > 0.0 && unmodelled.straightness_wavelength_mm <= 0.0 {
            let span = u.straightness_wavelength_mm.as_ref().map_or(0..0, Spanned::span);
            return self.bad(
                span,
                "unmodelled.straightness_wavelength_mm",
                &unmodelled.straightness_wavelength_mm,
                "must be > 0 when the amplitude is not zero (mm)",
            );
        }
        Ok(unmodelled)
    }

    /// The `[[path]]`s: at least one, names unique.
    fn paths(self, raw: &[PathToml]) -> Result<Vec<PathSpec>, FormatError> {
        if raw.is_empty() {
            return Err(FormatError::Syntax {
                file: self.file.to_owned(),
                line: 1,
                column: 1,
                message: "the scenario has no [[path]]: at least one is needed".into(),
            });
        }
        let mut paths: Vec<PathSpec> = Vec::with_capacity(raw.len());
        for (k, p) in raw.iter().enumerate() {
            let name = p.name.get_ref();
            if paths.iter().any(|q| &q.name == name) {
                return self.bad(
                    p.name.span(),
                    &format!("path[{k}].name"),
                    &format!("{name:?}"),
                    "names another path already: names must be unique",
                );
            }
            paths.push(self.path(k, p)?);
        }
        Ok(paths)
    }

    /// `[[path]]` number `k` (from 0).
    fn path(self, k: usize, p: &PathToml) -> Result<PathSpec, FormatError> {
        let key = |field: &str| format!("path[{k}].{field}");
        for (field, point) in [("from", &p.from), ("to", &p.to)] {
            if point.get_ref().0.iter().any(|v| !v.is_finite()) {
                return self.bad(
                    point.span(),
                    &key(field),
                    &format!("{:?}", point.get_ref().0),
                    "coordinates must be finite (mm)",
                );
            }
        }
        let most = crate::kind_scenario::MAX_POINTS;
        let points = match usize::try_from(*p.points.get_ref()) {
            Ok(n) if n >= 1 && *p.points.get_ref() <= most => n,
            _ => {
                let reason = format!("must be a whole number from 1 to {most}");
                return self.bad(p.points.span(), &key("points"), p.points.get_ref(), &reason);
            }
        };
        let axis = match p.axis.get_ref().as_str() {
            "x" => Axis::X,
            "y" => Axis::Y,
            other => {
                return self.bad(
                    p.axis.span(),
                    &key("axis"),
                    &format!("{other:?}"),
                    "must be \"x\" or \"y\"",
                );
            }
        };
        let [fx, fy] = p.from.get_ref().0;
        let [tx, ty] = p.to.get_ref().0;
        Ok(PathSpec {
            name: p.name.get_ref().clone(),
            from: Pose::<2>::new(fx, fy),
            to: Pose::<2>::new(tx, ty),
            points,
            axis,
        })
    }
}

/// Writes a scenario as a scenario file that [`parse_scenario`] reads back exactly.
#[must_use]
pub fn scenario_to_toml(scenario: &Scenario) -> String {
    let mut out = String::new();
    // Writing to a String cannot fail.
    let _ = writeln!(out, "name = {:?}", scenario.name);
    let _ = writeln!(out);
    write_machine_tables(&mut out, &scenario.machine, "machine.");
    let _ = writeln!(out);
    let _ = writeln!(out, "[instrument]");
    let _ = writeln!(
        out,
        "noise_um = {:?}         # standard deviation of one reading per axis, µm",
        scenario.instrument.noise_um
    );
    let _ = writeln!(
        out,
        "repeats = {}              # readings averaged per measured pose",
        scenario.instrument.repeats
    );
    let _ = writeln!(
        out,
        "seed = {}                 # of the instrument's noise",
        scenario.seed
    );
    let u = &scenario.unmodelled;
    if !u.is_none() {
        let _ = writeln!(out);
        let _ = writeln!(
            out,
            "[unmodelled]            # errors no parameter describes (simulated)"
        );
        let _ = writeln!(
            out,
            "backlash_mm = [{:?}, {:?}]",
            u.backlash_mm[0], u.backlash_mm[1]
        );
        let _ = writeln!(out, "sag_mm = {:?}", u.sag_mm);
        let _ = writeln!(out, "thermal_delta_t = {:?}", u.thermal_delta_t);
        let _ = writeln!(out, "thermal_alpha = {:?}", u.thermal_alpha);
        let _ = writeln!(
            out,
            "straightness_amplitude_mm = {:?}",
            u.straightness_amplitude_mm
        );
        let _ = writeln!(
            out,
            "straightness_wavelength_mm = {:?}",
            u.straightness_wavelength_mm
        );
    }
    for p in &scenario.paths {
        let _ = writeln!(out);
        let _ = writeln!(out, "[[path]]");
        let _ = writeln!(out, "name = {:?}", p.name);
        let _ = writeln!(out, "from = [{:?}, {:?}]", p.from.x, p.from.y);
        let _ = writeln!(out, "to = [{:?}, {:?}]", p.to.x, p.to.y);
        let _ = writeln!(out, "points = {}", p.points);
        let _ = writeln!(
            out,
            "axis = {:?}             # the component reported for this path",
            p.axis.name()
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unmodelled_errors_round_trip_and_are_checked() {
        let mut s = Scenario::paper_2015();
        s.unmodelled = Unmodelled {
            backlash_mm: [0.01, 0.02],
            sag_mm: 0.03,
            thermal_delta_t: 5.0,
            thermal_alpha: 1.2e-5,
            straightness_amplitude_mm: 0.01,
            straightness_wavelength_mm: 150.0,
        };
        let text = scenario_to_toml(&s);
        assert_eq!(parse_scenario("s.toml", &text).expect("reads back"), s);
        let bad =
            parse_scenario("s.toml", &text.replace("sag_mm = 0.03", "sag_mm = -1.0")).expect_err("refused");
        assert!(
            matches!(&bad, FormatError::Value { key, .. } if key == "unmodelled.sag_mm"),
            "{bad}"
        );
        let bad = parse_scenario(
            "s.toml",
            &text.replace(
                "straightness_wavelength_mm = 150.0",
                "straightness_wavelength_mm = 0.0",
            ),
        )
        .expect_err("refused");
        assert!(bad.to_string().contains("straightness_wavelength_mm"), "{bad}");
    }

    #[test]
    fn the_built_in_scenario_round_trips() {
        let s = Scenario::paper_2015();
        let text = scenario_to_toml(&s);
        assert_eq!(parse_scenario("s.toml", &text).expect("reads back"), s);
    }

    fn refusal(from: &str, to: &str) -> FormatError {
        let text = scenario_to_toml(&Scenario::paper_2015()).replacen(from, to, 1);
        assert_ne!(
            text,
            scenario_to_toml(&Scenario::paper_2015()),
            "pattern {from:?} not found"
        );
        parse_scenario("s.toml", &text).expect_err("must be refused")
    }

    #[test]
    fn refusals_name_the_key() {
        let key_of = |e: FormatError| match e {
            FormatError::Value { key, .. } => key,
            other => panic!("{other}"),
        };
        assert_eq!(
            key_of(refusal("noise_um = 0.0", "noise_um = -1.0")),
            "instrument.noise_um"
        );
        // 1e308 µm made every simulated reading infinite.
        let loud = refusal("noise_um = 0.0", "noise_um = 1e308");
        assert!(loud.to_string().contains("from 0 to 10000 µm"), "{loud}");
        assert_eq!(key_of(loud), "instrument.noise_um");
        assert_eq!(
            key_of(refusal("repeats = 1", "repeats = 0")),
            "instrument.repeats"
        );
        assert_eq!(key_of(refusal("seed = 1", "seed = -4")), "instrument.seed");
        assert_eq!(key_of(refusal("points = 41", "points = 0")), "path[0].points");
        // Beyond the most a path may hold (its series alone would take 160 TB).
        let huge = refusal("points = 41", "points = 10000000000000");
        assert!(huge.to_string().contains("from 1 to 10000000"), "{huge}");
        assert_eq!(key_of(huge), "path[0].points");
        assert_eq!(key_of(refusal("axis = \"y\"", "axis = \"z\"")), "path[1].axis");
        assert_eq!(key_of(refusal("name = \"y\"", "name = \"x\"")), "path[1].name");
        // The duplicate name is named before the path's other faults.
        let both = refusal("name = \"y\"\nfrom = [350.0", "name = \"x\"\nfrom = [nan");
        assert_eq!(key_of(both), "path[1].name");
        assert_eq!(key_of(refusal("from = [350.0", "from = [nan")), "path[1].from");
        assert_eq!(
            key_of(refusal("link_length = 200.0", "link_length = 0.0")),
            "machine.geometry.link_length"
        );
        assert_eq!(key_of(refusal("h1 = -0.05", "h1 = inf")), "machine.errors.h1");
        assert!(matches!(
            refusal("[instrument]", "[instrument]\ncolour = 2"),
            FormatError::Syntax { .. }
        ));
    }
}
