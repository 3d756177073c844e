//! What a full-pose calibration of a Stewart platform can and cannot see: the gauge
//! freedoms of its parameters.
//!
//! # Analysis
//!
//! Leg i's command depends on its own seven (eight with the scale) parameters only:
//! lᵢ = (|t + R·P′ᵢ − B′ᵢ| − legᵢ)/(1 + scaleᵢ). A first-order change δθ is invisible when
//! uᵢ·(R·δPᵢ − δBᵢ) − δlegᵢ − lᵢ·δscaleᵢ = 0 at every pose (uᵢ the unit leg vector; at the
//! nominal gain). Write wᵢ = t + R·Pᵢ for the platform joint in the base frame; over a 6-D
//! set of poses wᵢ and R vary independently. Varying R at fixed wᵢ changes only
//! (wᵢ − Bᵢ)·R·δPᵢ, which must stay constant: δPᵢ = 0. Then −(wᵢ − Bᵢ)·δBᵢ =
//! δlegᵢ·|wᵢ − Bᵢ| + δscaleᵢ·|wᵢ − Bᵢ|² for all wᵢ in an open set: the left side is linear in
//! wᵢ, the norm and its square are not (and are independent), so δBᵢ = 0, δlegᵢ = 0,
//! δscaleᵢ = 0.
//!
//! **So when the poses are measured in the base frame itself (and are the poses of the
//! platform frame itself), the 42 geometric parameters, and the 48 with the scales, have
//! no gauge freedom**: the null space of the stacked parameter Jacobian is {0}, provided
//! the poses vary in orientation as well as in position. (At a single orientation R is
//! fixed and δBᵢ = R·δPᵢ is invisible: 18 freedoms, a poorly designed pose set rather than
//! a gauge.)
//!
//! The familiar 12 gauge freedoms appear as soon as the frames are not given, which is the
//! case of every real instrument: a tracker measures a target frame (its reflectors, F in
//! the platform frame) in its own frame (which sees the base frame as W), so it reports
//! T_m = W·T·F. Add W and F as 12 parameters ([`FRAME_PARAM_NAMES`]), and then
//! * moving every base joint by one rigid motion g (B′ᵢ → g·B′ᵢ) moves the platform by g
//!   (every leg keeps its length: |g·T·P − g·B| = |T·P − B|), which W·g⁻¹ undoes: **6
//!   freedoms, a rigid motion of the base frame**;
//! * moving every platform joint by one rigid motion h (P′ᵢ → h·P′ᵢ) gives the pose T·h⁻¹,
//!   which F → h·F undoes: **6 freedoms, a rigid motion of the platform frame**;
//!
//! and nothing else (the per-leg argument above covers the joints and leg parameters once
//! W and F are fixed). The leg scales do not change the count: the measured poses are
//! metric, so no overall scaling of the geometry is invisible (the |wᵢ − Bᵢ|² term). Hence
//! 60 parameters with a null space of dimension exactly 12, spanned by [`gauge_basis`]; a
//! calibration fixes them by holding the frames at the identity (the instrument defines the
//! base frame, the target defines the platform frame) or, equivalently, by fixing six
//! base-joint and six platform-joint coordinates.

#[cfg(not(feature = "std"))]
use crate::prelude::*;

use nalgebra::{DMatrix, DVector, Vector3};

use super::Stewart;
use super::rotation::skew;
use crate::KinematicsError;
use crate::mechanism::Pose;

/// Names of the 12 frame parameters, in the order of the columns 48..60 of
/// [`measured_pose_jacobian`]: W, the base frame seen from the instrument (translation mm,
/// rotation vector rad), then F, the target frame in the platform frame (same units), both
/// at the identity.
pub const FRAME_PARAM_NAMES: [&str; 12] = [
    "instrument_base_x",
    "instrument_base_y",
    "instrument_base_z",
    "instrument_base_rx",
    "instrument_base_ry",
    "instrument_base_rz",
    "target_x",
    "target_y",
    "target_z",
    "target_rx",
    "target_ry",
    "target_rz",
];

/// Names of the 12 gauge directions returned by [`gauge_basis`].
pub const GAUGE_NAMES: [&str; 12] = [
    "base_translation_x",
    "base_translation_y",
    "base_translation_z",
    "base_rotation_x",
    "base_rotation_y",
    "base_rotation_z",
    "platform_translation_x",
    "platform_translation_y",
    "platform_translation_z",
    "platform_rotation_x",
    "platform_rotation_y",
    "platform_rotation_z",
];

/// The number of parameters of the extended model: the 48 error parameters, then the 12
/// frame parameters.
pub const EXTENDED_PARAMS: usize = 60;

/// One gauge direction: a change of the 60 extended parameters (48 error parameters, then
/// [`FRAME_PARAM_NAMES`]; mm, dimensionless and rad) that no measured pose can see.
#[derive(Debug, Clone, PartialEq)]
pub struct GaugeDirection {
    /// What moves: `base_translation_x`, ..., `platform_rotation_z`.
    pub name: &'static str,
    /// The direction, 60 entries (a unit translation of 1 mm or a rotation of 1 rad).
    pub direction: DVector<f64>,
}

/// ∂(measured pose)/∂(extended parameters) at fixed commands, evaluated at the pose those
/// commands reach: a 6×60 matrix in the pose-error chart of
/// [`super::rotation::pose_error`] (mm, rotation vector in degrees). Columns 0..48: the
/// error parameters ([`Stewart::param_jacobian_chart`]); 48..60: the frames W and F of
/// [`FRAME_PARAM_NAMES`] at the identity, T_m = W·T·F.
///
/// # Errors
/// As [`Stewart::jacobian_at`].
pub fn measured_pose_jacobian(machine: &Stewart, pose: &Pose<6>) -> Result<DMatrix<f64>, KinematicsError> {
    let (t, r) = super::kinematics::frame_of(pose)?;
    let deg = 180.0 / core::f64::consts::PI;
    let mut j = DMatrix::<f64>::zeros(6, EXTENDED_PARAMS);
    j.columns_mut(0, 48)
        .copy_from(&machine.param_jacobian_chart(pose)?);
    // W = (exp(φ), t_w): position t + φ × t + t_w, rotation exp(φ)·R.
    j.view_mut((0, 48), (3, 3)).fill_with_identity();
    j.view_mut((0, 51), (3, 3)).copy_from(&(-skew(&t)));
    j.view_mut((3, 51), (3, 3)).fill_with_identity();
    j.view_mut((3, 51), (3, 3)).scale_mut(deg);
    // F = (exp(φ), t_f): position t + R·t_f, rotation R·exp(φ) = exp(R·φ)·R.
    j.view_mut((0, 54), (3, 3)).copy_from(&r);
    j.view_mut((3, 57), (3, 3)).copy_from(&(r * deg));
    Ok(j)
}

/// A basis of the 12 gauge directions of the extended model (see the module's analysis),
/// at this machine's real joints: a rigid translation (1 mm) or rotation (1 rad, about the
/// frame's origin) of all base joints with the opposite motion of W, and the same of all
/// platform joints with the same motion of F.
#[must_use]
pub fn gauge_basis(machine: &Stewart) -> Vec<GaugeDirection> {
    let base = machine.real_base_joints().map(Vector3::from);
    let platform = machine.real_platform_joints().map(Vector3::from);
    let mut out = Vec::with_capacity(12);
    for (side, joints, first_frame, sign) in [(0, &base, 48, -1.0), (1, &platform, 54, 1.0)] {
        for k in 0..6 {
            let axis = Vector3::ith(k % 3, 1.0);
            let mut d = DVector::<f64>::zeros(EXTENDED_PARAMS);
            for (i, joint) in joints.iter().enumerate() {
                let motion = if k < 3 { axis } else { axis.cross(joint) };
                d.rows_mut(18 * side + 3 * i, 3).copy_from(&motion);
            }
            d[first_frame + k] = sign;
            out.push(GaugeDirection {
                name: GAUGE_NAMES[6 * side + k],
                direction: d,
            });
        }
    }
    out
}
