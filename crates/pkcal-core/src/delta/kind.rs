//! The linear delta's description: axes, parameters and machine-file schema (issue 13).

use super::{ErrorParams, Geometry, GeometrySpec, LinearDelta};
use crate::InvalidModel;
use crate::kind::{
    Axis, Field, GeometryValues, Kind, KindInfo, Param, Shape, Unit, check_geometry_shape, check_param_count,
};
#[cfg(not(feature = "std"))]
use crate::prelude::*;

const MM: Unit = Unit::Millimetre;
const DEG: Unit = Unit::Degree;
const RAD: Unit = Unit::Radian;
const ONE: Unit = Unit::Dimensionless;

/// The 21 error parameters in the order of [`super::PARAM_NAMES`]; typical errors are the
/// tolerances of issue 13's study (radius and arm 0.3 mm, angle 0.3°, endstop 2 mm, tilt
/// 1e-3 rad, scale 2e-3).
const PARAMS: [Param; 21] = [
    Param::new("radius_a", MM, 0.3, "radial offset of tower a"),
    Param::new("radius_b", MM, 0.3, "radial offset of tower b"),
    Param::new("radius_c", MM, 0.3, "radial offset of tower c"),
    Param::new("angle_a", DEG, 0.3, "angular offset of tower a"),
    Param::new("angle_b", DEG, 0.3, "angular offset of tower b"),
    Param::new("angle_c", DEG, 0.3, "angular offset of tower c"),
    Param::new("arm_a", MM, 0.3, "deviation of arm a from arm_length"),
    Param::new("arm_b", MM, 0.3, "deviation of arm b from arm_length"),
    Param::new("arm_c", MM, 0.3, "deviation of arm c from arm_length"),
    Param::new(
        "endstop_a",
        MM,
        2.0,
        "shift of switch a along its rail, up positive",
    ),
    Param::new(
        "endstop_b",
        MM,
        2.0,
        "shift of switch b along its rail, up positive",
    ),
    Param::new(
        "endstop_c",
        MM,
        2.0,
        "shift of switch c along its rail, up positive",
    ),
    Param::new(
        "tilt_radial_a",
        RAD,
        1e-3,
        "lean of rail a towards its radial direction",
    ),
    Param::new(
        "tilt_radial_b",
        RAD,
        1e-3,
        "lean of rail b towards its radial direction",
    ),
    Param::new(
        "tilt_radial_c",
        RAD,
        1e-3,
        "lean of rail c towards its radial direction",
    ),
    Param::new(
        "tilt_tangential_a",
        RAD,
        1e-3,
        "lean of rail a towards z × its radial direction",
    ),
    Param::new(
        "tilt_tangential_b",
        RAD,
        1e-3,
        "lean of rail b towards z × its radial direction",
    ),
    Param::new(
        "tilt_tangential_c",
        RAD,
        1e-3,
        "lean of rail c towards z × its radial direction",
    ),
    Param::new(
        "scale_a",
        ONE,
        2e-3,
        "travel error of carriage a per commanded mm (steps/mm)",
    ),
    Param::new(
        "scale_b",
        ONE,
        2e-3,
        "travel error of carriage b per commanded mm (steps/mm)",
    ),
    Param::new(
        "scale_c",
        ONE,
        2e-3,
        "travel error of carriage c per commanded mm (steps/mm)",
    ),
];

/// Klipper's implicit minimum arm angle, atan(1/12) in degrees (see
/// [`super::klipper_min_arm_angle_deg`]), as a constant for the schema's default.
const KLIPPER_MIN_ARM_ANGLE_DEG: [f64; 1] = [4.763_641_690_726_18];

const GEOMETRY: [Field; 7] = [
    Field::required(
        "delta_radius",
        Shape::Scalar,
        MM,
        "R: centre to each tower's carriage joint less the effector's joint offset",
    ),
    Field::required(
        "arm_length",
        Shape::PerItem(3),
        MM,
        "L: arm (diagonal rod) length, one number or [a, b, c]",
    ),
    Field::optional(
        "tower_angle_deg",
        Shape::Array(3),
        DEG,
        "tower angles [a, b, c]",
        &[210.0, 330.0, 90.0],
    ),
    Field::required(
        "position_endstop",
        Shape::PerItem(3),
        MM,
        "effector z at the centre when the carriage triggers its switch, one or [a, b, c]",
    ),
    Field::required(
        "print_radius",
        Shape::Scalar,
        MM,
        "largest effector distance from the z axis",
    ),
    Field::optional(
        "min_arm_angle_deg",
        Shape::Scalar,
        DEG,
        "smallest arm angle above the horizontal (Klipper's implicit atan(1/12))",
        &KLIPPER_MIN_ARM_ANGLE_DEG,
    ),
    Field::optional(
        "minimum_z_position",
        Shape::Scalar,
        MM,
        "lowest effector z",
        &[0.0],
    ),
];

/// The linear delta kind: Klipper's model exactly, plus 21 per-tower errors.
pub const INFO: KindInfo = KindInfo {
    name: "linear-delta",
    aliases: &["delta"],
    title: "linear delta (delta 3D printer): Klipper's model plus 21 per-tower errors",
    command_axes: &[Axis::new("a", MM), Axis::new("b", MM), Axis::new("c", MM)],
    pose_axes: &[Axis::new("x", MM), Axis::new("y", MM), Axis::new("z", MM)],
    params: &PARAMS,
    geometry: &GEOMETRY,
    notes: &[
        "Commands a, b, c: each carriage's distance below its endstop switch, mm, counted",
        "downwards as Klipper counts its stable positions (times the step distance).",
        "Pose x, y, z: the effector (nozzle), mm. Towers at R (cos θ, sin θ).",
        "Error angles in degrees, tilts in radians, scales dimensionless, the rest in mm.",
    ],
};

impl Kind<3, 3> for LinearDelta {
    const INFO: &'static KindInfo = &INFO;

    fn default_machine() -> Self {
        LinearDelta::kossel_plus_2017()
    }

    fn pose_bounds(&self) -> [[f64; 2]; 3] {
        let g = self.geometry();
        let r = g.max_xy();
        [[-r, r], [-r, r], [g.min_z(), g.max_z()]]
    }

    fn geometry_values(&self) -> GeometryValues {
        let s = self.geometry().spec();
        vec![
            vec![s.delta_radius],
            s.arm_length.to_vec(),
            s.tower_angle_deg.to_vec(),
            s.position_endstop.to_vec(),
            vec![s.print_radius],
            vec![s.min_arm_angle_deg],
            vec![s.minimum_z_position],
        ]
    }

    fn from_values(geometry: &[Vec<f64>], params: &[f64]) -> Result<Self, InvalidModel> {
        check_geometry_shape(&INFO, geometry)?;
        check_param_count(&INFO, params)?;
        let three = |k: usize| [geometry[k][0], geometry[k][1], geometry[k][2]];
        let spec = GeometrySpec {
            delta_radius: geometry[0][0],
            arm_length: three(1),
            tower_angle_deg: three(2),
            position_endstop: three(3),
            print_radius: geometry[4][0],
            min_arm_angle_deg: geometry[5][0],
            minimum_z_position: geometry[6][0],
        };
        let mut array = [0.0; 21];
        array.copy_from_slice(params);
        LinearDelta::new(Geometry::new(&spec)?, ErrorParams::from_array(array))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_linear_delta_conforms() {
        crate::testing::conformance::<LinearDelta, 3, 3>(11);
    }

    #[test]
    fn the_schema_default_is_klippers_arm_angle() {
        assert!((KLIPPER_MIN_ARM_ANGLE_DEG[0] - super::super::klipper_min_arm_angle_deg()).abs() < 1e-12);
    }
}
