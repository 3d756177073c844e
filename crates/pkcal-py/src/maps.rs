//! `pkcal.fit_map` and `pkcal.Map`.

use std::ffi::CString;

use numpy::PyArray2;
use numpy::ndarray::Array2;
use pyo3::exceptions::{PyTypeError, PyUserWarning};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::adapter::maps::{self as adapter, parse_method, parse_outside, parse_smoothing};
use crate::adapter::{read_text, write_atomic};
use crate::arrays;
use crate::errors::IntoPyResult;
use crate::machine::{PyMachine, fspath};

pub(crate) fn warn_all(py: Python<'_>, warnings: &[String]) -> PyResult<()> {
    for w in warnings {
        let text = CString::new(w.replace('\0', " ")).unwrap_or_default();
        PyErr::warn(py, &py.get_type::<PyUserWarning>(), &text, 2)?;
    }
    Ok(())
}

pub(crate) fn json_loads<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

fn smoothing_text(smoothing: &Bound<'_, PyAny>) -> PyResult<String> {
    if let Ok(s) = smoothing.extract::<String>() {
        return Ok(s);
    }
    smoothing
        .extract::<f64>()
        .map(|v| format!("{v:?}"))
        .map_err(|_| PyTypeError::new_err("smoothing: expected \"auto\", \"off\" or a number ≥ 0"))
}

/// A compensation map: the forward error field e = p_measured − FK_model(q) over the
/// workspace (mm), with its fit report. `save` writes the JSON file that `pkcal
/// compensate --map` reads; `Map.load` reads the files `pkcal calibrate` writes.
#[pyclass(name = "Map", module = "pkcal", frozen)]
pub struct PyMap {
    inner: adapter::Map,
}

#[pymethods]
impl PyMap {
    /// Reads a map file (JSON) as `pkcal compensate` does: format, digest and, when
    /// `machine` is given, that the map belongs to it. Raises MapFileError saying what is
    /// wrong, OSError for a file that cannot be read.
    #[staticmethod]
    #[pyo3(signature = (path, machine = None))]
    fn load(py: Python<'_>, path: &Bound<'_, PyAny>, machine: Option<&PyMachine>) -> PyResult<Self> {
        let path = fspath(path)?;
        let text = read_text(&path).py_err(py)?;
        let inner = adapter::load_map(&path, &text, machine.map(|m| &m.inner)).py_err(py)?;
        Ok(Self { inner })
    }

    /// Writes the map file (JSON, as `pkcal calibrate -o`), atomically. An existing file
    /// is replaced only with overwrite=True (OSError otherwise).
    #[pyo3(signature = (path, *, overwrite = false))]
    fn save(&self, py: Python<'_>, path: &Bound<'_, PyAny>, overwrite: bool) -> PyResult<()> {
        write_atomic(&fspath(path)?, self.inner.to_json().as_bytes(), overwrite).py_err(py)
    }

    /// The map file's text (JSON), byte for byte what `save` writes.
    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    /// Commands (n, 2) in mm that put the machine on targets (n, 2) in mm, as `pkcal
    /// compensate --targets`: every target is checked against the workspace, the
    /// fixed-point compensation runs without the GIL in parallel, every command is checked.
    ///
    /// `machine` must be the machine the map belongs to (MapFileError otherwise).
    /// `outside`: "refuse" (CompensationError), "clamp" (the error at the region's nearest
    /// point) or "extrapolate". errors="nan" returns (commands, ok) instead of raising.
    #[pyo3(signature = (machine, targets, outside = "refuse", *, errors = "raise"))]
    fn compensate<'py>(
        &self,
        py: Python<'py>,
        machine: &PyMachine,
        targets: &Bound<'py, PyAny>,
        outside: &str,
        errors: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let outside = parse_outside(outside).py_err(py)?;
        let nan = match errors {
            "raise" => false,
            "nan" => true,
            other => {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "errors={other:?}: expected \"raise\" or \"nan\""
                )));
            }
        };
        let rows = arrays::rows(targets, "targets", &machine.inner.pose_axes())?;
        let view = rows.view();
        let map = &self.inner;
        let out = py
            .detach(|| adapter::compensate(map, &machine.inner, view, outside, nan))
            .py_err(py)?;
        let values = arrays::output(py, out.values, view.nrows(), &[2], rows.single())?;
        match out.ok {
            None => Ok(values),
            Some(ok) => {
                Ok(pyo3::types::PyTuple::new(py, [values, arrays::mask(py, ok, rows.single())?])?.into_any())
            }
        }
    }

    /// The machine the map belongs to (the controller's model).
    #[getter]
    fn machine(&self) -> PyMachine {
        PyMachine {
            inner: self.inner.machine(),
        }
    }

    /// "bicubic" or "scattered" (the thin-plate spline, method="rbf").
    #[getter]
    fn method(&self) -> String {
        self.inner.file.method.clone()
    }

    /// The smoothing parameters λ along x and y (0: interpolation).
    #[getter]
    fn lambda_(&self) -> (f64, f64) {
        (self.inner.file.lambda[0], self.inner.file.lambda[1])
    }

    /// How the smoothing was chosen: "auto", "off" or "value".
    #[getter]
    fn smoothing(&self) -> String {
        self.inner.file.smoothing.clone()
    }

    /// Number of measured poses in the fit.
    #[getter]
    fn samples(&self) -> usize {
        self.inner.file.fit.samples
    }

    /// RMS of the Euclidean difference between the map and the measurements, µm.
    #[getter]
    fn residual_rms_um(&self) -> f64 {
        self.inner.file.fit.residual_rms_um
    }

    /// RMS error at poses left out of a refit, µm (None when no leave-out was possible).
    #[getter]
    fn leave_out_rms_um(&self) -> Option<f64> {
        self.inner.file.fit.leave_out_rms_um
    }

    /// How the leave-out check was made.
    #[getter]
    fn leave_out(&self) -> String {
        self.inner.file.fit.leave_out.clone()
    }

    /// Measurement noise estimated from the residuals, µm per axis (None for an
    /// interpolating fit or a loaded map).
    #[getter]
    fn noise_um(&self) -> Option<f64> {
        self.inner.noise_um()
    }

    /// Expected error between measured poses, µm rms: the leave-out error less the noise
    /// (None when unknown, e.g. for a loaded map).
    #[getter]
    fn expected_accuracy_um(&self) -> Option<f64> {
        self.inner.expected_accuracy_um()
    }

    /// Places the measurements leave uncovered: dicts with x, y, radius_mm, typical_mm.
    #[getter]
    fn gaps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for [x, y, r, t] in self.inner.gaps() {
            let d = PyDict::new(py);
            d.set_item("x", x)?;
            d.set_item("y", y)?;
            d.set_item("radius_mm", r)?;
            d.set_item("typical_mm", t)?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// The region where the map interpolates, a dict: {"kind": "rectangle", "x": [x0, x1],
    /// "y": [y0, y1]} or {"kind": "hull", "vertices": [[x, y], ...]} (mm).
    #[getter]
    fn region<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_loads(py, &self.inner.region_json())
    }

    /// The measurements the map was fitted to, (n, 4): d1, d2, x, y (mm).
    #[getter]
    fn measurements<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let m = &self.inner.file.measurements;
        let values: Vec<f64> = m.iter().flat_map(|r| [r.d1, r.d2, r.x, r.y]).collect();
        let array = Array2::from_shape_vec((m.len(), 4), values)
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
        Ok(PyArray2::from_owned_array(py, array))
    }

    /// SHA-256 of the map's content (hex).
    #[getter]
    fn content_sha256(&self) -> String {
        self.inner.file.content_sha256.clone()
    }

    /// Warnings of the fit (gaps, dropped gross errors), also issued as UserWarning.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.inner.warnings.clone()
    }

    fn __repr__(&self) -> String {
        format!(
            "pkcal.Map({}, {} poses, residual {:.4} µm rms)",
            self.inner.file.method, self.inner.file.fit.samples, self.inner.file.fit.residual_rms_um
        )
    }
}

/// Fits a compensation map to measurements, as `pkcal calibrate`.
///
/// machine: the controller's model (nominal, or an identified machine for a hybrid map).
/// commands: (n, 2) commanded slider inputs d1, d2, mm. measured: (n, 2) measured x, y, mm
/// (one row per measured pose; average repeated readings first).
/// method: "bicubic" (measurements on a grid of poses) or "rbf" (a thin-plate spline on
/// any layout). smoothing: "auto" (generalised cross-validation), "off" or λ ≥ 0.
/// drop_outliers: leave gross errors out instead of raising CalibrationError.
///
/// Raises KinematicsError for an inadmissible command (naming the row), CalibrationError
/// for a fit that fails or that would make the machine worse at held-out poses.
#[pyfunction]
#[pyo3(signature = (machine, commands, measured, method = "bicubic", smoothing = None, *, drop_outliers = false))]
pub fn fit_map(
    py: Python<'_>,
    machine: &PyMachine,
    commands: &Bound<'_, PyAny>,
    measured: &Bound<'_, PyAny>,
    method: &str,
    smoothing: Option<&Bound<'_, PyAny>>,
    drop_outliers: bool,
) -> PyResult<PyMap> {
    let method = parse_method(method).py_err(py)?;
    let smoothing = match smoothing {
        None => "auto".to_owned(),
        Some(s) => smoothing_text(s)?,
    };
    let smoothing = parse_smoothing(&smoothing).py_err(py)?;
    let q = arrays::rows(commands, "commands", &machine.inner.command_axes())?;
    let p = arrays::rows(measured, "measured", &machine.inner.pose_axes())?;
    let (qv, pv) = (q.view(), p.view());
    arrays::same_rows(&qv, "commands", &pv, "measured")?;
    let m = &machine.inner;
    let inner = py
        .detach(|| adapter::fit_map(m, qv, pv, method, smoothing, drop_outliers))
        .py_err(py)?;
    warn_all(py, &inner.warnings)?;
    Ok(PyMap { inner })
}
