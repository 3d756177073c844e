//! Conformance of the Stewart platform: IK against an independent re-derivation, FK round
//! trips on random machines, assembly modes, Jacobians against central differences, the
//! nominal machine as a special case, the gauge freedoms, limits and refusals.

use super::rotation::{exp_rotation, log_rotation, pose_from, rotation_of, rpy_of};
use super::*;
use nalgebra::{Matrix3, Matrix6, Rotation3, Unit, Vector6};
use proptest::prelude::*;

mod extreme;
mod gauge_and_limits;

/// R = Rz(c)·Ry(b)·Rx(a) built from nalgebra's axis-angle rotations (degrees in).
pub(super) fn rz_ry_rx(a: f64, b: f64, c: f64) -> Matrix3<f64> {
    let about = |axis: Vector3<f64>, deg: f64| {
        Rotation3::from_axis_angle(&Unit::new_normalize(axis), deg.to_radians()).into_inner()
    };
    about(Vector3::z(), c) * about(Vector3::y(), b) * about(Vector3::x(), a)
}

/// The commands of a real machine written out from the definitions, component by
/// component, with nalgebra's rotations: independent of the module's code paths.
pub(super) fn rederived_commands(m: &Stewart, pose: &Pose<6>) -> [f64; 6] {
    let r = rz_ry_rx(pose[3], pose[4], pose[5]);
    let b = m.real_base_joints();
    let p = m.real_platform_joints();
    let e = m.errors();
    core::array::from_fn(|i| {
        let mut sq = 0.0;
        for k in 0..3 {
            let rotated: f64 = (0..3).map(|j| r[(k, j)] * p[i][j]).sum();
            let d = pose[k] + rotated - b[i][k];
            sq += d * d;
        }
        (sq.sqrt() - e.leg[i]) / (1.0 + e.scale[i])
    })
}

pub(super) fn errors_from(v: &[f64], joints_mm: f64) -> ErrorParams {
    let mut a = [0.0; 48];
    for (k, x) in v.iter().enumerate() {
        a[k] = match k {
            0..36 => x * joints_mm,
            36..42 => x * 0.1,
            _ => x * 1e-4,
        };
    }
    ErrorParams::from_array(&a)
}

/// Random errors: joints up to `joints_mm`, leg offsets up to 0.1 mm, scales up to 1e-4.
fn random_errors(joints_mm: f64) -> impl Strategy<Value = ErrorParams> {
    proptest::collection::vec(-1.0f64..1.0, 48).prop_map(move |v| errors_from(&v, joints_mm))
}

/// A pose near home: position within ±`reach` mm, angles within ±`tilt` degrees.
fn pose_near(home: Pose<6>, reach: f64, tilt: f64) -> impl Strategy<Value = Pose<6>> {
    (
        proptest::array::uniform3(-1.0f64..1.0),
        proptest::array::uniform3(-1.0f64..1.0),
    )
        .prop_map(move |(t, r)| {
            home + Pose::<6>::new(
                t[0] * reach,
                t[1] * reach,
                t[2] * reach,
                r[0] * tilt,
                r[1] * tilt,
                r[2] * tilt,
            )
        })
}

pub(super) fn both() -> [(Stewart, f64); 2] {
    // Each machine with its typical translation scale, mm.
    [(Stewart::genhexkins(), 3.0), (Stewart::real_sized(), 40.0)]
}

fn distance(a: &Pose<6>, b: &Pose<6>) -> (f64, f64) {
    let e = pose_error(a, b);
    (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm())
}

#[test]
fn the_example_machine_file_is_genhexkins_with_every_parameter() {
    let file = include_str!("../../../../examples/stewart-genhexkins.toml");
    assert!(file.contains("kind = \"stewart\""));
    for name in PARAM_NAMES {
        assert!(file.contains(&format!("\n{name} = 0.0\n")), "{name}");
    }
    let g = Geometry::genhexkins();
    for [x, y, z] in g.base_joints().into_iter().chain(g.platform_joints()) {
        assert!(file.contains(&format!("[{x:?}, {y:?}, {z:?}]")), "{x} {y} {z}");
    }
    assert!(file.contains("R = Rz(c)·Ry(b)·Rx(a)") && file.contains("DEGREES"));
}

#[test]
fn genhexkins_home_legs_are_linuxcncs() {
    let m = Stewart::genhexkins();
    let legs = m.ideal_inverse(&m.geometry().home()).expect("finite");
    // genhexkins.h gives the joints to 3 decimals, so the six legs differ in the 4th:
    // 29.74636 .. 29.74671, around the ≈ 29.7466 of LinuxCNC's documentation.
    for l in legs.iter() {
        assert!((l - 29.7466).abs() < 3e-4, "{legs}");
    }
    assert!(legs.max() - legs.min() < 4e-4, "{legs}");
    assert_eq!(m.geometry().base_joints()[3], [0.0, -26.5, 0.0]);
    assert_eq!(m.geometry().platform_joints()[2], [10.459, -4.884, 0.0]);
}

#[test]
fn real_sized_home_is_as_documented() {
    let m = Stewart::real_sized();
    let home = m.geometry().home();
    for l in m.ideal_inverse(&home).expect("finite").iter() {
        assert!((l - 407.5).abs() < 0.1, "{l}");
    }
    for side in m.joint_angles_deg(&home).expect("finite") {
        for angle in side {
            assert!((angle - 30.8).abs() < 0.1, "{angle}");
        }
    }
}

#[test]
fn rotation_follows_linuxcncs_rpy_convention() {
    for (a, b, c) in [
        (10.0, 0.0, 0.0),
        (0.0, -25.0, 0.0),
        (0.0, 0.0, 170.0),
        (12.0, -33.0, 71.0),
    ] {
        let r = rotation_of(&Pose::<6>::new(0.0, 0.0, 0.0, a, b, c));
        assert!((r - rz_ry_rx(a, b, c)).norm() < 1e-15, "{a} {b} {c}");
    }
    // Roll alone turns y towards z, pitch alone z towards x, yaw alone x towards y.
    let r = rotation_of(&Pose::<6>::new(0.0, 0.0, 0.0, 90.0, 0.0, 0.0));
    assert!((r * Vector3::y() - Vector3::z()).norm() < 1e-15);
    let r = rotation_of(&Pose::<6>::new(0.0, 0.0, 0.0, 0.0, 90.0, 0.0));
    assert!((r * Vector3::z() - Vector3::x()).norm() < 1e-15);
    let r = rotation_of(&Pose::<6>::new(0.0, 0.0, 0.0, 0.0, 0.0, 90.0));
    assert!((r * Vector3::x() - Vector3::y()).norm() < 1e-15);
}

#[test]
fn pose_error_ignores_angle_branches_and_measures_true_rotations() {
    let p = Pose::<6>::new(1.0, 2.0, 3.0, 180.0, 20.0, -30.0);
    let q = Pose::<6>::new(1.0, 2.0, 3.0, -180.0, 20.0, -30.0);
    assert!(pose_error(&p, &q).norm() < 1e-12);
    // (a, b, c) and (a + 180, 180 − b, c + 180) are one orientation.
    let p = Pose::<6>::new(0.0, 0.0, 0.0, 10.0, 30.0, 40.0);
    let q = Pose::<6>::new(0.0, 0.0, 0.0, -170.0, 150.0, -140.0);
    assert!(pose_error(&p, &q).norm() < 1e-12, "{}", pose_error(&p, &q));
    // A yaw of 3° on top of a tilted pose is a rotation of 3° about the base z axis.
    let p = Pose::<6>::new(0.0, 0.0, 0.0, 20.0, -10.0, 33.0);
    let q = Pose::<6>::new(0.0, 0.0, 0.0, 20.0, -10.0, 30.0);
    assert!((pose_error(&p, &q) - Pose::<6>::new(0.0, 0.0, 0.0, 0.0, 0.0, 3.0)).norm() < 1e-12);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    #[test]
    fn both_newton_solvers_solve_the_system(v in proptest::collection::vec(-1.0f64..1.0, 42), zero_block in proptest::bool::ANY) {
        let mut m = [[0.0; 7]; 6];
        for (k, x) in v.iter().enumerate() {
            m[k / 7][k % 7] = *x;
        }
        if zero_block {
            // A singular top-left block: the block solver must decline, elimination pivots.
            for row in m.iter_mut().take(3) {
                row[..3].fill(0.0);
                row[0] = 1.0;
            }
        }
        let a = Matrix6::from_fn(|i, j| m[i][j]);
        let b = Vector6::from_fn(|i, _| m[i][6]);
        prop_assume!(a.determinant().abs() > 1e-3);
        let expected = a.lu().solve(&b).expect("regular");
        let blocks = kinematics::solve_by_blocks(&m);
        if zero_block {
            prop_assert!(blocks.is_none());
        }
        if let Some(x) = blocks {
            prop_assert!((a * x - b).norm() < 1e-9 * (1.0 + expected.norm()), "blocks: {x} vs {expected}");
        }
        let x = kinematics::solve_augmented(&mut m).expect("regular");
        prop_assert!((x - expected).norm() < 1e-9 * (1.0 + expected.norm()), "elimination: {x} vs {expected}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    #[test]
    fn rotation_maps_round_trip(v in proptest::array::uniform3(-1.0f64..1.0), scale in 1e-9f64..3.1) {
        let w = Vector3::from(v).normalize() * scale;
        let r = exp_rotation(&w);
        prop_assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-14);
        prop_assert!((log_rotation(&r) - w).norm() < 1e-13 * (1.0 + scale), "{w} vs {}", log_rotation(&r));
        let [a, b, c] = rpy_of(&r);
        prop_assert!((rz_ry_rx(a.to_degrees(), b.to_degrees(), c.to_degrees()) - r).norm() < 1e-13);
    }

    #[test]
    fn inverse_equals_a_rederivation(errors in random_errors(0.5), which in 0usize..2, pose_u in pose_near(Pose::<6>::zeros(), 1.0, 30.0)) {
        let (nominal, reach) = both()[which];
        let m = Stewart::new(*nominal.geometry(), errors).expect("valid");
        let home = m.geometry().home();
        let pose = home + Pose::<6>::new(pose_u[0] * reach, pose_u[1] * reach, pose_u[2] * reach, pose_u[3], pose_u[4], pose_u[5]);
        let real = m.inverse(&pose).expect("finite");
        let ideal = m.ideal_inverse(&pose).expect("finite");
        let expected = rederived_commands(&m, &pose);
        let expected_ideal = rederived_commands(&nominal, &pose);
        for i in 0..6 {
            prop_assert!((real[i] - expected[i]).abs() < 1e-9, "leg {i}: {} vs {}", real[i], expected[i]);
            prop_assert!((ideal[i] - expected_ideal[i]).abs() < 1e-9, "ideal leg {i}");
        }
    }

    #[test]
    fn forward_round_trips_on_random_machines(errors in random_errors(0.1), which in 0usize..2, u in pose_near(Pose::<6>::zeros(), 1.0, 10.0), g in pose_near(Pose::<6>::zeros(), 1.0, 1.0)) {
        let (nominal, reach) = both()[which];
        let m = Stewart::new(*nominal.geometry(), errors).expect("valid");
        let pose = m.geometry().home() + Pose::<6>::new(u[0] * reach, u[1] * reach, u[2] * reach, u[3], u[4], u[5]);
        let command = m.inverse(&pose).expect("finite");
        // From a guess within 1 mm and 1° per coordinate.
        let back = m.forward_from(&command, &(pose + g)).expect("converges");
        let (dt, dr) = distance(&back, &pose);
        prop_assert!(dt < 1e-9 && dr < 1e-9, "{pose} -> {back}: {dt:e} mm, {dr:e}°");
        // From home (the trait's forward).
        let back = m.forward(&command).expect("converges");
        let (dt, dr) = distance(&back, &pose);
        prop_assert!(dt < 1e-9 && dr < 1e-9, "from home: {dt:e} mm, {dr:e}°");
    }

    #[test]
    fn guesses_within_a_basin_reach_the_nearest_mode(which in 0usize..2, u in pose_near(Pose::<6>::zeros(), 1.0, 10.0), g in pose_near(Pose::<6>::zeros(), 1.0, 20.0)) {
        // Guesses up to one reach (3 mm / 40 mm) and 20° per coordinate away still come back
        // to the pose the legs were computed from, not to another assembly mode.
        let (m, reach) = both()[which];
        let pose = m.geometry().home() + Pose::<6>::new(u[0] * reach, u[1] * reach, u[2] * reach, u[3], u[4], u[5]);
        let command = m.ideal_inverse(&pose).expect("finite");
        let guess = pose + Pose::<6>::new(g[0] * reach, g[1] * reach, g[2] * reach, g[3], g[4], g[5]);
        let found = m.ideal_forward_from(&command, &guess).expect("converges");
        let (dt, dr) = distance(&found, &pose);
        prop_assert!(dt < 1e-9 && dr < 1e-9, "{guess} -> {found}, not {pose}");
    }

    #[test]
    fn far_guesses_converge_to_a_true_solution_or_say_no(which in 0usize..2, u in pose_near(Pose::<6>::zeros(), 1.0, 10.0), g in pose_near(Pose::<6>::zeros(), 1.0, 1.0)) {
        let (m, reach) = both()[which];
        let pose = m.geometry().home() + Pose::<6>::new(u[0] * reach, u[1] * reach, u[2] * reach, u[3], u[4], u[5]);
        let command = m.ideal_inverse(&pose).expect("finite");
        // Guesses 5 reaches and 60° away per coordinate.
        let guess = pose + Pose::<6>::new(g[0] * 5.0 * reach, g[1] * 5.0 * reach, g[2] * 5.0 * reach, g[3] * 60.0, g[4] * 60.0, g[5] * 60.0);
        match m.ideal_forward_from(&command, &guess) {
            Ok(found) => {
                let legs = m.ideal_inverse(&found).expect("finite");
                prop_assert!((legs - command).amax() <= FORWARD_OPTIONS.tolerance, "not a solution: {found} {legs} vs {command}");
            }
            Err(KinematicsError::NoConvergence { iterations, residual, tolerance, .. }) => {
                prop_assert!(residual > tolerance && iterations <= FORWARD_OPTIONS.max_iterations);
            }
            Err(KinematicsError::Singular { .. }) => {}
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }

    #[test]
    fn jacobians_match_central_differences(errors in random_errors(0.1), which in 0usize..2, u in pose_near(Pose::<6>::zeros(), 1.0, 10.0)) {
        let (nominal, reach) = both()[which];
        let m = Stewart::new(*nominal.geometry(), errors).expect("valid");
        let pose = m.geometry().home() + Pose::<6>::new(u[0] * reach, u[1] * reach, u[2] * reach, u[3], u[4], u[5]);
        let q = m.inverse(&pose).expect("finite");
        let h = 1e-5;
        // ∂pose/∂command (the trait's, through the forward solve) against differences of FK.
        let j = m.jacobian(&q).expect("regular");
        for k in 0..6 {
            let mut dq = Command::<6>::zeros();
            dq[k] = h;
            let fd = (m.forward_from(&(q + dq), &pose).expect("fk") - m.forward_from(&(q - dq), &pose).expect("fk")) / (2.0 * h);
            prop_assert!((fd - j.column(k)).norm() < 1e-6 * (1.0 + fd.norm()), "column {k}: {fd} vs {}", j.column(k));
        }
        // ∂command/∂pose in RPY degrees and in the rotation-vector chart.
        let jl = m.leg_jacobian(&pose).expect("regular");
        let jc = m.leg_jacobian_chart(&pose).expect("regular");
        let (t, r) = (Vector3::new(pose[0], pose[1], pose[2]), rotation_of(&pose));
        for k in 0..6 {
            let mut dp = Pose::<6>::zeros();
            dp[k] = h;
            let fd = (m.legs(&(pose + dp)).expect("ik") - m.legs(&(pose - dp)).expect("ik")) / (2.0 * h);
            prop_assert!((fd - jl.column(k)).norm() < 1e-6 * (1.0 + fd.norm()), "rpy column {k}");
            let moved = |s: f64| {
                let mut step = Vector6::zeros();
                step[k] = s;
                let dt = step.fixed_rows::<3>(0).into_owned();
                let dw = step.fixed_rows::<3>(3).into_owned() * core::f64::consts::PI / 180.0;
                pose_from(&(t + dt), &(exp_rotation(&dw) * r))
            };
            let fd = (m.legs(&moved(h)).expect("ik") - m.legs(&moved(-h)).expect("ik")) / (2.0 * h);
            prop_assert!((fd - jc.column(k)).norm() < 1e-6 * (1.0 + fd.norm()), "chart column {k}");
        }
    }

    #[test]
    fn parameter_jacobians_match_central_differences(errors in random_errors(0.1), which in 0usize..2, u in pose_near(Pose::<6>::zeros(), 1.0, 10.0)) {
        let (nominal, reach) = both()[which];
        let m = Stewart::new(*nominal.geometry(), errors).expect("valid");
        let pose = m.geometry().home() + Pose::<6>::new(u[0] * reach, u[1] * reach, u[2] * reach, u[3], u[4], u[5]);
        let q = m.inverse(&pose).expect("finite");
        let jp = m.param_jacobian(&q).expect("regular");
        let jchart = m.param_jacobian_chart(&pose).expect("regular");
        let jcmd = m.command_param_jacobian(&pose).expect("regular");
        prop_assert_eq!(jp.shape(), (6, 48));
        let base = m.params();
        for k in 0..48 {
            // Scales act through legs of 30–480 mm: a step of 1e-7 moves a leg by ≤ 5e-5 mm.
            let step = if k >= 42 { 1e-7 } else { 1e-5 };
            let (mut plus, mut minus) = (base.clone(), base.clone());
            plus[k] += step;
            minus[k] -= step;
            let (mp, mm) = (m.with_params(&plus), m.with_params(&minus));
            let (fp, fm) = (mp.forward_from(&q, &pose).expect("fk"), mm.forward_from(&q, &pose).expect("fk"));
            let fd = (fp - fm) / (2.0 * step);
            prop_assert!((fd - jp.column(k)).norm() < 1e-5 * (1.0 + fd.norm()), "{}: {fd} vs {}", PARAM_NAMES[k], jp.column(k));
            let fd = pose_error(&fp, &fm) / (2.0 * step);
            prop_assert!((fd - jchart.column(k)).norm() < 1e-5 * (1.0 + fd.norm()), "chart {}", PARAM_NAMES[k]);
            let fd = (mp.legs(&pose).expect("ik") - mm.legs(&pose).expect("ik")) / (2.0 * step);
            prop_assert!((fd - jcmd.column(k)).norm() < 1e-6 * (1.0 + fd.norm()), "command {}", PARAM_NAMES[k]);
        }
    }

    #[test]
    fn zero_errors_real_equals_ideal(which in 0usize..2, u in pose_near(Pose::<6>::zeros(), 1.0, 10.0)) {
        let (m, reach) = both()[which];
        prop_assert!(m.is_nominal());
        let pose = m.geometry().home() + Pose::<6>::new(u[0] * reach, u[1] * reach, u[2] * reach, u[3], u[4], u[5]);
        let q = m.ideal_inverse(&pose).expect("finite");
        prop_assert_eq!(m.inverse(&pose).expect("finite"), q);
        let (real, ideal) = (m.forward(&q).expect("fk"), m.ideal_forward(&q).expect("fk"));
        prop_assert!(pose_error(&real, &ideal).norm() < 1e-12);
        let (jr, ji) = (m.jacobian(&q).expect("regular"), m.ideal_jacobian(&q).expect("regular"));
        prop_assert!((jr - ji).norm() < 1e-9 * jr.norm());
    }
}

#[test]
fn mirrored_assembly_mode_is_found_from_a_guess_near_it() {
    // Every joint of genhexkins lies in z = 0: the platform mirrored through the base plane,
    // (x, y, −z, −a, −b, c), has the same legs: a second assembly mode.
    let m = Stewart::genhexkins();
    let pose = Pose::<6>::new(1.0, -2.0, 21.0, 4.0, -3.0, 7.0);
    let mirror = Pose::<6>::new(1.0, -2.0, -21.0, -4.0, 3.0, 7.0);
    let q = m.ideal_inverse(&pose).expect("finite");
    assert!((m.ideal_inverse(&mirror).expect("finite") - q).amax() < 1e-12);
    let nudge = Pose::<6>::new(0.8, -0.6, 0.9, 1.0, -1.0, 0.7);
    let from_above = m.ideal_forward_from(&q, &(pose + nudge)).expect("converges");
    let from_below = m.ideal_forward_from(&q, &(mirror + nudge)).expect("converges");
    assert!(pose_error(&from_above, &pose).norm() < 1e-9, "{from_above}");
    assert!(pose_error(&from_below, &mirror).norm() < 1e-9, "{from_below}");
}

#[test]
fn a_command_that_cannot_close_reports_no_convergence_with_its_residual() {
    let m = Stewart::genhexkins();
    // Legs of 1 mm cannot reach from base joints 26.5 mm out to platform joints 11.5 mm out.
    let q = Command::<6>::from_element(1.0);
    match m.forward(&q) {
        Err(KinematicsError::NoConvergence {
            iterations,
            residual,
            tolerance,
            ..
        }) => {
            assert!(residual > 1.0 && residual > tolerance, "{residual}");
            assert!(iterations <= FORWARD_OPTIONS.max_iterations);
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        m.forward(&Command::<6>::from_element(-3.0)),
        Err(KinematicsError::Domain { .. })
    ));
    assert!(matches!(
        m.inverse(&Pose::<6>::new(0.0, f64::NAN, 20.0, 0.0, 0.0, 0.0)),
        Err(KinematicsError::Domain { .. })
    ));
}

#[test]
fn a_guess_that_means_nothing_is_refused_by_name() {
    // An angle of 1e300° has a sine, but none that a user meant: it started Newton in an
    // arbitrary basin (z = 193 instead of 341 mm at legs of 350 mm on the real-sized
    // machine), reported as success.
    let m = Stewart::real_sized();
    let q = m.ideal_inverse(&m.geometry().home()).expect("finite");
    for (k, bad) in [(3, 1e300), (5, -180.5), (2, f64::NAN), (0, f64::INFINITY)] {
        let mut guess = m.geometry().home();
        guess[k] = bad;
        match m.forward_from(&q, &guess) {
            Err(KinematicsError::Domain { what, value }) => {
                assert!(
                    what.contains(&format!("guess's {}", ["x", "y", "z", "a", "b", "c"][k])),
                    "{what}"
                );
                assert!(value.is_nan() && bad.is_nan() || value == bad);
            }
            other => panic!("{k} = {bad}: {other:?}"),
        }
    }
    // ±180° is still a guess: from c = 180° to the pose at c = 179.5°.
    let mut pose = m.geometry().home();
    pose[5] = 179.5;
    let mut guess = pose;
    guess[5] = 180.0;
    let found = m
        .forward_from(&m.ideal_inverse(&pose).expect("finite"), &guess)
        .expect("converges");
    assert!(pose_error(&found, &pose).norm() < 1e-9, "{found}");
}
