//! Gross errors among measurements (a tracker reading off, a swapped row), found by a
//! local test that scales: each measurement's forward error is predicted from its k
//! nearest neighbours by a least-squares quadratic, and the residual is studentized by the
//! prediction's own error (the leave-one-out prediction variance σ²(1 + h₀), σ estimated
//! from the neighbours' residuals). Where the field is steep the neighbours' fit is poor
//! too, so the test widens there instead of calling good data gross.
//!
//! Cost: O(n log n) for n measurements (bucketed neighbour search and a fixed-size fit per
//! measurement), memory O(n).
//!
//! [`find_outliers`] is the scissor's (2-D commands, 2-D poses); [`find_pose_outliers`]
//! is the same test for any kind (N-D commands, M-D poses, angles compared in the kind's
//! pose-error chart), used by `calibrate` for the linear delta and the Stewart platform.

mod fdist;
mod kdtree;
mod local_fit;
mod local_nd;
mod lstsq;
mod neighbours;
mod poses;
#[cfg(test)]
mod poses_tests;
#[cfg(test)]
mod tests;

pub use poses::{ANGLE_RESOLUTION_DEG, PoseOutlier, QUADRATIC_DOF, find_pose_outliers};

use crate::maps::Sample;
use local_fit::{f2_critical, predict};
use neighbours::{Buckets, bounding_box};
use pkcal_core::{KinematicsError, Mechanism, Pose};

/// A measurement that disagrees with the others: a gross error (a tracker reading off, a
/// swapped row).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outlier {
    /// Index of the measurement, from 0.
    pub index: usize,
    /// Distance between the measurement and what its neighbours predict there, mm.
    pub residual: f64,
    /// The position the neighbouring measurements predict for this command, mm.
    pub predicted: Pose<2>,
}

/// Why measurements cannot be checked.
#[derive(Debug, thiserror::Error)]
pub enum OutlierError {
    /// The model cannot place a command.
    #[error("measurement {} (counting from 1): the model cannot place its command", index + 1)]
    Kinematics {
        /// Index of the measurement, from 0.
        index: usize,
        /// The kinematic failure.
        source: KinematicsError,
    },
    /// A non-finite value.
    #[error("measurement {} (from 1): {what} is not finite", index + 1)]
    NotFinite {
        /// Index of the measurement, from 0.
        index: usize,
        /// Which value.
        what: &'static str,
    },
    /// More measurements than the memory budget allows.
    #[error(
        "{count} measurements cannot be checked for gross errors: at most {MAX_MEASUREMENTS} \
         fit in the {} MiB this check may use ({BYTES_PER_MEASUREMENT} bytes each)",
        MEMORY_BUDGET >> 20
    )]
    TooMany {
        /// The number of measurements given.
        count: usize,
    },
}

/// Neighbours each measurement is predicted from.
pub const NEIGHBOURS: usize = 20;

/// Probability that a data set of good measurements (Gaussian noise, a field the local
/// quadratic represents) raises any alarm: the per-measurement level is this over n
/// (Bonferroni).
pub const FALSE_ALARM_RATE: f64 = 1e-6;

/// A resolution below which no residual is called gross, mm: 0.1 µm, a tenth of what
/// the best laser trackers resolve (it keeps noise-free data, whose local misfit is all
/// there is, from being judged against a spread of zero).
pub const RESOLUTION: f64 = 1e-4;

/// Memory the check may use, bytes (1 GiB).
pub const MEMORY_BUDGET: usize = 1 << 30;

/// Bytes the check needs per measurement (coordinates, errors, buckets, results), an upper
/// bound.
pub const BYTES_PER_MEASUREMENT: usize = 160;

/// The most measurements the check accepts: [`MEMORY_BUDGET`] / [`BYTES_PER_MEASUREMENT`].
pub const MAX_MEASUREMENTS: usize = MEMORY_BUDGET / BYTES_PER_MEASUREMENT;

/// Finds gross errors among measurements: each measurement is compared with the
/// prediction of its [`NEIGHBOURS`] nearest neighbours (in the map's coordinates scaled to
/// the unit square, a local quadratic trimmed of neighbours that disagree), studentized by
/// that prediction's error; one beyond the F(2, 2ν) critical value at level
/// [`FALSE_ALARM_RATE`] / n is gross. Works for any layout, grids included.
///
/// # Errors
/// [`OutlierError`] for a command the model cannot place, a non-finite value, or more
/// than [`MAX_MEASUREMENTS`] measurements (refused before anything is allocated).
pub fn find_outliers<Mech: Mechanism<2, 2>>(
    model: &Mech,
    samples: &[Sample],
) -> Result<Vec<Outlier>, OutlierError> {
    if samples.len() > MAX_MEASUREMENTS {
        return Err(OutlierError::TooMany { count: samples.len() });
    }
    if samples.len() <= NEIGHBOURS {
        return Ok(Vec::new());
    }
    let (coordinates, errors) = model_errors(model, samples)?;
    let found = flag(&unit_square(&coordinates), &errors);
    Ok(found
        .into_iter()
        .map(|(index, predicted_error)| Outlier {
            index,
            residual: (errors[index] - predicted_error).norm(),
            // measured = FK_model + e, so the prediction is FK_model + ê.
            predicted: samples[index].measured - errors[index] + predicted_error,
        })
        .collect())
}

/// Map coordinates ν = FK_ideal(q) and forward errors e = p_measured − FK_model(q).
fn model_errors<Mech: Mechanism<2, 2>>(
    model: &Mech,
    samples: &[Sample],
) -> Result<(Vec<Pose<2>>, Vec<Pose<2>>), OutlierError> {
    let mut coordinates = Vec::with_capacity(samples.len());
    let mut errors = Vec::with_capacity(samples.len());
    for (index, s) in samples.iter().enumerate() {
        if !s.measured.iter().all(|v| v.is_finite()) {
            return Err(OutlierError::NotFinite {
                index,
                what: "the measured position",
            });
        }
        let fail = |source| OutlierError::Kinematics { index, source };
        coordinates.push(model.ideal_forward(&s.command).map_err(fail)?);
        errors.push(s.measured - model.forward(&s.command).map_err(fail)?);
    }
    Ok((coordinates, errors))
}

/// Coordinates scaled per axis to [0, 1] (an axis without extent is left at 0).
fn unit_square(points: &[Pose<2>]) -> Vec<Pose<2>> {
    let (lo, hi) = bounding_box(points);
    let extent = (hi - lo).map(|d| if d > 0.0 { d } else { 1.0 });
    points.iter().map(|p| (p - lo).component_div(&extent)).collect()
}

/// The gross errors among `errors` at `points`, with the error their neighbours predict.
fn flag(points: &[Pose<2>], errors: &[Pose<2>]) -> Vec<(usize, Pose<2>)> {
    let buckets = Buckets::new(points);
    let level = FALSE_ALARM_RATE / points.len() as f64;
    (0..points.len())
        .filter_map(|i| {
            let near = buckets.nearest(i, NEIGHBOURS);
            let reach = near.last().map_or(1.0, |k| (points[*k] - points[i]).norm());
            let offsets: Vec<Pose<2>> = near.iter().map(|k| (points[*k] - points[i]) / reach).collect();
            let local: Vec<Pose<2>> = near.iter().map(|k| errors[*k]).collect();
            let p = predict(&offsets, &local, errors[i], level, RESOLUTION * RESOLUTION)?;
            (p.statistic > f2_critical(2.0 * p.dof as f64, level)).then_some((i, p.error))
        })
        .collect()
}
