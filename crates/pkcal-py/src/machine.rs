//! `pkcal.Machine`: a mechanism of a registered kind, its files, its error parameters and
//! its vectorised kinematics.

use numpy::PyArrayMethods;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};

use crate::adapter::kinematics::{Op, Options, output_width, run_into};
use crate::adapter::machine::{Value, default_machine, from_keywords, from_toml};
use crate::adapter::{Machine, read_text};
use crate::arrays;
use crate::errors::IntoPyResult;

/// A parallel mechanism: its nominal geometry (what its controller computes with) and the
/// error parameters of the real machine. Immutable: `with_params` returns a new machine.
///
/// `Machine(kind, *, errors=None, **geometry)` builds one from keyword arguments. The
/// kinds: "scissor-2015" (alias "scissor"), 2 sliders (d1, d2 in mm) and a planar pose
/// (x, y in mm). Its geometry keys are link_length (mm), stroke ([min, max] mm),
/// min_gap (mm) and min_link_angle_deg (degrees); missing keys take the built-in
/// paper-2015 geometry. `errors` maps error-parameter names (see `param_names`) to values
/// (mm, rad or dimensionless); missing ones are 0.
///
/// Raises InvalidModelError for values that are not physical (naming the key, the value and
/// the limit), ValueError for an unknown kind or key.
#[pyclass(name = "Machine", module = "pkcal", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyMachine {
    /// The machine.
    pub inner: Machine,
}

/// Whether a source string is TOML text (otherwise it is a path).
fn is_text(s: &str) -> bool {
    s.contains('\n') || s.trim_start().starts_with('[')
}

/// A path given as str or os.PathLike.
///
/// # Errors
/// `TypeError` for anything else.
pub fn fspath(obj: &Bound<'_, PyAny>) -> PyResult<String> {
    obj.py()
        .import("os")?
        .call_method1("fspath", (obj,))
        .and_then(|p| p.extract())
        .map_err(|_| PyTypeError::new_err("expected a path (str or os.PathLike)"))
}

/// A path or a text: (name for messages, text). os.PathLike objects are paths.
pub fn source_text(obj: &Bound<'_, PyAny>) -> PyResult<(String, String)> {
    let py = obj.py();
    if let Ok(s) = obj.extract::<String>() {
        if is_text(&s) {
            return Ok(("<string>".into(), s));
        }
        return Ok((s.clone(), read_text(&s).py_err(py)?));
    }
    let path: String = py
        .import("os")?
        .call_method1("fspath", (obj,))
        .and_then(|p| p.extract())
        .map_err(|_| PyTypeError::new_err("expected a path (str or os.PathLike) or TOML text"))?;
    Ok((path.clone(), read_text(&path).py_err(py)?))
}

/// A number given for `what`: a float or an int (NumPy's too), never a bool (True is not
/// 1 mm) nor a string.
///
/// # Errors
/// `TypeError` naming `what`, the type given and what is expected (`unit`).
pub fn number_of(what: &str, value: &Bound<'_, PyAny>, unit: &str) -> PyResult<f64> {
    let refused = || -> PyResult<PyErr> {
        Ok(PyTypeError::new_err(format!(
            "{what}: expected a number ({unit}), got {}",
            value.get_type().name()?
        )))
    };
    let type_name = value.get_type().name()?;
    if value.cast::<PyBool>().is_ok() || type_name == "bool" || type_name == "bool_" {
        return Err(refused()?);
    }
    match value.extract::<f64>() {
        Ok(v) => Ok(v),
        Err(_) => Err(refused()?),
    }
}

fn geometry_value(key: &str, value: &Bound<'_, PyAny>) -> PyResult<Value> {
    let what = format!("geometry key `{key}`");
    let wrong = || PyTypeError::new_err(format!("{what}: expected a number or a list of numbers (mm)"));
    if value.cast::<PyBool>().is_ok() {
        return Err(wrong());
    }
    if let Ok(v) = value.extract::<f64>() {
        return Ok(Value::Number(v));
    }
    let items: Vec<Bound<'_, PyAny>> = value.extract().map_err(|_| wrong())?;
    items
        .iter()
        .enumerate()
        .map(|(i, v)| number_of(&format!("{what}[{i}]"), v, "mm"))
        .collect::<PyResult<_>>()
        .map(Value::List)
}

fn errors_of(errors: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<(String, f64)>> {
    let Some(errors) = errors else {
        return Ok(Vec::new());
    };
    errors
        .iter()
        .map(|(k, v)| {
            let key: String = k.extract()?;
            let value = number_of(&format!("errors[{key:?}]"), &v, "mm, rad or dimensionless")?;
            Ok((key, value))
        })
        .collect()
}

fn set_params(names: &[&str], values: &mut [f64], d: &Bound<'_, PyDict>) -> PyResult<()> {
    for (k, v) in d.iter() {
        let key: String = k.extract()?;
        let value = number_of(&format!("params[{key:?}]"), &v, "mm, rad or dimensionless")?;
        set_param(names, values, key, value)?;
    }
    Ok(())
}

fn set_param(names: &[&str], values: &mut [f64], key: String, value: f64) -> PyResult<()> {
    let Some(k) = names.iter().position(|n| *n == key) else {
        return Err(PyValueError::new_err(format!(
            "unknown parameter `{key}`; the parameters are {}",
            names.join(", ")
        )));
    };
    values[k] = value;
    Ok(())
}

impl PyMachine {
    fn kinematics<'py>(
        &self,
        py: Python<'py>,
        op: Op,
        input: &Bound<'py, PyAny>,
        (check, errors): (bool, &str),
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let nan = arrays::parse_errors_mode(errors)?;
        let machine = &self.inner;
        let (what, axes) = if op.takes_poses() {
            ("poses", machine.pose_axes())
        } else {
            ("commands", machine.command_axes())
        };
        let rows = arrays::rows(input, what, &axes)?;
        let view = rows.view();
        let (_, row_shape) = output_width(machine, op);
        let shape = arrays::output_shape(view.nrows(), &row_shape, rows.single());
        let out_axes = if op.takes_poses() {
            machine.command_axes()
        } else {
            machine.pose_axes()
        };
        let array = arrays::output_array(py, out, &shape, &out_axes)?;
        let mut written = array.try_readwrite().map_err(|e| {
            PyValueError::new_err(format!(
                "out must be writeable and share no memory with the {what} ({e})"
            ))
        })?;
        let values = written
            .as_slice_mut()
            .map_err(|e| PyValueError::new_err(format!("out: {e}")))?;
        let ok = py
            .detach(|| run_into(machine, op, view, Options { check, nan }, values))
            .py_err(py)?;
        drop(written);
        arrays::array_or_pair(py, array, ok, rows.single())
    }
}

#[pymethods]
impl PyMachine {
    #[new]
    #[pyo3(signature = (kind, *, errors = None, **geometry))]
    fn new(
        py: Python<'_>,
        kind: &str,
        errors: Option<&Bound<'_, PyDict>>,
        geometry: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        if errors.is_none() && geometry.is_none() {
            return Ok(Self {
                inner: default_machine(kind).py_err(py)?,
            });
        }
        let keys: Vec<(String, Value)> = match geometry {
            None => Vec::new(),
            Some(g) => g
                .iter()
                .map(|(k, v)| {
                    let key: String = k.extract()?;
                    Ok((key.clone(), geometry_value(&key, &v)?))
                })
                .collect::<PyResult<_>>()?,
        };
        let inner = from_keywords(kind, &keys, &errors_of(errors)?).py_err(py)?;
        Ok(Self { inner })
    }

    /// A machine from a machine file: a path (str or os.PathLike) or the TOML text itself
    /// (a string with a newline or starting with `[`).
    ///
    /// Raises FormatError naming the file, line, column, key and value (as `pkcal`), OSError
    /// for a file that cannot be read.
    #[staticmethod]
    fn from_toml(path_or_text: &Bound<'_, PyAny>) -> PyResult<Self> {
        let (name, text) = source_text(path_or_text)?;
        Ok(Self {
            inner: from_toml(&name, &text).py_err(path_or_text.py())?,
        })
    }

    /// The machine file (TOML) of this machine; `Machine.from_toml` reads it back exactly.
    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    /// The canonical kind name, e.g. "scissor-2015".
    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind()
    }

    /// Names of the actuator inputs, the columns of a command array (mm).
    #[getter]
    fn command_axes(&self) -> Vec<&'static str> {
        self.inner.command_axes()
    }

    /// Names of the pose coordinates, the columns of a pose array (mm).
    #[getter]
    fn pose_axes(&self) -> Vec<&'static str> {
        self.inner.pose_axes()
    }

    /// Names of the error parameters, in order (the columns of `param_jacobian`).
    #[getter]
    fn param_names(&self) -> Vec<&'static str> {
        self.inner.param_names()
    }

    /// The error parameters as a dict name → value (mm, rad or dimensionless), in order.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, value) in self.inner.param_names().iter().zip(self.inner.params()) {
            d.set_item(*name, value)?;
        }
        Ok(d)
    }

    /// The nominal geometry as a dict of machine-file keys (mm; degrees for `*_deg`).
    #[getter]
    fn geometry<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (key, value) in self.inner.geometry() {
            match value {
                Value::Number(v) => d.set_item(key, v)?,
                Value::List(v) => d.set_item(key, v)?,
            }
        }
        Ok(d)
    }

    /// The same nominal machine with other error parameters: a dict name → value (the
    /// others keep their values), a sequence of all of them in `param_names` order, or
    /// keyword arguments. Raises InvalidModelError for values that are not physical,
    /// ValueError for an unknown name or a wrong count.
    #[pyo3(signature = (params = None, **kwargs))]
    fn with_params(
        &self,
        py: Python<'_>,
        params: Option<&Bound<'_, PyAny>>,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let names = self.inner.param_names();
        let mut values = self.inner.params();
        if let Some(p) = params {
            if let Ok(d) = p.cast::<PyDict>() {
                set_params(&names, &mut values, d)?;
            } else {
                let items: Vec<Bound<'_, PyAny>> = p.extract().map_err(|_| {
                    PyTypeError::new_err("params: expected a dict name → value or a sequence of numbers")
                })?;
                let all = items
                    .iter()
                    .enumerate()
                    .map(|(i, v)| {
                        let name = names.get(i).copied().unwrap_or("?");
                        number_of(&format!("params[{i}] ({name})"), v, "mm, rad or dimensionless")
                    })
                    .collect::<PyResult<Vec<f64>>>()?;
                if all.len() != names.len() {
                    return Err(PyValueError::new_err(format!(
                        "params: {} values given, the {} mechanism has {} error parameters ({})",
                        all.len(),
                        self.inner.kind(),
                        names.len(),
                        names.join(", ")
                    )));
                }
                values = all;
            }
        }
        if let Some(kw) = kwargs {
            set_params(&names, &mut values, kw)?;
        }
        Ok(Self {
            inner: self.inner.with_params(&values).py_err(py)?,
        })
    }

    /// The same machine without errors: the model its controller computes with.
    fn nominal(&self, py: Python<'_>) -> PyResult<Self> {
        Ok(Self {
            inner: self.inner.to_nominal().py_err(py)?,
        })
    }

    /// Ideal (nominal-model) inverse kinematics: poses (n, M) or (M,) in mm → commands
    /// (n, N) or (N,) in mm.
    ///
    /// With check=True (the default) every pose is checked against the workspace and every
    /// command against the strokes, as `pkcal ik` does; check=False gives the bare formula.
    /// errors="raise" raises KinematicsError naming the first failing row (`.row`);
    /// errors="nan" returns (commands, ok) with NaN rows where ok is False. out: a float64,
    /// C-contiguous array of the result's shape to write into (and return) instead of a new
    /// one, e.g. reused between calls; on an error its contents are unspecified. Runs without
    /// the GIL, in parallel for large n.
    #[pyo3(signature = (poses, *, check = true, errors = "raise", out = None))]
    fn ideal_inverse<'py>(
        &self,
        py: Python<'py>,
        poses: &Bound<'py, PyAny>,
        check: bool,
        errors: &str,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.kinematics(py, Op::IdealInverse, poses, (check, errors), out)
    }

    /// Inverse kinematics of the real machine (Newton's method on `forward`): poses (n, M)
    /// in mm → commands (n, N) in mm. Checks, errors and out as `ideal_inverse` (`pkcal ik
    /// --real`).
    #[pyo3(signature = (poses, *, check = true, errors = "raise", out = None))]
    fn inverse<'py>(
        &self,
        py: Python<'py>,
        poses: &Bound<'py, PyAny>,
        check: bool,
        errors: &str,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.kinematics(py, Op::Inverse, poses, (check, errors), out)
    }

    /// Ideal (nominal-model) forward kinematics: commands (n, N) or (N,) in mm → poses
    /// (n, M) or (M,) in mm. With check=True every command is checked against the strokes
    /// and the gap limits; errors and out as `ideal_inverse`.
    #[pyo3(signature = (commands, *, check = true, errors = "raise", out = None))]
    fn ideal_forward<'py>(
        &self,
        py: Python<'py>,
        commands: &Bound<'py, PyAny>,
        check: bool,
        errors: &str,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.kinematics(py, Op::IdealForward, commands, (check, errors), out)
    }

    /// Forward kinematics of the real machine (its error parameters): commands (n, N) in
    /// mm → poses (n, M) in mm, as `pkcal fk`. The batch kernel, without the GIL, in
    /// parallel. Checks, errors and out as `ideal_forward`.
    #[pyo3(signature = (commands, *, check = true, errors = "raise", out = None))]
    fn forward<'py>(
        &self,
        py: Python<'py>,
        commands: &Bound<'py, PyAny>,
        check: bool,
        errors: &str,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.kinematics(py, Op::Forward, commands, (check, errors), out)
    }

    /// ∂pose/∂command of the ideal model at commands (n, N) in mm: (n, M, N),
    /// dimensionless (mm/mm). Checks, errors and out as `ideal_forward`.
    #[pyo3(signature = (commands, *, check = true, errors = "raise", out = None))]
    fn ideal_jacobian<'py>(
        &self,
        py: Python<'py>,
        commands: &Bound<'py, PyAny>,
        check: bool,
        errors: &str,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.kinematics(py, Op::IdealJacobian, commands, (check, errors), out)
    }

    /// ∂pose/∂command of the real machine at commands (n, N) in mm: (n, M, N),
    /// dimensionless (mm/mm). Checks, errors and out as `ideal_forward`.
    #[pyo3(signature = (commands, *, check = true, errors = "raise", out = None))]
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        commands: &Bound<'py, PyAny>,
        check: bool,
        errors: &str,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.kinematics(py, Op::Jacobian, commands, (check, errors), out)
    }

    /// ∂pose/∂(error parameters) of the real machine at commands (n, N) in mm: (n, M, P),
    /// columns in `param_names` order (mm per the parameter's unit: mm/mm, mm/rad, mm).
    /// Checks, errors and out as `ideal_forward`.
    #[pyo3(signature = (commands, *, check = true, errors = "raise", out = None))]
    fn param_jacobian<'py>(
        &self,
        py: Python<'py>,
        commands: &Bound<'py, PyAny>,
        check: bool,
        errors: &str,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.kinematics(py, Op::ParamJacobian, commands, (check, errors), out)
    }

    fn __repr__(&self) -> String {
        let nonzero = self.inner.params().iter().filter(|v| **v != 0.0).count();
        format!(
            "pkcal.Machine({:?}, {} error parameters, {nonzero} non-zero)",
            self.inner.kind(),
            self.inner.param_names().len()
        )
    }
}
