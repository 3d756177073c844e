//! Limits and refusals of the linear delta: each limit names itself, bad models and
//! unreachable inputs are errors, parameters keep their documented order.

use super::*;

fn violation(r: Result<(), KinematicsError>) -> LimitViolation {
    match r {
        Err(KinematicsError::OutsideWorkspace(v)) => v,
        other => panic!("expected a limit, got {other:?}"),
    }
}

#[test]
fn each_pose_limit_refuses_and_names_itself() {
    let m = kossel();
    let limit = |x, y, z| {
        let v = violation(m.check_pose(&Vector3::new(x, y, z)));
        (v.limit, v.quantity, v.bound)
    };
    assert!(m.check_pose(&Vector3::new(50.0, -30.0, 10.0)).is_ok());
    assert_eq!(limit(0.0, 0.0, -0.5), (Limit::MinZ, "z", 0.0));
    assert_eq!(limit(0.0, 0.0, 296.0), (Limit::MaxZ, "z", 295.6));
    assert_eq!(limit(0.0, 116.0, 10.0), (Limit::PrintRadius, "r_xy", 115.0));
    // Klipper's taper above limit_z = A − L: the radius shrinks to max_z − z.
    let (lim, quantity, bound) = limit(10.0, 0.0, 290.0);
    assert_eq!((lim, quantity), (Limit::PrintRadius, "r_xy"));
    assert!((bound - 5.6).abs() < 1e-9, "{bound}");
    assert_eq!(limit(f64::NAN, 0.0, 1.0).0, Limit::Finite);
    let wide = LinearDelta::nominal(
        Geometry::new(&GeometrySpec {
            print_radius: 200.0,
            ..spec()
        })
        .expect("valid"),
    );
    let v = violation(wide.check_pose(&Vector3::new(140.0, 0.0, 10.0)));
    assert_eq!((v.limit, v.quantity), (Limit::Reach, "r_xy"));
    assert!((v.bound - (269.0 - 134.4)).abs() < 1e-9);
    let steep = LinearDelta::nominal(
        Geometry::new(&GeometrySpec {
            min_arm_angle_deg: 30.0,
            ..spec()
        })
        .expect("valid"),
    );
    let far_from_a = Vector3::new(
        110.0 * 30f64.to_radians().cos(),
        110.0 * 30f64.to_radians().sin(),
        10.0,
    );
    let v = violation(steep.check_pose(&far_from_a));
    assert_eq!((v.limit, v.quantity), (Limit::MinLinkAngle, "h_a - z"));
    assert!((v.bound - 269.0 * 0.5).abs() < 1e-9 && v.value < v.bound);
    assert!(v.to_string().contains("min_link_angle"), "{v}");
}

#[test]
fn each_command_limit_refuses_and_names_itself() {
    let m = kossel();
    let [[_, top_a], _, [_, top_c]] = m.geometry().travel();
    let v = violation(m.check_command(&Command::<3>::new(-0.5, 10.0, 10.0)));
    assert_eq!((v.limit, v.quantity), (Limit::StrokeMin, "a"));
    assert!((v.excess() - 0.5).abs() < 1e-12);
    let v = violation(m.check_command(&Command::<3>::new(100.0, 100.0, top_c + 1.0)));
    assert_eq!((v.limit, v.quantity, v.bound), (Limit::StrokeMax, "c", top_c));
    assert!(
        (top_a - (528.62 - 269.0 * (1f64 / 12.0).atan().sin())).abs() < 0.01,
        "{top_a}"
    );
    // A command within travel whose pose is outside the print radius.
    let q = m
        .ideal_inverse(&Vector3::new(0.0, 120.0, 20.0))
        .expect("inside the formula");
    assert_eq!(violation(m.check_command(&q)).limit, Limit::PrintRadius);
    assert_eq!(
        violation(m.check_command(&Command::<3>::new(f64::INFINITY, 0.0, 0.0))).limit,
        Limit::Finite
    );
}

#[test]
fn unreachable_inputs_are_errors_not_nans() {
    let m = only(|e| e.arm = [0.1, 0.0, 0.0]);
    // Carriage c 600 mm below the other two: the spheres cannot meet.
    let far = Command::<3>::new(0.0, 0.0, 600.0);
    assert!(
        matches!(m.forward(&far), Err(KinematicsError::CannotAssemble { joint: "effector", gap }) if gap > 0.0)
    );
    assert!(matches!(
        m.ideal_forward(&far),
        Err(KinematicsError::Domain { .. })
    ));
    let away = Vector3::new(1000.0, 0.0, 0.0);
    assert!(matches!(
        m.inverse(&away),
        Err(KinematicsError::CannotAssemble {
            joint: "carriage a",
            ..
        })
    ));
    assert!(matches!(
        m.ideal_inverse(&away),
        Err(KinematicsError::Domain { .. })
    ));
    assert!(matches!(
        m.forward(&Command::<3>::new(f64::NAN, 0.0, 0.0)),
        Err(KinematicsError::Domain { .. })
    ));
}

/// A command of 10^308 mm: the carriages' distance overflowed and the frame was reported
/// degenerate ("singular Jacobian, |det| = 0"); the arms simply cannot meet, by a gap.
#[test]
fn carriages_far_apart_cannot_assemble_by_a_finite_gap() {
    let m = LinearDelta::new(*kossel().geometry(), ErrorParams::default()).expect("valid");
    for q in [[1e308, 300.0, 300.0], [300.0, -1e300, 300.0], [0.0, 0.0, 900.0]] {
        for result in [m.forward(&Vector3::from(q)), m.ideal_forward(&Vector3::from(q))] {
            match result {
                Err(KinematicsError::CannotAssemble { gap, .. }) => {
                    assert!(gap.is_finite() && gap > 0.0, "{q:?}: {gap}");
                }
                Err(KinematicsError::Domain { value, .. }) => {
                    assert!(value.is_finite() && value > 0.0, "{q:?}: {value}");
                }
                other => panic!("{q:?}: {other:?}"),
            }
        }
    }
}

#[test]
fn invalid_geometries_name_their_key() {
    let cases = [
        (
            GeometrySpec {
                delta_radius: 0.0,
                ..spec()
            },
            "delta_radius",
        ),
        (
            GeometrySpec {
                delta_radius: f64::NAN,
                ..spec()
            },
            "delta_radius",
        ),
        (
            GeometrySpec {
                arm_length: [269.0, 134.0, 269.0],
                ..spec()
            },
            "arm_length",
        ),
        (
            GeometrySpec {
                print_radius: -1.0,
                ..spec()
            },
            "print_radius",
        ),
        (
            GeometrySpec {
                min_arm_angle_deg: 90.0,
                ..spec()
            },
            "min_arm_angle_deg",
        ),
        (
            GeometrySpec {
                min_arm_angle_deg: 70.0,
                ..spec()
            },
            "min_arm_angle_deg",
        ),
        (
            GeometrySpec {
                tower_angle_deg: [210.0, 330.0, 570.0],
                ..spec()
            },
            "tower_angle_deg",
        ),
        (
            GeometrySpec {
                minimum_z_position: 300.0,
                ..spec()
            },
            "minimum_z_position",
        ),
        (
            GeometrySpec {
                position_endstop: [295.6, f64::INFINITY, 295.6],
                ..spec()
            },
            "position_endstop",
        ),
        // Towers that coincide to rounding: every pose was singular (export fitted one).
        (
            GeometrySpec {
                delta_radius: 1e-320,
                ..spec()
            },
            "delta_radius",
        ),
        (
            GeometrySpec {
                tower_angle_deg: [90.0, 90.00001, 90.00002],
                ..spec()
            },
            "delta_radius",
        ),
    ];
    for (s, key) in cases {
        let err = Geometry::new(&s).expect_err("invalid");
        assert_eq!(err.key, key, "{err}");
    }
}

#[test]
fn non_physical_errors_are_refused_by_name() {
    let g = Geometry::kossel_plus_2017();
    let refuse = |edit: fn(&mut ErrorParams)| {
        let mut e = ErrorParams::default();
        edit(&mut e);
        LinearDelta::new(g, e).expect_err("invalid").key
    };
    assert_eq!(refuse(|e| e.arm[2] = -300.0), "arm_c");
    assert_eq!(refuse(|e| e.radius[0] = -200.0), "radius_a");
    assert_eq!(refuse(|e| e.scale[1] = -1.0), "scale_b");
    assert_eq!(refuse(|e| e.tilt_tangential[0] = 1.0), "tilt_tangential_a");
    assert_eq!(refuse(|e| e.angle_deg[2] = f64::NAN), "angle_c");
    let err = kossel().try_with_params(&[0.0; 20]).expect_err("too short");
    assert_eq!((err.key, err.value), ("params", 20.0));
}

#[test]
#[should_panic(expected = "21 error parameters")]
fn with_params_of_the_wrong_length_is_a_programming_error() {
    let _ = kossel().with_params(&[0.0; 13]);
}

#[test]
fn params_round_trip_in_the_documented_order() {
    let values: [f64; 21] = core::array::from_fn(|k| 0.01 * (k as f64 + 1.0));
    let m = kossel().try_with_params(&values).expect("valid");
    assert_eq!(m.params(), values.to_vec());
    assert_eq!(m.errors().angle_deg, [0.04, 0.05, 0.06]);
    assert_eq!(m.errors().tilt_tangential[2], 0.18);
    assert_eq!(m.param_names()[17], "tilt_tangential_c");
    assert_eq!(m.with_params(&m.params()), m);
    assert_eq!(m.to_nominal(), kossel());
}

#[test]
fn an_unvalidated_zero_gain_is_an_error_not_an_infinity() {
    let mut values = [0.0; 21];
    values[18] = -1.0; // scale_a: the carriage would not move
    let m = kossel().with_params(&values);
    let err = m
        .inverse(&Vector3::new(0.0, 0.0, 10.0))
        .expect_err("no finite command");
    assert!(matches!(err, KinematicsError::Domain { .. }), "{err}");
}

#[test]
fn near_the_assembly_limit_the_jacobian_is_refused_or_huge() {
    // Lower carriage c until the arm spheres stop meeting: just before, the effector lies
    // almost in the carriages' plane and ∂pose/∂command blows up.
    let m = only(|e| e.tilt_radial = [1e-3, 0.0, -1e-3]);
    let (mut ok, mut bad) = (0.0, 600.0);
    for _ in 0..200 {
        let mid = 0.5 * (ok + bad);
        if m.forward(&Command::<3>::new(0.0, 0.0, mid)).is_ok() {
            ok = mid
        } else {
            bad = mid
        }
    }
    assert!(bad - ok < 1e-9 && ok > 100.0, "{ok}");
    match m.jacobian(&Command::<3>::new(0.0, 0.0, ok)) {
        Err(KinematicsError::Singular { .. }) => {}
        Ok(j) => assert!(j.norm() > 1e3, "{j}"),
        Err(other) => panic!("{other}"),
    }
    assert!(
        m.jacobian(&Command::<3>::new(0.0, 0.0, 0.5 * ok))
            .expect("regular")
            .norm()
            < 10.0
    );
}
