//! `pkcal.fit_map` and `pkcal.Map`.

use std::ffi::CString;

use numpy::PyArray2;
use numpy::ndarray::Array2;
use pyo3::exceptions::{PyTypeError, PyUserWarning};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::adapter::maps::{self as adapter, parse_method, parse_outside, parse_smoothing};
use crate::adapter::nd_maps::{self, NdMap};
use crate::adapter::{Failure, Machine, read_text, write_atomic};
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

/// A map of either file format: the scissor's (the CLI's, version 1) or version 2 (the
/// other kinds', pkcal-core's N-D fields).
// One per Python `Map` object, built once and never moved in a loop: boxing gains nothing.
#[allow(clippy::large_enum_variant)]
enum Inner {
    Scissor(adapter::Map),
    Nd(NdMap),
}

/// Whether a map file's text is version 2 (`"format": "pkcal-map", "version": 2`).
fn is_version_2(text: &str) -> bool {
    serde_json::from_str::<serde_json::Value>(text).is_ok_and(|v| {
        v.get("format").and_then(|f| f.as_str()) == Some("pkcal-map")
            && v.get("version").and_then(serde_json::Value::as_u64) == Some(2)
    })
}

fn load_any(file: &str, text: &str, given: Option<&Machine>) -> Result<Inner, Failure> {
    if is_version_2(text) {
        return nd_maps::load_map(file, text, given).map(Inner::Nd);
    }
    adapter::load_map(file, text, given).map(Inner::Scissor)
}

/// A compensation map: the forward error field e = p_measured − FK_model(q) over the
/// workspace (mm), with its fit report. For the scissor `save` writes the JSON file that
/// `pkcal compensate --map` reads and `Map.load` reads the files `pkcal calibrate` writes;
/// for the other kinds (the linear delta) the file is the map format version 2 (JSON,
/// `pkcal_core::field::file`) holding the fitted coefficients, the machine file and the
/// measurements.
#[pyclass(name = "Map", module = "pkcal", frozen)]
pub struct PyMap {
    inner: Inner,
}

impl PyMap {
    fn scissor(&self) -> Option<&adapter::Map> {
        match &self.inner {
            Inner::Scissor(m) => Some(m),
            Inner::Nd(_) => None,
        }
    }
}

#[pymethods]
impl PyMap {
    /// Reads a map file (JSON) as `pkcal compensate` does: format, digest and, when
    /// `machine` is given, that the map belongs to it. A version-2 file (any kind but the
    /// scissor) is read by pkcal-core's map reader; without `machine` its machine is the
    /// one stored in it. Raises MapFileError saying what is wrong, OSError for a file that
    /// cannot be read.
    #[staticmethod]
    #[pyo3(signature = (path, machine = None))]
    fn load(py: Python<'_>, path: &Bound<'_, PyAny>, machine: Option<&PyMachine>) -> PyResult<Self> {
        let path = fspath(path)?;
        let text = read_text(&path).py_err(py)?;
        let inner = load_any(&path, &text, machine.map(|m| &m.inner)).py_err(py)?;
        Ok(Self { inner })
    }

    /// Writes the map file (JSON: the scissor's as `pkcal calibrate -o`, version 2 for the
    /// other kinds), atomically. An existing file is replaced only with overwrite=True
    /// (OSError otherwise).
    #[pyo3(signature = (path, *, overwrite = false))]
    fn save(&self, py: Python<'_>, path: &Bound<'_, PyAny>, overwrite: bool) -> PyResult<()> {
        write_atomic(&fspath(path)?, self.to_json().as_bytes(), overwrite).py_err(py)
    }

    /// The map file's text (JSON), byte for byte what `save` writes.
    fn to_json(&self) -> String {
        match &self.inner {
            Inner::Scissor(m) => m.to_json(),
            Inner::Nd(m) => m.to_json(),
        }
    }

    /// The map file's format version: 1 (the scissor's CLI map) or 2.
    #[getter]
    fn version(&self) -> u32 {
        match &self.inner {
            Inner::Scissor(_) => 1,
            Inner::Nd(m) => m.file.version,
        }
    }

    /// Commands (n, N) in mm that put the machine on targets (n, M) in mm, as `pkcal
    /// compensate --targets`: every target is checked against the workspace, the
    /// compensation runs without the GIL in parallel, every command is checked.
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
        let nan = arrays::parse_errors_mode(errors)?;
        let rows = arrays::rows(targets, "targets", &machine.inner.pose_axes())?;
        let view = rows.view();
        let m = &machine.inner;
        let out = py
            .detach(|| match &self.inner {
                Inner::Scissor(map) => adapter::compensate(map, m, view, outside, nan),
                Inner::Nd(map) => nd_maps::compensate(map, m, view, outside, nan),
            })
            .py_err(py)?;
        let width = m.command_axes().len();
        arrays::values_or_pair(py, (out.values, out.ok), view.nrows(), &[width], rows.single())
    }

    /// The machine the map belongs to (the controller's model).
    #[getter]
    fn machine(&self) -> PyMachine {
        let inner = match &self.inner {
            Inner::Scissor(m) => m.machine(),
            Inner::Nd(m) => m.machine.clone(),
        };
        PyMachine { inner }
    }

    /// The method: "bicubic" or "scattered" (the thin-plate spline, method="rbf") for the
    /// scissor; "bicubic" (a tensor-product cubic spline on a grid, tricubic in 3-D) or
    /// "rbf" (a polyharmonic RBF, r³ in 3-D) for the other kinds.
    #[getter]
    fn method(&self) -> String {
        match &self.inner {
            Inner::Scissor(m) => m.file.method.clone(),
            Inner::Nd(m) => m
                .fit_text("method")
                .unwrap_or_else(|| m.file.field.method().to_owned()),
        }
    }

    /// The smoothing parameters λ (0: interpolation): along x and y for the scissor; one
    /// per pose axis (grid) or error component (RBF) for the other kinds (dimensionless).
    #[getter]
    fn lambda_<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        let values = match &self.inner {
            Inner::Scissor(m) => m.file.lambda.to_vec(),
            Inner::Nd(m) => m.lambda(),
        };
        pyo3::types::PyTuple::new(py, values)
    }

    /// How the smoothing was chosen: "auto", "off" or "value".
    #[getter]
    fn smoothing(&self) -> String {
        match &self.inner {
            Inner::Scissor(m) => m.file.smoothing.clone(),
            Inner::Nd(m) => m.fit_text("smoothing").unwrap_or_default(),
        }
    }

    /// Number of measured poses in the fit.
    #[getter]
    fn samples(&self) -> usize {
        match &self.inner {
            Inner::Scissor(m) => m.file.fit.samples,
            Inner::Nd(m) => m.fit_number("samples").unwrap_or(0.0) as usize,
        }
    }

    /// RMS of the Euclidean difference between the map and the measured errors, µm.
    #[getter]
    fn residual_rms_um(&self) -> f64 {
        match &self.inner {
            Inner::Scissor(m) => m.file.fit.residual_rms_um,
            Inner::Nd(m) => m.fit_number("residual_rms_um").unwrap_or(f64::NAN),
        }
    }

    /// RMS error at poses left out of a refit, µm (None when no leave-out was possible,
    /// and always for the version-2 maps of the other kinds: pkcal-calib's N-D fits have
    /// no leave-out estimate).
    #[getter]
    fn leave_out_rms_um(&self) -> Option<f64> {
        self.scissor().and_then(|m| m.file.fit.leave_out_rms_um)
    }

    /// How the leave-out check was made ("none" for a version-2 map).
    #[getter]
    fn leave_out(&self) -> String {
        self.scissor()
            .map_or_else(|| "none".to_owned(), |m| m.file.fit.leave_out.clone())
    }

    /// Measurement noise estimated from the residuals, µm per axis (None for an
    /// interpolating fit, a loaded map or a version-2 map).
    #[getter]
    fn noise_um(&self) -> Option<f64> {
        self.scissor().and_then(adapter::Map::noise_um)
    }

    /// Expected error between measured poses, µm rms: the leave-out error less the noise
    /// (None when unknown, e.g. for a loaded map or a version-2 map).
    #[getter]
    fn expected_accuracy_um(&self) -> Option<f64> {
        self.scissor().and_then(adapter::Map::expected_accuracy_um)
    }

    /// Places the measurements leave uncovered: dicts with x, y, radius_mm, typical_mm
    /// (the scissor's; empty for a version-2 map).
    #[getter]
    fn gaps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for [x, y, r, t] in self.scissor().map(adapter::Map::gaps).unwrap_or_default() {
            let d = PyDict::new(py);
            d.set_item("x", x)?;
            d.set_item("y", y)?;
            d.set_item("radius_mm", r)?;
            d.set_item("typical_mm", t)?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// The region where the map interpolates, a dict (mm). The scissor's: {"kind":
    /// "rectangle", "x": [x0, x1], "y": [y0, y1]} or {"kind": "hull", "vertices": [[x, y],
    /// ...]}; a version-2 map's: {"shape": "box", "lower": [...], "upper": [...]} or
    /// {"shape": "hull", "vertices": [...]}.
    #[getter]
    fn region<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = match &self.inner {
            Inner::Scissor(m) => m.region_json(),
            Inner::Nd(m) => m.region_json(),
        };
        json_loads(py, &text)
    }

    /// The measurements the map was fitted to, (n, N + M): the command columns, then the
    /// measured pose columns (mm); the scissor's d1, d2, x, y.
    #[getter]
    fn measurements<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (values, width) = match &self.inner {
            Inner::Scissor(s) => {
                let m = &s.file.measurements;
                (m.iter().flat_map(|r| [r.d1, r.d2, r.x, r.y]).collect(), 4)
            }
            Inner::Nd(m) => m.measurements(),
        };
        let array = Array2::from_shape_vec((values.len() / width, width), values)
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
        Ok(PyArray2::from_owned_array(py, array))
    }

    /// SHA-256 of the map's content (hex): the scissor's file field `content_sha256`; for
    /// a version-2 map the digest of its JSON text.
    #[getter]
    fn content_sha256(&self) -> String {
        match &self.inner {
            Inner::Scissor(m) => m.file.content_sha256.clone(),
            Inner::Nd(m) => m.content_sha256(),
        }
    }

    /// Warnings of the fit (gaps, dropped gross errors), also issued as UserWarning.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.scissor().map(|m| m.warnings.clone()).unwrap_or_default()
    }

    fn __repr__(&self) -> String {
        format!(
            "pkcal.Map({}, {}, {} poses, residual {:.4} µm rms)",
            self.machine().inner.kind(),
            self.method(),
            self.samples(),
            self.residual_rms_um()
        )
    }
}

/// Fits a compensation map to measurements, as `pkcal calibrate`.
///
/// machine: the controller's model (nominal, or an identified machine for a hybrid map).
/// commands: (n, N) commanded actuator inputs, mm (the scissor's d1, d2; the delta's a, b,
/// c; the hexapod's l1..l6). measured: (n, M) measured poses, mm (the scissor's x, y; the
/// delta's x, y, z; the hexapod's x, y, z mm and a, b, c degrees), one
/// row per measured pose (average repeated readings first); every coordinate must be
/// measured (no NaN: partial measurements such as z-only probes go to `identify`).
/// method: "bicubic" (measurements on a grid of poses: for the delta a full x-y-z grid of
/// nominal poses, at least 4 per axis) or "rbf" (a thin-plate spline for the scissor, a
/// polyharmonic r³ RBF in 3-D, on any layout). smoothing: "auto" (generalised
/// cross-validation), "off" or λ ≥ 0.
/// drop_outliers: leave gross errors out instead of raising CalibrationError (the
/// scissor's screen; the other kinds have none and refuse drop_outliers=True).
///
/// The scissor's map is the CLI's (version 1). The linear delta's and the Stewart
/// platform's are version-2 maps of pkcal-core's N-D fields, without the scissor's
/// gross-error screen and held-out guard. A Stewart pose (x, y, z mm; a, b, c degrees)
/// has 6 coordinates: method="rbf" (a 6-D polyharmonic r³ RBF, mm and degrees each scaled
/// by the region's extent); method="bicubic" raises ValueError (a grid in 6-D is out of
/// reach). Its errors are fitted in the pose chart (angle differences, degrees).
///
/// Raises KinematicsError for an inadmissible command (naming the row), CalibrationError
/// for a fit that fails or that would make the machine worse at held-out poses, ValueError
/// for a kind without maps or a NaN in `measured`.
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
    if !matches!(m, Machine::Scissor(_)) {
        if drop_outliers {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "drop_outliers=True: the {} kind's maps have no gross-error screen (the scissor's only)",
                m.kind()
            )));
        }
        let inner = py
            .detach(|| nd_maps::fit_map(m, qv, pv, method, smoothing))
            .py_err(py)?;
        return Ok(PyMap {
            inner: Inner::Nd(inner),
        });
    }
    let inner = py
        .detach(|| adapter::fit_map(m, qv, pv, method, smoothing, drop_outliers))
        .py_err(py)?;
    warn_all(py, &inner.warnings)?;
    Ok(PyMap {
        inner: Inner::Scissor(inner),
    })
}
