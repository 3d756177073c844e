//! Rotations of the Stewart platform: LinuxCNC's roll-pitch-yaw angles (degrees in the pose
//! vector, radians inside), the exponential map and its inverse (rotation vectors, radians),
//! and a proper pose error.
//!
//! Convention (posemath's `PmRpy`, as LinuxCNC's `genhexkins` uses it): the pose
//! `[x, y, z, a, b, c]` has roll a about the fixed x axis applied first, then pitch b about
//! the fixed y axis, then yaw c about the fixed z axis: R = Rz(c)·Ry(b)·Rx(a).

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::{Matrix3, Vector3};

use crate::mechanism::Pose;

/// The rotation R = Rz(c)·Ry(b)·Rx(a) of a pose `[x, y, z, a, b, c]` (a, b, c in degrees).
#[inline]
#[must_use]
pub fn rotation_of(pose: &Pose<6>) -> Matrix3<f64> {
    rpy_matrix(pose[3].to_radians(), pose[4].to_radians(), pose[5].to_radians())
}

/// R = Rz(yaw)·Ry(pitch)·Rx(roll), angles in radians.
#[inline]
#[must_use]
pub fn rpy_matrix(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    rpy_from_sin_cos(roll.sin_cos(), pitch.sin_cos(), yaw.sin_cos())
}

#[inline]
fn rpy_from_sin_cos((sr, cr): (f64, f64), (sp, cp): (f64, f64), (sy, cy): (f64, f64)) -> Matrix3<f64> {
    Matrix3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// The roll-pitch-yaw angles [a, b, c] of a rotation matrix, radians, on the principal
/// branch: pitch in [−π/2, π/2], roll and yaw in (−π, π]. At gimbal lock (|pitch| = π/2,
/// where only a ± c is defined) the roll is set to 0.
#[must_use]
pub fn rpy_of(r: &Matrix3<f64>) -> [f64; 3] {
    let cos_pitch = (r[(0, 0)] * r[(0, 0)] + r[(1, 0)] * r[(1, 0)]).sqrt();
    let pitch = (-r[(2, 0)]).atan2(cos_pitch);
    if cos_pitch < 1e-12 {
        // R = [[0, ∓sin(c ∓ a), ...], [0, cos(c ∓ a), ...], ...]: with a = 0, c from row 0/1.
        return [0.0, pitch, (-r[(0, 1)]).atan2(r[(1, 1)])];
    }
    [r[(2, 1)].atan2(r[(2, 2)]), pitch, r[(1, 0)].atan2(r[(0, 0)])]
}

/// The rate matrix E(b, c) of R = Rz(c)·Ry(b)·Rx(a): the angular velocity (base frame) is
/// ω = E·[ȧ, ḃ, ċ]. Its columns are the roll axis Rz(c)·Ry(b)·x̂, the pitch axis Rz(c)·ŷ and
/// the yaw axis ẑ; det E = cos b, singular at gimbal lock. Angles in radians.
#[inline]
#[must_use]
pub fn rpy_rate_matrix(pitch: f64, yaw: f64) -> Matrix3<f64> {
    let (sb, cb) = pitch.sin_cos();
    let (sc, cc) = yaw.sin_cos();
    Matrix3::new(cb * cc, -sc, 0.0, cb * sc, cc, 0.0, -sb, 0.0, 1.0)
}

/// The skew-symmetric matrix `[v]×` with `[v]×·w = v × w`.
#[inline]
#[must_use]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The exponential map: the rotation by |v| radians about v/|v| (Rodrigues), with series
/// near v = 0 so that no division by a small angle occurs.
#[inline]
#[must_use]
pub fn exp_rotation(v: &Vector3<f64>) -> Matrix3<f64> {
    let theta_sq = v.norm_squared();
    let (sinc, cosc) = if theta_sq < 1e-8 {
        // sin θ/θ and (1 − cos θ)/θ², to O(θ⁴) (error below 1e-17).
        (1.0 - theta_sq / 6.0, 0.5 - theta_sq / 24.0)
    } else {
        let theta = theta_sq.sqrt();
        (theta.sin() / theta, (1.0 - theta.cos()) / theta_sq)
    };
    // I + sinc·[v]× + cosc·[v]×², with [v]×² = v·vᵀ − θ²·I.
    let d = 1.0 - cosc * theta_sq;
    let (x, y, z) = (v.x, v.y, v.z);
    let (sx, sy, sz) = (sinc * x, sinc * y, sinc * z);
    let (cxy, cxz, cyz) = (cosc * x * y, cosc * x * z, cosc * y * z);
    Matrix3::new(
        d + cosc * x * x,
        cxy - sz,
        cxz + sy,
        cxy + sz,
        d + cosc * y * y,
        cyz - sx,
        cxz - sy,
        cyz + sx,
        d + cosc * z * z,
    )
}

/// The rotation vector of a rotation matrix (inverse of [`exp_rotation`]), radians, angle in
/// [0, π]. Through the unit quaternion (Shepperd's branch choice, every square root of a
/// number ≥ 1) and an `atan2` for the angle, so it stays accurate at small angles and near π.
#[must_use]
pub fn log_rotation(r: &Matrix3<f64>) -> Vector3<f64> {
    let [w, x, y, z] = quaternion_of(r);
    let (w, v) = if w < 0.0 {
        (-w, Vector3::new(-x, -y, -z))
    } else {
        (w, Vector3::new(x, y, z))
    };
    let n = v.norm();
    if n == 0.0 {
        return Vector3::zeros();
    }
    v * (2.0 * n.atan2(w) / n)
}

/// The unit quaternion [w, x, y, z] of a rotation matrix (one of its two signs).
fn quaternion_of(r: &Matrix3<f64>) -> [f64; 4] {
    let (m00, m11, m22) = (r[(0, 0)], r[(1, 1)], r[(2, 2)]);
    let trace = m00 + m11 + m22;
    if trace > 0.0 {
        let s = 2.0 * (1.0 + trace).sqrt();
        return [
            0.25 * s,
            (r[(2, 1)] - r[(1, 2)]) / s,
            (r[(0, 2)] - r[(2, 0)]) / s,
            (r[(1, 0)] - r[(0, 1)]) / s,
        ];
    }
    if m00 >= m11 && m00 >= m22 {
        let s = 2.0 * (1.0 + m00 - m11 - m22).sqrt();
        return [
            (r[(2, 1)] - r[(1, 2)]) / s,
            0.25 * s,
            (r[(0, 1)] + r[(1, 0)]) / s,
            (r[(0, 2)] + r[(2, 0)]) / s,
        ];
    }
    if m11 >= m22 {
        let s = 2.0 * (1.0 + m11 - m00 - m22).sqrt();
        return [
            (r[(0, 2)] - r[(2, 0)]) / s,
            (r[(0, 1)] + r[(1, 0)]) / s,
            0.25 * s,
            (r[(1, 2)] + r[(2, 1)]) / s,
        ];
    }
    let s = 2.0 * (1.0 + m22 - m00 - m11).sqrt();
    [
        (r[(1, 0)] - r[(0, 1)]) / s,
        (r[(0, 2)] + r[(2, 0)]) / s,
        (r[(1, 2)] + r[(2, 1)]) / s,
        0.25 * s,
    ]
}

/// The error of pose `a` against pose `b` (both `[x, y, z, a, b, c]`, mm and degrees), as a
/// proper 6-vector: the position difference t_a − t_b (mm), then the rotation vector of
/// R_a·R_bᵀ (degrees; the rotation that carries b's orientation onto a's, in the base
/// frame). Its norm is zero exactly when the poses coincide, whatever the angle branches
/// (a roll of 180° and one of −180° give a zero error); never subtract RPY angles instead.
#[must_use]
pub fn pose_error(a: &Pose<6>, b: &Pose<6>) -> Pose<6> {
    let dr = log_rotation(&(rotation_of(a) * rotation_of(b).transpose()));
    Pose::<6>::new(
        a[0] - b[0],
        a[1] - b[1],
        a[2] - b[2],
        dr.x.to_degrees(),
        dr.y.to_degrees(),
        dr.z.to_degrees(),
    )
}

/// The pose `[x, y, z, a, b, c]` (mm, degrees, principal RPY branch) of a translation
/// (mm) and a rotation.
#[must_use]
pub fn pose_from(t: &Vector3<f64>, r: &Matrix3<f64>) -> Pose<6> {
    let [a, b, c] = rpy_of(r);
    Pose::<6>::new(t.x, t.y, t.z, a.to_degrees(), b.to_degrees(), c.to_degrees())
}
