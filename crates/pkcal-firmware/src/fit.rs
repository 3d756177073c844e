//! The firmware model's best fit to a real machine: the 10 values every delta firmware
//! takes (R; the three tower angles, arm lengths and endstops) chosen so that the real
//! machine, driven by the firmware's own kinematics, strays least from where it is told to
//! go over the print volume.
//!
//! What is minimised: pose differences, in mm. For each sample pose p of the print volume
//! the firmware commands q = fw.ideal_inverse(p) and the real machine reaches
//! real.forward(q); the residual is real.forward(q) − p. The sum of squares over all
//! samples is minimised by Levenberg–Marquardt with the analytic Jacobian
//! J_real(q) · ∂q/∂(firmware values). The residual error reported (max and RMS of |e|, µm)
//! is over the same samples.
//!
//! Samples: a hexagonal polar grid of the disc of `print_radius` (the centre and rings of
//! 6k points) at evenly spaced heights from `minimum_z_position` to Klipper's `limit_z`
//! (where the print radius starts to taper), or to [`FitOptions::z_max`].

use pkcal_core::delta::{Geometry, GeometrySpec};
use pkcal_core::nalgebra::{DMatrix, DVector, Vector3};
use pkcal_core::{Command, LinearDelta, Mechanism, Pose};

use crate::ExportError;

/// The firmware values in the fit's order: R, θa, θb, θc (degrees), La, Lb, Lc, ea, eb, ec.
pub const FIT_NAMES: [&str; 10] = [
    "delta_radius",
    "angle_a",
    "angle_b",
    "angle_c",
    "arm_length_a",
    "arm_length_b",
    "arm_length_c",
    "position_endstop_a",
    "position_endstop_b",
    "position_endstop_c",
];

/// Where and how hard to fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Rings of the polar grid (ring k has 6k points at k/rings of the print radius).
    pub rings: usize,
    /// Heights sampled (at least 2).
    pub levels: usize,
    /// The highest sampled z, mm; `None`: Klipper's `limit_z` (capped at `max_z`).
    pub z_max: Option<f64>,
    /// Levenberg–Marquardt iterations at most.
    pub max_iterations: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            rings: 6,
            levels: 5,
            z_max: None,
            max_iterations: 100,
        }
    }
}

/// The fitted firmware geometry and what it leaves.
#[derive(Debug, Clone, PartialEq)]
pub struct FirmwareFit {
    /// The firmware's geometry: the fitted 10 values; print radius, minimum arm angle and
    /// minimum z from the machine's nominal geometry.
    pub geometry: Geometry,
    /// The largest position error left over the samples, µm.
    pub max_error_um: f64,
    /// The RMS position error left over the samples, µm.
    pub rms_error_um: f64,
    /// The largest position error of the unfitted nominal geometry, µm (for comparison).
    pub nominal_max_error_um: f64,
    /// Sample poses used.
    pub samples: usize,
    /// Levenberg–Marquardt iterations taken.
    pub iterations: usize,
}

/// The sample poses of the print volume (see the module's doc), mm; only poses the nominal
/// geometry admits are kept.
#[must_use]
pub fn sample_poses(geometry: &Geometry, options: &FitOptions) -> Vec<Pose<3>> {
    let radius = geometry.max_xy();
    let z0 = geometry.min_z();
    let z1 = options
        .z_max
        .unwrap_or_else(|| geometry.limit_z())
        .min(geometry.max_z());
    let levels = options.levels.max(2);
    let rings = options.rings.max(1);
    let mut out = Vec::new();
    for l in 0..levels {
        let z = z0 + (z1 - z0) * l as f64 / (levels - 1) as f64;
        out.push(Pose::<3>::new(0.0, 0.0, z));
        for k in 1..=rings {
            let r = radius * k as f64 / rings as f64;
            for j in 0..6 * k {
                let a = core::f64::consts::TAU * j as f64 / (6 * k) as f64;
                out.push(Pose::<3>::new(r * a.cos(), r * a.sin(), z));
            }
        }
    }
    out.retain(|p| geometry.check_position(p, 0.0).is_ok());
    out
}

/// The 10 firmware values of a geometry.
fn values_of(spec: &GeometrySpec) -> [f64; 10] {
    let [ta, tb, tc] = spec.tower_angle_deg;
    let [la, lb, lc] = spec.arm_length;
    let [ea, eb, ec] = spec.position_endstop;
    [spec.delta_radius, ta, tb, tc, la, lb, lc, ea, eb, ec]
}

fn spec_of(values: &[f64], base: &GeometrySpec) -> GeometrySpec {
    GeometrySpec {
        delta_radius: values[0],
        tower_angle_deg: [values[1], values[2], values[3]],
        arm_length: [values[4], values[5], values[6]],
        position_endstop: [values[7], values[8], values[9]],
        ..*base
    }
}

/// The firmware's carriage command at pose p and its derivatives by the 10 values:
/// qᵢ = eᵢ + sqrt(Lᵢ² − R²) − z − sᵢ, sᵢ = sqrt(Lᵢ² − (x − R cos θᵢ)² − (y − R sin θᵢ)²).
fn command_and_derivatives(v: &[f64], p: &Pose<3>) -> Option<(Command<3>, [[f64; 10]; 3])> {
    let r = v[0];
    let mut q = Command::<3>::zeros();
    let mut d = [[0.0; 10]; 3];
    for i in 0..3 {
        let (sin, cos) = v[1 + i].to_radians().sin_cos();
        let arm = v[4 + i];
        let (u, w) = (p.x - r * cos, p.y - r * sin);
        let s2 = arm * arm - u * u - w * w;
        let rise2 = arm * arm - r * r;
        if !(s2 > 0.0 && rise2 > 0.0) {
            return None;
        }
        let (s, rise) = (s2.sqrt(), rise2.sqrt());
        q[i] = v[7 + i] + rise - p.z - s;
        d[i][0] = -r / rise - (u * cos + w * sin) / s;
        d[i][1 + i] = -r * (w * cos - u * sin) / s * core::f64::consts::PI / 180.0;
        d[i][4 + i] = arm / rise - arm / s;
        d[i][7 + i] = 1.0;
    }
    Some((q, d))
}

/// Residuals (3 per sample, mm) and, when asked, their Jacobian by the 10 values.
fn residuals(
    real: &LinearDelta,
    v: &[f64],
    poses: &[Pose<3>],
    jacobian: Option<&mut DMatrix<f64>>,
) -> Option<DVector<f64>> {
    let mut r = DVector::zeros(3 * poses.len());
    let mut jac = jacobian;
    for (k, p) in poses.iter().enumerate() {
        let (q, dq) = command_and_derivatives(v, p)?;
        let reached = real.forward(&q).ok()?;
        let e: Vector3<f64> = reached - p;
        r.fixed_rows_mut::<3>(3 * k).copy_from(&e);
        if let Some(j) = jac.as_deref_mut() {
            let jr = real.jacobian(&q).ok()?;
            for row in 0..3 {
                for col in 0..10 {
                    j[(3 * k + row, col)] = (0..3).map(|i| jr[(row, i)] * dq[i][col]).sum();
                }
            }
        }
    }
    Some(r)
}

fn error_figures(r: &DVector<f64>) -> (f64, f64) {
    let norms: Vec<f64> = r
        .as_slice()
        .chunks(3)
        .map(|e| e.iter().map(|x| x * x).sum::<f64>().sqrt())
        .collect();
    let max = norms.iter().copied().fold(0.0, f64::max);
    let rms = (norms.iter().map(|n| n * n).sum::<f64>() / norms.len().max(1) as f64).sqrt();
    (max * 1e3, rms * 1e3)
}

fn unreachable_sample(real: &LinearDelta, v: &[f64], poses: &[Pose<3>]) -> ExportError {
    let p = poses
        .iter()
        .find(|p| {
            command_and_derivatives(v, p)
                .and_then(|(q, _)| real.forward(&q).ok())
                .is_none()
        })
        .copied()
        .unwrap_or_else(Pose::<3>::zeros);
    ExportError::Fit {
        reason: format!(
            "the real machine cannot follow the firmware model at ({:.3}, {:.3}, {:.3}) mm",
            p.x, p.y, p.z
        ),
    }
}

/// One Levenberg–Marquardt step from `v` with damping `lambda`: the new values, or `None`
/// when the damped normal equations are singular.
fn lm_step(j: &DMatrix<f64>, r: &DVector<f64>, v: &[f64; 10], lambda: f64) -> Option<[f64; 10]> {
    let jtj = j.transpose() * j;
    let mut a = jtj.clone();
    for i in 0..10 {
        a[(i, i)] += lambda * jtj[(i, i)].max(1e-12);
    }
    let g = j.transpose() * r;
    let delta = a.cholesky()?.solve(&(-g));
    Some(core::array::from_fn(|i| v[i] + delta[i]))
}

/// Fits the firmware model to `real` over its print volume (see the module's doc). A
/// machine with no errors is returned as it is, with zero error.
///
/// # Errors
/// [`ExportError::Fit`] when there are fewer than 4 admissible sample poses, when the real
/// machine cannot reach a pose the firmware commands, or when the fitted values are not a
/// valid geometry.
pub fn fit_firmware(real: &LinearDelta, options: &FitOptions) -> Result<FirmwareFit, ExportError> {
    let nominal = *real.geometry();
    let poses = sample_poses(&nominal, options);
    if poses.len() < 4 {
        return Err(ExportError::Fit {
            reason: format!("only {} sample poses lie in the print volume", poses.len()),
        });
    }
    let base = *nominal.spec();
    let mut v = values_of(&base);
    let mut j = DMatrix::zeros(3 * poses.len(), 10);
    let mut r =
        residuals(real, &v, &poses, Some(&mut j)).ok_or_else(|| unreachable_sample(real, &v, &poses))?;
    let nominal_max_error_um = error_figures(&r).0;
    let (mut cost, mut lambda, mut iterations) = (r.norm_squared(), 1e-3, 0);
    while iterations < options.max_iterations && !real.is_nominal() {
        iterations += 1;
        let Some(trial) = lm_step(&j, &r, &v, lambda) else {
            lambda *= 10.0;
            continue;
        };
        let mut trial_j = DMatrix::zeros(3 * poses.len(), 10);
        match residuals(real, &trial, &poses, Some(&mut trial_j)) {
            Some(trial_r) if trial_r.norm_squared() <= cost => {
                let gain = cost - trial_r.norm_squared();
                (v, r, j, cost) = (trial, trial_r, trial_j, cost - gain);
                lambda = (lambda / 10.0).max(1e-12);
                if gain <= 1e-15 * cost.max(1e-30) || cost < 1e-24 {
                    break;
                }
            }
            _ => lambda *= 10.0,
        }
        if lambda > 1e12 {
            break;
        }
    }
    let geometry = Geometry::new(&spec_of(&v, &base)).map_err(|e| ExportError::Fit {
        reason: format!("the fitted firmware geometry is invalid: {e}"),
    })?;
    let (max_error_um, rms_error_um) = error_figures(&r);
    Ok(FirmwareFit {
        geometry,
        max_error_um,
        rms_error_um,
        nominal_max_error_um,
        samples: poses.len(),
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_derivatives_match_central_differences() {
        let spec = GeometrySpec::kossel_plus_2017();
        let mut v = values_of(&spec);
        v[2] += 0.3;
        v[5] += 0.7;
        let p = Pose::<3>::new(31.0, -47.0, 12.0);
        let (_, d) = command_and_derivatives(&v, &p).expect("inside");
        for col in 0..10 {
            let h = 1e-6;
            let (mut up, mut down) = (v, v);
            up[col] += h;
            down[col] -= h;
            let (qu, _) = command_and_derivatives(&up, &p).expect("inside");
            let (qd, _) = command_and_derivatives(&down, &p).expect("inside");
            for i in 0..3 {
                let fd = (qu[i] - qd[i]) / (2.0 * h);
                assert!(
                    (fd - d[i][col]).abs() < 1e-7,
                    "tower {i}, {}: {fd} vs {}",
                    FIT_NAMES[col],
                    d[i][col]
                );
            }
        }
    }

    #[test]
    fn the_firmware_command_is_the_nominal_inverse() {
        let machine = LinearDelta::kossel_plus_2017();
        let p = Pose::<3>::new(-20.0, 55.0, 3.0);
        let (q, _) = command_and_derivatives(&values_of(machine.geometry().spec()), &p).expect("inside");
        let expected = machine.ideal_inverse(&p).expect("inside");
        assert!((q - expected).norm() < 1e-12);
    }
}
