//! `simulate`: the paper's simulation, printed like its Table 1.

use std::fmt::Write as _;

use anyhow::{Context, Result, ensure};
use pkcal_calib::{ComponentSummary, ErrorSummary};
use pkcal_sim::{Axis, PAPER_TABLE_1, Scenario, SimulationSummary};
use serde_json::{Value, json};

use super::read_text;
use crate::cli::{SimOverrides, SimulateArgs};
use crate::output::{finite, print_json};

/// The scenario of `path` when it names a `kind` (any kind's layout); `None` for a
/// scissor scenario (no `kind`) or no file.
pub fn kind_scenario(path: Option<&std::path::Path>) -> Result<Option<pkcal_sim::generic::KindScenario>> {
    let Some(path) = path else { return Ok(None) };
    let text = read_text(path)?;
    if pkcal_io::kind_scenario::scenario_kind(&text).is_none() {
        return Ok(None);
    }
    Ok(Some(pkcal_io::kind_scenario::parse_kind_scenario(
        &path.display().to_string(),
        &text,
    )?))
}

/// The scenario of `path` (or the built-in paper-2015) with the command line's overrides.
pub fn load_scenario(path: Option<&std::path::Path>, o: &SimOverrides) -> Result<Scenario> {
    let mut scenario = match path {
        None => Scenario::paper_2015(),
        Some(path) => pkcal_io::parse_scenario(&path.display().to_string(), &read_text(path)?)?,
    };
    if let Some(noise) = o.noise_um {
        ensure!(
            noise.is_finite() && noise >= 0.0,
            "--noise-um {noise}: the noise must be a finite number ≥ 0 (µm)"
        );
        scenario.instrument.noise_um = noise;
    }
    if let Some(r) = o.repeats {
        ensure!(r >= 1, "--repeats {r}: at least one reading is needed");
        scenario.instrument.repeats = r;
    }
    if let Some(seed) = o.seed {
        scenario.seed = seed;
    }
    Ok(scenario)
}

pub fn simulate(args: &SimulateArgs) -> Result<()> {
    if let Some(mut s) = kind_scenario(args.scenario.as_deref())? {
        super::generic::simulate::apply_overrides(&mut s, &args.sim)?;
        return super::generic::simulate::simulate(&s, args.json.json);
    }
    let scenario = load_scenario(args.scenario.as_deref(), &args.sim)?;
    let result = pkcal_sim::simulate_summary(&scenario, args.sim.iterations)
        .with_context(|| format!("scenario `{}`", scenario.name))?;
    if args.json.json {
        print_json(&to_json(&result)?);
    } else {
        out!("{}", table(&result));
    }
    Ok(())
}

fn stats_json(s: &ComponentSummary) -> Result<Value> {
    Ok(json!({
        "max": finite("max", s.max)?, "min": finite("min", s.min)?,
        "mean": finite("mean", s.mean)?, "rms": finite("rms", s.rms)?,
    }))
}

fn error_stats_json(s: &ErrorSummary) -> Result<Value> {
    Ok(json!({ "x": stats_json(&s.x)?, "y": stats_json(&s.y)?, "norm": stats_json(&s.norm)? }))
}

fn to_json(r: &SimulationSummary) -> Result<Value> {
    let paths = r
        .paths
        .iter()
        .map(|p| {
            Ok(json!({
                "name": p.name, "axis": p.axis.name(), "points": p.points,
                "before_um": error_stats_json(&p.before_um)?, "after_um": error_stats_json(&p.after_um)?,
            }))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(json!({ "scenario": r.scenario, "iterations": r.iterations, "paths": paths }))
}

/// A number of µm with 5 significant digits, in the style of the paper's table.
pub(crate) fn um(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let magnitude = v.abs().log10().floor() as i32;
    if !(-4..6).contains(&magnitude) {
        return format!("{v:.3e}");
    }
    let decimals = (4 - magnitude).max(0) as usize;
    format!("{v:.decimals$}")
}

fn row3(s: &ComponentSummary) -> [String; 3] {
    [um(s.max), um(s.min), um(s.mean)]
}

fn table(r: &SimulationSummary) -> String {
    let mut out = String::new();
    write_heading(&mut out, r);
    write_components(&mut out, r);
    write_euclidean(&mut out, r);
    if r.scenario == "paper-2015" {
        write_paper_note(&mut out);
    }
    out
}

/// The scenario, the correction steps and the instrument.
fn write_heading(out: &mut String, r: &SimulationSummary) {
    let inst = &r.instrument;
    let instrument = if inst.noise_um > 0.0 {
        format!(
            "instrument σ = {} µm per axis, {} reading(s) averaged",
            inst.noise_um, inst.repeats
        )
    } else {
        "perfect instrument".to_owned()
    };
    let steps = if r.iterations == 1 {
        "1 correction step (the paper's method)".to_owned()
    } else {
        format!("{} correction steps", r.iterations)
    };
    // Writing to a String cannot fail.
    let _ = writeln!(
        out,
        "pkcal simulate: scenario {}, {steps}, {instrument}",
        r.scenario
    );
    let _ = writeln!(out);
}

/// Each path's own component before and after calibration, with the paper's Table 1 rows.
fn write_components(out: &mut String, r: &SimulationSummary) {
    let _ = writeln!(
        out,
        "Position error of the end effector, µm: the path's own component, as in the paper's Table 1"
    );
    let _ = writeln!(
        out,
        "{:<22}{:^33}  |{:^36}",
        "", "before calibration", "after calibration"
    );
    let _ = writeln!(
        out,
        "{:<22}{:>11}{:>11}{:>11}  |{:>12}{:>12}{:>12}",
        "path (component)", "max", "min", "mean", "max", "min", "mean"
    );
    for p in &r.paths {
        let (b, a) = match p.axis {
            Axis::X => (&p.before_um.x, &p.after_um.x),
            Axis::Y => (&p.before_um.y, &p.after_um.y),
        };
        let [b0, b1, b2] = row3(b);
        let [a0, a1, a2] = row3(a);
        let label = format!("{} ({}), {} pts", p.name, p.axis.name(), p.points);
        let _ = writeln!(
            out,
            "{label:<22}{b0:>11}{b1:>11}{b2:>11}  |{a0:>12}{a1:>12}{a2:>12}"
        );
        if r.scenario == "paper-2015"
            && let Some(paper) = PAPER_TABLE_1.iter().find(|row| row.path == p.name)
        {
            let [b0, b1, b2] = paper.before.map(um);
            let [a0, a1, a2] = paper.after.map(um);
            let _ = writeln!(
                out,
                "{:<22}{b0:>11}{b1:>11}{b2:>11}  |{a0:>12}{a1:>12}{a2:>12}",
                "  paper (Li 2015)"
            );
        }
    }
}

/// The Euclidean error per path before and after calibration.
fn write_euclidean(out: &mut String, r: &SimulationSummary) {
    let _ = writeln!(out);
    let _ = writeln!(out, "Euclidean error, µm");
    let _ = writeln!(
        out,
        "{:<22}{:>11}{:>11}{:>11}  |{:>12}{:>12}{:>12}",
        "path", "max", "mean", "rms", "max", "mean", "rms"
    );
    for p in &r.paths {
        let (b, a) = (&p.before_um.norm, &p.after_um.norm);
        let _ = writeln!(
            out,
            "{:<22}{:>11}{:>11}{:>11}  |{:>12}{:>12}{:>12}",
            p.name,
            um(b.max),
            um(b.mean),
            um(b.rms),
            um(a.max),
            um(a.mean),
            um(a.rms)
        );
    }
}

/// What the paper leaves out, and how to change the run.
fn write_paper_note(out: &mut String) {
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "The paper publishes neither its link length, nor its error values, nor its paths: ours\n\
         (spec section 5) give \"before\" errors of its size; the \"after\" errors depend on them.\n\
         `pkcal scenario` prints the scenario; --iterations, --noise-um, --repeats change the run."
    );
}

#[cfg(test)]
mod tests {
    use super::um;

    #[test]
    fn micrometres_keep_five_significant_digits() {
        assert_eq!(um(472.04), "472.04");
        assert_eq!(um(3778.4), "3778.4");
        assert_eq!(um(0.36068), "0.36068");
        assert_eq!(um(11.3), "11.300");
        assert_eq!(um(0.0), "0");
        assert_eq!(um(1.23e-7), "1.230e-7");
    }
}
