//! What a map fit reports: the residuals, the leave-out estimate of the map's error between
//! measured poses, the noise estimate and the gaps in the layout ([`FitReport`], [`Gap`]);
//! and why a fit is refused ([`MapError`]).

use super::Method;
use pkcal_core::{KinematicsError, Pose};

/// A place the measurements leave uncovered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gap {
    /// Centre of the gap (model pose), mm.
    pub at: Pose<2>,
    /// Distance from there to the nearest measured pose, mm.
    pub radius: f64,
    /// The typical distance between neighbouring measured poses, mm.
    pub typical: f64,
}

/// How well a map fits its measurements.
#[derive(Debug, Clone, PartialEq)]
pub struct FitReport {
    /// The method.
    pub method: Method,
    /// The smoothing parameters used, along x and along y (0: interpolation; the
    /// thin-plate spline has one, given twice).
    pub lambda: [f64; 2],
    /// Number of measured poses.
    pub samples: usize,
    /// RMS of the Euclidean difference between the map and the measurements, µm.
    pub residual_rms_um: f64,
    /// RMS of the error at measured poses left out of a refit, µm: an estimate of the
    /// map's error between measured poses (pessimistic, since the refit has fewer poses).
    pub leave_out_rms_um: f64,
    /// How the leave-out estimate was made.
    pub leave_out: String,
    /// The measurement noise per axis estimated from the residuals, σ̂² = RSS/(2(n − tr S)),
    /// µm; `None` for an interpolating fit (no degrees of freedom left).
    pub noise_um: Option<f64>,
    /// Places the measurements leave uncovered.
    pub gaps: Vec<Gap>,
}

/// Why a map cannot be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MapError {
    /// Too few measured poses.
    #[error("{method} needs at least {needed} measured poses, got {got}")]
    TooFew {
        /// The method.
        method: &'static str,
        /// How many it needs.
        needed: usize,
        /// How many there are.
        got: usize,
    },
    /// Measurements that are not a full grid (for `bicubic`).
    #[error("the measured poses are not a full grid ({detail}); use --method scattered for any layout")]
    NotAGrid {
        /// What is missing or extra.
        detail: String,
    },
    /// Two measured poses at the same model pose.
    #[error("measured poses {first} and {second} have the same command")]
    Duplicate {
        /// Index of the first, from 0.
        first: usize,
        /// Index of the second.
        second: usize,
    },
    /// The model cannot be evaluated at a measured command.
    #[error("measured pose {index}: {source}")]
    Kinematics {
        /// Index of the measurement, from 0.
        index: usize,
        /// The failure.
        source: KinematicsError,
    },
    /// A smoothing parameter that is negative or not finite.
    #[error("smoothing {0} must be a finite number ≥ 0")]
    BadSmoothing(f64),
    /// A layout of measured poses that spans no area (on a line, at one point) or holds a
    /// non-finite pose.
    #[error("{detail}")]
    Degenerate {
        /// What is degenerate, with the numbers.
        detail: String,
    },
    /// A linear system that cannot be solved (points on a line, for the thin-plate spline).
    #[error("the fit is singular: {0}")]
    Singular(&'static str),
}

impl FitReport {
    /// The report of a fit made without diagnostics (a map rebuilt from its file): the
    /// method, λ and the residual only; no leave-out estimate (NaN), noise or gaps.
    pub(super) fn without_diagnostics(
        method: Method,
        lambda: [f64; 2],
        samples: usize,
        residual_rms_um: f64,
    ) -> Self {
        Self {
            method,
            lambda,
            samples,
            residual_rms_um,
            leave_out_rms_um: f64::NAN,
            leave_out: String::new(),
            noise_um: None,
            gaps: Vec::new(),
        }
    }

    /// The expected error of the map between measured poses, µm: the leave-out RMS with
    /// the measurement noise it contains (2σ̂² for the Euclidean error) taken out.
    #[must_use]
    pub fn expected_accuracy_um(&self) -> f64 {
        let noise_sq = self.noise_um.map_or(0.0, |s| 2.0 * s * s);
        (self.leave_out_rms_um.powi(2) - noise_sq).max(0.0).sqrt()
    }
}

/// σ̂ per axis from the residual sum of squares (both components, mm²) and the trace of the
/// smoother, µm.
pub(super) fn noise_estimate(rss_mm2: f64, n: usize, trace: f64) -> Option<f64> {
    let dof = n as f64 - trace;
    (dof > 0.5 && trace < n as f64 - 0.5).then(|| (rss_mm2 / (2.0 * dof)).sqrt() * 1e3)
}
