//! Fitting error fields (a grid in 1 to 3 dimensions, scattered in 1 to 6) from (nominal pose ν, error e) samples:
//!
//! - [`grid`]: a tensor-product cubic spline ([`pkcal_core::field::TensorSpline`]) on a
//!   full rectilinear grid, smoothed along each axis by a Whittaker–Henderson smoother
//!   (third-difference penalty) whose λ per axis is chosen by generalised
//!   cross-validation in the penalty eigenbases; with no smoothing it interpolates the
//!   grid values by a not-a-knot spline.
//! - [`rbf`]: a polyharmonic RBF with a linear tail ([`pkcal_core::field::Polyharmonic`])
//!   on any layout, regularised per error component with λ chosen by GCV from one
//!   eigen-decomposition of the kernel matrix on the tail's orthogonal complement.
//!
//! Poses and errors are mm. The fitted fields are what `pkcal_core` evaluates; nothing
//! here is needed to load them again.

pub mod grid;
pub mod rbf;

#[cfg(test)]
mod test_support;
#[cfg(test)]
mod tests_grid;
#[cfg(test)]
mod tests_rbf;
#[cfg(test)]
mod tests_rbf6;
#[cfg(test)]
mod tests_scissor;
#[cfg(test)]
mod tests_stewart;

use pkcal_core::Pose;
use pkcal_core::field::FieldError;

pub use grid::{GridFit, TensorFitter, fit_tensor_spline};
pub use rbf::{RbfFit, RbfFitter, fit_polyharmonic, fit_polyharmonic_grouped};

/// One sample of an error field: the nominal pose ν where it was measured and the error
/// e = p_measured − FK_model(q) there, mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorSample<const M: usize> {
    /// The nominal pose ν, mm.
    pub nominal: Pose<M>,
    /// The error e, mm.
    pub error: Pose<M>,
}

/// The smoothing of a fit: per grid axis for a tensor spline, per error component for a
/// polyharmonic field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Smoothing<const M: usize> {
    /// λ chosen by generalised cross-validation.
    Auto,
    /// No smoothing: the field interpolates the samples.
    Off,
    /// Given values λ ≥ 0 (dimensionless for the grid; in scaled coordinates for the RBF).
    Given([f64; M]),
}

/// Why a field cannot be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FitError {
    /// Too few samples.
    #[error("{method} in {dimension} dimensions needs at least {needed} samples, got {got} ({why})")]
    TooFew {
        /// The method.
        method: &'static str,
        /// The field's dimension.
        dimension: usize,
        /// How many it needs.
        needed: usize,
        /// How many there are.
        got: usize,
        /// Why that many.
        why: &'static str,
    },
    /// Samples that are not a full rectilinear grid.
    #[error("the samples are not a full grid: {0}; use the polyharmonic fit for any layout")]
    NotAGrid(String),
    /// Two samples at the same pose.
    #[error("samples {first} and {second} (from 0) are at the same pose")]
    Duplicate {
        /// Index of the first.
        first: usize,
        /// Index of the second.
        second: usize,
    },
    /// Samples that span fewer dimensions than the field.
    #[error(
        "the sample poses span only {span} of the {dimension} dimensions ({shape}); a linear tail cannot be fitted"
    )]
    Degenerate {
        /// The dimension of their affine hull.
        span: usize,
        /// The field's dimension.
        dimension: usize,
        /// What that looks like.
        shape: &'static str,
    },
    /// A value that is not a finite number.
    #[error("sample {index} (from 0) has a coordinate that is not a finite number")]
    NotFinite {
        /// Index of the sample.
        index: usize,
    },
    /// A smoothing parameter that is negative or not finite.
    #[error("smoothing {0} must be a finite number ≥ 0")]
    BadSmoothing(f64),
    /// A linear system that cannot be solved.
    #[error("the fit is singular: {0}")]
    Singular(String),
    /// The fitted parts do not make a field (a bug if it happens: reported, not hidden).
    #[error(transparent)]
    Field(#[from] FieldError),
}

/// An error unless every sample is finite and every given λ is finite and ≥ 0.
fn check_inputs<const M: usize>(samples: &[ErrorSample<M>], smoothing: Smoothing<M>) -> Result<(), FitError> {
    if let Some(index) = samples
        .iter()
        .position(|s| !s.nominal.iter().chain(s.error.iter()).all(|v| v.is_finite()))
    {
        return Err(FitError::NotFinite { index });
    }
    match smoothing {
        Smoothing::Given(l) => match l.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
            Some(v) => Err(FitError::BadSmoothing(*v)),
            None => Ok(()),
        },
        Smoothing::Auto | Smoothing::Off => Ok(()),
    }
}

/// The first pair of samples closer than `tol`, mm.
fn find_duplicate<const M: usize>(samples: &[ErrorSample<M>], tol: f64) -> Option<(usize, usize)> {
    (0..samples.len()).find_map(|i| {
        (i + 1..samples.len())
            .find(|j| (samples[i].nominal - samples[*j].nominal).norm() <= tol)
            .map(|j| (i, j))
    })
}

/// RMS of the Euclidean difference between a field and the samples, mm.
fn residual_rms<const M: usize>(samples: &[ErrorSample<M>], field: impl Fn(&Pose<M>) -> Pose<M>) -> f64 {
    let sum: f64 = samples
        .iter()
        .map(|s| (field(&s.nominal) - s.error).norm_squared())
        .sum();
    (sum / samples.len().max(1) as f64).sqrt()
}
