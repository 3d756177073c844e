//! # pkcal-core
//!
//! The kinematics that a motion controller links: mechanism models behind one
//! [`Mechanism`] trait, their ideal and real kinematics with analytic Jacobians, their
//! workspaces, and (later) the application of a compensation map. No I/O, no allocation on
//! the kinematics paths, no dependency beyond `nalgebra`, `thiserror` and `libm` (plus `rayon`
//! and `serde` behind their features).
//!
//! Units: millimetres and radians.
//!
//! ```
//! use pkcal_core::{Mechanism, Pose, Scissor};
//! let machine = Scissor::paper_2015();
//! let target = Pose::<2>::new(350.0, 300.0);
//! machine.check_pose(&target)?;
//! let command = machine.inverse(&target)?; // the real machine's inverse kinematics
//! assert!((machine.forward(&command)? - target).norm() < 1e-10);
//! # Ok::<(), pkcal_core::KinematicsError>(())
//! ```
//!
//! Features: `std` (default) links the standard library; without it the crate is
//! `#![no_std]` with `alloc`, and the float functions come from `libm` (see the private
//! `math` module). `parallel` (implies `std`) adds the rayon batch kernels; `serde` (works
//! with `alloc` alone) the map file, version 2; `testing` the conformance suite.
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

extern crate alloc;

#[cfg(not(feature = "std"))]
mod math;
#[cfg(not(feature = "std"))]
mod prelude;

pub mod batch;
pub mod circle;
pub mod compensation;
pub mod delta;
mod error;
pub mod field;
pub mod kind;
mod mechanism;
pub mod registry;
pub mod scissor;
pub mod stewart;
#[cfg(any(test, feature = "testing"))]
pub mod testing;

pub use compensation::{BicubicField, CompensationError, ErrorField, Outside, ThinPlateField};
pub use delta::LinearDelta;
pub use error::{InvalidModel, KinematicsError, Limit, LimitViolation};
pub use kind::{Kind, KindInfo};
pub use mechanism::{Command, Mechanism, NewtonOptions, Pose, newton_inverse};
pub use nalgebra;
pub use registry::{AnyMachine, KINDS, find_kind};
pub use scissor::{ErrorParams, Geometry, Scissor};
pub use stewart::{ErrorParams as StewartErrors, Geometry as StewartGeometry, Stewart, pose_error};
