//! The outcome of a simulation of any kind: statistics of the pose errors before and
//! after calibration, per pose axis and for the position norm, with the failures by cause.

use pkcal_calib::ComponentStats;
use pkcal_core::kind::{KindInfo, Unit};
use pkcal_core::{CompensationError, KinematicsError, Pose};
use serde::Serialize;

/// Statistics of |error| along one pose axis (or of the position norm).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AxisStats {
    /// The axis's name (`x`, `a`), or `position` for the Euclidean norm of the position axes.
    pub axis: String,
    /// The unit of the figures: `um` (positions) or `deg` (angles).
    pub unit: &'static str,
    /// Largest |error|.
    pub max: f64,
    /// Mean |error|.
    pub mean: f64,
    /// Root mean square.
    pub rms: f64,
}

impl AxisStats {
    fn of(axis: &str, unit: &'static str, values: impl IntoIterator<Item = f64>) -> Self {
        let s = ComponentStats::of(values);
        Self {
            axis: axis.to_owned(),
            unit,
            max: s.max,
            mean: s.mean,
            rms: s.rms,
        }
    }
}

/// Poses that gave no error figure, by cause.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Failures {
    /// The calibration itself failed: every target after calibration counts here.
    pub not_calibrated: usize,
    /// The compensation needed the map outside the measured region.
    pub outside_map: usize,
    /// The compensation's Newton solve did not converge.
    pub no_convergence: usize,
    /// A kinematic failure: the pose or the command is outside the machine's limits, or
    /// the real machine's forward kinematics failed.
    pub unreachable: usize,
}

impl Failures {
    /// All failures.
    #[must_use]
    pub fn total(&self) -> usize {
        self.not_calibrated + self.outside_map + self.no_convergence + self.unreachable
    }

    pub(super) fn count(&mut self, e: &CompensationError) {
        match e {
            CompensationError::OutsideRegion { .. } => self.outside_map += 1,
            CompensationError::NoConvergence { .. } => self.no_convergence += 1,
            _ => self.unreachable += 1,
        }
    }

    pub(super) fn count_kinematics(&mut self, _: &KinematicsError) {
        self.unreachable += 1;
    }
}

/// The error over a set of poses: per axis and for the position norm.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ErrorSummary {
    /// Poses with an error figure.
    pub evaluated: usize,
    /// Poses without one, by cause.
    pub failures: Failures,
    /// Per pose axis, in the kind's axis order.
    pub axes: Vec<AxisStats>,
    /// The Euclidean norm over the position (mm) axes, µm.
    pub position: AxisStats,
}

impl ErrorSummary {
    /// The summary of pose errors `errors` (axis units) of a kind `info`.
    #[must_use]
    pub fn of<const M: usize>(info: &KindInfo, errors: &[Pose<M>], failures: Failures) -> Self {
        let axes = info
            .pose_axes
            .iter()
            .enumerate()
            .map(|(k, a)| {
                let (unit, factor) = scale(a.unit);
                AxisStats::of(a.name, unit, errors.iter().map(|e| e[k] * factor))
            })
            .collect();
        let positions: Vec<usize> = (0..M)
            .filter(|k| info.pose_axes.get(*k).is_some_and(|a| a.unit == Unit::Millimetre))
            .collect();
        let norms = errors
            .iter()
            .map(|e| positions.iter().map(|k| e[*k] * e[*k]).sum::<f64>().sqrt() * 1e3);
        Self {
            evaluated: errors.len(),
            failures,
            axes,
            position: AxisStats::of("position", "um", norms),
        }
    }
}

/// The unit of a figure and the factor from the axis's unit.
fn scale(unit: Unit) -> (&'static str, f64) {
    match unit {
        Unit::Millimetre => ("um", 1e3),
        Unit::Radian => ("deg", 180.0 / core::f64::consts::PI),
        _ => ("deg", 1.0),
    }
}

/// One set of poses (the held-out targets, or a path), before and after calibration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SetResult {
    /// `held-out` or the path's name.
    pub name: String,
    /// How many poses.
    pub points: usize,
    /// The error commanding the nominal model's inverse kinematics.
    pub before: ErrorSummary,
    /// The error commanding the calibration.
    pub after: ErrorSummary,
}

/// The outcome of [`super::run`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KindResult {
    /// The scenario's name.
    pub scenario: String,
    /// The kind's name.
    pub kind: &'static str,
    /// The calibration method (`map (bicubic)`, `identify`, …).
    pub method: String,
    /// The instrument's σ per pose axis (axis units; `null` for an axis not measured).
    pub sigma: Vec<Option<f64>>,
    /// Poses measured (the plan's admissible poses).
    pub measured_poses: usize,
    /// Readings taken (poses × repeats).
    pub readings: usize,
    /// Distances measured between pairs of effector positions.
    pub distances: usize,
    /// Why the calibration failed, if it did (every target after it is then a failure).
    pub calibration_failure: Option<String>,
    /// The held-out targets, then each path.
    pub sets: Vec<SetResult>,
    /// The bed error of a scenario with a warped `[bed]`, after an identification.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bed: Option<super::BedResult>,
}
