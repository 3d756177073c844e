//! The float functions of a build without `std`, from `libm`.
//!
//! `core` has no `sqrt`, `sin`, `atan2`, ... on `f64` (they call the platform's libm, which
//! is part of std). This module is compiled only without the `std` feature: it gives `f64`
//! the same methods through the [`Float`] trait, so the code reads `x.sqrt()` in both
//! builds. With `std` the inherent methods of std are used, exactly as before (a std build's
//! results are bit for bit those of a build without this module); without `std` the results
//! come from `libm` and may differ from a std build in the last bits.

/// The methods of std's `f64` that `core` lacks, computed by `libm`.
pub(crate) trait Float: Sized {
    /// Square root.
    fn sqrt(self) -> Self;
    /// Sine, radians.
    fn sin(self) -> Self;
    /// Cosine, radians.
    fn cos(self) -> Self;
    /// Sine and cosine, radians.
    fn sin_cos(self) -> (Self, Self);
    /// Tangent, radians.
    fn tan(self) -> Self;
    /// Arcsine, radians.
    fn asin(self) -> Self;
    /// Arccosine, radians.
    fn acos(self) -> Self;
    /// Arctangent, radians.
    fn atan(self) -> Self;
    /// Four-quadrant arctangent of `self / x`, radians.
    fn atan2(self, x: Self) -> Self;
    /// Integer power.
    fn powi(self, n: i32) -> Self;
    /// Natural logarithm.
    fn ln(self) -> Self;
    /// `sqrt(self² + other²)` without undue overflow.
    fn hypot(self, other: Self) -> Self;
    /// Largest integer not above `self`.
    fn floor(self) -> Self;
    /// Nearest integer, halves away from zero.
    fn round(self) -> Self;
    /// Euclidean remainder (as std: `self % rhs`, made non-negative).
    fn rem_euclid(self, rhs: Self) -> Self;
}

impl Float for f64 {
    fn sqrt(self) -> f64 {
        libm::sqrt(self)
    }
    fn sin(self) -> f64 {
        libm::sin(self)
    }
    fn cos(self) -> f64 {
        libm::cos(self)
    }
    fn sin_cos(self) -> (f64, f64) {
        libm::sincos(self)
    }
    fn tan(self) -> f64 {
        libm::tan(self)
    }
    fn asin(self) -> f64 {
        libm::asin(self)
    }
    fn acos(self) -> f64 {
        libm::acos(self)
    }
    fn atan(self) -> f64 {
        libm::atan(self)
    }
    fn atan2(self, x: f64) -> f64 {
        libm::atan2(self, x)
    }
    fn powi(self, n: i32) -> f64 {
        libm::pow(self, f64::from(n))
    }
    fn ln(self) -> f64 {
        libm::log(self)
    }
    fn hypot(self, other: f64) -> f64 {
        libm::hypot(self, other)
    }
    fn floor(self) -> f64 {
        libm::floor(self)
    }
    fn round(self) -> f64 {
        libm::round(self)
    }
    fn rem_euclid(self, rhs: f64) -> f64 {
        let r = self % rhs;
        if r < 0.0 { r + rhs.abs() } else { r }
    }
}
