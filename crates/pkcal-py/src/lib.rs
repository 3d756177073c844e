//! # pkcal (Python)
//!
//! `import pkcal`: the pkcal crates from Python, with NumPy arrays. Units: mm and radians
//! (degrees where a key says `_deg`), errors in µm where a name says `_um`.
//!
//! Layout: [`adapter`] is the only module that calls pkcal's Rust APIs; [`machine`],
//! [`maps`], [`identify`] and [`sim`] are the Python classes and functions; [`arrays`] checks and
//! converts NumPy arrays; [`errors`] holds the exceptions.
#![deny(missing_docs)]

pub mod adapter;
pub mod arrays;
pub mod errors;
pub mod identification;
pub mod identify;
pub mod machine;
pub mod maps;
pub mod sim;

use pyo3::prelude::*;

/// The mechanism kinds this build knows (canonical names).
#[pyfunction]
fn kinds() -> Vec<&'static str> {
    adapter::kind_names()
}

/// Kinematic calibration of parallel mechanisms, from Python with NumPy arrays.
#[pymodule]
fn pkcal(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<machine::PyMachine>()?;
    m.add_class::<maps::PyMap>()?;
    m.add_class::<identify::PyAnalysis>()?;
    m.add_class::<identification::PyIdentification>()?;
    m.add_function(wrap_pyfunction!(maps::fit_map, m)?)?;
    m.add_function(wrap_pyfunction!(identify::identify, m)?)?;
    m.add_function(wrap_pyfunction!(identify::analyze, m)?)?;
    m.add_function(wrap_pyfunction!(sim::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(sim::builtin_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(sim::plan, m)?)?;
    m.add_function(wrap_pyfunction!(sim::measure, m)?)?;
    m.add_function(wrap_pyfunction!(kinds, m)?)?;
    errors::register(m)?;
    Ok(())
}
