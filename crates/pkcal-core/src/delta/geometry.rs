//! Nominal geometry of a linear delta, exactly Klipper's model
//! (`klippy/kinematics/delta.py`), its workspace and its limits.

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::{Matrix3, Vector2, Vector3};

use crate::{InvalidModel, KinematicsError, Limit, LimitViolation};

/// Slack of the command limits, mm: 1 nm, far below a step (10 µm) and far above the
/// rounding of a kinematics round trip (about 1e-12 mm at 300 mm).
pub const COMMAND_TOLERANCE: f64 = 1e-9;

/// Names of the towers, in the order of the commands `a, b, c`.
pub const TOWER_NAMES: [&str; 3] = ["a", "b", "c"];

/// Klipper's default tower angles (stepper_a, stepper_b, stepper_c), degrees.
pub const DEFAULT_TOWER_ANGLES_DEG: [f64; 3] = [210.0, 330.0, 90.0];

/// The smallest arm angle that Klipper's move checks imply, degrees: `delta.py` limits the
/// print radius where a tower would move `4 · SLOW_RATIO` = 12 times faster than the
/// effector's xy, i.e. where the arm's slope above the horizontal is 1/12:
/// atan(1/12) ≈ 4.764° (Klipper also subtracts half a step, about 6 µm, which pkcal omits).
#[must_use]
pub fn klipper_min_arm_angle_deg() -> f64 {
    (1.0f64 / 12.0).atan().to_degrees()
}

/// The values of a delta's machine file, before validation. Names and units follow
/// Klipper's `printer.cfg`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeometrySpec {
    /// `delta_radius`: R, the horizontal distance from the centre to each tower's carriage
    /// joint minus the effector's joint offset, mm.
    pub delta_radius: f64,
    /// `arm_length` of towers a, b, c: Lᵢ, mm.
    pub arm_length: [f64; 3],
    /// `angle` of towers a, b, c: θᵢ, degrees (Klipper's default `[210, 330, 90]`).
    pub tower_angle_deg: [f64; 3],
    /// `position_endstop` of towers a, b, c: eᵢ, the effector's z at the centre when a
    /// carriage triggers its switch, mm.
    pub position_endstop: [f64; 3],
    /// `print_radius`: the largest effector distance from the z axis, mm.
    pub print_radius: f64,
    /// The smallest angle between an arm and the horizontal plane, degrees (Klipper's
    /// implicit value: [`klipper_min_arm_angle_deg`]).
    pub min_arm_angle_deg: f64,
    /// `minimum_z_position`: the lowest effector z, mm (Klipper's default 0).
    pub minimum_z_position: f64,
}

impl GeometrySpec {
    /// The Anycubic Kossel Linear Plus (2017) of Klipper's
    /// `config/printer-anycubic-kossel-plus-2017.cfg`: `delta_radius: 134.4`,
    /// `arm_length: 269.0`, `position_endstop: 295.6`, default tower angles. Its bed is
    /// 230 mm across (that config's `[delta_calibrate] radius: 115`), so
    /// `print_radius` = 115 mm; `minimum_z_position` = 0 and Klipper's arm angle.
    #[must_use]
    pub fn kossel_plus_2017() -> Self {
        Self {
            delta_radius: 134.4,
            arm_length: [269.0; 3],
            tower_angle_deg: DEFAULT_TOWER_ANGLES_DEG,
            position_endstop: [295.6; 3],
            print_radius: 115.0,
            min_arm_angle_deg: klipper_min_arm_angle_deg(),
            minimum_z_position: 0.0,
        }
    }
}

/// A validated nominal geometry with the quantities Klipper derives from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    spec: GeometrySpec,
    towers: [Vector2<f64>; 3],
    abs_endstop: [f64; 3],
    min_arm_sine: f64,
    max_z: f64,
    limit_z: f64,
    travel_max: [f64; 3],
}

fn invalid(key: &'static str, value: f64, reason: String) -> InvalidModel {
    InvalidModel { key, value, reason }
}

impl Geometry {
    /// Validates a specification and derives Klipper's quantities.
    ///
    /// # Errors
    /// [`InvalidModel`] naming the machine-file key and the value: a value that is not
    /// finite, R ≤ 0, an arm not longer than R (Klipper: `above=radius`), a print radius
    /// ≤ 0, a minimum arm angle outside (0°, 90°), two towers at the same angle,
    /// `minimum_z_position` above the lowest endstop (Klipper: `maxval=max_z`), or an arm
    /// angle limit that excludes even the centre.
    pub fn new(spec: &GeometrySpec) -> Result<Self, InvalidModel> {
        check_finite(spec)?;
        check_ranges(spec)?;
        let towers = spec.tower_angle_deg.map(|deg| {
            let (s, c) = deg.to_radians().sin_cos();
            Vector2::new(spec.delta_radius * c, spec.delta_radius * s)
        });
        let r2 = spec.delta_radius * spec.delta_radius;
        let abs_endstop: [f64; 3] =
            core::array::from_fn(|i| spec.position_endstop[i] + (spec.arm_length[i].powi(2) - r2).sqrt());
        let max_z = spec
            .position_endstop
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        if spec.minimum_z_position > max_z {
            let reason = format!("must not exceed the lowest position_endstop {max_z} mm");
            return Err(invalid("minimum_z_position", spec.minimum_z_position, reason));
        }
        let min_arm_sine = spec.min_arm_angle_deg.to_radians().sin();
        let limit_z = (0..3)
            .map(|i| abs_endstop[i] - spec.arm_length[i])
            .fold(f64::INFINITY, f64::min);
        let travel_max = core::array::from_fn(|i| {
            abs_endstop[i] - spec.minimum_z_position - spec.arm_length[i] * min_arm_sine
        });
        let geometry = Self {
            spec: *spec,
            towers,
            abs_endstop,
            min_arm_sine,
            max_z,
            limit_z,
            travel_max,
        };
        geometry.check_centre_admissible()?;
        geometry.check_centre_conditioning()?;
        Ok(geometry)
    }

    /// Refuses towers that coincide to rounding (a delta radius of 1e-320 mm, say): at the
    /// centre the three arms must span space, |det M| above 1e-10 of the product of the
    /// arm lengths (the forward kinematics' own test), else every pose is singular.
    fn check_centre_conditioning(&self) -> Result<(), InvalidModel> {
        let rows: [Vector3<f64>; 3] = core::array::from_fn(|i| {
            let rise = (self.spec.arm_length[i].powi(2) - self.spec.delta_radius.powi(2)).sqrt();
            Vector3::new(self.towers[i].x, self.towers[i].y, rise)
        });
        let det = Matrix3::from_rows(&rows.map(|r| r.transpose())).determinant();
        let scale: f64 = self.spec.arm_length.iter().product();
        if det.abs() > 1e-10 * scale {
            return Ok(());
        }
        let reason = format!(
            "is too small for arms of {:?} mm: the towers coincide to rounding, so every pose is singular (|det| {:.3e} of the arms' product {scale:.3e})",
            self.spec.arm_length,
            det.abs()
        );
        Err(invalid("delta_radius", self.spec.delta_radius, reason))
    }

    fn check_centre_admissible(&self) -> Result<(), InvalidModel> {
        for (name, arm) in TOWER_NAMES.iter().zip(self.spec.arm_length) {
            let rise = (arm.powi(2) - self.spec.delta_radius.powi(2)).sqrt();
            if rise < arm * self.min_arm_sine {
                let reason = format!(
                    "leaves no workspace: tower {name}'s arm is at {:.3}° at the centre",
                    (rise / arm).asin().to_degrees()
                );
                return Err(invalid("min_arm_angle_deg", self.spec.min_arm_angle_deg, reason));
            }
        }
        Ok(())
    }

    /// The built-in printer: [`GeometrySpec::kossel_plus_2017`].
    #[must_use]
    pub fn kossel_plus_2017() -> Self {
        Self::new(&GeometrySpec::kossel_plus_2017())
            .unwrap_or_else(|_| unreachable!("the built-in geometry is valid"))
    }

    /// The specification this geometry was built from.
    #[must_use]
    pub fn spec(&self) -> &GeometrySpec {
        &self.spec
    }
    /// R, `delta_radius`, mm.
    #[must_use]
    pub fn delta_radius(&self) -> f64 {
        self.spec.delta_radius
    }
    /// Lᵢ, the arm lengths, mm.
    #[must_use]
    pub fn arm_length(&self) -> [f64; 3] {
        self.spec.arm_length
    }
    /// (txᵢ, tyᵢ) = R (cos θᵢ, sin θᵢ), the tower positions, mm.
    #[must_use]
    pub fn towers(&self) -> [Vector2<f64>; 3] {
        self.towers
    }
    /// Aᵢ = eᵢ + sqrt(Lᵢ² − R²): the carriage height at the switch (Klipper's
    /// `abs_endstops`), mm.
    #[must_use]
    pub fn abs_endstop(&self) -> [f64; 3] {
        self.abs_endstop
    }
    /// The highest effector z: the lowest `position_endstop` (Klipper's `max_z`), mm.
    #[must_use]
    pub fn max_z(&self) -> f64 {
        self.max_z
    }
    /// The lowest effector z, `minimum_z_position`, mm.
    #[must_use]
    pub fn min_z(&self) -> f64 {
        self.spec.minimum_z_position
    }
    /// min(Aᵢ − Lᵢ): above this z the print radius tapers to `max_z − z` (Klipper's
    /// `limit_z`), mm.
    #[must_use]
    pub fn limit_z(&self) -> f64 {
        self.limit_z
    }
    /// The largest effector distance from the z axis: min(print_radius, min Lᵢ − R), mm.
    #[must_use]
    pub fn max_xy(&self) -> f64 {
        self.spec
            .print_radius
            .min(self.min_arm() - self.spec.delta_radius)
    }
    fn min_arm(&self) -> f64 {
        self.spec.arm_length.iter().copied().fold(f64::INFINITY, f64::min)
    }
    /// The carriage travel below each switch, [0, Aᵢ − min_z − Lᵢ sin(min arm angle)], mm:
    /// the carriage never rises above its switch, and it is lowest with the effector at
    /// `minimum_z_position` and the arm at its smallest angle.
    #[must_use]
    pub fn travel(&self) -> [[f64; 2]; 3] {
        self.travel_max.map(|t| [0.0, t])
    }

    /// The carriage's height above the effector, sqrt(Lᵢ² − (txᵢ − x)² − (tyᵢ − y)²), mm
    /// (Klipper's `kin_delta.c`, without the z).
    ///
    /// # Errors
    /// [`KinematicsError::Domain`] when the effector is farther than Lᵢ from tower i.
    #[inline]
    pub fn arm_rise(&self, i: usize, x: f64, y: f64) -> Result<f64, KinematicsError> {
        let (dx, dy) = (self.towers[i].x - x, self.towers[i].y - y);
        let sq = self.spec.arm_length[i].powi(2) - dx * dx - dy * dy;
        if sq >= 0.0 {
            Ok(sq.sqrt())
        } else {
            Err(KinematicsError::Domain {
                what: "the effector's distance to a tower against its arm",
                value: sq,
            })
        }
    }

    /// The nominal carriage points (txᵢ, tyᵢ, Aᵢ − dᵢ) for commands d, mm.
    #[must_use]
    pub fn carriage_points(&self, d: &Vector3<f64>) -> [Vector3<f64>; 3] {
        core::array::from_fn(|i| Vector3::new(self.towers[i].x, self.towers[i].y, self.abs_endstop[i] - d[i]))
    }

    /// Whether carriage commands (mm below each switch) are within their travel, each to
    /// `tol` mm.
    ///
    /// # Errors
    /// [`KinematicsError::OutsideWorkspace`] naming the first carriage out of range.
    pub fn check_travel(&self, d: &Vector3<f64>, tol: f64) -> Result<(), KinematicsError> {
        for i in 0..3 {
            if !d[i].is_finite() {
                return out(Limit::Finite, TOWER_NAMES[i], d[i], 0.0, true);
            }
        }
        for i in 0..3 {
            if d[i] < -tol {
                return out(Limit::StrokeMin, TOWER_NAMES[i], d[i], 0.0, true);
            }
            if d[i] > self.travel_max[i] + tol {
                return out(Limit::StrokeMax, TOWER_NAMES[i], d[i], self.travel_max[i], false);
            }
        }
        Ok(())
    }

    /// Whether an effector position lies in the nominal workspace, each bound to `tol` mm:
    /// z range, print radius (tapered above [`Geometry::limit_z`] as Klipper does), reach,
    /// the arms' angle, then the carriage travel.
    ///
    /// # Errors
    /// [`KinematicsError::OutsideWorkspace`] naming the first limit broken.
    pub fn check_position(&self, p: &Vector3<f64>, tol: f64) -> Result<(), KinematicsError> {
        for (k, name) in ["x", "y", "z"].into_iter().enumerate() {
            if !p[k].is_finite() {
                return out(Limit::Finite, name, p[k], 0.0, true);
            }
        }
        self.check_height(p.z, tol)?;
        self.check_radius(p.x.hypot(p.y), p.z, tol)?;
        self.check_arm_angles(p, tol)?;
        let command =
            Vector3::from_fn(|i, _| self.abs_endstop[i] - p.z - self.arm_rise(i, p.x, p.y).unwrap_or(0.0));
        self.check_travel(&command, tol)
    }

    fn check_height(&self, z: f64, tol: f64) -> Result<(), KinematicsError> {
        if z < self.min_z() - tol {
            return out(Limit::MinZ, "z", z, self.min_z(), true);
        }
        if z > self.max_z + tol {
            return out(Limit::MaxZ, "z", z, self.max_z, false);
        }
        Ok(())
    }

    fn check_radius(&self, r: f64, z: f64, tol: f64) -> Result<(), KinematicsError> {
        if r > self.spec.print_radius + tol {
            return out(Limit::PrintRadius, "r_xy", r, self.spec.print_radius, false);
        }
        let reach = self.min_arm() - self.spec.delta_radius;
        if r > reach + tol {
            return out(Limit::Reach, "r_xy", r, reach, false);
        }
        if z > self.limit_z && r > self.max_z - z + tol {
            return out(Limit::PrintRadius, "r_xy", r, self.max_z - z, false);
        }
        Ok(())
    }

    fn check_arm_angles(&self, p: &Vector3<f64>, tol: f64) -> Result<(), KinematicsError> {
        const RISE: [&str; 3] = ["h_a - z", "h_b - z", "h_c - z"];
        for (i, quantity) in RISE.into_iter().enumerate() {
            let bound = self.spec.arm_length[i] * self.min_arm_sine;
            let rise = self.arm_rise(i, p.x, p.y).unwrap_or(0.0);
            if rise < bound - tol {
                return out(Limit::MinLinkAngle, quantity, rise, bound, true);
            }
        }
        Ok(())
    }
}

fn out(
    limit: Limit,
    quantity: &'static str,
    value: f64,
    bound: f64,
    lower: bool,
) -> Result<(), KinematicsError> {
    Err(KinematicsError::OutsideWorkspace(LimitViolation {
        limit,
        quantity,
        value,
        bound,
        lower,
    }))
}

fn check_finite(spec: &GeometrySpec) -> Result<(), InvalidModel> {
    let scalars = [
        ("delta_radius", spec.delta_radius),
        ("print_radius", spec.print_radius),
        ("min_arm_angle_deg", spec.min_arm_angle_deg),
        ("minimum_z_position", spec.minimum_z_position),
    ];
    let towers = (0..3).flat_map(|i| {
        [
            ("arm_length", spec.arm_length[i]),
            ("tower_angle_deg", spec.tower_angle_deg[i]),
            ("position_endstop", spec.position_endstop[i]),
        ]
    });
    for (key, value) in scalars.into_iter().chain(towers) {
        if !value.is_finite() {
            return Err(invalid(key, value, "must be a finite number".into()));
        }
    }
    Ok(())
}

fn check_ranges(spec: &GeometrySpec) -> Result<(), InvalidModel> {
    let r = spec.delta_radius;
    if !(r > 0.0) {
        return Err(invalid("delta_radius", r, "must be positive (mm)".into()));
    }
    for (i, &arm) in spec.arm_length.iter().enumerate() {
        if !(arm > r) {
            let reason = format!(
                "tower {}'s arm must be longer than delta_radius = {r} mm",
                TOWER_NAMES[i]
            );
            return Err(invalid("arm_length", arm, reason));
        }
    }
    if !(spec.print_radius > 0.0) {
        return Err(invalid(
            "print_radius",
            spec.print_radius,
            "must be positive (mm)".into(),
        ));
    }
    let angle = spec.min_arm_angle_deg;
    if !(angle > 0.0 && angle < 90.0) {
        return Err(invalid(
            "min_arm_angle_deg",
            angle,
            "must lie in (0°, 90°)".into(),
        ));
    }
    check_distinct_towers(&spec.tower_angle_deg)
}

fn check_distinct_towers(angles: &[f64; 3]) -> Result<(), InvalidModel> {
    for (i, j) in [(0, 1), (1, 2), (0, 2)] {
        let gap = (angles[i] - angles[j]).rem_euclid(360.0);
        if gap.min(360.0 - gap) < 1e-6 {
            let reason = format!(
                "towers {} and {} stand at the same angle",
                TOWER_NAMES[i], TOWER_NAMES[j]
            );
            return Err(invalid("tower_angle_deg", angles[j], reason));
        }
    }
    Ok(())
}
