//! `pkcal.identify`, `pkcal.analyze` and their result types.

use numpy::ndarray::Array2;
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::adapter::identify::{
    self as adapter, AnalysisOut, Identified, IdentifyArgs, free_params, parse_loss,
};
use crate::arrays;
use crate::errors::IntoPyResult;
use crate::machine::PyMachine;
use crate::maps::{json_loads, warn_all};

/// The identifiability of a set of error parameters from a set of poses.
#[pyclass(name = "Analysis", module = "pkcal", frozen)]
pub struct PyAnalysis {
    inner: AnalysisOut,
}

fn directions<'py>(py: Python<'py>, ds: &[Vec<(String, f64)>]) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for d in ds {
        let dict = PyDict::new(py);
        for (n, c) in d {
            dict.set_item(n, c)?;
        }
        list.append(dict)?;
    }
    Ok(list)
}

#[pymethods]
impl PyAnalysis {
    /// The parameters analysed, in column order.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.inner.names.clone()
    }
    /// Singular values of the Jacobian with unit-norm columns, largest first (dimensionless).
    #[getter]
    fn singular_values<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.singular_values.clone())
    }
    /// σ_max/σ_min (inf when rank-deficient).
    #[getter]
    fn condition_number(&self) -> f64 {
        self.inner.condition_number
    }
    /// The numerical rank.
    #[getter]
    fn rank(&self) -> usize {
        self.inner.rank
    }
    /// Directions the poses cannot separate: dicts parameter → coefficient (largest ±1).
    #[getter]
    fn unidentifiable<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        directions(py, &self.inner.unidentifiable)
    }
    /// Directions identifiable only weakly (σ < 1e-4 σ_max), as `unidentifiable`.
    #[getter]
    fn weakly_identifiable<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        directions(py, &self.inner.weak)
    }
    /// A base (identifiable) set chosen by QR with column pivoting.
    #[getter]
    fn base(&self) -> Vec<String> {
        self.inner.base.clone()
    }
    /// Observability indices {"o1": Π σ, "o2": σ_min/σ_max, "o3": σ_min}.
    #[getter]
    fn observability<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in ["o1", "o2", "o3"].iter().zip(self.inner.observability) {
            d.set_item(*k, v)?;
        }
        Ok(d)
    }
    /// The object `pkcal identify --analyze --json` prints.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_loads(py, &self.inner.json.to_string())
    }
    fn __repr__(&self) -> String {
        format!(
            "pkcal.Analysis(rank {} of {})",
            self.inner.rank,
            self.inner.names.len()
        )
    }
}

fn names_list(
    py: Python<'_>,
    machine: &PyMachine,
    params: Option<&Bound<'_, PyAny>>,
    fix: Option<&Bound<'_, PyAny>>,
) -> PyResult<Vec<usize>> {
    let list = |o: Option<&Bound<'_, PyAny>>, what: &str| -> PyResult<Option<Vec<String>>> {
        match o {
            None => Ok(None),
            Some(o) if o.extract::<String>().is_ok_and(|s| s == "all") => Ok(None),
            Some(o) => o
                .extract::<Vec<String>>()
                .map(Some)
                .map_err(|_| PyTypeError::new_err(format!("{what}: expected a list of parameter names"))),
        }
    };
    let params = list(params, "params")?;
    let fix = list(fix, "fix")?.unwrap_or_default();
    free_params(&machine.inner, params.as_deref(), &fix).py_err(py)
}

/// The identifiability of error parameters from planned poses, as `pkcal identify
/// --analyze`, before anything is measured.
///
/// poses: (n, 2) planned targets x, y, mm (each checked against the workspace).
/// params: parameter names (None: all); fix: names to leave out; frame: include the
/// instrument's frame (tx, ty, rotation).
#[pyfunction]
#[pyo3(signature = (machine, poses, params = None, *, fix = None, frame = false))]
pub fn analyze(
    py: Python<'_>,
    machine: &PyMachine,
    poses: &Bound<'_, PyAny>,
    params: Option<&Bound<'_, PyAny>>,
    fix: Option<&Bound<'_, PyAny>>,
    frame: bool,
) -> PyResult<PyAnalysis> {
    let free = names_list(py, machine, params, fix)?;
    let rows = arrays::rows(poses, "poses", &machine.inner.pose_axes())?;
    let view = rows.view();
    let m = &machine.inner;
    let inner = py.detach(|| adapter::analyze(m, view, &free, frame)).py_err(py)?;
    Ok(PyAnalysis { inner })
}

/// The result of `pkcal.identify`.
#[pyclass(name = "Identification", module = "pkcal", frozen)]
pub struct PyIdentification {
    inner: Identified,
}

fn named<'py>(py: Python<'py>, names: &[String], values: &[f64]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (n, v) in names.iter().zip(values) {
        d.set_item(n, v)?;
    }
    Ok(d)
}

#[pymethods]
impl PyIdentification {
    /// The identified machine.
    #[getter]
    fn machine(&self) -> PyMachine {
        PyMachine {
            inner: self.inner.machine.clone(),
        }
    }
    /// Names of the identified parameters (a base set, and the frame's when asked for).
    #[getter]
    fn names(&self) -> Vec<String> {
        self.inner.names.clone()
    }
    /// Identified values, name → value (mm, rad or dimensionless).
    #[getter]
    fn values<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        named(py, &self.inner.names, &self.inner.values)
    }
    /// Standard errors, name → σ (units of the parameter), from σ²(JᵀJ)⁺; `None` for a
    /// parameter the data do not determine (see `not_determined`).
    #[getter]
    fn std_errors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (n, e) in self.inner.names.iter().zip(&self.inner.std_errors) {
            d.set_item(n, *e)?;
        }
        Ok(d)
    }
    /// The combinations of the identified parameters the data do not determine at the
    /// estimate (dicts parameter → coefficient, largest ±1); empty when all are determined.
    #[getter]
    fn not_determined<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        directions(py, &self.inner.not_determined)
    }
    /// Correlation matrix of the identified parameters, (p, p), rows and columns in `names`
    /// order.
    #[getter]
    fn correlation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let p = self.inner.names.len();
        let array = Array2::from_shape_vec((p, p), self.inner.correlation.clone())
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
        Ok(PyArray2::from_owned_array(py, array))
    }
    /// Singular values of the column-scaled Jacobian at the identified machine.
    #[getter]
    fn singular_values<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.analysis.singular_values.clone())
    }
    /// Numerical rank at the identified machine.
    #[getter]
    fn rank(&self) -> usize {
        self.inner.analysis.rank
    }
    /// Directions the poses cannot separate (dicts parameter → coefficient).
    #[getter]
    fn unidentifiable<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        directions(py, &self.inner.analysis.unidentifiable)
    }
    /// The identifiability at the identified machine.
    #[getter]
    fn analysis(&self) -> PyAnalysis {
        PyAnalysis {
            inner: self.inner.analysis.clone(),
        }
    }
    /// The identifiability at the starting machine.
    #[getter]
    fn analysis_at_start(&self) -> PyAnalysis {
        PyAnalysis {
            inner: self.inner.start_analysis.clone(),
        }
    }
    /// Requested parameters kept at their start values (not separable here).
    #[getter]
    fn not_identified(&self) -> Vec<String> {
        self.inner.not_identified.clone()
    }
    /// RMS of the Euclidean residual before the identification, µm.
    #[getter]
    fn rms_before_um(&self) -> f64 {
        self.inner.rms_um[0]
    }
    /// RMS of the Euclidean residual after, µm.
    #[getter]
    fn rms_after_um(&self) -> f64 {
        self.inner.rms_um[1]
    }
    /// Rows (0-based, of the given arrays) whose residual is a gross error.
    #[getter]
    fn outlier_rows(&self) -> Vec<usize> {
        self.inner.outlier_rows.clone()
    }
    /// Function evaluations of the solver.
    #[getter]
    fn evaluations(&self) -> usize {
        self.inner.evaluations
    }
    /// The instrument's frame {"tx": mm, "ty": mm, "rotation": rad}, or None.
    #[getter]
    fn frame<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some([tx, ty, r]) = self.inner.frame else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("tx", tx)?;
        d.set_item("ty", ty)?;
        d.set_item("rotation", r)?;
        Ok(Some(d))
    }
    /// Warnings (gross errors dropped or down-weighted), also issued as UserWarning.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.inner.warnings.clone()
    }
    /// The object `pkcal identify --json` prints (with `outlier_rows`, 0-based rows, in
    /// place of `outlier_lines`).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_loads(py, &self.inner.json.to_string())
    }
    fn __repr__(&self) -> String {
        format!(
            "pkcal.Identification({} parameters, residual {:.4} → {:.6} µm rms)",
            self.inner.names.len(),
            self.inner.rms_um[0],
            self.inner.rms_um[1]
        )
    }
}

/// Identifies the error parameters of a machine from measurements, as `pkcal identify`.
///
/// machine: the starting machine (its errors are the start values). commands: (n, 2)
/// slider inputs, mm; measured: (n, 2) measured poses, mm. params: names to identify
/// (None: all); fix: names kept at their start values; loss: "l2" or "huber";
/// frame: identify the instrument's frame too; drop_outliers: leave gross errors out.
///
/// Raises CalibrationError for gross errors (unless dropped or loss="huber"), a failed
/// solve, or a model that predicts held-out poses worse than the start.
#[pyfunction]
#[pyo3(signature = (machine, commands, measured, params = None, loss = "l2", *, fix = None, frame = false, drop_outliers = false))]
#[allow(clippy::too_many_arguments)]
pub fn identify(
    py: Python<'_>,
    machine: &PyMachine,
    commands: &Bound<'_, PyAny>,
    measured: &Bound<'_, PyAny>,
    params: Option<&Bound<'_, PyAny>>,
    loss: &str,
    fix: Option<&Bound<'_, PyAny>>,
    frame: bool,
    drop_outliers: bool,
) -> PyResult<PyIdentification> {
    let args = IdentifyArgs {
        free: names_list(py, machine, params, fix)?,
        loss: parse_loss(loss).py_err(py)?,
        frame,
        drop_outliers,
    };
    let q = arrays::rows(commands, "commands", &machine.inner.command_axes())?;
    let p = arrays::rows(measured, "measured", &machine.inner.pose_axes())?;
    let (qv, pv) = (q.view(), p.view());
    arrays::same_rows(&qv, "commands", &pv, "measured")?;
    let m = &machine.inner;
    let inner = py.detach(|| adapter::identify(m, qv, pv, &args)).py_err(py)?;
    warn_all(py, &inner.warnings)?;
    Ok(PyIdentification { inner })
}
