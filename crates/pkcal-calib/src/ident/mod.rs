//! Generic parametric identification of any mechanism kind ([`pkcal_core::Kind`]): the
//! error parameters that best explain measurements of every kind a lab or an owner has,
//! each weighted by its own σ, and what the data could not determine.
//!
//! * [`Observation`]: a pose measured at a command (all or some coordinates, σ per
//!   coordinate, residuals in the kind's [`pkcal_core::Kind::pose_error`] chart), the
//!   same pose compared in command space (IK residuals: the command the model needs for
//!   the measured pose against the one given), or a distance between two effector
//!   positions (the first three pose coordinates, mm).
//! * [`identify`]: Levenberg–Marquardt on the weighted residuals (r/σ) with the analytic
//!   parameter Jacobian ([`pkcal_core::Mechanism::param_jacobian`]), over the free
//!   parameters of [`IdentOptions`] (free, fixed, tied, bounded, with a prior σ each).
//! * [`Identifiability`]: SVD of the weighted Jacobian with columns scaled by each
//!   parameter's `typical` error, its rank, a base set by QR with column pivoting, the
//!   unseen combinations named with the position error they can hide, standard errors on
//!   the base set (`None`, never 0, outside it), correlations and plain-words advice.
//!   Parameters outside the base set are not moved: they stay at their prior value.
//! * [`robust`]: gross errors found by a leave-one-out residual test with a robust (MAD)
//!   scale, refused, left out or down-weighted by Huber's loss.
//! * [`data_locks`]: what a linear delta's data cannot support whatever the rank says
//!   (tilt and scale from one height, arm lengths from heights alone), to hold.
//! * [`identify_with_frame`]: the instrument's frame ([`RigidFrame`]) fitted jointly, the
//!   gauge it shares with the machine ([`frame_gauge`]) given to the frame.

mod advice;
mod analysis;
mod frame;
mod frame_fit;
mod holdout;
mod locks;
mod observation;
mod options;
mod problem;
pub mod robust;
mod solve;

pub use analysis::{Combination, Identifiability, WEAK, analyse};
pub use frame::{FRAME_PARAMS, FrameKind, Framed, RigidFrame};
pub use frame_fit::{
    FrameFit, GaugeOverlap, frame_gauge, frame_std_errors, held_options, identify_with_frame,
};
pub use holdout::{HOLDOUT_MIN_TRAIN, HeldOut, held_out_check};
pub use locks::{DataLocks, ONE_HEIGHT_MM, data_locks};
pub use observation::Observation;
pub use options::{Bound, IdentOptions, Prior};
pub use solve::{Identified, ScaledJacobian, assess, identify, weighted_jacobian};

use pkcal_core::{InvalidModel, KinematicsError};

/// Why an identification could not run.
#[derive(Debug, thiserror::Error)]
pub enum IdentError {
    /// An option names a parameter the kind does not have, or is inconsistent.
    #[error("option `{option}`: {reason}")]
    Option {
        /// The option (`free`, `fix`, `tie`, `bounds`, `prior`).
        option: &'static str,
        /// What is wrong, naming the parameter and the value.
        reason: String,
    },
    /// An observation is unusable (σ not positive, no measured coordinate, …).
    #[error("observation {index} (from 0): {reason}")]
    Observation {
        /// Its index in the list given.
        index: usize,
        /// What is wrong and the value.
        reason: String,
    },
    /// The model could not be evaluated at an observation's command.
    #[error("observation {index} (from 0): {source}")]
    Kinematics {
        /// Its index in the list given.
        index: usize,
        /// The kinematic failure.
        source: KinematicsError,
    },
    /// The kind refused a parameter vector tried by the solver.
    #[error("the kind refused the parameters: {0}")]
    Model(#[from] InvalidModel),
    /// Levenberg–Marquardt stopped without converging.
    #[error("Levenberg–Marquardt did not converge ({reason}) after {evaluations} evaluations")]
    NoConvergence {
        /// The solver's termination reason.
        reason: String,
        /// Residual evaluations used.
        evaluations: usize,
    },
}
