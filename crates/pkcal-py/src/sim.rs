//! `pkcal.simulate`: the paper's simulation, as `pkcal simulate --json`.

use pyo3::prelude::*;

use crate::adapter::sim::{Overrides, builtin_scenario_toml, load_scenario, simulate as run};
use crate::errors::IntoPyResult;
use crate::machine::source_text;

/// Runs the paper's simulation (the built-in paper-2015 scenario by default) and returns
/// the dict `pkcal simulate --json` prints: {"scenario", "iterations", "paths": [{"name",
/// "axis", "points", "before_um", "after_um"}]}, the error statistics (max, min, mean, rms
/// of x, y and the Euclidean norm) in µm.
///
/// scenario: a scenario file's path or TOML text (None: built-in). iterations: correction
/// steps per target (1: the paper's method). noise_um: instrument noise per axis, µm;
/// repeats: readings averaged; seed: the noise's seed (None keeps the scenario's value).
///
/// Raises FormatError for a bad scenario, ValueError for a bad override, SimulationError
/// naming the path and the point that fails.
#[pyfunction]
#[pyo3(signature = (scenario = None, iterations = 1, noise_um = None, repeats = None, seed = None))]
pub fn simulate<'py>(
    py: Python<'py>,
    scenario: Option<&Bound<'py, PyAny>>,
    iterations: usize,
    noise_um: Option<f64>,
    repeats: Option<u32>,
    seed: Option<u64>,
) -> PyResult<Bound<'py, PyAny>> {
    let source = scenario.map(source_text).transpose()?;
    let overrides = Overrides {
        noise_um,
        repeats,
        seed,
    };
    let scenario =
        load_scenario(source.as_ref().map(|(f, t)| (f.as_str(), t.as_str())), &overrides).py_err(py)?;
    let value = py.detach(|| run(&scenario, iterations)).py_err(py)?;
    py.import("json")?.call_method1("loads", (value.to_string(),))
}

/// The built-in paper-2015 scenario as a scenario file (TOML), as `pkcal scenario`.
#[pyfunction]
pub fn builtin_scenario() -> String {
    builtin_scenario_toml()
}
