//! `pkcal.simulate`, `pkcal.builtin_scenario`, `pkcal.plan` and `pkcal.measure`: the
//! simulation, the default scenarios, the measurement plans and the virtual instrument of
//! every kind, as the CLI's `simulate --json`, `scenario`, `plan` and `measure`.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::adapter::Machine;
use crate::adapter::kind_sim::{self, KindLayout};
use crate::adapter::sim::{Layout, Overrides, builtin_scenario_toml, load_scenario, simulate as run};
use crate::errors::IntoPyResult;
use crate::machine::{PyMachine, source_text};

/// Runs a simulation and returns the dict `pkcal simulate --json` prints for it.
///
/// scenario: a scenario file's path or TOML text (None: the built-in paper-2015 scenario of
/// the scissor). A scissor scenario (no `kind` key) gives {"scenario", "iterations",
/// "paths": [{"name", "axis", "points", "before_um", "after_um"}]}, the error statistics
/// (max, min, mean, rms of x, y and the Euclidean norm) in µm. A scenario with a `kind`
/// (`builtin_scenario(kind="linear-delta")`, "stewart", ...) gives {"scenario", "kind",
/// "method", "measured_poses", "readings", "calibration_failure", "sets": [{"name",
/// "points", "before", "after"}]}, the error per pose axis in µm (degrees for angles) and
/// of the position (µm), with the failures counted by cause.
///
/// iterations: correction steps per target (1: the paper's method; a kind scenario takes
/// 1 only). noise_um: instrument noise per axis, µm (on angles 1 µm counts as 0.001°);
/// repeats: readings averaged; seed: the noise's seed (None keeps the scenario's value).
///
/// Raises FormatError for a bad scenario, ValueError for a bad override, SimulationError
/// naming the scenario and what fails.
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
    let kind_scenario = match &source {
        Some((file, text)) => kind_sim::load(file, text, &overrides, iterations).py_err(py)?,
        None => None,
    };
    let value = match kind_scenario {
        Some(s) => py.detach(|| kind_sim::simulate(&s)).py_err(py)?,
        None => {
            let source = source.as_ref().map(|(f, t)| (f.as_str(), t.as_str()));
            let scenario = load_scenario(source, &overrides).py_err(py)?;
            py.detach(|| run(&scenario, iterations)).py_err(py)?
        }
    };
    py.import("json")?.call_method1("loads", (value.to_string(),))
}

/// A default scenario as a scenario file (TOML text), as `pkcal scenario [--kind KIND]`.
///
/// kind: None gives the built-in paper-2015 scenario of the scissor; a kind name
/// ("linear-delta", "stewart", "scissor-2015" or an alias) gives that kind's default
/// scenario (its default machine with deterministic errors, σ 10 µm, its default plan and
/// method). Raises ValueError for an unknown kind.
#[pyfunction]
#[pyo3(signature = (kind = None))]
pub fn builtin_scenario(py: Python<'_>, kind: Option<&str>) -> PyResult<String> {
    match kind {
        None => Ok(builtin_scenario_toml()),
        Some(k) => kind_sim::default_scenario_toml(k).py_err(py),
    }
}

/// Measurement poses inside the workspace, as `pkcal plan --grid | --random`: (n, M) in the
/// pose axes' units (mm; degrees for a Stewart platform's angles).
///
/// grid: counts along the first pose axes, (nx, ny) for the scissor, (nx, ny) or
/// (nx, ny, nz) for the other kinds (the axes beyond the grid's at the centre of the
/// region), x fastest, the poses outside the workspace left out; or random: n seeded random
/// poses (seed) inside it. region: [min, max] of the leading pose axes, flat
/// (x0, x1, y0, y1[, z0, z1, ...]), default the workspace's bounding box (the scissor takes
/// the four values x0, x1, y0, y1); margin: keep poses at least this far inside the
/// workspace along every position axis, mm. Raises ValueError for a bad layout or region
/// or a plan without poses.
#[pyfunction]
#[pyo3(signature = (machine, *, grid = None, random = None, region = None, margin = 0.0, seed = 1))]
pub fn plan<'py>(
    py: Python<'py>,
    machine: &PyMachine,
    grid: Option<Vec<usize>>,
    random: Option<usize>,
    region: Option<Vec<f64>>,
    margin: f64,
    seed: u64,
) -> PyResult<Bound<'py, PyAny>> {
    let layout = match (grid, random) {
        (Some(counts), None) => KindLayout::Grid(counts),
        (None, Some(n)) => KindLayout::Random(n, seed),
        _ => {
            return Err(PyValueError::new_err(
                "plan: give one layout, grid=(nx, ny[, nz]) or random=n",
            ));
        }
    };
    let values = match &machine.inner {
        Machine::Scissor(_) => plan_scissor(&machine.inner, layout, region.as_deref(), margin).py_err(py)?,
        other => py
            .detach(|| kind_sim::plan(other, &layout, region.as_deref(), margin))
            .py_err(py)?,
    };
    let width = machine.inner.pose_axes().len();
    let n = values.len() / width;
    crate::arrays::output(py, values, n, &[width], false)
}

fn plan_scissor(
    machine: &Machine,
    layout: KindLayout,
    region: Option<&[f64]>,
    margin: f64,
) -> Result<Vec<f64>, crate::adapter::Failure> {
    use crate::adapter::Failure;
    let shown = |v: &[f64]| v.iter().map(f64::to_string).collect::<Vec<_>>().join(", ");
    let layout = match layout {
        KindLayout::Grid(c) if c.len() == 2 => Layout::Grid(c[0], c[1]),
        KindLayout::Grid(c) => {
            let text: Vec<String> = c.iter().map(usize::to_string).collect();
            return Err(Failure::Argument(format!(
                "grid=({}): a scissor-2015 pose has 2 axes (x, y): expected (nx, ny)",
                text.join(", ")
            )));
        }
        KindLayout::Random(n, seed) => Layout::Random(n, seed),
    };
    let region = match region {
        None => None,
        Some(&[x0, x1, y0, y1]) => Some(([x0, x1], [y0, y1])),
        Some(other) => {
            return Err(Failure::Argument(format!(
                "region=({}): expected four numbers X0, X1, Y0, Y1 (mm)",
                shown(other)
            )));
        }
    };
    crate::adapter::sim::plan(machine, layout, region, margin)
}

/// The virtual instrument, as `pkcal measure --commands`: runs commands (n, N) mm on the
/// real machine `machine` (its errors are the truth) and reads each `repeats` times with
/// Gaussian noise of `noise_um` µm per pose axis (on a Stewart platform's angles 1 µm
/// counts as 0.001°), seeded by `seed`. Returns the readings (n·repeats, M) in the pose
/// axes' units, the readings of one command together, bit for bit those of `pkcal measure`
/// with the same seed. Raises KinematicsError naming the first inadmissible command,
/// ValueError for a bad noise or repeat count.
#[pyfunction]
#[pyo3(signature = (machine, commands, *, noise_um = 0.0, repeats = 1, seed = 1))]
pub fn measure<'py>(
    py: Python<'py>,
    machine: &PyMachine,
    commands: &Bound<'py, PyAny>,
    noise_um: f64,
    repeats: u32,
    seed: u64,
) -> PyResult<Bound<'py, PyAny>> {
    let rows = crate::arrays::rows(commands, "commands", &machine.inner.command_axes())?;
    let view = rows.view();
    let m = &machine.inner;
    let values = py
        .detach(|| match m {
            Machine::Scissor(_) => crate::adapter::sim::measure(m, view, noise_um, repeats, seed),
            other => kind_sim::measure(other, view, noise_um, repeats, seed),
        })
        .py_err(py)?;
    let width = m.pose_axes().len();
    let n = values.len() / width;
    crate::arrays::output(py, values, n, &[width], false)
}
