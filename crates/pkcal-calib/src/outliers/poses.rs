//! Gross errors among measured poses of any kind (a delta's x, y, z; a Stewart platform's
//! x, y, z and three angles), by the scissor's local test in N dimensions: each
//! measurement's forward error e = pose_error(measured, FK_model(q)) (the kind's
//! pose-error chart: a rotation vector in degrees for the Stewart platform) is predicted
//! from its nearest neighbours in command space by a least-squares polynomial per pose
//! coordinate, trimmed of neighbours that disagree, and the residual is studentized by
//! the prediction's own error, per group of axes that share a unit (positions in mm,
//! angles in degrees): F(m, m ν) at level [`FALSE_ALARM_RATE`] / (n · groups).
//!
//! The polynomial is quadratic where the data allow it (at least
//! [`QUADRATIC_DOF`] + terms neighbours: 24 for the delta's 3 commands, 42 for the
//! Stewart's 6), else linear (12 and 21); fewer measurements than that are not tested.
//! Cost: O(n log n) for n measurements (a k-d tree and a fixed-size fit per measurement).

use pkcal_core::kind::Unit;
use pkcal_core::{Command, Kind, Pose};

use super::kdtree::KdTree;
use super::local_nd::{Degree, Group, Judged, predict};
use super::{FALSE_ALARM_RATE, MAX_MEASUREMENTS, OutlierError, RESOLUTION};
use crate::outliers::fdist::f_critical;

/// Residual degrees of freedom of a local fit before trimming: the neighbours are this
/// many more than the polynomial's terms (the scissor's 20 neighbours of 6 terms).
pub const QUADRATIC_DOF: usize = 14;

/// An angle's resolution, degrees: below it no angular residual is called gross (a tenth
/// of the 0.001° the best six-degree-of-freedom probes resolve).
pub const ANGLE_RESOLUTION_DEG: f64 = 1e-4;

/// A measured pose that disagrees with its neighbours.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseOutlier<const M: usize> {
    /// Index of the measurement, from 0.
    pub index: usize,
    /// Measured error less the error its neighbours predict, per pose axis, in the kind's
    /// pose-error chart (mm; degrees of rotation vector for angles).
    pub residual: Pose<M>,
    /// The error (measured against the model, pose-error chart) the neighbours predict.
    pub predicted_error: Pose<M>,
    /// |residual| over the position (mm) axes, mm.
    pub position_mm: f64,
    /// |residual| over the angle axes, degrees (`None` for a kind without angles).
    pub orientation_deg: Option<f64>,
    /// √F of the group of axes farthest beyond its threshold, in local σ.
    pub statistic: f64,
    /// That group's threshold √F(m, m ν; α), in local σ.
    pub threshold: f64,
}

/// The groups of pose axes sharing a unit, with their resolution floors.
fn groups_of(info: &pkcal_core::KindInfo) -> Vec<(Unit, Group)> {
    let mut out: Vec<(Unit, Group)> = Vec::new();
    for (k, a) in info.pose_axes.iter().enumerate() {
        match out.iter_mut().find(|(u, _)| *u == a.unit) {
            Some((_, g)) => g.axes.push(k),
            None => {
                let floor = match a.unit {
                    Unit::Degree => ANGLE_RESOLUTION_DEG,
                    Unit::Radian => ANGLE_RESOLUTION_DEG.to_radians(),
                    _ => RESOLUTION,
                };
                out.push((
                    a.unit,
                    Group {
                        axes: vec![k],
                        floor2: floor * floor,
                    },
                ));
            }
        }
    }
    out
}

/// The local polynomial and neighbour count for `n` measurements in `dims` command
/// dimensions; `None` when too few to test.
fn design(n: usize, dims: usize) -> Option<(Degree, usize)> {
    [Degree::Quadratic, Degree::Linear]
        .into_iter()
        .map(|d| (d, d.terms(dims) + QUADRATIC_DOF.min(2 * d.terms(dims))))
        .find(|(_, k)| *k < n)
}

/// Finds gross errors among measured poses `data` (command, measured pose) of a machine
/// whose model is `model`: see the module's doc. The outliers come in index order.
///
/// # Errors
/// [`OutlierError`] for a command the model cannot place, a non-finite value, or more
/// than [`MAX_MEASUREMENTS`] measurements (refused before anything is allocated).
pub fn find_pose_outliers<K: Kind<N, M>, const N: usize, const M: usize>(
    model: &K,
    data: &[(Command<N>, Pose<M>)],
) -> Result<Vec<PoseOutlier<M>>, OutlierError> {
    if data.len() > MAX_MEASUREMENTS {
        return Err(OutlierError::TooMany { count: data.len() });
    }
    let errors = pose_errors(model, data)?;
    let Some((degree, k)) = design(data.len(), N) else {
        return Ok(Vec::new());
    };
    let points = unit_cube(data);
    let tree = KdTree::new(&points);
    let groups: Vec<Group> = groups_of(K::INFO).into_iter().map(|(_, g)| g).collect();
    let level = FALSE_ALARM_RATE / (data.len() * groups.len()) as f64;
    let mut found = Vec::new();
    for i in 0..data.len() {
        let near = tree.nearest(i, k);
        let reach = near
            .last()
            .map_or(1.0, |j| distance(&points[*j], &points[i]))
            .max(f64::MIN_POSITIVE);
        let offsets: Vec<Vec<f64>> = near
            .iter()
            .map(|j| (0..N).map(|d| (points[*j][d] - points[i][d]) / reach).collect())
            .collect();
        let local: Vec<Vec<f64>> = near.iter().map(|j| errors[*j].as_slice().to_vec()).collect();
        if let Some(j) = predict(&offsets, &local, errors[i].as_slice(), &groups, degree, level)
            && let Some(o) = judge(i, &errors[i], &j, &groups, K::INFO, level)
        {
            found.push(o);
        }
    }
    Ok(found)
}

/// The outlier at `index` when a group's statistic exceeds its critical value.
fn judge<const M: usize>(
    index: usize,
    own: &Pose<M>,
    j: &Judged,
    groups: &[Group],
    info: &pkcal_core::KindInfo,
    level: f64,
) -> Option<PoseOutlier<M>> {
    let (statistic, threshold) = groups
        .iter()
        .zip(&j.statistics)
        .map(|(g, f)| {
            let m = g.axes.len();
            (f.sqrt(), f_critical(m, m * j.dof, level).sqrt())
        })
        .max_by(|a, b| (a.0 / a.1).total_cmp(&(b.0 / b.1)))?;
    if statistic <= threshold {
        return None;
    }
    let predicted_error = Pose::<M>::from_fn(|a, _| j.error[a]);
    let residual = own - predicted_error;
    let norm_of = |unit: Unit| {
        let axes = info.pose_axes.iter().zip(residual.iter());
        let sq: f64 = axes.filter(|(a, _)| a.unit == unit).map(|(_, r)| r * r).sum();
        sq.sqrt()
    };
    let angles = info.pose_axes.iter().any(|a| a.unit == Unit::Degree);
    Some(PoseOutlier {
        index,
        residual,
        predicted_error,
        position_mm: norm_of(Unit::Millimetre),
        orientation_deg: angles.then(|| norm_of(Unit::Degree)),
        statistic,
        threshold,
    })
}

fn distance<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    (0..N).map(|d| (a[d] - b[d]).powi(2)).sum::<f64>().sqrt()
}

/// Forward errors e = pose_error(measured, FK_model(q)), each value checked finite.
fn pose_errors<K: Kind<N, M>, const N: usize, const M: usize>(
    model: &K,
    data: &[(Command<N>, Pose<M>)],
) -> Result<Vec<Pose<M>>, OutlierError> {
    data.iter()
        .enumerate()
        .map(|(index, (q, measured))| {
            if !q.iter().all(|v| v.is_finite()) {
                return Err(OutlierError::NotFinite {
                    index,
                    what: "the command",
                });
            }
            if !measured.iter().all(|v| v.is_finite()) {
                return Err(OutlierError::NotFinite {
                    index,
                    what: "the measured pose",
                });
            }
            let at = model
                .forward(q)
                .map_err(|source| OutlierError::Kinematics { index, source })?;
            Ok(model.pose_error(measured, &at))
        })
        .collect()
}

/// Commands scaled per axis to [0, 1] (an axis without extent is left at 0).
fn unit_cube<const N: usize, const M: usize>(data: &[(Command<N>, Pose<M>)]) -> Vec<[f64; N]> {
    let mut lo = [f64::INFINITY; N];
    let mut hi = [f64::NEG_INFINITY; N];
    for (q, _) in data {
        for d in 0..N {
            lo[d] = lo[d].min(q[d]);
            hi[d] = hi[d].max(q[d]);
        }
    }
    data.iter()
        .map(|(q, _)| {
            core::array::from_fn(|d| {
                let extent = hi[d] - lo[d];
                if extent > 0.0 {
                    (q[d] - lo[d]) / extent
                } else {
                    0.0
                }
            })
        })
        .collect()
}
