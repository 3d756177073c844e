//! Compensation maps of any kind: the error samples of measurements against a model, the
//! map fitted to them (a tensor-product spline on a grid in at most 3 pose coordinates, or
//! a polyharmonic RBF on any layout in at most 6, [`crate::fit`]), a leave-out estimate of
//! its accuracy, compensated with by the core's solver (a [`Field`] is a
//! [`pkcal_core::ErrorField`]).
//!
//! A map is a forward error field e(ν) = p_measured − FK_model(q) over the nominal poses
//! ν = FK_ideal(q) (see [`pkcal_core::compensation`]), taken in the pose's own chart:
//! the compensation solves FK_model(q) + e(ν) = target coordinate by coordinate, so the
//! map must hold the chart's difference for that solve to land on the target. For the
//! Stewart platform that is the difference of the roll, pitch and yaw angles (wrapped to
//! ±180°), not the rotation vector of `pose_error`: the two agree to first order only at
//! zero orientation (at 5° of pitch they differ by 9 % of the error). Poses and errors are
//! in the pose axes' units (mm; degrees for angles). The RBF scales each unit group by
//! its own extent ([`crate::fit::rbf`]).

use pkcal_core::field::{Field, Kernel};
use pkcal_core::kind::Unit;
use pkcal_core::{Command, Kind, KindInfo, KinematicsError, Pose};

use crate::fit::{ErrorSample, FitError, Smoothing, fit_polyharmonic_grouped, fit_tensor_spline};

/// Per pose axis of a kind its unit group for the RBF's scaling (0: mm, 1: degrees,
/// 2: radians, 3: dimensionless).
#[must_use]
pub fn unit_groups<const M: usize>(info: &KindInfo) -> [usize; M] {
    core::array::from_fn(|d| match info.pose_axes.get(d).map(|a| a.unit) {
        Some(Unit::Degree) => 1,
        Some(Unit::Radian) => 2,
        Some(Unit::Dimensionless) => 3,
        _ => 0,
    })
}

/// The difference a − b in the pose chart of `info`'s axes: angles in degrees wrapped to
/// (−180°, 180°] (so that 179° against −179° is −2°, not 358°), other axes as they are.
#[must_use]
pub fn chart_difference<const M: usize>(info: &KindInfo, a: &Pose<M>, b: &Pose<M>) -> Pose<M> {
    let groups = unit_groups::<M>(info);
    Pose::<M>::from_fn(|d, _| {
        let raw = a[d] - b[d];
        match groups[d] {
            1 => wrap(raw, 180.0),
            2 => wrap(raw, core::f64::consts::PI),
            _ => raw,
        }
    })
}

/// `x` wrapped to (−half, half] by whole turns of 2·half.
fn wrap(x: f64, half: f64) -> f64 {
    if x > -half && x <= half {
        return x;
    }
    let turns = ((x + half) / (2.0 * half)).floor();
    let w = x - turns * 2.0 * half;
    if w <= -half { w + 2.0 * half } else { w }
}

/// The method of a map fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapMethod {
    /// A tensor-product cubic spline on a full rectilinear grid of nominal poses.
    Grid,
    /// A polyharmonic RBF (r² log r in 2-D, r³ otherwise) with a linear tail, any layout.
    Scattered,
}

impl MapMethod {
    /// The method's name in a map file (`tensor-spline`, `polyharmonic`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            MapMethod::Grid => "tensor-spline",
            MapMethod::Scattered => "polyharmonic",
        }
    }
}

/// The error samples of measurements (command, measured pose) against `model`: at
/// ν = FK_ideal(q), e = measured − FK_model(q) in the pose chart ([`chart_difference`]).
///
/// # Errors
/// The index (from 0) of the measurement whose command the model cannot place, with the
/// kinematic failure.
pub fn error_samples<K: Kind<N, M>, const N: usize, const M: usize>(
    model: &K,
    measurements: &[(Command<N>, Pose<M>)],
) -> Result<Vec<ErrorSample<M>>, (usize, KinematicsError)> {
    measurements
        .iter()
        .enumerate()
        .map(|(i, (q, measured))| {
            let nominal = model.ideal_forward(q).map_err(|e| (i, e))?;
            let predicted = model.forward(q).map_err(|e| (i, e))?;
            Ok(ErrorSample {
                nominal,
                error: chart_difference(K::INFO, measured, &predicted),
            })
        })
        .collect()
}

/// A fitted map and how well it does. Statistics in µm are over the position (mm) axes;
/// those in millidegrees over the angle axes (`None` for a kind without).
#[derive(Debug, Clone, PartialEq)]
pub struct MapFit<const M: usize> {
    /// The field.
    pub field: Field<M>,
    /// The method.
    pub method: MapMethod,
    /// λ per grid axis (grid) or per error component (scattered); 0: interpolation.
    pub lambda: [f64; M],
    /// How many samples were fitted.
    pub samples: usize,
    /// RMS of |field − sample| at the samples, µm.
    pub residual_rms_um: f64,
    /// RMS of |sample error| (the error without a map), µm.
    pub before_rms_um: f64,
    /// RMS of |field − sample| at every fifth sample, held out of a refit of the others,
    /// µm; `None` for a grid (a grid with nodes left out is no grid) or fewer than 20
    /// samples.
    pub leave_out_rms_um: Option<f64>,
    /// The angle axes' statistics (residual, before, leave-out), millidegrees.
    pub orientation_mdeg: Option<OrientationStats>,
}

/// A map's statistics over the angle axes, millidegrees (RMS of the norm over a, b, c).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientationStats {
    /// RMS of |field − sample| at the samples.
    pub residual_rms: f64,
    /// RMS of |sample error| (without a map).
    pub before_rms: f64,
    /// As [`MapFit::leave_out_rms_um`].
    pub leave_out_rms: Option<f64>,
}

/// Fewest samples for the leave-out estimate (every fifth held out).
const LEAVE_OUT_MIN: usize = 20;

fn fit_field<const M: usize>(
    samples: &[ErrorSample<M>],
    method: MapMethod,
    smoothing: Smoothing<M>,
    groups: [usize; M],
) -> Result<(Field<M>, [f64; M], f64), FitError> {
    Ok(match method {
        MapMethod::Grid => {
            let f = fit_tensor_spline(samples, smoothing)?;
            (Field::TensorSpline(f.spline), f.lambda, f.residual_rms)
        }
        MapMethod::Scattered => {
            let f = fit_polyharmonic_grouped(samples, Kernel::default_for(M), smoothing, groups)?;
            (Field::Polyharmonic(f.field), f.lambda, f.residual_rms)
        }
    })
}

/// RMS of the norm of the `group` axes of `values`, times `unit` (1e3: µm or mdeg).
fn rms_of<const M: usize>(values: impl Iterator<Item = Pose<M>>, groups: [usize; M], group: usize) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for v in values {
        sum += (0..M)
            .filter(|d| groups[*d] == group)
            .map(|d| v[d] * v[d])
            .sum::<f64>();
        n += 1;
    }
    (sum / n.max(1) as f64).sqrt() * 1e3
}

/// Fits a map to `samples` with `method` and `smoothing`, the pose axes in the unit
/// groups `groups` ([`unit_groups`]: all 0 for a kind in mm), and (scattered, ≥ 20
/// samples) estimates its accuracy between samples by refitting without every fifth one.
///
/// # Errors
/// [`FitError`] of the fit (too few samples, not a grid, a duplicate, …).
pub fn fit_map<const M: usize>(
    samples: &[ErrorSample<M>],
    method: MapMethod,
    smoothing: Smoothing<M>,
    groups: [usize; M],
) -> Result<MapFit<M>, FitError> {
    let (field, lambda, _) = fit_field(samples, method, smoothing, groups)?;
    let held_out = if method == MapMethod::Scattered && samples.len() >= LEAVE_OUT_MIN {
        let train: Vec<ErrorSample<M>> = samples
            .iter()
            .enumerate()
            .filter(|(i, _)| i % 5 != 0)
            .map(|(_, s)| *s)
            .collect();
        let (refit, _, _) = fit_field(&train, method, smoothing, groups)?;
        let held: Vec<Pose<M>> = samples
            .iter()
            .step_by(5)
            .map(|s| refit.error(&s.nominal) - s.error)
            .collect();
        Some(held)
    } else {
        None
    };
    let residuals: Vec<Pose<M>> = samples
        .iter()
        .map(|s| field.error(&s.nominal) - s.error)
        .collect();
    let stats = |group: usize| {
        (
            rms_of(residuals.iter().copied(), groups, group),
            rms_of(samples.iter().map(|s| s.error), groups, group),
            held_out
                .as_ref()
                .map(|h| rms_of(h.iter().copied(), groups, group)),
        )
    };
    let (residual_rms_um, before_rms_um, leave_out_rms_um) = stats(0);
    let orientation_mdeg = groups.contains(&1).then(|| {
        let (residual_rms, before_rms, leave_out_rms) = stats(1);
        OrientationStats {
            residual_rms,
            before_rms,
            leave_out_rms,
        }
    });
    Ok(MapFit {
        field,
        method,
        lambda,
        samples: samples.len(),
        residual_rms_um,
        before_rms_um,
        leave_out_rms_um,
        orientation_mdeg,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use pkcal_core::compensation::{PoseJacobian, compensate};
    use pkcal_core::{LinearDelta, Mechanism, Outside};

    fn delta_pair() -> (LinearDelta, LinearDelta) {
        let nominal = <LinearDelta as Kind<3, 3>>::default_machine();
        let mut p = vec![0.0; nominal.params().len()];
        let info = <LinearDelta as Kind<3, 3>>::INFO;
        for (name, v) in [
            ("radius_a", 0.3),
            ("arm_b", -0.2),
            ("endstop_c", 0.5),
            ("scale_a", 2e-3),
        ] {
            p[info.param_index(name).expect("a delta parameter")] = v;
        }
        let real = nominal.try_with_params(&p).expect("valid");
        (nominal, real)
    }

    /// A 6 × 6 × 4 grid of nominal poses inside the print radius (|x|, |y| ≤ r/√2).
    fn poses(nominal: &LinearDelta) -> Vec<Pose<3>> {
        let b = nominal.pose_bounds();
        let h = 0.6 * b[0][1];
        let region = [[-h, h], [-h, h], [b[2][0] + 10.0, b[2][0] + 110.0]];
        box_grid(&region, [6, 6, 4])
            .into_iter()
            .filter(|p| nominal.check_pose(p).is_ok())
            .collect()
    }

    fn box_grid(region: &[[f64; 2]; 3], n: [usize; 3]) -> Vec<Pose<3>> {
        let mut out = Vec::new();
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let t =
                        |a: usize, m: usize, r: [f64; 2]| r[0] + (r[1] - r[0]) * a as f64 / (m - 1) as f64;
                    out.push(Pose::<3>::new(
                        t(i, n[0], region[0]),
                        t(j, n[1], region[1]),
                        t(k, n[2], region[2]),
                    ));
                }
            }
        }
        out
    }

    #[test]
    fn a_delta_map_compensates_the_real_machine_between_its_nodes() {
        let (nominal, real) = delta_pair();
        let grid = poses(&nominal);
        assert_eq!(grid.len(), 144, "the grid lies inside the print radius");
        let data: Vec<(Command<3>, Pose<3>)> = grid
            .iter()
            .map(|p| {
                let q = nominal.ideal_inverse(p).expect("inside");
                (q, real.forward(&q).expect("reachable"))
            })
            .collect();
        let samples = error_samples(&nominal, &data).expect("placeable");
        for method in [MapMethod::Grid, MapMethod::Scattered] {
            let fit = fit_map(&samples, method, Smoothing::Off, [0; 3]).expect("fits");
            assert!(fit.residual_rms_um < 1e-6, "{method:?}: {}", fit.residual_rms_um);
            assert!(fit.before_rms_um > 100.0, "{}", fit.before_rms_um);
            let map = fit.field.clone();
            // Between the nodes: the centre of a grid cell.
            let target = (grid[0] + grid[6 + 1 + 36]) / 2.0;
            let q = compensate(&nominal, &map, &target, Outside::Refuse).expect("inside");
            let reached = real.forward(&q).expect("reachable");
            // The real error is smooth (curvature ~1e-6 /mm over 20 mm cells): a few µm.
            assert!(
                (reached - target).norm() < 5e-3,
                "{method:?}: {:?}",
                reached - target
            );
        }
        let scattered = fit_map(&samples, MapMethod::Scattered, Smoothing::Off, [0; 3]).expect("fits");
        let leave_out = scattered.leave_out_rms_um.expect("enough samples");
        assert!(leave_out < 0.1 * scattered.before_rms_um, "{leave_out}");
    }

    #[test]
    fn the_clamp_derivative_projects_onto_the_region() {
        let (nominal, real) = delta_pair();
        let grid = poses(&nominal);
        let data: Vec<(Command<3>, Pose<3>)> = grid
            .iter()
            .map(|p| {
                let q = nominal.ideal_inverse(p).expect("inside");
                (q, real.forward(&q).expect("reachable"))
            })
            .collect();
        let samples = error_samples(&nominal, &data).expect("placeable");
        let map = fit_map(&samples, MapMethod::Grid, Smoothing::Off, [0; 3])
            .expect("fits")
            .field;
        let inside = grid[50];
        assert_eq!(map.clamp_and_jacobian(&inside).1, PoseJacobian::<3>::identity());
        let beyond = Pose::<3>::new(1e3, inside.y, inside.z);
        let (c, j) = map.clamp_and_jacobian(&beyond);
        assert!(map.contains(&c));
        let expected = PoseJacobian::<3>::from_diagonal(&Pose::<3>::new(0.0, 1.0, 1.0));
        // The box's clamp is linear away from its faces: its derivative exactly.
        assert_eq!(j, expected);
    }
}
