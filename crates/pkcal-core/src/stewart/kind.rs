//! The Stewart platform's description: axes, parameters and machine-file schema (issue 14).

use super::{DEFAULT_MAX_CONDITION, ErrorParams, Geometry, PARAM_NAMES, Stewart, pose_error};
use crate::kind::{
    Axis, Field, GeometryValues, Kind, KindInfo, Param, Shape, Unit, check_geometry_shape, check_param_count,
};
#[cfg(not(feature = "std"))]
use crate::prelude::*;
use crate::{InvalidModel, Pose};

const MM: Unit = Unit::Millimetre;

/// The 48 error parameters in the order of [`PARAM_NAMES`]: joint positions and leg
/// offsets (typical error 0.1 mm) and leg scales (1e-3).
const PARAMS: [Param; 48] = {
    let mut params = [Param::new("", MM, 0.1, ""); 48];
    let mut k = 0;
    while k < 48 {
        let (unit, typical, description) = match k / 18 {
            0 if k < 18 => (MM, 0.1, "base joint position error, base frame"),
            1 if k < 36 => (MM, 0.1, "platform joint position error, platform frame"),
            _ if k < 42 => (MM, 0.1, "leg length offset"),
            _ => (Unit::Dimensionless, 1e-3, "leg length scale error"),
        };
        params[k] = Param::new(PARAM_NAMES[k], unit, typical, description);
        k += 1;
    }
    params
};

const GEOMETRY: [Field; 6] = [
    Field::required(
        "base_joints",
        Shape::Points(6),
        MM,
        "B1..B6, the base joints in the base frame",
    ),
    Field::required(
        "platform_joints",
        Shape::Points(6),
        MM,
        "P1..P6, the platform joints in the platform frame",
    ),
    Field::required("leg_range", Shape::Array(2), MM, "[min, max] of every leg length"),
    Field::required(
        "max_joint_angle_deg",
        Shape::PerItem(2),
        Unit::Degree,
        "joint cone half-angles, one number or [base, platform]",
    ),
    Field::required(
        "home",
        Shape::Array(6),
        MM,
        "the home pose [x, y, z, a, b, c] (mm, degrees)",
    ),
    Field::optional(
        "max_condition",
        Shape::Scalar,
        Unit::Dimensionless,
        "singularity margin: the largest condition number of the scaled leg Jacobian",
        &[DEFAULT_MAX_CONDITION],
    ),
];

/// The Stewart platform kind (a general 6-6 hexapod), in LinuxCNC's pose convention.
pub const INFO: KindInfo = KindInfo {
    name: "stewart",
    aliases: &["hexapod"],
    title: "Stewart platform (6-6 hexapod), LinuxCNC pose convention",
    command_axes: &[
        Axis::new("l1", MM),
        Axis::new("l2", MM),
        Axis::new("l3", MM),
        Axis::new("l4", MM),
        Axis::new("l5", MM),
        Axis::new("l6", MM),
    ],
    pose_axes: &[
        Axis::new("x", MM),
        Axis::new("y", MM),
        Axis::new("z", MM),
        Axis::new("a", Unit::Degree),
        Axis::new("b", Unit::Degree),
        Axis::new("c", Unit::Degree),
    ],
    params: &PARAMS,
    geometry: &GEOMETRY,
    notes: &[
        "Commands l1..l6: leg lengths, mm. Pose x, y, z (mm): the platform frame's origin in",
        "the base frame; a, b, c: roll, pitch, yaw in DEGREES with R = Rz(c)·Ry(b)·Rx(a),",
        "LinuxCNC's genhexkins convention. Leg i: |t + R·Pi − Bi|.",
    ],
};

impl Kind<6, 6> for Stewart {
    const INFO: &'static KindInfo = &INFO;

    fn default_machine() -> Self {
        Stewart::real_sized()
    }

    /// A box around home whose half-side is half the leg stroke in position and 15° in
    /// angle: a hexapod's workspace has no simple bounding box, and this one holds the
    /// poses plans and tests sample.
    fn pose_bounds(&self) -> [[f64; 2]; 6] {
        let g = self.geometry();
        let half = 0.5 * (g.leg_range()[1] - g.leg_range()[0]);
        let home = g.home();
        core::array::from_fn(|i| {
            let h = if i < 3 { half } else { 15.0 };
            [home[i] - h, home[i] + h]
        })
    }

    fn pose_error(&self, a: &Pose<6>, b: &Pose<6>) -> Pose<6> {
        pose_error(a, b)
    }

    fn geometry_values(&self) -> GeometryValues {
        let g = self.geometry();
        vec![
            g.base_joints().as_flattened().to_vec(),
            g.platform_joints().as_flattened().to_vec(),
            g.leg_range().to_vec(),
            g.max_joint_angle_deg().to_vec(),
            g.home().as_slice().to_vec(),
            vec![g.max_condition()],
        ]
    }

    fn from_values(geometry: &[Vec<f64>], params: &[f64]) -> Result<Self, InvalidModel> {
        check_geometry_shape(&INFO, geometry)?;
        check_param_count(&INFO, params)?;
        let points = |k: usize| -> [[f64; 3]; 6] {
            core::array::from_fn(|i| [geometry[k][3 * i], geometry[k][3 * i + 1], geometry[k][3 * i + 2]])
        };
        let home: [f64; 6] = core::array::from_fn(|i| geometry[4][i]);
        let g = Geometry::new(
            points(0),
            points(1),
            [geometry[2][0], geometry[2][1]],
            [geometry[3][0], geometry[3][1]],
            home,
        )?;
        let g = if geometry[5][0] == DEFAULT_MAX_CONDITION {
            g
        } else {
            g.with_max_condition(geometry[5][0])?
        };
        let mut array = [0.0; 48];
        array.copy_from_slice(params);
        Stewart::new(g, ErrorParams::from_array(&array))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stewart_platform_conforms() {
        crate::testing::conformance::<Stewart, 6, 6>(13);
    }

    #[test]
    fn the_parameter_table_follows_the_names() {
        assert!(PARAMS.iter().zip(PARAM_NAMES).all(|(p, n)| p.name == n));
        assert_eq!(PARAMS[17].unit, MM);
        assert_eq!(PARAMS[41].description, "leg length offset");
        assert_eq!(PARAMS[47].unit, Unit::Dimensionless);
    }
}
