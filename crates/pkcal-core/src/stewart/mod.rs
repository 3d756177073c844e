//! The Stewart platform (Gough–Stewart hexapod): six legs of variable length between base
//! joints Bᵢ (base frame) and platform joints Pᵢ (platform frame), a 6-DOF pose.
//!
//! # Pose convention: degrees, LinuxCNC's roll-pitch-yaw
//!
//! The pose vector is `[x, y, z, a, b, c]`: the platform frame's origin in the base frame
//! (mm), and its orientation as roll a, pitch b, yaw c in **degrees**, composed as
//! **R = Rz(c)·Ry(b)·Rx(a)** (roll about the fixed x axis first, then pitch about the fixed
//! y axis, then yaw about the fixed z axis). This is LinuxCNC's convention (`genhexkins`
//! converts its a, b, c words from degrees and builds R with posemath's `pmRpyMatConvert`,
//! whose columns are those of Rz·Ry·Rx), so that pose files and command lines interchange
//! with it. Only the pose vector carries degrees: everything inside computes in radians
//! ([`rotation`]). Never subtract two poses' angles as an error: use
//! [`rotation::pose_error`] (position difference and the rotation vector of R_a·R_bᵀ).
//!
//! Commands are the six leg lengths `l1..l6` (mm); leg i joins Bᵢ to Pᵢ (LinuxCNC numbers
//! them 0..5), Lᵢ = |t + R·Pᵢ − Bᵢ|.
//!
//! # Error parameters (48, in this order)
//!
//! `base_1_x .. base_6_z` (18, mm): the real base joints are B′ᵢ = Bᵢ + δBᵢ;
//! `platform_1_x .. platform_6_z` (18, mm): P′ᵢ = Pᵢ + δPᵢ (platform frame);
//! `leg_1 .. leg_6` (mm) and `scale_1 .. scale_6` (dimensionless): a leg commanded to lᵢ is
//! physically **L′ᵢ = (1 + scale_i)·lᵢ + leg_i** long (offset of the leg's zero, error of
//! its screw lead). The real inverse kinematics is lᵢ = (|t + R·P′ᵢ − B′ᵢ| − leg_i)/(1 +
//! scale_i), in closed form. Which of these a full-pose calibration can see is derived in
//! [`gauge`].
//!
//! # Limits
//!
//! The leg range (`stroke_min`/`stroke_max` on `l1..l6`), the joints' bending angles
//! (`joint_angle` on `base_joint_i`, `platform_joint_i`: the angle between the leg and the
//! base z axis, resp. the platform z axis, degrees), the singularity margin
//! (`singularity_margin` on `cond(J)`, the condition number of the scaled leg Jacobian) and,
//! for target poses, the angle range ±180° (`angle_range`).

#[cfg(not(feature = "std"))]
use crate::prelude::*;

pub mod gauge;
mod geometry;
pub mod kind;
mod kinematics;
pub mod limits;
pub mod rotation;

pub use geometry::{DEFAULT_MAX_CONDITION, Geometry};
pub use kinematics::FORWARD_OPTIONS;
pub use rotation::pose_error;

use nalgebra::{DMatrix, SMatrix, Vector3};

use crate::mechanism::{Command, Mechanism, NewtonOptions, Pose};
use crate::{InvalidModel, KinematicsError};

/// Names of the 48 error parameters, in the order of [`ErrorParams::to_array`].
pub const PARAM_NAMES: [&str; 48] = [
    "base_1_x",
    "base_1_y",
    "base_1_z",
    "base_2_x",
    "base_2_y",
    "base_2_z",
    "base_3_x",
    "base_3_y",
    "base_3_z",
    "base_4_x",
    "base_4_y",
    "base_4_z",
    "base_5_x",
    "base_5_y",
    "base_5_z",
    "base_6_x",
    "base_6_y",
    "base_6_z",
    "platform_1_x",
    "platform_1_y",
    "platform_1_z",
    "platform_2_x",
    "platform_2_y",
    "platform_2_z",
    "platform_3_x",
    "platform_3_y",
    "platform_3_z",
    "platform_4_x",
    "platform_4_y",
    "platform_4_z",
    "platform_5_x",
    "platform_5_y",
    "platform_5_z",
    "platform_6_x",
    "platform_6_y",
    "platform_6_z",
    "leg_1",
    "leg_2",
    "leg_3",
    "leg_4",
    "leg_5",
    "leg_6",
    "scale_1",
    "scale_2",
    "scale_3",
    "scale_4",
    "scale_5",
    "scale_6",
];

/// The error parameters of a real Stewart platform. All zero: the nominal machine.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorParams {
    /// δBᵢ, the errors of the base joints (base frame), mm.
    pub base: [[f64; 3]; 6],
    /// δPᵢ, the errors of the platform joints (platform frame), mm.
    pub platform: [[f64; 3]; 6],
    /// The leg length offsets: physical length (1 + scaleᵢ)·lᵢ + legᵢ, mm.
    pub leg: [f64; 6],
    /// The leg scale errors, dimensionless, > −1.
    pub scale: [f64; 6],
}

impl ErrorParams {
    /// The parameters in the order of [`PARAM_NAMES`].
    #[must_use]
    pub fn to_array(&self) -> [f64; 48] {
        let mut out = [0.0; 48];
        out[..18].copy_from_slice(self.base.as_flattened());
        out[18..36].copy_from_slice(self.platform.as_flattened());
        out[36..42].copy_from_slice(&self.leg);
        out[42..].copy_from_slice(&self.scale);
        out
    }

    /// Parameters from values in the order of [`PARAM_NAMES`].
    #[must_use]
    pub fn from_array(v: &[f64; 48]) -> Self {
        let triple = |k: usize| [v[k], v[k + 1], v[k + 2]];
        Self {
            base: core::array::from_fn(|i| triple(3 * i)),
            platform: core::array::from_fn(|i| triple(18 + 3 * i)),
            leg: core::array::from_fn(|i| v[36 + i]),
            scale: core::array::from_fn(|i| v[42 + i]),
        }
    }
}

/// A Stewart platform: the nominal geometry its controller computes with and the error
/// parameters of the real machine. See the [module documentation](self) for the pose
/// convention (degrees, R = Rz(c)·Ry(b)·Rx(a)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stewart {
    geometry: Geometry,
    errors: ErrorParams,
    // Cached from the errors: the real joints B′ᵢ, P′ᵢ (mm) and the gains 1 + scaleᵢ.
    base: [Vector3<f64>; 6],
    platform: [Vector3<f64>; 6],
    gain: [f64; 6],
}

impl Stewart {
    /// A machine from its nominal geometry and its errors.
    ///
    /// # Errors
    /// [`InvalidModel`] naming the parameter when an error is not finite or a scale is
    /// not above −1.
    pub fn new(geometry: Geometry, errors: ErrorParams) -> Result<Self, InvalidModel> {
        for (key, value) in PARAM_NAMES.iter().zip(errors.to_array()) {
            if !value.is_finite() {
                return Err(InvalidModel {
                    key,
                    value,
                    reason: "must be a finite number".into(),
                });
            }
        }
        for (key, s) in PARAM_NAMES[42..].iter().zip(errors.scale) {
            if !(s > -1.0) {
                return Err(InvalidModel {
                    key,
                    value: s,
                    reason: "must exceed -1 (a leg that does not move)".into(),
                });
            }
        }
        Ok(Self::build(geometry, errors))
    }

    fn build(geometry: Geometry, errors: ErrorParams) -> Self {
        Self {
            base: core::array::from_fn(|i| geometry.base[i] + Vector3::from(errors.base[i])),
            platform: core::array::from_fn(|i| geometry.platform[i] + Vector3::from(errors.platform[i])),
            gain: errors.scale.map(|s| 1.0 + s),
            geometry,
            errors,
        }
    }

    /// The nominal machine (no errors).
    #[must_use]
    pub fn nominal(geometry: Geometry) -> Self {
        Self::build(geometry, ErrorParams::default())
    }

    /// The nominal machine of LinuxCNC's default geometry ([`Geometry::genhexkins`]).
    #[must_use]
    pub fn genhexkins() -> Self {
        Self::nominal(Geometry::genhexkins())
    }

    /// The nominal real-sized 6-6 machine ([`Geometry::real_sized`]).
    #[must_use]
    pub fn real_sized() -> Self {
        Self::nominal(Geometry::real_sized())
    }

    /// The nominal geometry.
    #[must_use]
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// The error parameters of the real machine.
    #[must_use]
    pub fn errors(&self) -> &ErrorParams {
        &self.errors
    }

    /// The same machine without errors: the model its controller uses.
    #[must_use]
    pub fn to_nominal(&self) -> Self {
        Self::nominal(self.geometry)
    }

    /// The real base joints B′ᵢ = Bᵢ + δBᵢ (base frame), mm.
    #[must_use]
    pub fn real_base_joints(&self) -> [[f64; 3]; 6] {
        self.base.map(Into::into)
    }

    /// The real platform joints P′ᵢ = Pᵢ + δPᵢ (platform frame), mm.
    #[must_use]
    pub fn real_platform_joints(&self) -> [[f64; 3]; 6] {
        self.platform.map(Into::into)
    }

    /// The joints' bending angles of the nominal machine at a pose, degrees: [base, platform]
    /// (see [`limits::joint_angles_deg`]).
    ///
    /// # Errors
    /// [`KinematicsError::Domain`] when a pose coordinate is not finite.
    pub fn joint_angles_deg(&self, pose: &Pose<6>) -> Result<[[f64; 6]; 2], KinematicsError> {
        let (t, r) = kinematics::frame_of(pose)?;
        Ok(limits::joint_angles_deg(
            &self.geometry.base,
            &self.geometry.platform,
            &t,
            &r,
        ))
    }

    /// The condition number of the nominal machine's scaled leg Jacobian at a pose
    /// (dimensionless; see [`Geometry::max_condition`]).
    ///
    /// # Errors
    /// [`KinematicsError::Domain`] when a pose coordinate is not finite.
    pub fn condition_number(&self, pose: &Pose<6>) -> Result<f64, KinematicsError> {
        let (t, r) = kinematics::frame_of(pose)?;
        let g = &self.geometry;
        Ok(limits::condition_number(
            &g.base,
            &g.platform,
            g.platform_radius,
            &t,
            &r,
        ))
    }
}

fn to_dynamic(j: &SMatrix<f64, 6, 48>) -> DMatrix<f64> {
    DMatrix::from_column_slice(6, 48, j.as_slice())
}

impl Mechanism<6, 6> for Stewart {
    fn param_names(&self) -> &'static [&'static str] {
        &PARAM_NAMES
    }

    fn params(&self) -> Vec<f64> {
        self.errors.to_array().to_vec()
    }

    fn is_nominal(&self) -> bool {
        self.errors == ErrorParams::default()
    }

    fn with_params(&self, params: &[f64]) -> Self {
        let array: &[f64; 48] = params.try_into().unwrap_or_else(|_| {
            panic!(
                "the Stewart platform has 48 error parameters, got {}",
                params.len()
            )
        });
        Self::build(self.geometry, ErrorParams::from_array(array))
    }

    /// lᵢ = |t + R·Pᵢ − Bᵢ| in closed form ([`Stewart::ideal_legs`]).
    #[inline]
    fn ideal_inverse(&self, pose: &Pose<6>) -> Result<Command<6>, KinematicsError> {
        self.ideal_legs(pose)
    }

    /// Newton's method from the home pose ([`Stewart::ideal_forward_from`]).
    fn ideal_forward(&self, command: &Command<6>) -> Result<Pose<6>, KinematicsError> {
        self.ideal_forward_from(command, &self.geometry.home)
    }

    fn ideal_jacobian(&self, command: &Command<6>) -> Result<SMatrix<f64, 6, 6>, KinematicsError> {
        let nominal = self.to_nominal();
        nominal.jacobian_at(&self.ideal_forward(command)?)
    }

    /// Newton's method from the home pose ([`Stewart::forward_from`]).
    fn forward(&self, command: &Command<6>) -> Result<Pose<6>, KinematicsError> {
        self.forward_from(command, &self.geometry.home)
    }

    fn jacobian(&self, command: &Command<6>) -> Result<SMatrix<f64, 6, 6>, KinematicsError> {
        self.jacobian_at(&self.forward(command)?)
    }

    fn param_jacobian(&self, command: &Command<6>) -> Result<DMatrix<f64>, KinematicsError> {
        Ok(to_dynamic(&self.param_jacobian_at(&self.forward(command)?)?))
    }

    /// The leg range, then (at the nominal pose reached from home) the joint angles and the
    /// singularity margin.
    fn check_command(&self, command: &Command<6>) -> Result<(), KinematicsError> {
        limits::check_legs(&self.geometry, command)?;
        let pose = self.ideal_forward(command)?;
        let (t, r) = kinematics::frame_of(&pose)?;
        limits::check_configuration(&self.geometry, &t, &r)
    }

    fn check_pose(&self, pose: &Pose<6>) -> Result<(), KinematicsError> {
        limits::check_pose_limits(&self.geometry, pose)
    }

    /// The real inverse kinematics is in closed form ([`Stewart::legs`]): no Newton solve,
    /// `options` are not used.
    fn inverse_with(&self, pose: &Pose<6>, _options: NewtonOptions) -> Result<Command<6>, KinematicsError> {
        self.legs(pose)
    }
}

#[cfg(test)]
mod tests;
