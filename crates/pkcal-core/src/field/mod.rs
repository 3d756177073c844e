//! Error fields as a controller evaluates them: a tensor-product cubic spline on a
//! rectilinear grid in 1 to 3 dimensions ([`TensorSpline`]) and a polyharmonic radial
//! basis function with a linear tail on any layout in 1 to 6 dimensions ([`Polyharmonic`]:
//! the Stewart platform's pose `x, y, z, a, b, c`, for which a grid is out of reach).
//!
//! Both are plain data: public constructors validate what they are given (lengths,
//! finiteness, sorted knots, a convex region) and return a [`FieldError`], never panic.
//! Evaluation of the error e(u) and of its derivative ∂e/∂u (an M×M matrix, row: error
//! component, column: pose coordinate) allocates nothing. Poses and errors are mm.
//!
//! With the `serde` feature both (de)serialise through their plain data forms
//! ([`TensorSplineData`], [`PolyharmonicData`]), validated on the way in, and
//! `file::MapFile` (feature `serde`) is the self-describing map file (format version 2) that stores the
//! fitted coefficients, so that loading one needs no fit and evaluates bit for bit as at
//! fit time.

mod rbf;
mod region;
mod spline;

#[cfg(feature = "serde")]
pub mod file;

#[cfg(test)]
mod tests;

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::SMatrix;

use crate::Pose;
use crate::compensation::ErrorField;

pub use rbf::{Kernel, Polyharmonic, PolyharmonicData};
pub use region::{HULL_TOLERANCE, Region, RegionData};
pub use spline::{TensorSpline, TensorSplineData};

/// The largest dimension of a field (a polyharmonic one): poses of up to 6 coordinates.
pub const MAX_DIMENSION: usize = 6;

/// The largest dimension of a tensor-product spline: a grid in more dimensions is out of
/// reach (7 nodes per axis in 6-D would be 117,649 poses to measure).
pub const MAX_GRID_DIMENSION: usize = 3;

/// Why the parts of a field do not make one.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FieldError {
    /// A dimension outside 1 ..= [`MAX_DIMENSION`].
    #[error("fields have 1 to {MAX_DIMENSION} dimensions, not {0}")]
    Dimension(usize),
    /// A tensor-product spline of a dimension outside 1 ..= [`MAX_GRID_DIMENSION`].
    #[error(
        "tensor-product splines have 1 to {MAX_GRID_DIMENSION} dimensions, not {0} (a grid in {0}-D is out of reach: use a polyharmonic field)"
    )]
    GridDimension(usize),
    /// A list of the wrong length.
    #[error("`{what}` has {got} entries where {expected} are needed")]
    Length {
        /// What the list is.
        what: &'static str,
        /// The length needed.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A value that is not a finite number.
    #[error("`{what}` entry {index} (from 0) is {value}, not a finite number")]
    NotFinite {
        /// What the list is.
        what: &'static str,
        /// Index of the value, from 0, in the flattened list.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A knot vector that is not a clamped cubic one.
    #[error("knots of axis {axis} (from 0): {detail}")]
    Knots {
        /// The axis, from 0.
        axis: usize,
        /// What is wrong.
        detail: String,
    },
    /// Any other part that is out of its domain (a scale, a region).
    #[error("{0}")]
    Invalid(String),
}

/// Index of the first value that is not finite, with the value.
fn first_non_finite(values: impl IntoIterator<Item = f64>) -> Option<(usize, f64)> {
    values.into_iter().enumerate().find(|(_, v)| !v.is_finite())
}

/// An error unless every value is finite.
fn check_finite(what: &'static str, values: impl IntoIterator<Item = f64>) -> Result<(), FieldError> {
    match first_non_finite(values) {
        Some((index, value)) => Err(FieldError::NotFinite { what, index, value }),
        None => Ok(()),
    }
}

/// An error unless `got == expected`.
fn check_length(what: &'static str, expected: usize, got: usize) -> Result<(), FieldError> {
    if got == expected {
        Ok(())
    } else {
        Err(FieldError::Length { what, expected, got })
    }
}

/// An error unless 1 ≤ M ≤ [`MAX_DIMENSION`].
fn check_dimension<const M: usize>() -> Result<(), FieldError> {
    if (1..=MAX_DIMENSION).contains(&M) {
        Ok(())
    } else {
        Err(FieldError::Dimension(M))
    }
}

/// An error unless 1 ≤ M ≤ [`MAX_GRID_DIMENSION`].
fn check_grid_dimension<const M: usize>() -> Result<(), FieldError> {
    check_dimension::<M>()?;
    if M <= MAX_GRID_DIMENSION {
        Ok(())
    } else {
        Err(FieldError::GridDimension(M))
    }
}

/// One of the two field kinds, as a loaded map holds it.
#[derive(Debug, Clone, PartialEq)]
pub enum Field<const M: usize> {
    /// A tensor-product cubic spline.
    TensorSpline(TensorSpline<M>),
    /// A polyharmonic RBF.
    Polyharmonic(Polyharmonic<M>),
}

impl<const M: usize> Field<M> {
    /// The error at model pose `u`, mm (outside the region: the field's extension).
    #[inline]
    #[must_use]
    pub fn error(&self, u: &Pose<M>) -> Pose<M> {
        match self {
            Field::TensorSpline(f) => f.error(u),
            Field::Polyharmonic(f) => f.error(u),
        }
    }

    /// ∂e/∂u at `u` (row: error component, column: pose coordinate), dimensionless.
    #[inline]
    #[must_use]
    pub fn jacobian(&self, u: &Pose<M>) -> SMatrix<f64, M, M> {
        match self {
            Field::TensorSpline(f) => f.jacobian(u),
            Field::Polyharmonic(f) => f.jacobian(u),
        }
    }

    /// Whether `u` lies in the region where the field interpolates measurements.
    #[must_use]
    pub fn contains(&self, u: &Pose<M>) -> bool {
        match self {
            Field::TensorSpline(f) => f.contains(u),
            Field::Polyharmonic(f) => f.contains(u),
        }
    }

    /// The point of the region nearest to `u` (itself when inside), mm.
    #[must_use]
    pub fn clamp(&self, u: &Pose<M>) -> Pose<M> {
        match self {
            Field::TensorSpline(f) => f.clamp(u),
            Field::Polyharmonic(f) => f.clamp(u),
        }
    }

    /// The error at `u` (mm) and ∂e/∂u there, in one evaluation.
    #[inline]
    #[must_use]
    pub fn error_and_jacobian(&self, u: &Pose<M>) -> (Pose<M>, SMatrix<f64, M, M>) {
        match self {
            Field::TensorSpline(f) => f.error_and_jacobian(u),
            Field::Polyharmonic(f) => f.error_and_jacobian(u),
        }
    }

    /// [`Field::clamp`] and its derivative ∂clamp/∂u (dimensionless): the identity inside,
    /// the projection onto the face or edge `u` is clamped to, zero at a corner.
    #[must_use]
    pub fn clamp_and_jacobian(&self, u: &Pose<M>) -> (Pose<M>, SMatrix<f64, M, M>) {
        match self {
            Field::TensorSpline(f) => f.clamp_and_jacobian(u),
            Field::Polyharmonic(f) => f.clamp_and_jacobian(u),
        }
    }
}

/// A loaded field is what [`crate::compensation::compensate`] applies: a map file of
/// version 2 compensates with no other type.
impl<const M: usize> ErrorField<M> for Field<M> {
    fn error(&self, u: &Pose<M>) -> Pose<M> {
        Field::error(self, u)
    }

    fn error_and_jacobian(&self, u: &Pose<M>) -> (Pose<M>, SMatrix<f64, M, M>) {
        Field::error_and_jacobian(self, u)
    }

    fn contains(&self, u: &Pose<M>) -> bool {
        Field::contains(self, u)
    }

    fn clamp(&self, u: &Pose<M>) -> Pose<M> {
        Field::clamp(self, u)
    }

    fn clamp_and_jacobian(&self, u: &Pose<M>) -> (Pose<M>, SMatrix<f64, M, M>) {
        Field::clamp_and_jacobian(self, u)
    }
}
