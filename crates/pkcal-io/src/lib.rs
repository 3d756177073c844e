//! # pkcal-io
//!
//! The file formats of pkcal and their checks: machine files and scenario files (TOML).
//! Every refusal names the file, the line and column, the key and the value.
#![deny(missing_docs)]

mod error;
pub mod machine;
pub mod scenario;
mod spans;

pub use error::FormatError;
pub use machine::{machine_to_toml, parse_machine};
pub use scenario::{parse_scenario, scenario_to_toml};
