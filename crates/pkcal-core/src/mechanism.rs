//! The interface every mechanism implements, so that calibration, simulation and reports
//! stay generic: N actuators, an M-coordinate pose, P error parameters.

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::{DMatrix, SMatrix, SVector};

use crate::KinematicsError;
use crate::batch::BatchError;

/// Actuator inputs of a mechanism with N actuators, mm.
pub type Command<const N: usize> = SVector<f64, N>;
/// Pose of a mechanism's end effector with M coordinates, mm.
pub type Pose<const M: usize> = SVector<f64, M>;

/// Options of the Newton solve of the real machine's inverse kinematics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonOptions {
    /// Stop when |FK(q) − target| is at most this, mm.
    pub tolerance: f64,
    /// Give up after this many iterations.
    pub max_iterations: usize,
}

impl Default for NewtonOptions {
    fn default() -> Self {
        Self {
            tolerance: 1e-11,
            max_iterations: 30,
        }
    }
}

/// A parallel mechanism: its nominal (ideal) model, the real machine that its error
/// parameters describe, and its workspace.
///
/// The ideal model is what a controller computes with; the real model is the same
/// mechanism with manufacturing and assembly errors. Implementations are immutable values:
/// [`Mechanism::with_params`] returns a new model, as a calibration needs.
pub trait Mechanism<const N: usize, const M: usize>: Clone + Send + Sync {
    /// Names of the error parameters, in the order of [`Mechanism::params`].
    fn param_names(&self) -> &'static [&'static str];

    /// Current values of the error parameters (units as documented by the mechanism).
    fn params(&self) -> Vec<f64>;

    /// Whether every error parameter is zero: the real model is then the ideal one.
    fn is_nominal(&self) -> bool {
        self.params().iter().all(|p| *p == 0.0)
    }

    /// The same nominal mechanism with other error parameters.
    ///
    /// # Panics
    /// When `params.len()` differs from `param_names().len()`: a programming error.
    #[must_use]
    fn with_params(&self, params: &[f64]) -> Self;

    /// Ideal inverse kinematics: the command that puts the nominal mechanism at `pose`.
    /// Checks only the formula's domain, not the workspace (see [`Mechanism::check_pose`]),
    /// because calibration applies it to measured poses that may lie just outside.
    ///
    /// # Errors
    /// [`KinematicsError::Domain`] when the pose is beyond the formula's domain.
    fn ideal_inverse(&self, pose: &Pose<M>) -> Result<Command<N>, KinematicsError>;

    /// Ideal forward kinematics: the pose of the nominal mechanism at `command`.
    ///
    /// # Errors
    /// [`KinematicsError::Domain`] when the command is beyond the formula's domain.
    fn ideal_forward(&self, command: &Command<N>) -> Result<Pose<M>, KinematicsError>;

    /// ∂pose/∂command of the ideal model, an M×N matrix.
    ///
    /// # Errors
    /// As [`Mechanism::ideal_forward`], and [`KinematicsError::Singular`] at a singularity.
    fn ideal_jacobian(&self, command: &Command<N>) -> Result<SMatrix<f64, M, N>, KinematicsError>;

    /// Forward kinematics of the real machine that the error parameters describe.
    ///
    /// # Errors
    /// [`KinematicsError::CannotAssemble`] when the links cannot close.
    fn forward(&self, command: &Command<N>) -> Result<Pose<M>, KinematicsError>;

    /// [`Mechanism::forward`] of a batch: commands as N slices (one per actuator, structure
    /// of arrays) into poses as M slices. Every pose is bit-identical to the scalar call's;
    /// on a failure, the error is the scalar call's at the lowest failing index, and the
    /// poses before that index are written (those after it are unspecified).
    ///
    /// The default is the scalar loop; a mechanism overrides it with a faster kernel that
    /// keeps that contract (the scissor computes several poses at once, lane by lane).
    ///
    /// # Errors
    /// The first failing command, by index, with the error of [`Mechanism::forward`].
    ///
    /// # Panics
    /// When the slices differ in length (a programming error).
    fn forward_batch(
        &self,
        commands: [&[f64]; N],
        poses: [&mut [f64]; M],
    ) -> Result<(), BatchError<KinematicsError>> {
        crate::batch::forward_each(self, commands, poses)
    }

    /// [`Mechanism::forward_batch`] with commands and poses row by row, the layout of a
    /// row-major (n, N) array: `commands` holds n·N values (N a row), `poses` receives n·M
    /// (M a row); the same contract, with row indices.
    ///
    /// # Errors
    /// The first failing command, by index, with the error of [`Mechanism::forward`].
    ///
    /// # Panics
    /// When the lengths are not n·N and n·M for one n (a programming error).
    fn forward_rows(&self, commands: &[f64], poses: &mut [f64]) -> Result<(), BatchError<KinematicsError>> {
        crate::batch::forward_rows_each(self, commands, poses)
    }

    /// ∂pose/∂command of the real machine, an M×N matrix.
    ///
    /// # Errors
    /// As [`Mechanism::forward`], and [`KinematicsError::Singular`] at a singularity.
    fn jacobian(&self, command: &Command<N>) -> Result<SMatrix<f64, M, N>, KinematicsError>;

    /// ∂pose/∂parameters of the real machine, an M×P matrix (P = number of parameters),
    /// columns in the order of [`Mechanism::param_names`].
    ///
    /// # Errors
    /// As [`Mechanism::jacobian`].
    fn param_jacobian(&self, command: &Command<N>) -> Result<DMatrix<f64>, KinematicsError>;

    /// Whether a command is admissible (strokes, collisions, singularity margins).
    ///
    /// # Errors
    /// [`KinematicsError::OutsideWorkspace`] naming the first limit broken and by how much.
    fn check_command(&self, command: &Command<N>) -> Result<(), KinematicsError>;

    /// Whether every command of a batch given row by row (N values a row) passes
    /// [`Mechanism::check_command`], for a batch that checks its commands before
    /// [`Mechanism::forward_rows`]. The default checks row by row; a mechanism may
    /// override it with a branch-free version of the same test (the scissor does). `false`
    /// tells nothing of which row or limit: [`Mechanism::check_command`] words that.
    fn admits_command_rows(&self, commands: &[f64]) -> bool {
        commands.len() % N == 0
            && commands
                .chunks_exact(N)
                .all(|q| self.check_command(&Command::<N>::from_column_slice(q)).is_ok())
    }

    /// Whether a target pose lies in the nominal workspace.
    ///
    /// # Errors
    /// [`KinematicsError::OutsideWorkspace`] naming the first limit broken and by how much.
    fn check_pose(&self, pose: &Pose<M>) -> Result<(), KinematicsError>;

    /// Inverse kinematics of the real machine: Newton's method on [`Mechanism::forward`],
    /// started from the ideal inverse. Does not check the workspace.
    ///
    /// # Errors
    /// [`KinematicsError::NoConvergence`] with the iterations and the residual left, or the
    /// errors of the forward model and its Jacobian.
    fn inverse(&self, pose: &Pose<M>) -> Result<Command<N>, KinematicsError> {
        self.inverse_with(pose, NewtonOptions::default())
    }

    /// [`Mechanism::inverse`] with explicit solver options.
    ///
    /// # Errors
    /// As [`Mechanism::inverse`].
    fn inverse_with(&self, pose: &Pose<M>, options: NewtonOptions) -> Result<Command<N>, KinematicsError> {
        newton_inverse(self, pose, self.ideal_inverse(pose)?, options)
    }
}

/// Newton's method for `forward(q) = pose` from `start`, for square mechanisms (N = M) or
/// in the least-squares sense otherwise (Gauss–Newton through the pseudo-inverse).
///
/// # Errors
/// As [`Mechanism::inverse`].
pub fn newton_inverse<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    mechanism: &Mech,
    pose: &Pose<M>,
    start: Command<N>,
    options: NewtonOptions,
) -> Result<Command<N>, KinematicsError> {
    let mut q = start;
    let mut residual = f64::INFINITY;
    for _ in 0..=options.max_iterations {
        let r = mechanism.forward(&q)? - pose;
        residual = r.norm();
        if residual <= options.tolerance {
            return Ok(q);
        }
        q -= solve_square_or_least_squares(&mechanism.jacobian(&q)?, &r)?;
    }
    Err(KinematicsError::NoConvergence {
        solver: "Newton (real inverse kinematics)",
        iterations: options.max_iterations,
        residual,
        tolerance: options.tolerance,
    })
}

fn solve_square_or_least_squares<const N: usize, const M: usize>(
    j: &SMatrix<f64, M, N>,
    r: &SVector<f64, M>,
) -> Result<SVector<f64, N>, KinematicsError> {
    // JᵀJ is N×N; for a square J this is the Newton step, otherwise Gauss–Newton.
    let jtj = j.transpose() * j;
    match jtj.cholesky() {
        Some(chol) => Ok(chol.solve(&(j.transpose() * r))),
        // JᵀJ is not positive definite: its determinant is zero to working precision.
        None => Err(KinematicsError::Singular { determinant: 0.0 }),
    }
}
