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

/// Measurement poses inside the workspace, as `pkcal plan`: (n, 2) x, y in mm.
///
/// grid: (nx, ny) poses over the region, row by row (x fastest), those outside the
/// workspace left out; or random: n seeded random poses (seed) inside it. region:
/// (x0, x1, y0, y1) mm, default the workspace's bounding box; margin: keep poses at least
/// this far inside the workspace boundary, mm. Raises ValueError for a bad layout or a
/// region without poses.
#[pyfunction]
#[pyo3(signature = (machine, *, grid = None, random = None, region = None, margin = 0.0, seed = 1))]
pub fn plan<'py>(
    py: Python<'py>,
    machine: &crate::machine::PyMachine,
    grid: Option<(usize, usize)>,
    random: Option<usize>,
    region: Option<(f64, f64, f64, f64)>,
    margin: f64,
    seed: u64,
) -> PyResult<Bound<'py, PyAny>> {
    use crate::adapter::sim::{Layout, plan as run_plan};
    let layout = match (grid, random) {
        (Some((nx, ny)), None) => Layout::Grid(nx, ny),
        (None, Some(n)) => Layout::Random(n, seed),
        _ => {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "plan: give one layout, grid=(nx, ny) or random=n",
            ));
        }
    };
    let region = region.map(|(x0, x1, y0, y1)| ([x0, x1], [y0, y1]));
    let values = run_plan(&machine.inner, layout, region, margin).py_err(py)?;
    let n = values.len() / 2;
    crate::arrays::output(py, values, n, &[2], false)
}

/// The virtual instrument, as `pkcal measure`: runs commands (n, 2) mm on the real
/// machine `machine` and reads each `repeats` times with Gaussian noise of `noise_um` µm
/// per axis (seeded by `seed`). Returns the readings (n·repeats, 2) x, y in mm, the
/// readings of one command together, bit for bit those of `pkcal measure` with the same
/// seed. Raises KinematicsError naming the first inadmissible command, ValueError for a
/// bad noise or repeat count.
#[pyfunction]
#[pyo3(signature = (machine, commands, *, noise_um = 0.0, repeats = 1, seed = 1))]
pub fn measure<'py>(
    py: Python<'py>,
    machine: &crate::machine::PyMachine,
    commands: &Bound<'py, PyAny>,
    noise_um: f64,
    repeats: u32,
    seed: u64,
) -> PyResult<Bound<'py, PyAny>> {
    let rows = crate::arrays::rows(commands, "commands", &machine.inner.command_axes())?;
    let view = rows.view();
    let m = &machine.inner;
    let values = py
        .detach(|| crate::adapter::sim::measure(m, view, noise_um, repeats, seed))
        .py_err(py)?;
    let n = values.len() / 2;
    crate::arrays::output(py, values, n, &[2], false)
}
