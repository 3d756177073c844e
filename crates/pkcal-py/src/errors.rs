//! The Python exceptions of pkcal and the conversion of the adapter's failures into them.
//!
//! ```text
//! PkcalError(Exception)
//! ├── FormatError            a file or text that cannot be parsed (file:line:column: key)
//! │   └── MapFileError       a map file that cannot be used (digest, version, machine)
//! ├── InvalidModelError      geometry or error parameters that are not physical
//! ├── KinematicsError        a row that fails (outside the workspace, cannot assemble); .row
//! │   └── CompensationError  a target the map cannot compensate; .row
//! ├── CalibrationError       a fit or identification that fails or is refused
//! └── SimulationError        a simulation that cannot run
//! ```
//! Bad arguments raise `ValueError` (a bad option value, a wrong shape) or `TypeError` (a
//! wrong dtype); unreadable files raise `OSError`.

use pyo3::exceptions::{PyException, PyOSError, PyValueError};
use pyo3::prelude::*;

use crate::adapter::Failure;

pyo3::create_exception!(
    pkcal,
    PkcalError,
    PyException,
    "Base class of every error pkcal raises (besides ValueError/TypeError for bad arguments and OSError for unreadable files)."
);
pyo3::create_exception!(
    pkcal,
    FormatError,
    PkcalError,
    "A machine, scenario or map text that cannot be parsed; the message names the file, the 1-based line and column, the key and the value."
);
pyo3::create_exception!(
    pkcal,
    MapFileError,
    FormatError,
    "A map file that cannot be used: another format version, edited or damaged (its SHA-256 no longer matches), or built for another machine."
);
pyo3::create_exception!(
    pkcal,
    InvalidModelError,
    PkcalError,
    "Geometry or error parameters that do not describe a physical machine; the message names the key, the value and the limit."
);
pyo3::create_exception!(
    pkcal,
    KinematicsError,
    PkcalError,
    "A row of a batch that fails: outside the workspace (the limit and by how much, mm), links that cannot be assembled, a singular configuration. `.row` is the first failing row (0-based), or None."
);
pyo3::create_exception!(
    pkcal,
    CompensationError,
    KinematicsError,
    "A target that a compensation map cannot compensate (outside the map's region under outside=\"refuse\", no convergence). `.row` is the first failing row (0-based)."
);
pyo3::create_exception!(
    pkcal,
    CalibrationError,
    PkcalError,
    "A fit or an identification that fails or is refused (too few poses, not a grid, gross errors, a result worse than no calibration at held-out poses)."
);
pyo3::create_exception!(
    pkcal,
    SimulationError,
    PkcalError,
    "A simulation that cannot run (a path point outside the workspace, a kinematics failure); the message names the path and the point."
);

fn with_row(py: Python<'_>, err: PyErr, row: Option<usize>) -> PyErr {
    // Setting an attribute on a fresh exception instance cannot fail in practice; if it did,
    // the exception would still carry its message.
    let _ = err.value(py).setattr("row", row);
    err
}

/// The Python exception for a failure.
pub fn to_py(py: Python<'_>, failure: Failure) -> PyErr {
    match failure {
        Failure::Format(m) => FormatError::new_err(m),
        Failure::MapFile(m) => MapFileError::new_err(m),
        Failure::InvalidModel(m) => InvalidModelError::new_err(m),
        Failure::Kinematics { row, message } => with_row(py, KinematicsError::new_err(message), row),
        Failure::Compensation { row, message } => with_row(py, CompensationError::new_err(message), row),
        Failure::Calibration(m) => CalibrationError::new_err(m),
        Failure::Simulation(m) => SimulationError::new_err(m),
        Failure::Io(m) => PyOSError::new_err(m),
        Failure::Argument(m) => PyValueError::new_err(m),
    }
}

/// Converts an adapter result into a Python result.
pub trait IntoPyResult<T> {
    /// The value, or the failure as a Python exception.
    fn py_err(self, py: Python<'_>) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for Result<T, Failure> {
    fn py_err(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|f| to_py(py, f))
    }
}

/// Adds the exception classes to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("PkcalError", py.get_type::<PkcalError>())?;
    m.add("FormatError", py.get_type::<FormatError>())?;
    m.add("MapFileError", py.get_type::<MapFileError>())?;
    m.add("InvalidModelError", py.get_type::<InvalidModelError>())?;
    m.add("KinematicsError", py.get_type::<KinematicsError>())?;
    m.add("CompensationError", py.get_type::<CompensationError>())?;
    m.add("CalibrationError", py.get_type::<CalibrationError>())?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    Ok(())
}
