//! The 21 error parameters of a real linear delta (issue 13).

use super::Geometry;
use super::rail::TowerErrors;
use crate::InvalidModel;
#[cfg(not(feature = "std"))]
use crate::prelude::*;

/// Names of the 21 error parameters, in the order of [`ErrorParams::to_array`]: seven groups
/// of three towers (a, b, c).
pub const PARAM_NAMES: [&str; 21] = [
    "radius_a",
    "radius_b",
    "radius_c",
    "angle_a",
    "angle_b",
    "angle_c",
    "arm_a",
    "arm_b",
    "arm_c",
    "endstop_a",
    "endstop_b",
    "endstop_c",
    "tilt_radial_a",
    "tilt_radial_b",
    "tilt_radial_c",
    "tilt_tangential_a",
    "tilt_tangential_b",
    "tilt_tangential_c",
    "scale_a",
    "scale_b",
    "scale_c",
];

/// The per-tower errors of a real delta; index 0, 1, 2 = tower a, b, c. All zero: the
/// nominal (Klipper) machine.
///
/// Tower i's rail passes at z = 0 through (R + radius_i)(cos φᵢ, sin φᵢ) with
/// φᵢ = θᵢ + angle_i; its direction is the unit vector of
/// tan(tilt_radial_i) r̂ᵢ + tan(tilt_tangential_i) t̂ᵢ + ẑ with r̂ᵢ = (cos θᵢ, sin θᵢ, 0)
/// and t̂ᵢ = ẑ × r̂ᵢ; rail distance is measured from that z = 0 point, the switch sits at
/// Aᵢ + endstop_i, the arm is Lᵢ + arm_i, and a command dᵢ puts the carriage
/// (1 + scale_i) dᵢ below the switch.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorParams {
    /// Radial offset of each tower, mm.
    pub radius: [f64; 3],
    /// Angular offset of each tower, DEGREES (as Klipper's `angle`).
    pub angle_deg: [f64; 3],
    /// Deviation of each arm from its nominal length, mm.
    pub arm: [f64; 3],
    /// Shift of each switch along its rail, upwards positive, mm.
    pub endstop: [f64; 3],
    /// Lean of each rail towards its radial direction r̂ᵢ, rad.
    pub tilt_radial: [f64; 3],
    /// Lean of each rail towards its tangential direction t̂ᵢ = ẑ × r̂ᵢ, rad.
    pub tilt_tangential: [f64; 3],
    /// Error of each carriage's travel per commanded mm (steps-per-mm error), dimensionless.
    pub scale: [f64; 3],
}

impl ErrorParams {
    /// The parameters in the order of [`PARAM_NAMES`].
    #[must_use]
    pub fn to_array(&self) -> [f64; 21] {
        let groups = self.groups();
        core::array::from_fn(|k| groups[k / 3][k % 3])
    }

    /// Parameters from values in the order of [`PARAM_NAMES`].
    #[must_use]
    pub fn from_array(v: [f64; 21]) -> Self {
        let g = |group: usize| [v[3 * group], v[3 * group + 1], v[3 * group + 2]];
        Self {
            radius: g(0),
            angle_deg: g(1),
            arm: g(2),
            endstop: g(3),
            tilt_radial: g(4),
            tilt_tangential: g(5),
            scale: g(6),
        }
    }

    fn groups(&self) -> [[f64; 3]; 7] {
        [
            self.radius,
            self.angle_deg,
            self.arm,
            self.endstop,
            self.tilt_radial,
            self.tilt_tangential,
            self.scale,
        ]
    }

    pub(crate) fn tower(&self, i: usize) -> TowerErrors {
        TowerErrors {
            radius: self.radius[i],
            angle_deg: self.angle_deg[i],
            arm: self.arm[i],
            endstop: self.endstop[i],
            tilt_radial: self.tilt_radial[i],
            tilt_tangential: self.tilt_tangential[i],
            scale: self.scale[i],
        }
    }

    /// Whether the errors describe a physical machine with this nominal geometry.
    pub(crate) fn validate(&self, geometry: &Geometry) -> Result<(), InvalidModel> {
        let values = self.to_array();
        for (&key, &value) in PARAM_NAMES.iter().zip(values.iter()) {
            if !value.is_finite() {
                return Err(InvalidModel {
                    key,
                    value,
                    reason: "must be a finite number".into(),
                });
            }
        }
        let r = geometry.delta_radius();
        let arms = geometry.arm_length();
        for (i, &key) in PARAM_NAMES.iter().enumerate() {
            let (group, tower) = (i / 3, i % 3);
            let value = values[i];
            let reason = match group {
                0 if r + value <= 0.0 => {
                    format!("makes the tower's radius R + {key} non-positive (R = {r} mm)")
                }
                2 if arms[tower] + value <= 0.0 => {
                    format!("makes the arm L + {key} non-positive (L = {} mm)", arms[tower])
                }
                4 | 5 if !(value.abs() < core::f64::consts::FRAC_PI_4) => {
                    "must be below 45° (π/4 rad) in size".into()
                }
                6 if value <= -1.0 => "must exceed -1 (a carriage that does not move)".into(),
                _ => continue,
            };
            return Err(InvalidModel { key, value, reason });
        }
        Ok(())
    }
}
