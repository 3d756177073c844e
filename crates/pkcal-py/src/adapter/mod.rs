//! The one place that calls pkcal's Rust APIs. Everything else in the binding speaks plain
//! Rust (`Vec<f64>`, strings, [`Failure`]) and Python; when a pkcal API changes, only this
//! module follows.
//!
//! A machine of any kind is a [`Machine`]: one enum arm per kind of pkcal's registry
//! (`pkcal_core::KINDS`). Adding a kind is one arm in [`Machine`], in its conversions and in
//! [`with_mechanism!`]; its axes, parameters, file format and default come from the
//! registry. The scissor's maps and identification are the CLI's (`maps`, `identify`);
//! the other kinds' are pkcal's generic layers (`nd_maps`, `nd_ident`, and `nd_robust`
//! for `identify` as the CLI runs it); the simulation,
//! plans and instrument are the scissor paper's (`sim`) and pkcal-sim's generic ones for
//! every kind (`kind_sim`).

pub mod files;
pub mod identify;
pub mod kind_sim;
pub mod kinematics;
pub mod machine;
pub mod maps;
pub mod nd_ident;
pub mod nd_maps;
pub mod nd_robust;
pub mod sim;

pub use files::{read_text, write_atomic};
use pkcal_core::{AnyMachine, LinearDelta, Scissor, Stewart};

/// A machine of one of the registered kinds (`pkcal_core::KINDS`), with its error
/// parameters.
#[derive(Debug, Clone, PartialEq)]
// As pkcal's `AnyMachine`: a machine is built once and borrowed; boxing the large kinds would
// hide the concrete type from the generic code `with_mechanism!` calls.
#[allow(clippy::large_enum_variant)]
pub enum Machine {
    /// The scissor mechanism of Li et al. (2015): 2 sliders, planar pose.
    Scissor(Scissor),
    /// A linear delta: 3 carriages, pose (x, y, z).
    LinearDelta(LinearDelta),
    /// A Stewart platform: 6 legs, pose (x, y, z and three angles).
    Stewart(Stewart),
}

impl Machine {
    /// The machine as pkcal's registry holds it.
    #[must_use]
    pub fn to_any(&self) -> AnyMachine {
        match self {
            Machine::Scissor(m) => AnyMachine::Scissor(*m),
            Machine::LinearDelta(m) => AnyMachine::LinearDelta(*m),
            Machine::Stewart(m) => AnyMachine::Stewart(*m),
        }
    }

    /// A machine from pkcal's registry.
    #[must_use]
    pub fn from_any(machine: AnyMachine) -> Machine {
        match machine {
            AnyMachine::Scissor(m) => Machine::Scissor(m),
            AnyMachine::LinearDelta(m) => Machine::LinearDelta(m),
            AnyMachine::Stewart(m) => Machine::Stewart(m),
        }
    }
}

/// Runs `$body` with `$m` bound to the concrete mechanism of a [`Machine`].
macro_rules! with_mechanism {
    ($machine:expr, $m:ident => $body:expr) => {
        match $machine {
            $crate::adapter::Machine::Scissor($m) => $body,
            $crate::adapter::Machine::LinearDelta($m) => $body,
            $crate::adapter::Machine::Stewart($m) => $body,
        }
    };
}
pub(crate) use with_mechanism;

/// What went wrong, sorted by the Python exception it becomes. Messages are the CLI's.
#[derive(Debug, Clone, PartialEq)]
pub enum Failure {
    /// A file or text that cannot be parsed (TOML, JSON, CSV): file, line, column, key.
    Format(String),
    /// A map file that cannot be used (digest, version, another machine).
    MapFile(String),
    /// Geometry or error parameters that do not describe a physical machine.
    InvalidModel(String),
    /// A row of a batch failed in the kinematics (`row` from 0).
    Kinematics {
        /// The first failing row, from 0 (`None` for a single computation).
        row: Option<usize>,
        /// The message.
        message: String,
    },
    /// A target could not be compensated (`row` from 0).
    Compensation {
        /// The first failing row, from 0.
        row: Option<usize>,
        /// The message.
        message: String,
    },
    /// A fit or identification that fails or is refused.
    Calibration(String),
    /// A simulation that cannot run.
    Simulation(String),
    /// A file that cannot be read or written.
    Io(String),
    /// An argument that is not acceptable (a bad name or option value).
    Argument(String),
}

impl Failure {
    /// The message, whatever the exception it becomes.
    #[must_use]
    pub fn message(&self) -> &str {
        match self {
            Failure::Format(m)
            | Failure::MapFile(m)
            | Failure::InvalidModel(m)
            | Failure::Calibration(m)
            | Failure::Simulation(m)
            | Failure::Io(m)
            | Failure::Argument(m)
            | Failure::Kinematics { message: m, .. }
            | Failure::Compensation { message: m, .. } => m,
        }
    }
}

/// The registered kinds' canonical names, in registry order.
#[must_use]
pub fn kind_names() -> Vec<&'static str> {
    pkcal_core::KINDS.iter().map(|k| k.name).collect()
}

/// Resolves a kind name or alias to its canonical name.
///
/// # Errors
/// [`Failure::Argument`] listing the known kinds (pkcal's message).
pub fn canonical_kind(kind: &str) -> Result<&'static str, Failure> {
    pkcal_core::find_kind(kind)
        .map(|info| info.name)
        .map_err(|e| Failure::Argument(e.to_string()))
}

/// An error with its causes, one line, as the CLI prints it (`error: a: b: c`).
#[must_use]
pub fn chain(e: &dyn std::error::Error) -> String {
    let causes = core::iter::successors(Some(e), |c| c.source());
    pkcal_io::error_line(causes.map(ToString::to_string))
}

/// Refuses a number that is not finite at an output boundary, as the CLI does.
///
/// # Errors
/// [`Failure::Calibration`] naming the quantity.
pub fn finite(what: &str, value: f64) -> Result<f64, Failure> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Failure::Calibration(format!(
            "internal error: {what} is {value}; nothing was written"
        )))
    }
}
