//! Machines far from the default: the real-sized geometry scaled from 1 µm to 100 km, with
//! errors of 1 % of its size. Inverse then forward kinematics either round-trip or refuse
//! by name; never a NaN, never a panic.

use super::*;

/// The real-sized geometry scaled by `s` (joints, leg range, home position).
fn scaled(s: f64) -> Geometry {
    let g = Geometry::real_sized();
    let scale = |j: [[f64; 3]; 6]| j.map(|p| p.map(|c| c * s));
    let [lo, hi] = g.leg_range();
    let h = g.home();
    Geometry::new(
        scale(g.base_joints()),
        scale(g.platform_joints()),
        [lo * s, hi * s],
        g.max_joint_angle_deg(),
        [h[0] * s, h[1] * s, h[2] * s, h[3], h[4], h[5]],
    )
    .expect("a scaled machine is a machine")
}

#[test]
fn a_platform_of_kilometres_still_closes_its_forward_kinematics() {
    // Was: NoConvergence at legs of 40 km, the absolute 1e-11 mm being below f64's
    // resolution of such a length (7e-9 mm): `pkcal ik` refused every pose.
    for s in [1e3, 1e5] {
        let m = Stewart::nominal(scaled(s));
        let home = m.geometry().home();
        let pose = Pose::<6>::new(0.01 * s, -0.02 * s, home[2], 1.0, 2.0, 3.0);
        let q = m.ideal_inverse(&pose).expect("finite");
        let found = m.forward_from(&q, &home).expect("converges");
        let legs = m.ideal_inverse(&found).expect("finite");
        assert!(
            (legs - q).amax() <= 1e-11 + 64.0 * f64::EPSILON * q.amax(),
            "{legs} vs {q}"
        );
        assert!(
            pose_error(&found, &pose).norm() < 1e-9 * s.max(1.0),
            "{found} vs {pose}"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn scaled_machines_round_trip_or_refuse_by_name(
        exponent in -3.0f64..5.0,
        v in proptest::collection::vec(-1.0f64..1.0, 48),
        u in proptest::array::uniform6(-1.0f64..1.0),
    ) {
        let s = 10f64.powf(exponent);
        let nominal = Stewart::nominal(scaled(s));
        // Joint errors of 1 % of the base radius, leg offsets of 0.1 % of the legs.
        let mut errors = errors_from(&v, 3.0 * s);
        for k in 0..6 {
            errors.leg[k] = v[36 + k] * 0.4 * s;
        }
        let Ok(m) = Stewart::new(*nominal.geometry(), errors) else {
            return Ok(());
        };
        let home = m.geometry().home();
        let pose = home + Pose::<6>::new(u[0] * 0.1 * s, u[1] * 0.1 * s, u[2] * 0.1 * s, u[3] * 10.0, u[4] * 10.0, u[5] * 10.0);
        match m.inverse(&pose) {
            Ok(q) => {
                prop_assert!(q.iter().all(|l| l.is_finite()), "{q}");
                match m.forward_from(&q, &home) {
                    Ok(found) => {
                        prop_assert!(found.iter().all(|c| c.is_finite()), "{found}");
                        let legs = m.inverse(&found).expect("a solution's legs");
                        let tolerance = FORWARD_OPTIONS.tolerance.max(16.0 * f64::EPSILON * q.amax()) * 4.0;
                        prop_assert!((legs - q).amax() <= tolerance, "scale {s}: {legs} vs {q}");
                    }
                    Err(KinematicsError::NoConvergence { residual, tolerance, .. }) => {
                        prop_assert!(residual > tolerance, "{residual} {tolerance}");
                    }
                    Err(KinematicsError::Singular { .. }) => {}
                    Err(e) => prop_assert!(false, "scale {s}: unexpected {e}"),
                }
            }
            Err(e) => prop_assert!(!e.to_string().contains("NaN"), "scale {s}: {e}"),
        }
    }
}
