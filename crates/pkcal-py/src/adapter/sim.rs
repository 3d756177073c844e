//! Simulation: `pkcal simulate`, its scenario and overrides, and its `--json` object.

use pkcal_calib::{ComponentStats, ErrorStats};
use pkcal_sim::{Scenario, SimulationResult};
use serde_json::{Value, json};

use super::{Failure, chain, finite};

/// What a simulation overrides in its scenario (the CLI's `--noise-um`, `--repeats`,
/// `--seed`); `None` keeps the scenario's value.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Overrides {
    /// Instrument noise per axis, µm.
    pub noise_um: Option<f64>,
    /// Readings averaged per measurement.
    pub repeats: Option<u32>,
    /// Seed of the instrument's noise.
    pub seed: Option<u64>,
}

/// The scenario of a file's text (or the built-in paper-2015) with the overrides.
///
/// # Errors
/// [`Failure::Format`] for a bad file, [`Failure::Argument`] for a bad override.
pub fn load_scenario(source: Option<(&str, &str)>, o: &Overrides) -> Result<Scenario, Failure> {
    let mut scenario = match source {
        None => Scenario::paper_2015(),
        Some((file, text)) => pkcal_io::parse_scenario(file, text).map_err(|e| Failure::Format(chain(&e)))?,
    };
    if let Some(noise) = o.noise_um {
        if !(noise.is_finite() && noise >= 0.0) {
            return Err(Failure::Argument(format!(
                "noise_um={noise}: the noise must be a finite number ≥ 0 (µm)"
            )));
        }
        scenario.instrument.noise_um = noise;
    }
    if let Some(r) = o.repeats {
        if r < 1 {
            return Err(Failure::Argument(format!(
                "repeats={r}: at least one reading is needed"
            )));
        }
        scenario.instrument.repeats = r;
    }
    if let Some(seed) = o.seed {
        scenario.seed = seed;
    }
    Ok(scenario)
}

/// Runs the simulation and returns `pkcal simulate --json`'s object.
///
/// # Errors
/// [`Failure::Simulation`] naming the scenario and the failing point.
pub fn simulate(scenario: &Scenario, iterations: usize) -> Result<Value, Failure> {
    let result = pkcal_sim::simulate(scenario, iterations)
        .map_err(|e| Failure::Simulation(format!("scenario `{}`: {}", scenario.name, chain(&e))))?;
    to_json(&result)
}

/// The built-in scenario as a scenario file.
#[must_use]
pub fn builtin_scenario_toml() -> String {
    pkcal_io::scenario_to_toml(&Scenario::paper_2015())
}

fn stats_json(s: &ComponentStats) -> Result<Value, Failure> {
    Ok(json!({
        "max": finite("max", s.max)?, "min": finite("min", s.min)?,
        "mean": finite("mean", s.mean)?, "rms": finite("rms", s.rms)?,
    }))
}

fn error_stats_json(s: &ErrorStats) -> Result<Value, Failure> {
    Ok(json!({ "x": stats_json(&s.x)?, "y": stats_json(&s.y)?, "norm": stats_json(&s.norm)? }))
}

fn to_json(r: &SimulationResult) -> Result<Value, Failure> {
    let paths = r
        .paths
        .iter()
        .map(|p| {
            Ok(json!({
                "name": p.name, "axis": p.axis.name(), "points": p.targets.len(),
                "before_um": error_stats_json(&p.before_um)?, "after_um": error_stats_json(&p.after_um)?,
            }))
        })
        .collect::<Result<Vec<_>, Failure>>()?;
    Ok(json!({ "scenario": r.scenario, "iterations": r.iterations, "paths": paths }))
}
