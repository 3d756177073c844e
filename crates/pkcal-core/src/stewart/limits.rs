//! Workspace limits of the Stewart platform, each named when broken: the leg range
//! (`stroke_min`, `stroke_max` on `l1..l6`), the joint bending angles (`joint_angle` on
//! `base_joint_i` / `platform_joint_i`, degrees), the singularity margin
//! (`singularity_margin` on `cond(J)`) and the angle range ±180° of a target pose.

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::{Matrix3, Matrix6, Vector3};

use super::geometry::Geometry;
use super::rotation::rotation_of;
use crate::mechanism::{Command, Pose};
use crate::{KinematicsError, Limit, LimitViolation};

/// The names of the leg-length commands, as used in limits and files.
pub const LEG_NAMES: [&str; 6] = ["l1", "l2", "l3", "l4", "l5", "l6"];
/// The names of the base joints' bending angles.
pub const BASE_JOINT_NAMES: [&str; 6] = [
    "base_joint_1",
    "base_joint_2",
    "base_joint_3",
    "base_joint_4",
    "base_joint_5",
    "base_joint_6",
];
/// The names of the platform joints' bending angles.
pub const PLATFORM_JOINT_NAMES: [&str; 6] = [
    "platform_joint_1",
    "platform_joint_2",
    "platform_joint_3",
    "platform_joint_4",
    "platform_joint_5",
    "platform_joint_6",
];
/// The name of the singularity margin's quantity: the condition number of the scaled leg
/// Jacobian.
pub const CONDITION_NAME: &str = "cond(J)";
const POSE_NAMES: [&str; 6] = ["x", "y", "z", "a", "b", "c"];

/// Slack of the leg range, mm: 1 nm, as the scissor's command tolerance.
pub const LEG_TOLERANCE: f64 = 1e-9;

fn out(limit: Limit, quantity: &'static str, value: f64, bound: f64, lower: bool) -> KinematicsError {
    KinematicsError::OutsideWorkspace(LimitViolation {
        limit,
        quantity,
        value,
        bound,
        lower,
    })
}

/// Leg lengths inside the leg range (to [`LEG_TOLERANCE`]) and finite.
pub(super) fn check_legs(g: &Geometry, legs: &Command<6>) -> Result<(), KinematicsError> {
    let [lo, hi] = g.leg_range;
    for (i, &l) in legs.iter().enumerate() {
        if !l.is_finite() {
            return Err(out(Limit::Finite, LEG_NAMES[i], l, 0.0, true));
        }
        if l < lo - LEG_TOLERANCE {
            return Err(out(Limit::StrokeMin, LEG_NAMES[i], l, lo, true));
        }
        if l > hi + LEG_TOLERANCE {
            return Err(out(Limit::StrokeMax, LEG_NAMES[i], l, hi, false));
        }
    }
    Ok(())
}

/// A target pose: finite coordinates, angles within ±180°.
pub(super) fn check_pose_coordinates(pose: &Pose<6>) -> Result<(), KinematicsError> {
    for (i, &v) in pose.iter().enumerate() {
        if !v.is_finite() {
            return Err(out(Limit::Finite, POSE_NAMES[i], v, 0.0, true));
        }
        if i >= 3 && v.abs() > 180.0 {
            let bound = 180f64.copysign(v);
            return Err(out(Limit::AngleRange, POSE_NAMES[i], v, bound, v < 0.0));
        }
    }
    Ok(())
}

/// Every limit of the nominal machine at a pose, in order: coordinates, legs, base joint
/// angles, platform joint angles, singularity margin.
pub(super) fn check_pose_limits(g: &Geometry, pose: &Pose<6>) -> Result<(), KinematicsError> {
    check_pose_coordinates(pose)?;
    let t = Vector3::new(pose[0], pose[1], pose[2]);
    let r = rotation_of(pose);
    check_legs(g, &Command::<6>::from(g.legs_at(&t, &r)))?;
    check_configuration(g, &t, &r)
}

/// Joint angles and singularity margin of the nominal machine at (t, R).
pub(super) fn check_configuration(
    g: &Geometry,
    t: &Vector3<f64>,
    r: &Matrix3<f64>,
) -> Result<(), KinematicsError> {
    let [base, platform] = joint_angles_deg(&g.base, &g.platform, t, r);
    let [base_max, platform_max] = g.max_joint_angle_deg;
    if let Some(i) = base.iter().position(|a| !(*a <= base_max)) {
        return Err(out(
            Limit::JointAngle,
            BASE_JOINT_NAMES[i],
            base[i],
            base_max,
            false,
        ));
    }
    if let Some(i) = platform.iter().position(|a| !(*a <= platform_max)) {
        return Err(out(
            Limit::JointAngle,
            PLATFORM_JOINT_NAMES[i],
            platform[i],
            platform_max,
            false,
        ));
    }
    let condition = condition_number(&g.base, &g.platform, g.platform_radius, t, r);
    if !(condition <= g.max_condition) {
        return Err(out(
            Limit::Singularity,
            CONDITION_NAME,
            condition,
            g.max_condition,
            false,
        ));
    }
    Ok(())
}

/// The bending angles of the joints, degrees: at the base, the angle between the leg
/// direction uᵢ (base joint → platform joint) and the base z axis; at the platform, the
/// angle between uᵢ and the platform z axis R·ẑ. A leg of zero length counts as bent by
/// 180° (its direction is undefined).
#[must_use]
pub fn joint_angles_deg(
    base: &[Vector3<f64>; 6],
    platform: &[Vector3<f64>; 6],
    t: &Vector3<f64>,
    r: &Matrix3<f64>,
) -> [[f64; 6]; 2] {
    let platform_z = r.column(2).into_owned();
    let mut angles = [[180.0; 6]; 2];
    for i in 0..6 {
        let leg = t + r * platform[i] - base[i];
        let length = leg.norm();
        if length > 0.0 {
            let u = leg / length;
            angles[0][i] = u.z.clamp(-1.0, 1.0).acos().to_degrees();
            angles[1][i] = u.dot(&platform_z).clamp(-1.0, 1.0).acos().to_degrees();
        }
    }
    angles
}

/// The rows [uᵢ, (R·Pᵢ × uᵢ)/ρ] of the scaled leg Jacobian (dimensionless), or `None` when a
/// leg has zero length.
fn scaled_leg_jacobian(
    base: &[Vector3<f64>; 6],
    platform: &[Vector3<f64>; 6],
    radius: f64,
    t: &Vector3<f64>,
    r: &Matrix3<f64>,
) -> Option<Matrix6<f64>> {
    let mut j = Matrix6::zeros();
    for i in 0..6 {
        let arm = r * platform[i];
        let leg = t + arm - base[i];
        let length = leg.norm();
        if !(length > 0.0) {
            return None;
        }
        let u = leg / length;
        let moment = arm.cross(&u) / radius;
        j.fixed_view_mut::<1, 3>(i, 0).copy_from(&u.transpose());
        j.fixed_view_mut::<1, 3>(i, 3).copy_from(&moment.transpose());
    }
    Some(j)
}

/// The condition number σ_max/σ_min of the scaled leg Jacobian (rows
/// [uᵢ, (R·Pᵢ × uᵢ)/ρ], dimensionless): 1 for an isotropic configuration, infinite at a
/// singularity (or when a leg has zero length).
#[must_use]
pub fn condition_number(
    base: &[Vector3<f64>; 6],
    platform: &[Vector3<f64>; 6],
    radius: f64,
    t: &Vector3<f64>,
    r: &Matrix3<f64>,
) -> f64 {
    let Some(j) = scaled_leg_jacobian(base, platform, radius, t, r) else {
        return f64::INFINITY;
    };
    let s = j.singular_values();
    let (max, min) = (s.max(), s.min());
    if min > 0.0 { max / min } else { f64::INFINITY }
}
