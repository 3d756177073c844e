//! The linear delta (issue 13): three carriages on vertical towers, each driving a pair of
//! parallel arms to the effector. The nominal model is Klipper's (`klippy/kinematics/delta.py`,
//! `klippy/chelper/kin_delta.c`, `klippy/mathutil.py`); the real model adds 21 per-tower
//! errors, with closed-form inverse and forward kinematics and analytic Jacobians.
//!
//! Commands `a, b, c` are each carriage's distance below its endstop switch, mm: Klipper's
//! "stable position" (steps since the switch, `delta_calibrate.py`) times the step
//! distance, (Aᵢ − hᵢ) with Aᵢ = position_endstopᵢ + sqrt(Lᵢ² − R²) and hᵢ the carriage
//! height. The pose is the effector's (x, y, z), mm.
//!
//! ```
//! use pkcal_core::{LinearDelta, Mechanism, Pose};
//! let printer = LinearDelta::kossel_plus_2017();
//! let centre = Pose::<3>::new(0.0, 0.0, 0.0);
//! let homed = printer.ideal_inverse(&centre)?;
//! // At the centre every carriage is position_endstop below its switch.
//! assert!((homed.x - 295.6).abs() < 1e-9);
//! assert!((printer.ideal_forward(&homed)? - centre).norm() < 1e-9);
//! # Ok::<(), pkcal_core::KinematicsError>(())
//! ```

mod errors;
mod geometry;
pub mod kind;
mod rail;
mod trilateration;

#[cfg(not(feature = "std"))]
use crate::prelude::*;
pub use errors::{ErrorParams, PARAM_NAMES};
pub use geometry::{
    COMMAND_TOLERANCE, DEFAULT_TOWER_ANGLES_DEG, Geometry, GeometrySpec, TOWER_NAMES,
    klipper_min_arm_angle_deg,
};

use nalgebra::{DMatrix, Matrix3, SMatrix, Vector3};

use crate::mechanism::{Command, Mechanism, NewtonOptions, Pose};
use crate::{InvalidModel, KinematicsError};
use rail::Rail;
use trilateration::{Miss, depth_on_lower_side, lower_intersection};

const CARRIAGES: [&str; 3] = ["carriage a", "carriage b", "carriage c"];

/// A linear delta: the nominal geometry, which its firmware computes with, and the error
/// parameters of the real machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearDelta {
    geometry: Geometry,
    errors: ErrorParams,
    rails: [Rail; 3],
    nominal_rails: [Rail; 3],
}

impl LinearDelta {
    /// A machine from its nominal geometry and its errors.
    ///
    /// # Errors
    /// [`InvalidModel`] naming the parameter when an error is not finite, makes an arm or
    /// the tower's radius non-positive, leans a rail 45° or more, or has scale ≤ −1.
    pub fn new(geometry: Geometry, errors: ErrorParams) -> Result<Self, InvalidModel> {
        errors.validate(&geometry)?;
        Ok(Self::build(geometry, errors))
    }

    fn build(geometry: Geometry, errors: ErrorParams) -> Self {
        let rails_for = |e: &ErrorParams| {
            core::array::from_fn(|i| {
                let spec = geometry.spec();
                let a = geometry.abs_endstop()[i];
                Rail::new(
                    spec.tower_angle_deg[i],
                    spec.delta_radius,
                    spec.arm_length[i],
                    a,
                    &e.tower(i),
                )
            })
        };
        Self {
            geometry,
            errors,
            rails: rails_for(&errors),
            nominal_rails: rails_for(&ErrorParams::default()),
        }
    }

    /// The nominal machine (no errors).
    #[must_use]
    pub fn nominal(geometry: Geometry) -> Self {
        Self::build(geometry, ErrorParams::default())
    }

    /// The nominal Anycubic Kossel Linear Plus of [`GeometrySpec::kossel_plus_2017`].
    #[must_use]
    pub fn kossel_plus_2017() -> Self {
        Self::nominal(Geometry::kossel_plus_2017())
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

    /// The same machine without errors: the model its firmware uses.
    #[must_use]
    pub fn to_nominal(&self) -> Self {
        Self::nominal(self.geometry)
    }

    /// [`Mechanism::with_params`] without the panic: the same nominal machine with other
    /// errors, in the order of [`PARAM_NAMES`].
    ///
    /// # Errors
    /// [`InvalidModel`] with key `params` and the length given when it is not 21, or as
    /// [`LinearDelta::new`].
    pub fn try_with_params(&self, params: &[f64]) -> Result<Self, InvalidModel> {
        let array: [f64; 21] = params.try_into().map_err(|_| InvalidModel {
            key: "params",
            value: params.len() as f64,
            reason: "a linear delta has 21 error parameters".into(),
        })?;
        Self::new(self.geometry, ErrorParams::from_array(array))
    }

    /// The real carriage joints at a command, mm.
    #[must_use]
    pub fn carriage_points(&self, command: &Command<3>) -> [Vector3<f64>; 3] {
        core::array::from_fn(|i| self.rails[i].carriage(command[i]))
    }

    fn effector(rails: &[Rail; 3], command: &Command<3>) -> Result<Vector3<f64>, Miss> {
        if let Some(d) = command.iter().find(|d| !d.is_finite()) {
            return Err(Miss::NotFinite(*d));
        }
        let centres = core::array::from_fn(|i| rails[i].carriage(command[i]));
        lower_intersection(&centres, rails.map(|r| r.arm * r.arm))
    }

    /// The effector E, the inverse of M (rows (E − Cᵢ)ᵀ: the gradients of the closure
    /// equations ½|E − Cᵢ|² = ½Lᵢ²) and the offsets E − Cᵢ.
    fn closure(rails: &[Rail; 3], command: &Command<3>) -> Result<Closure, KinematicsError> {
        let effector = Self::effector(rails, command).map_err(real_miss)?;
        let offsets: [Vector3<f64>; 3] = core::array::from_fn(|i| effector - rails[i].carriage(command[i]));
        let m = Matrix3::from_rows(&offsets.map(|o| o.transpose()));
        let det = m.determinant();
        // |det M| against the product of its row lengths: the sine-like volume of the arms.
        let scale = offsets.iter().map(|o| o.norm_squared()).product::<f64>().sqrt();
        match m.try_inverse() {
            Some(inverse) if det.abs() > 1e-10 * scale => Ok(Closure { inverse, offsets }),
            _ => Err(KinematicsError::Singular { determinant: det }),
        }
    }

    /// ∂E/∂d by implicit differentiation of (E − Cᵢ)·(E − Cᵢ) = Lᵢ²:
    /// M dE = −diag((1 + scaleᵢ)(E − Cᵢ)·uᵢ) dd, since ∂Cᵢ/∂dᵢ = −(1 + scaleᵢ) uᵢ.
    fn pose_jacobian(rails: &[Rail; 3], command: &Command<3>) -> Result<SMatrix<f64, 3, 3>, KinematicsError> {
        let c = Self::closure(rails, command)?;
        let diag = Vector3::from_fn(|i, _| -rails[i].gain * c.offsets[i].dot(&rails[i].dir));
        Ok(c.inverse * Matrix3::from_diagonal(&diag))
    }
}

impl LinearDelta {
    /// Refuses a pose on the far side of the plane of its carriage joints `carriages`
    /// (rails leaning near 45°, radius errors of tens of percent): the arms reach it, but
    /// only in the upper assembly, which the forward kinematics (the lower point) never
    /// returns, so the command would not round trip. The side is a sign (no square root
    /// on the way of every inverse); the depth is computed for the message only.
    fn check_assembly(pose: &Pose<3>, carriages: &[Vector3<f64>; 3]) -> Result<(), KinematicsError> {
        let c = carriages;
        let normal = (c[1] - c[0]).cross(&(c[2] - c[0]));
        // lower_intersection steps along −ez when ez points up, else along ez.
        let lower_side = if normal.z > 0.0 { -normal } else { normal };
        if (pose - c[0]).dot(&lower_side) >= 0.0 {
            return Ok(());
        }
        match depth_on_lower_side(c, pose) {
            Some(depth) if depth < 0.0 => Err(KinematicsError::Domain {
                what: "the effector's depth below the plane of the carriage joints, mm (above it: the upper assembly, which the forward kinematics does not take)",
                value: depth,
            }),
            _ => Ok(()),
        }
    }
}

struct Closure {
    inverse: Matrix3<f64>,
    offsets: [Vector3<f64>; 3],
}

fn real_miss(miss: Miss) -> KinematicsError {
    match miss {
        Miss::Apart(gap) => KinematicsError::CannotAssemble {
            joint: "effector",
            gap,
        },
        Miss::Degenerate => KinematicsError::Singular { determinant: 0.0 },
        Miss::NotFinite(value) => KinematicsError::Domain {
            what: "a carriage command",
            value,
        },
    }
}

fn ideal_miss(miss: Miss) -> KinematicsError {
    match miss {
        Miss::Apart(gap) => KinematicsError::Domain {
            what: "the gap between the three arm spheres",
            value: gap,
        },
        Miss::Degenerate => KinematicsError::Singular { determinant: 0.0 },
        Miss::NotFinite(value) => KinematicsError::Domain {
            what: "a carriage command",
            value,
        },
    }
}

impl Mechanism<3, 3> for LinearDelta {
    fn param_names(&self) -> &'static [&'static str] {
        &PARAM_NAMES
    }

    fn params(&self) -> Vec<f64> {
        self.errors.to_array().to_vec()
    }

    fn is_nominal(&self) -> bool {
        self.errors == ErrorParams::default()
    }

    /// Does not validate the values (see [`LinearDelta::try_with_params`]).
    fn with_params(&self, params: &[f64]) -> Self {
        let array: [f64; 21] = params
            .try_into()
            .unwrap_or_else(|_| panic!("the linear delta has 21 error parameters, got {}", params.len()));
        Self::build(self.geometry, ErrorParams::from_array(array))
    }

    /// Klipper's `kin_delta.c`: hᵢ = z + sqrt(Lᵢ² − (txᵢ − x)² − (tyᵢ − y)²), and the
    /// command is Aᵢ − hᵢ.
    #[inline]
    fn ideal_inverse(&self, pose: &Pose<3>) -> Result<Command<3>, KinematicsError> {
        let a = self.geometry.abs_endstop();
        let mut d = Command::<3>::zeros();
        for i in 0..3 {
            d[i] = a[i] - (pose.z + self.geometry.arm_rise(i, pose.x, pose.y)?);
        }
        Ok(d)
    }

    /// Klipper's `_actuator_to_cartesian`: trilateration of the spheres of radius Lᵢ about
    /// (txᵢ, tyᵢ, Aᵢ − dᵢ), lower root.
    #[inline]
    fn ideal_forward(&self, command: &Command<3>) -> Result<Pose<3>, KinematicsError> {
        Self::effector(&self.nominal_rails, command).map_err(ideal_miss)
    }

    fn ideal_jacobian(&self, command: &Command<3>) -> Result<SMatrix<f64, 3, 3>, KinematicsError> {
        Self::pose_jacobian(&self.nominal_rails, command)
    }

    /// Trilateration of the spheres of radius Lᵢ + arm_i about the real carriage joints.
    #[inline]
    fn forward(&self, command: &Command<3>) -> Result<Pose<3>, KinematicsError> {
        Self::effector(&self.rails, command).map_err(real_miss)
    }

    fn jacobian(&self, command: &Command<3>) -> Result<SMatrix<f64, 3, 3>, KinematicsError> {
        Self::pose_jacobian(&self.rails, command)
    }

    /// ∂E/∂p = −M⁻¹ ∂F/∂p with Fᵢ = ½|E − Cᵢ|² − ½Lᵢ²: for a parameter of tower i only
    /// Fᵢ depends on it, ∂Fᵢ/∂p = −(E − Cᵢ)·∂Cᵢ/∂p, and ∂Fᵢ/∂arm_i = −(Lᵢ + arm_i).
    fn param_jacobian(&self, command: &Command<3>) -> Result<DMatrix<f64>, KinematicsError> {
        let c = Self::closure(&self.rails, command)?;
        let mut j = DMatrix::zeros(3, 21);
        for (i, rail) in self.rails.iter().enumerate() {
            let lever = c.inverse.column(i).into_owned();
            let [radius, angle, endstop, tilt_r, tilt_t, scale] = rail.d_carriage(command[i]);
            let along = |dc: Vector3<f64>| c.offsets[i].dot(&dc);
            let columns = [
                along(radius),
                along(angle),
                rail.arm,
                along(endstop),
                along(tilt_r),
                along(tilt_t),
            ];
            for (group, g) in columns.into_iter().chain([along(scale)]).enumerate() {
                j.set_column(3 * group + i, &(lever * g));
            }
        }
        Ok(j)
    }

    /// Carriage travel (each command in [0, Aᵢ − min_z − Lᵢ sin θ_min]), then the
    /// workspace of the pose the nominal machine reaches, all to [`COMMAND_TOLERANCE`].
    fn check_command(&self, command: &Command<3>) -> Result<(), KinematicsError> {
        self.geometry.check_travel(command, COMMAND_TOLERANCE)?;
        self.geometry
            .check_position(&self.ideal_forward(command)?, COMMAND_TOLERANCE)
    }

    /// z in [minimum_z_position, max_z], xy within `print_radius` (tapered to max_z − z
    /// above `limit_z`, as Klipper does) and min Lᵢ − R, every arm at least θ_min above the
    /// horizontal, every carriage within its travel.
    fn check_pose(&self, pose: &Pose<3>) -> Result<(), KinematicsError> {
        self.geometry.check_position(pose, 0.0)
    }

    /// Closed form, carriage by carriage (each a quadratic along its tilted rail); the
    /// Newton options are not used.
    fn inverse_with(&self, pose: &Pose<3>, _options: NewtonOptions) -> Result<Command<3>, KinematicsError> {
        let mut d = Command::<3>::zeros();
        let mut carriages = [Vector3::zeros(); 3];
        for (i, rail) in self.rails.iter().enumerate() {
            (d[i], carriages[i]) =
                rail.carriage_above(pose)
                    .map_err(|e| KinematicsError::CannotAssemble {
                        joint: CARRIAGES[i],
                        gap: e.gap,
                    })?;
            // Unvalidated errors (with_params) can make a scale of −1: no finite command.
            if !d[i].is_finite() {
                return Err(KinematicsError::Domain {
                    what: "a carriage command (is 1 + scale zero?)",
                    value: d[i],
                });
            }
        }
        Self::check_assembly(pose, &carriages)?;
        Ok(d)
    }
}

#[cfg(test)]
mod tests;
