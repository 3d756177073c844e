//! Compensation maps from measurements: the forward error field
//! e = p_measured − FK_model(q_commanded), fitted over the workspace so that it is valid
//! between measured poses, not only at them.
//!
//! - [`Method::Bicubic`]: measurements on a grid of model poses; a tensor-product cubic
//!   spline with not-a-knot ends (exact for cubics, O(h⁴) everywhere).
//! - [`Method::Scattered`]: any layout; a thin-plate spline.
//!
//! Noisy measurements are smoothed: on a grid by a discrete smoothing spline (the
//! Whittaker–Henderson smoother, a second-difference penalty along each axis), scattered by
//! a regularised thin-plate spline; the parameter λ is chosen by generalised
//! cross-validation under [`Smoothing::Auto`]. Both splines are written here because no
//! well-kept crate offers smoothing tensor splines or regularised thin-plate splines with
//! GCV on nalgebra.
//!
//! The module is split by concern:
//! - this file: the inputs ([`Sample`], [`Method`], [`Smoothing`]), the fitted field
//!   ([`FittedField`]) and the entry points [`fit_map`] and [`rebuild_map`];
//! - `report`: what a fit reports ([`FitReport`], [`Gap`]) and why it fails ([`MapError`]);
//! - `grid`: the bicubic fit on a grid, its spline slope operator and the eigenbasis
//!   smoother with its GCV search ([`GridFitter`]);
//! - `scattered`: the thin-plate fit on any layout, with its convex hull, spread check
//!   and gap search.

mod grid;
mod report;
mod scattered;

pub use grid::{GridFitter, GridLambda, spline_slope_operator};
pub use report::{FitReport, Gap, MapError};
pub use scattered::convex_hull;

use grid::fit_bicubic;
use pkcal_core::compensation::PoseJacobian;
use pkcal_core::{BicubicField, Command, ErrorField, Mechanism, Pose, ThinPlateField};
use scattered::fit_scattered;

/// One measured pose: the command run and the mean of its readings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The command, mm.
    pub command: Command<2>,
    /// The measured position (mean of the readings), mm.
    pub measured: Pose<2>,
}

/// How a map is fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Tensor-product bicubic spline on a grid of measured poses.
    Bicubic,
    /// Thin-plate spline on any layout.
    Scattered,
}

impl Method {
    /// `"bicubic"` or `"scattered"`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Method::Bicubic => "bicubic",
            Method::Scattered => "scattered",
        }
    }
}

/// The smoothing of a fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Smoothing {
    /// λ chosen by generalised cross-validation.
    Auto,
    /// No smoothing: the map interpolates the measurements.
    Off,
    /// A given λ ≥ 0.
    Value(f64),
    /// Given λ along x and along y (a grid); the thin-plate spline takes the first.
    Axes([f64; 2]),
}

/// A fitted map: one of the two field kinds.
#[derive(Debug, Clone, PartialEq)]
pub enum FittedField {
    /// A bicubic field.
    Bicubic(BicubicField),
    /// A thin-plate field.
    ThinPlate(ThinPlateField),
}

impl ErrorField<2> for FittedField {
    fn error(&self, u: &Pose<2>) -> Pose<2> {
        match self {
            FittedField::Bicubic(f) => f.error(u),
            FittedField::ThinPlate(f) => f.error(u),
        }
    }
    fn error_and_jacobian(&self, u: &Pose<2>) -> (Pose<2>, PoseJacobian<2>) {
        match self {
            FittedField::Bicubic(f) => f.error_and_jacobian(u),
            FittedField::ThinPlate(f) => f.error_and_jacobian(u),
        }
    }
    fn contains(&self, u: &Pose<2>) -> bool {
        match self {
            FittedField::Bicubic(f) => f.contains(u),
            FittedField::ThinPlate(f) => f.contains(u),
        }
    }
    fn clamp(&self, u: &Pose<2>) -> Pose<2> {
        match self {
            FittedField::Bicubic(f) => f.clamp(u),
            FittedField::ThinPlate(f) => f.clamp(u),
        }
    }
    fn clamp_and_jacobian(&self, u: &Pose<2>) -> (Pose<2>, PoseJacobian<2>) {
        match self {
            FittedField::Bicubic(f) => f.clamp_and_jacobian(u),
            FittedField::ThinPlate(f) => f.clamp_and_jacobian(u),
        }
    }
}

/// Nominal poses ν = FK_ideal(q) of the samples' commands (the map's coordinates) and
/// their forward errors against the model, e = p_measured − FK_model(q).
fn model_errors<Mech: Mechanism<2, 2>>(
    model: &Mech,
    samples: &[Sample],
) -> Result<Vec<(Pose<2>, Pose<2>)>, MapError> {
    samples
        .iter()
        .enumerate()
        .map(|(index, s)| {
            let fail = |source| MapError::Kinematics { index, source };
            let nu = model.ideal_forward(&s.command).map_err(fail)?;
            let p = model.forward(&s.command).map_err(fail)?;
            Ok((nu, s.measured - p))
        })
        .collect()
}

/// Fits a compensation map to measurements.
///
/// `model` is the controller's model (the nominal machine, or an identified one).
///
/// # Errors
/// [`MapError`] naming what is wrong with the measurements.
pub fn fit_map<Mech: Mechanism<2, 2>>(
    model: &Mech,
    samples: &[Sample],
    method: Method,
    smoothing: Smoothing,
) -> Result<(FittedField, FitReport), MapError> {
    fit(model, samples, method, smoothing, true)
}

/// Rebuilds a map from its stored measurements and smoothing parameters, without the
/// diagnostics of a calibration (leave-out refits, noise estimate, gaps): what loading a
/// map file needs. The report holds the method, λ and the residual RMS only.
///
/// # Errors
/// As [`fit_map`].
pub fn rebuild_map<Mech: Mechanism<2, 2>>(
    model: &Mech,
    samples: &[Sample],
    method: Method,
    lambda: [f64; 2],
) -> Result<(FittedField, FitReport), MapError> {
    fit(model, samples, method, Smoothing::Axes(lambda), false)
}

fn fit<Mech: Mechanism<2, 2>>(
    model: &Mech,
    samples: &[Sample],
    method: Method,
    smoothing: Smoothing,
    diagnostics: bool,
) -> Result<(FittedField, FitReport), MapError> {
    let given = match smoothing {
        Smoothing::Value(v) => vec![v],
        Smoothing::Axes(v) => v.to_vec(),
        Smoothing::Auto | Smoothing::Off => vec![],
    };
    if let Some(v) = given.into_iter().find(|v| !(v.is_finite() && *v >= 0.0)) {
        return Err(MapError::BadSmoothing(v));
    }
    let data = model_errors(model, samples)?;
    match method {
        Method::Bicubic => fit_bicubic(&data, smoothing, diagnostics),
        Method::Scattered => fit_scattered(&data, smoothing, diagnostics),
    }
}

fn rms_um(diffs: impl Iterator<Item = Pose<2>>) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for d in diffs {
        sum += d.norm_squared();
        n += 1;
    }
    if n == 0 {
        0.0
    } else {
        (sum / n as f64).sqrt() * 1e3
    }
}

#[cfg(test)]
mod tests;

pub use crate::outliers::{Outlier, find_outliers};
