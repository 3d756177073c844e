//! NumPy arrays in and out: shape and dtype checks with clear messages, any strides.

use numpy::ndarray::{Array, ArrayView2, Axis, IxDyn};
use numpy::{
    PyArray1, PyArray2, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};

/// A float64 input of shape (n, width), or (width,) for a single row.
pub enum Rows<'py> {
    /// An (n, width) array.
    Many(PyReadonlyArray2<'py, f64>),
    /// A (width,) array: one row.
    One(PyReadonlyArray1<'py, f64>),
}

impl Rows<'_> {
    /// The rows as an (n, width) view (one row for a single input), with the array's
    /// strides.
    pub fn view(&self) -> ArrayView2<'_, f64> {
        match self {
            Rows::Many(a) => a.as_array(),
            Rows::One(a) => a.as_array().insert_axis(Axis(0)),
        }
    }

    /// Whether the input was a single row (1-D).
    pub fn single(&self) -> bool {
        matches!(self, Rows::One(_))
    }
}

fn shape_text(shape: &[usize]) -> String {
    let parts: Vec<String> = shape.iter().map(ToString::to_string).collect();
    if parts.len() == 1 {
        format!("({},)", parts[0])
    } else {
        format!("({})", parts.join(", "))
    }
}

/// Reads `obj` (named `what` in messages) as float64 rows of `axes.len()` columns. Lists
/// and tuples are converted with `numpy.asarray(obj, dtype=float)`; arrays must already be
/// float64 (no silent conversion of integers or float32).
///
/// # Errors
/// `TypeError` for another dtype or type, `ValueError` for another shape.
pub fn rows<'py>(obj: &Bound<'py, PyAny>, what: &str, axes: &[&str]) -> PyResult<Rows<'py>> {
    let py = obj.py();
    let width = axes.len();
    let expected = format!(
        "shape (n, {width}) (columns {}) or ({width},) for one row",
        axes.join(", ")
    );
    let array: Bound<'py, PyAny> = if obj.cast::<PyUntypedArray>().is_ok() {
        obj.clone()
    } else if obj.cast::<PyList>().is_ok() || obj.cast::<PyTuple>().is_ok() {
        let np = py.import("numpy")?;
        np.call_method1("asarray", (obj, np.getattr("float64")?))
            .map_err(|e| {
                PyValueError::new_err(format!("{what}: cannot be read as numbers of {expected}: {e}"))
            })?
    } else {
        return Err(PyTypeError::new_err(format!(
            "{what} must be a NumPy float64 array of {expected}, got {}",
            obj.get_type().name()?
        )));
    };
    let untyped = array.cast::<PyUntypedArray>()?;
    let dtype = untyped.dtype();
    if !dtype.is_equiv_to(&numpy::dtype::<f64>(py)) {
        return Err(PyTypeError::new_err(format!(
            "{what} has dtype {dtype}, not float64: convert it with numpy.asarray({what}, dtype=float)"
        )));
    }
    let shape = untyped.shape().to_vec();
    match (shape.len(), shape.last()) {
        (1, Some(&w)) if w == width => Ok(Rows::One(array.cast::<PyArray1<f64>>()?.try_readonly()?)),
        (2, Some(&w)) if w == width => Ok(Rows::Many(array.cast::<PyArray2<f64>>()?.try_readonly()?)),
        _ => Err(PyValueError::new_err(format!(
            "{what} must have {expected}, got shape {}",
            shape_text(&shape)
        ))),
    }
}

/// The shape of a batch's output: (n, *row_shape), or `row_shape` alone for a single input.
#[must_use]
pub fn output_shape(n: usize, row_shape: &[usize], single: bool) -> Vec<usize> {
    let mut shape: Vec<usize> = if single { Vec::new() } else { vec![n] };
    shape.extend_from_slice(row_shape);
    shape
}

/// The array a batch writes into: `out` when given (float64, C-contiguous, writeable, of
/// `shape`), else a new one from `numpy.empty`, every element of which the caller writes.
///
/// # Errors
/// `TypeError` for another type or dtype, `ValueError` for another shape, a non-contiguous
/// or read-only array.
pub fn output_array<'py>(
    py: Python<'py>,
    out: Option<&Bound<'py, PyAny>>,
    shape: &[usize],
    axes: &[&str],
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let Some(out) = out else {
        // numpy.empty, as a caller's own `out` would be: no zeroing pass (a memset of the
        // whole array, one core); the batch writes every element (a value or NaN) before
        // the array is returned, and drops it on an error.
        let empty = py.import("numpy")?.call_method1("empty", (shape.to_vec(),))?;
        return Ok(empty.cast_into::<PyArrayDyn<f64>>()?);
    };
    let expected = format!(
        "shape {} (values of {} per input row)",
        shape_text(shape),
        axes.join(", ")
    );
    let Ok(untyped) = out.cast::<PyUntypedArray>() else {
        return Err(PyTypeError::new_err(format!(
            "out must be a NumPy float64 array of {expected}, got {}",
            out.get_type().name()?
        )));
    };
    let dtype = untyped.dtype();
    if !dtype.is_equiv_to(&numpy::dtype::<f64>(py)) {
        return Err(PyTypeError::new_err(format!(
            "out has dtype {dtype}, not float64: create it with numpy.empty({}, dtype=float)",
            shape_text(shape)
        )));
    }
    if untyped.shape() != shape {
        return Err(PyValueError::new_err(format!(
            "out must have {expected}, got shape {}",
            shape_text(untyped.shape())
        )));
    }
    if !untyped.is_c_contiguous() {
        return Err(PyValueError::new_err(
            "out must be C-contiguous (as numpy.empty makes it), got a strided view; pass a contiguous array or no out",
        ));
    }
    Ok(out.cast::<PyArrayDyn<f64>>()?.clone())
}

/// What a batch written into an [`output_array`] returns: the array, or with a mask
/// (errors="nan") the tuple (array, ok).
pub fn array_or_pair<'py>(
    py: Python<'py>,
    values: Bound<'py, PyArrayDyn<f64>>,
    ok: Option<Vec<bool>>,
    single: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let values = values.into_any();
    match ok {
        None => Ok(values),
        Some(ok) => Ok(pyo3::types::PyTuple::new(py, [values, mask(py, ok, single)?])?.into_any()),
    }
}

/// An output array of shape (n, *row_shape) from row-major values, or `row_shape` alone
/// for a single input.
pub fn output<'py>(
    py: Python<'py>,
    values: Vec<f64>,
    n: usize,
    row_shape: &[usize],
    single: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let array = Array::from_shape_vec(IxDyn(&output_shape(n, row_shape, single)), values)
        .map_err(|e| PyValueError::new_err(format!("internal error: output shape: {e}")))?;
    Ok(PyArrayDyn::from_owned_array(py, array).into_any())
}

/// What a batch returns: the values (as [`output`]), or with a mask (errors="nan") the
/// tuple (values, ok).
pub fn values_or_pair<'py>(
    py: Python<'py>,
    (values, ok): (Vec<f64>, Option<Vec<bool>>),
    n: usize,
    row_shape: &[usize],
    single: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let values = output(py, values, n, row_shape, single)?;
    match ok {
        None => Ok(values),
        Some(ok) => Ok(pyo3::types::PyTuple::new(py, [values, mask(py, ok, single)?])?.into_any()),
    }
}

/// The mask of rows that succeeded: a bool array (n,), or a bool for a single input.
pub fn mask<'py>(py: Python<'py>, ok: Vec<bool>, single: bool) -> PyResult<Bound<'py, PyAny>> {
    if single {
        return Ok(pyo3::types::PyBool::new(py, ok.first().copied().unwrap_or(false))
            .to_owned()
            .into_any());
    }
    Ok(PyArray1::from_vec(py, ok).into_any())
}

/// `errors=`: false for "raise" (a failing row raises), true for "nan" (NaN rows and a
/// mask).
///
/// # Errors
/// `ValueError` for another value.
pub fn parse_errors_mode(errors: &str) -> PyResult<bool> {
    match errors {
        "raise" => Ok(false),
        "nan" => Ok(true),
        other => Err(PyValueError::new_err(format!(
            "errors={other:?}: expected \"raise\" (a failing row raises KinematicsError) or \"nan\" (NaN rows and a mask)"
        ))),
    }
}

/// Checks that two row inputs have the same number of rows.
///
/// # Errors
/// `ValueError` naming both.
pub fn same_rows(
    a: &ArrayView2<'_, f64>,
    a_name: &str,
    b: &ArrayView2<'_, f64>,
    b_name: &str,
) -> PyResult<()> {
    if a.nrows() == b.nrows() {
        return Ok(());
    }
    Err(PyValueError::new_err(format!(
        "{a_name} has {} rows and {b_name} {}: they must have one row per measured pose",
        a.nrows(),
        b.nrows()
    )))
}
