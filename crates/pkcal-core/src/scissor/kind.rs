//! The scissor mechanism's description: its axes, parameters and machine-file schema.

use super::{ErrorParams, Geometry, Scissor};
use crate::kind::{Axis, Field, GeometryValues, Kind, KindInfo, Param, Shape, Unit, check_geometry_shape};
#[cfg(not(feature = "std"))]
use crate::prelude::*;
use crate::{InvalidModel, kind::check_param_count};

const MM: Unit = Unit::Millimetre;

/// A parameter; its typical error is 0.1 mm for lengths and 1e-3 for scales and angles.
const fn param(name: &'static str, unit: Unit, description: &'static str) -> Param {
    let typical = match unit {
        Unit::Millimetre => 0.1,
        _ => 1e-3,
    };
    Param {
        name,
        unit,
        description,
        typical,
    }
}

/// The error parameters, in the order of [`super::PARAM_NAMES`] (spec section 3).
const PARAMS: [Param; 13] = [
    param("h1", MM, "lateral offset of pivot A from the rail line"),
    param("h2", MM, "lateral offset of pivot B from the rail line"),
    param("e1", MM, "zero offset of slider A"),
    param("e2", MM, "zero offset of slider B"),
    param(
        "s1",
        Unit::Dimensionless,
        "scale error of slider A (lead-screw pitch)",
    ),
    param("s2", Unit::Dimensionless, "scale error of slider B"),
    param(
        "gamma",
        Unit::Radian,
        "tilt of the rail from the y axis, positive towards +x",
    ),
    param("dl_ac", MM, "deviation of |AC| from l"),
    param("dl_cp", MM, "deviation of |CP| from l"),
    param("dl_bc", MM, "deviation of |BC| from l"),
    param("dl_cq", MM, "deviation of |CQ| from l"),
    param("dl_pe", MM, "deviation of |PE| from l"),
    param("dl_qe", MM, "deviation of |QE| from l"),
];

const GEOMETRY: [Field; 4] = [
    Field {
        name: "link_length",
        shape: Shape::Scalar,
        unit: MM,
        description: "l, the nominal length of every half link",
        default: None,
    },
    Field {
        name: "stroke",
        shape: Shape::Array(2),
        unit: MM,
        description: "travel [min, max] of both sliders",
        default: None,
    },
    Field {
        name: "min_gap",
        shape: Shape::Scalar,
        unit: MM,
        description: "smallest d2 - d1",
        default: None,
    },
    Field {
        name: "min_link_angle_deg",
        shape: Shape::Scalar,
        unit: Unit::Degree,
        description: "theta_min, the smallest angle between the links and the rail",
        default: None,
    },
];

/// The scissor kind: two sliders on one rail (Li, Zhang, Wu and Bao, 2015).
pub const INFO: KindInfo = KindInfo {
    name: "scissor-2015",
    aliases: &["scissor"],
    title: "2-DOF scissor mechanism: two sliders on one rail (Li et al. 2015)",
    command_axes: &[Axis { name: "d1", unit: MM }, Axis { name: "d2", unit: MM }],
    pose_axes: &[Axis { name: "x", unit: MM }, Axis { name: "y", unit: MM }],
    params: &PARAMS,
    geometry: &GEOMETRY,
    notes: &[
        "Commands d1, d2: slider positions along the rail, mm. Pose x, y: the end effector, mm.",
        "A file without `kind` is a scissor-2015 file.",
    ],
};

impl Kind<2, 2> for Scissor {
    const INFO: &'static KindInfo = &INFO;

    fn default_machine() -> Self {
        Scissor::nominal(Geometry::paper_2015())
    }

    fn pose_bounds(&self) -> [[f64; 2]; 2] {
        [self.geometry().x_range(), self.geometry().y_range()]
    }

    fn geometry_values(&self) -> GeometryValues {
        let g = self.geometry();
        vec![
            vec![g.link_length()],
            g.stroke().to_vec(),
            vec![g.min_gap()],
            vec![g.min_link_angle().to_degrees()],
        ]
    }

    fn from_values(geometry: &[Vec<f64>], params: &[f64]) -> Result<Self, InvalidModel> {
        check_geometry_shape(&INFO, geometry)?;
        check_param_count(&INFO, params)?;
        let geometry = Geometry::new(
            geometry[0][0],
            [geometry[1][0], geometry[1][1]],
            geometry[2][0],
            geometry[3][0].to_radians(),
        )?;
        let mut array = [0.0; 13];
        array.copy_from_slice(params);
        Scissor::new(geometry, ErrorParams::from_array(array))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Mechanism;
    use crate::scissor::PARAM_NAMES;

    #[test]
    fn the_description_matches_the_model() {
        let names: Vec<_> = INFO.params.iter().map(|p| p.name).collect();
        assert_eq!(names, PARAM_NAMES);
        let m = Scissor::paper_2015();
        assert_eq!(m.param_names(), names.as_slice());
        assert!(INFO.is_named("scissor") && INFO.is_named("scissor-2015") && !INFO.is_named("delta"));
    }

    #[test]
    fn values_round_trip_the_machine() {
        let m = Scissor::paper_2015();
        let back = Scissor::from_values(&m.geometry_values(), &m.params()).expect("valid");
        assert_eq!(back.geometry().link_length(), m.geometry().link_length());
        assert_eq!(back.params(), m.params());
        assert!(Scissor::default_machine().is_nominal());
    }

    #[test]
    fn bad_values_are_refused_by_name() {
        let m = Scissor::paper_2015();
        let e = m.try_with_params(&[0.0; 12]).expect_err("12 of 13");
        assert_eq!(e.key, "errors");
        let mut g = m.geometry_values();
        g[1].pop();
        assert_eq!(
            Scissor::from_values(&g, &m.params()).expect_err("short").key,
            "stroke"
        );
        let mut p = m.params();
        p[10] = -500.0;
        assert_eq!(m.try_with_params(&p).expect_err("negative link").key, "dl_cq");
    }
}
