//! `pkcal.Identification`: the result of `pkcal.identify`, as NumPy arrays, dicts and
//! lists.

use numpy::ndarray::Array2;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::adapter::identify::Identified;
use crate::identify::{PyAnalysis, directions};
use crate::machine::PyMachine;
use crate::maps::json_loads;

/// The result of `pkcal.identify`.
#[pyclass(name = "Identification", module = "pkcal", frozen)]
pub struct PyIdentification {
    pub(crate) inner: Identified,
}

fn named<'py>(py: Python<'py>, names: &[String], values: &[f64]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (n, v) in names.iter().zip(values) {
        d.set_item(n, v)?;
    }
    Ok(d)
}

impl PyIdentification {
    /// The frame's terms as a dict name → `pick(term)`, None without a frame.
    fn frame_dict<'py>(
        &self,
        py: Python<'py>,
        pick: impl Fn(&(String, f64, Option<f64>)) -> Option<f64>,
    ) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(terms) = &self.inner.frame else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        for t in terms {
            d.set_item(&t.0, pick(t))?;
        }
        Ok(Some(d))
    }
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
    /// What to measure next, in plain words (the other kinds than the scissor).
    #[getter]
    fn advice(&self) -> Vec<String> {
        self.inner.analysis.advice.clone()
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
    /// The instrument's frame identified with frame=True, or None: {"tx": mm, "ty": mm,
    /// "rotation": rad} for the scissor; {"tx", "ty", "tz": mm, "rx", "ry", "rz": degrees}
    /// (R = Rz·Ry·Rx, fixed axes) for the 3-D kinds, as `pkcal identify --frame` writes it.
    #[getter]
    fn frame<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.frame_dict(py, |(_, v, _)| Some(*v))
    }
    /// The frame's standard errors (units of `frame`), None for a coordinate held (the
    /// gauge it shares with the machine) or not determined; None without frame=True.
    #[getter]
    fn frame_std_errors<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.frame_dict(py, |(_, _, e)| *e)
    }
    /// The other kinds' gross errors (those dropped, else those the Huber loss
    /// down-weighted): dicts {"row": 0-based row, "residual": fit − measured per measured
    /// coordinate (mm; degrees for the Stewart's angles), "statistic": robust σ,
    /// "threshold": robust σ}; empty for the scissor (see `outlier_rows`).
    #[getter]
    fn gross_errors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for g in &self.inner.gross_errors {
            let d = PyDict::new(py);
            d.set_item("row", g.row)?;
            d.set_item("residual", PyArray1::from_vec(py, g.residual.clone()))?;
            d.set_item("statistic", g.statistic)?;
            d.set_item("threshold", g.threshold)?;
            list.append(d)?;
        }
        Ok(list)
    }
    /// The other kinds' rows (0-based) left out with drop_outliers=True.
    #[getter]
    fn dropped_rows(&self) -> Vec<usize> {
        self.inner.dropped_rows.clone()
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
