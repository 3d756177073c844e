//! Nominal geometry of a Stewart platform and its validation.

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::{Matrix3, Vector3};

use super::limits::check_pose_limits;
use super::rotation::rotation_of;
use crate::mechanism::Pose;
use crate::{InvalidModel, KinematicsError};

/// The default largest condition number of the scaled leg Jacobian (the singularity
/// margin, see [`Geometry::max_condition`]): 100, far above both built-in geometries'
/// values near home (1.62 for [`Geometry::genhexkins`], 2.66 for [`Geometry::real_sized`],
/// at most 2.2 and 3.3 within ±3 mm / ±40 mm and ±10° of it) and far below a singularity
/// (where it is infinite).
pub const DEFAULT_MAX_CONDITION: f64 = 100.0;

/// Nominal geometry of a Stewart platform (a general 6-6 hexapod; 6-3 designs, where two
/// legs share a joint, included).
///
/// Leg i (1..6) joins base joint Bᵢ, given in the base frame, to platform joint Pᵢ, given
/// in the platform frame. The pose `[x, y, z, a, b, c]` places the platform frame in the
/// base frame: origin (x, y, z) in mm, orientation by roll-pitch-yaw angles a, b, c in
/// **degrees** with R = Rz(c)·Ry(b)·Rx(a) (LinuxCNC's `genhexkins` convention), so that
/// Lᵢ = |t + R·Pᵢ − Bᵢ|.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    pub(super) base: [Vector3<f64>; 6],
    pub(super) platform: [Vector3<f64>; 6],
    pub(super) leg_range: [f64; 2],
    pub(super) max_joint_angle_deg: [f64; 2],
    pub(super) max_condition: f64,
    pub(super) home: Pose<6>,
    // The length that makes the angular columns of the Jacobian comparable with the linear
    // ones: the RMS distance of the platform joints from the platform origin, mm.
    pub(super) platform_radius: f64,
}

fn bad<T>(key: &'static str, value: f64, reason: String) -> Result<T, InvalidModel> {
    Err(InvalidModel { key, value, reason })
}

impl Geometry {
    /// A validated geometry.
    ///
    /// * `base_joints`: B₁..B₆ in the base frame, mm.
    /// * `platform_joints`: P₁..P₆ in the platform frame, mm.
    /// * `leg_range`: [min, max] of every leg length, mm, 0 < min < max.
    /// * `max_joint_angle_deg`: [base, platform], the half-angles of the joints' cones,
    ///   degrees in (0, 180]: the base cone's axis is the base z axis (a leg may lean from
    ///   the base +z by at most this), the platform cone's axis is the platform z axis R·ẑ.
    /// * `home`: the home pose `[x, y, z, a, b, c]` (mm, degrees, |a|, |b|, |c| ≤ 180).
    ///
    /// Refused: non-finite values; a base or a platform whose joints are all collinear
    /// (or coincide); three or more legs meeting in one joint on the same side (two sharing
    /// one, as in 6-3 designs, is fine); a leg range that excludes the home pose; a home pose
    /// that breaks a joint-angle limit or the singularity margin
    /// ([`DEFAULT_MAX_CONDITION`]).
    ///
    /// # Errors
    /// [`InvalidModel`] naming the machine-file key (`base_joints`, `platform_joints`,
    /// `leg_range`, `max_joint_angle_deg`, `home`), the value and the reason.
    pub fn new(
        base_joints: [[f64; 3]; 6],
        platform_joints: [[f64; 3]; 6],
        leg_range: [f64; 2],
        max_joint_angle_deg: [f64; 2],
        home: [f64; 6],
    ) -> Result<Self, InvalidModel> {
        check_finite("base_joints", base_joints.as_flattened())?;
        check_finite("platform_joints", platform_joints.as_flattened())?;
        check_finite("leg_range", &leg_range)?;
        check_finite("max_joint_angle_deg", &max_joint_angle_deg)?;
        check_finite("home", &home)?;
        check_ranges(leg_range, max_joint_angle_deg, &home)?;
        let base = base_joints.map(Vector3::from);
        let platform = platform_joints.map(Vector3::from);
        check_joints("base_joints", "base", &base)?;
        check_joints("platform_joints", "platform", &platform)?;
        let platform_radius = (platform.iter().map(|p| p.norm_squared()).sum::<f64>() / 6.0).sqrt();
        let geometry = Self {
            base,
            platform,
            leg_range,
            max_joint_angle_deg,
            max_condition: DEFAULT_MAX_CONDITION,
            home: Pose::<6>::from(home),
            platform_radius: platform_radius.max(f64::MIN_POSITIVE),
        };
        geometry.check_home()?;
        Ok(geometry)
    }

    /// The same geometry with another singularity margin: the largest admissible condition
    /// number of the scaled leg Jacobian (see [`Geometry::max_condition`]), > 1.
    ///
    /// # Errors
    /// [`InvalidModel`] (key `max_condition`) when it is not above 1 or when the home pose
    /// breaks it.
    pub fn with_max_condition(mut self, max_condition: f64) -> Result<Self, InvalidModel> {
        if !(max_condition > 1.0 && max_condition.is_finite()) {
            return bad(
                "max_condition",
                max_condition,
                "must be a finite number above 1".into(),
            );
        }
        self.max_condition = max_condition;
        self.check_home().map_err(|e| InvalidModel {
            key: "max_condition",
            value: max_condition,
            reason: e.reason,
        })?;
        Ok(self)
    }

    /// LinuxCNC's default hexapod (`genhexkins.h`, the `DEFAULT_BASE_*` and
    /// `DEFAULT_PLATFORM_*` values, legs 0..5 there are 1..6 here): a 6-3 design whose base
    /// joints meet in pairs (legs 2–3, 4–5 and 6–1), home (0, 0, 20, 0, 0, 0) where every
    /// leg is ≈ 29.7466. LinuxCNC sets no leg range nor joint limits; the ones here are
    /// ours: legs [22, 40] mm, joint cones of 75° (at home the legs lean 47.7° from the
    /// vertical).
    #[must_use]
    pub fn genhexkins() -> Self {
        let base = [
            [-22.95, 13.25, 0.0],
            [22.95, 13.25, 0.0],
            [22.95, 13.25, 0.0],
            [0.0, -26.5, 0.0],
            [0.0, -26.5, 0.0],
            [-22.95, 13.25, 0.0],
        ];
        let platform = [
            [-1.0, 11.5, 0.0],
            [1.0, 11.5, 0.0],
            [10.459, -4.884, 0.0],
            [9.459, -6.616, 0.0],
            [-9.459, -6.616, 0.0],
            [-10.459, -4.884, 0.0],
        ];
        Self::new(
            base,
            platform,
            [22.0, 40.0],
            [75.0, 75.0],
            [0.0, 0.0, 20.0, 0.0, 0.0, 0.0],
        )
        .unwrap_or_else(|e| unreachable!("the built-in genhexkins geometry is valid: {e}"))
    }

    /// A real-sized 6-6 hexapod of our own choosing, with the proportions of common
    /// positioning hexapods: base joints on a circle of radius 300 mm, platform joints on
    /// one of 150 mm, each in three pairs 20° apart (base pairs centred at 90°, 210°, 330°,
    /// platform pairs at 30°, 150°, 270°, every leg joining a base joint to the nearest
    /// joint of the neighbouring platform pair), home 350 mm above the base, where every
    /// leg is ≈ 407.5 mm long and leans ≈ 30.8° from the vertical. Legs [330, 480] mm (a
    /// 150 mm stroke), joint cones of 55°.
    #[must_use]
    pub fn real_sized() -> Self {
        let base_deg = [80.0, 100.0, 200.0, 220.0, 320.0, 340.0];
        let platform_deg = [40.0, 140.0, 160.0, 260.0, 280.0, 20.0];
        let on_circle = |radius: f64, deg: f64| {
            let (s, c) = f64::to_radians(deg).sin_cos();
            [radius * c, radius * s, 0.0]
        };
        Self::new(
            base_deg.map(|d| on_circle(300.0, d)),
            platform_deg.map(|d| on_circle(150.0, d)),
            [330.0, 480.0],
            [55.0, 55.0],
            [0.0, 0.0, 350.0, 0.0, 0.0, 0.0],
        )
        .unwrap_or_else(|e| unreachable!("the built-in real-sized geometry is valid: {e}"))
    }

    /// B₁..B₆, the base joints in the base frame, mm.
    #[must_use]
    pub fn base_joints(&self) -> [[f64; 3]; 6] {
        self.base.map(Into::into)
    }
    /// P₁..P₆, the platform joints in the platform frame, mm.
    #[must_use]
    pub fn platform_joints(&self) -> [[f64; 3]; 6] {
        self.platform.map(Into::into)
    }
    /// [min, max] of every leg length, mm.
    #[must_use]
    pub fn leg_range(&self) -> [f64; 2] {
        self.leg_range
    }
    /// [base, platform] half-angles of the joint cones, degrees.
    #[must_use]
    pub fn max_joint_angle_deg(&self) -> [f64; 2] {
        self.max_joint_angle_deg
    }
    /// The largest admissible condition number of the scaled leg Jacobian: rows
    /// [uᵢ, (R·Pᵢ × uᵢ)/ρ] with uᵢ the unit leg vector and ρ = [`Geometry::platform_radius`],
    /// so that both halves are dimensionless (dimensionless).
    #[must_use]
    pub fn max_condition(&self) -> f64 {
        self.max_condition
    }
    /// ρ, the RMS distance of the platform joints from the platform origin, mm.
    #[must_use]
    pub fn platform_radius(&self) -> f64 {
        self.platform_radius
    }
    /// The home pose `[x, y, z, a, b, c]`, mm and degrees.
    #[must_use]
    pub fn home(&self) -> Pose<6> {
        self.home
    }

    /// The nominal leg lengths at a pose (no validation), mm.
    pub(super) fn legs_at(&self, t: &Vector3<f64>, r: &Matrix3<f64>) -> [f64; 6] {
        core::array::from_fn(|i| (t + r * self.platform[i] - self.base[i]).norm())
    }

    fn check_home(&self) -> Result<(), InvalidModel> {
        let home = self.home;
        let t = Vector3::new(home[0], home[1], home[2]);
        let legs = self.legs_at(&t, &rotation_of(&home));
        let [lo, hi] = self.leg_range;
        if let Some(i) = legs.iter().position(|l| !(*l >= lo && *l <= hi)) {
            return bad(
                "leg_range",
                if legs[i] < lo { lo } else { hi },
                format!(
                    "excludes the home pose: leg {} is {} mm long there, outside [{lo}, {hi}] mm",
                    i + 1,
                    legs[i]
                ),
            );
        }
        match check_pose_limits(self, &home) {
            Ok(()) => Ok(()),
            Err(KinematicsError::OutsideWorkspace(v)) => {
                bad("home", v.value, format!("the home pose breaks a limit: {v}"))
            }
            Err(e) => bad("home", f64::NAN, format!("the home pose is not admissible: {e}")),
        }
    }
}

fn check_finite(key: &'static str, values: &[f64]) -> Result<(), InvalidModel> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => bad(key, values[i], format!("entry {} must be a finite number", i + 1)),
        None => Ok(()),
    }
}

fn check_ranges(leg_range: [f64; 2], max_angle: [f64; 2], home: &[f64; 6]) -> Result<(), InvalidModel> {
    let [lo, hi] = leg_range;
    if !(lo > 0.0) {
        return bad("leg_range", lo, "the shortest leg must be positive (mm)".into());
    }
    if !(hi > lo) {
        return bad("leg_range", hi, format!("the range [{lo}, {hi}] mm is empty"));
    }
    for (side, angle) in ["base", "platform"].iter().zip(max_angle) {
        if !(angle > 0.0 && angle <= 180.0) {
            return bad(
                "max_joint_angle_deg",
                angle,
                format!("the {side} cone half-angle must lie in (0°, 180°]"),
            );
        }
    }
    for (name, angle) in ["a", "b", "c"].iter().zip(&home[3..]) {
        if angle.abs() > 180.0 {
            return bad(
                "home",
                *angle,
                format!("angle {name} must lie in [-180°, 180°] (degrees, not radians)"),
            );
        }
    }
    Ok(())
}

/// Refuses joints that are all collinear or where three legs or more meet.
fn check_joints(key: &'static str, side: &str, joints: &[Vector3<f64>; 6]) -> Result<(), InvalidModel> {
    let extent = joints
        .iter()
        .flat_map(|a| joints.iter().map(move |b| (a - b).norm()))
        .fold(0.0, f64::max);
    let tol = 1e-9 * extent.max(1.0);
    for (i, a) in joints.iter().enumerate() {
        let meeting: Vec<usize> = (0..6).filter(|&j| (joints[j] - a).norm() <= tol).collect();
        if meeting.len() >= 3 {
            let legs: Vec<String> = meeting.iter().map(|j| (j + 1).to_string()).collect();
            return bad(
                key,
                (i + 1) as f64,
                format!(
                    "legs {} meet in one {side} joint at ({}, {}, {}): at most two legs may share a joint",
                    legs.join(", "),
                    a.x,
                    a.y,
                    a.z
                ),
            );
        }
    }
    if largest_distance_from_line(joints) <= tol {
        return bad(
            key,
            extent,
            format!("the {side} joints are all collinear: the platform is degenerate"),
        );
    }
    Ok(())
}

/// The largest distance of a joint from the line through the two joints farthest apart, mm.
fn largest_distance_from_line(joints: &[Vector3<f64>; 6]) -> f64 {
    let mut pair = (0, 0, 0.0);
    for i in 0..6 {
        for j in i + 1..6 {
            let d = (joints[i] - joints[j]).norm();
            if d > pair.2 {
                pair = (i, j, d);
            }
        }
    }
    if pair.2 == 0.0 {
        return 0.0;
    }
    let axis = (joints[pair.1] - joints[pair.0]) / pair.2;
    joints
        .iter()
        .map(|p| (p - joints[pair.0]).cross(&axis).norm())
        .fold(0.0, f64::max)
}
