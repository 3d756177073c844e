//! # pkcal-sim
//!
//! Simulation for pkcal: a virtual instrument with seeded Gaussian noise
//! ([`instrument`]), target paths, grids and random targets ([`paths`]), and the
//! scenario of the paper's simulation with its run ([`scenario`]). No file I/O: scenario
//! files are read by `pkcal-io`.
#![deny(missing_docs)]

pub mod compare;
pub mod generic;
pub mod instrument;
pub mod montecarlo;
pub mod path_split;
pub mod paths;
pub mod physical;
pub mod reach;
pub mod scenario;
pub mod survey;

pub use instrument::{Instrument, VirtualInstrument};
pub use physical::{PhysicalMachine, Unmodelled};
pub use scenario::{
    Axis, PAPER_TABLE_1, PaperRow, PathResult, PathSpec, PathSummary, Scenario, SimulationError,
    SimulationResult, SimulationSummary, simulate, simulate_summary,
};
