//! # pkcal-calib
//!
//! Calibration of parallel mechanisms, generic over [`pkcal_core::Mechanism`]:
//! the paper's pointwise non-parametric compensation ([`nonparametric`]) and the
//! statistics of position errors ([`stats`]). No I/O.
#![deny(missing_docs)]

pub mod design;
pub mod fit;
pub mod ident;
pub mod identify;
pub mod mapping;
pub mod maps;
pub mod nonparametric;
pub mod outliers;
pub mod plausibility;
pub mod stats;

pub use nonparametric::{Iteration, IterationOptions, Stop, correct, iterate};
pub use stats::{ComponentStats, ComponentSummary, ErrorMoments, ErrorStats, ErrorSummary};
