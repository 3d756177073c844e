//! # pkcal-io
//!
//! The file formats of pkcal and their checks: machine and scenario files (TOML), pose,
//! command and measurement files (CSV), compensation maps (JSON).
//! Every refusal names the file, the line and column, the key and the value.
//!
//! Features (both on by default): `sim`, the scenario and tolerance files
//! ([`scenario`], [`tolerances`]; they build `pkcal-sim` types), and `calib`, the frame
//! files ([`frame`], [`rigid_frame`]), writing a version-1 map from a fit and rebuilding its field on
//! loading ([`map::load_map`]; they need `pkcal-calib`). Without them the crate reads and
//! writes the other formats with `pkcal-core` alone, and pulls in neither the simulator,
//! the calibration code nor rayon.
#![deny(missing_docs)]

mod error;
#[cfg(feature = "calib")]
pub mod frame;
#[cfg(all(feature = "sim", feature = "calib"))]
pub mod ident_options;
pub mod input;
#[cfg(feature = "sim")]
pub mod kind_scenario;
#[cfg(feature = "sim")]
pub mod kind_tolerances;
pub mod limits;
pub mod machine;
pub mod machine_file;
pub mod map;
pub mod points;
#[cfg(feature = "calib")]
pub mod rigid_frame;
pub mod samples;
#[cfg(feature = "sim")]
pub mod scenario;
mod spans;
pub mod survey;
pub mod table;
#[cfg(feature = "sim")]
pub mod tolerances;

pub use error::{FormatError, error_line, escape_controls, excerpt};
pub use machine::{machine_to_toml, parse_machine};
#[cfg(feature = "sim")]
pub use scenario::{parse_scenario, scenario_to_toml};
