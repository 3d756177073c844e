//! # pkcal-io
//!
//! The file formats of pkcal and their checks: machine and scenario files (TOML), pose,
//! command and measurement files (CSV), compensation maps (JSON).
//! Every refusal names the file, the line and column, the key and the value.
#![deny(missing_docs)]

mod error;
pub mod frame;
pub mod kind_scenario;
pub mod kind_tolerances;
pub mod limits;
pub mod machine;
pub mod machine_file;
pub mod map;
pub mod points;
pub mod samples;
pub mod scenario;
mod spans;
pub mod survey;
pub mod table;
pub mod tolerances;

pub use error::{FormatError, escape_controls};
pub use machine::{machine_to_toml, parse_machine};
pub use scenario::{parse_scenario, scenario_to_toml};
