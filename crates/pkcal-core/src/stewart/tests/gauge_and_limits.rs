//! The gauge freedoms (derived in `gauge`), the named limits and the refusals.

use super::super::gauge::{GAUGE_NAMES, gauge_basis, measured_pose_jacobian};
use super::super::rotation::{exp_rotation, pose_from, rotation_of};
use super::*;
use crate::Limit;
use nalgebra::DMatrix;

/// A reproducible sequence in [−1, 1) (xorshift64).
struct Sequence(u64);

impl Sequence {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

fn random_machine(nominal: &Stewart, seed: u64) -> Stewart {
    let mut s = Sequence(seed);
    let v: Vec<f64> = (0..48).map(|_| s.next()).collect();
    Stewart::new(*nominal.geometry(), errors_from(&v, 0.1)).expect("valid")
}

/// `count` poses around home: ±reach mm, ±`tilt`° (tilt 0: the home orientation only).
fn poses(m: &Stewart, reach: f64, tilt: f64, count: usize, seed: u64) -> Vec<Pose<6>> {
    let mut s = Sequence(seed);
    let home = m.geometry().home();
    (0..count)
        .map(|_| {
            let t = [s.next() * reach, s.next() * reach, s.next() * reach];
            let r = [s.next() * tilt, s.next() * tilt, s.next() * tilt];
            home + Pose::<6>::new(t[0], t[1], t[2], r[0], r[1], r[2])
        })
        .collect()
}

/// The stacked Jacobian over poses, `columns` first columns of `one`.
fn stacked(poses: &[Pose<6>], columns: usize, one: impl Fn(&Pose<6>) -> DMatrix<f64>) -> DMatrix<f64> {
    let mut j = DMatrix::<f64>::zeros(6 * poses.len(), columns);
    for (k, pose) in poses.iter().enumerate() {
        j.view_mut((6 * k, 0), (6, columns))
            .copy_from(&one(pose).columns(0, columns));
    }
    j
}

/// The singular values of a matrix relative to its largest, ascending.
fn relative_singular_values(j: &DMatrix<f64>) -> Vec<f64> {
    let s = j.clone().svd(false, false).singular_values;
    let max = s.max();
    let mut v: Vec<f64> = s.iter().map(|x| x / max).collect();
    v.sort_by(f64::total_cmp);
    v
}

/// The number of relative singular values below 1e-10, and the smallest one above.
fn null_dimension(j: &DMatrix<f64>) -> (usize, f64) {
    let s = relative_singular_values(j);
    let null = s.iter().filter(|x| **x < 1e-10).count();
    (null, s.get(null).copied().unwrap_or(f64::NAN))
}

#[test]
fn poses_measured_in_the_base_frame_see_every_parameter() {
    for (nominal, reach) in both() {
        let m = random_machine(&nominal, 7);
        let set = poses(&m, reach, 10.0, 40, 11);
        let one = |p: &Pose<6>| {
            DMatrix::from_column_slice(6, 48, m.param_jacobian_chart(p).expect("regular").as_slice())
        };
        for columns in [42, 48] {
            let (null, smallest) = null_dimension(&stacked(&set, columns, one));
            assert_eq!(null, 0, "{columns} parameters");
            // Far above rounding: a genuine rank, not a numerically empty direction.
            assert!(
                smallest > 1e-7,
                "{columns} parameters: smallest relative σ {smallest:e}"
            );
        }
    }
}

#[test]
fn unknown_instrument_and_target_frames_give_exactly_twelve_gauge_freedoms() {
    for (nominal, reach) in both() {
        let m = random_machine(&nominal, 3);
        let set = poses(&m, reach, 10.0, 40, 5);
        let j = stacked(&set, 60, |p| measured_pose_jacobian(&m, p).expect("regular"));
        let (null, smallest) = null_dimension(&j);
        assert_eq!(null, 12);
        assert!(smallest > 1e-7, "smallest identifiable relative σ {smallest:e}");
        // The named basis spans that null space: J·g = 0 and the 12 are independent.
        let basis = gauge_basis(&m);
        let names: Vec<&str> = basis.iter().map(|g| g.name).collect();
        assert_eq!(names, GAUGE_NAMES);
        let mut g = DMatrix::<f64>::zeros(60, 12);
        for (k, direction) in basis.iter().enumerate() {
            let image = &j * &direction.direction;
            assert!(
                image.norm() < 1e-10 * j.norm() * direction.direction.norm(),
                "{}",
                direction.name
            );
            g.set_column(k, &direction.direction);
        }
        assert_eq!(null_dimension(&g).0, 0, "the gauge directions are independent");
    }
}

#[test]
fn one_orientation_confuses_base_and_platform_joints() {
    // Translations alone (R fixed) cannot tell δBᵢ from R·δPᵢ: 18 invisible directions.
    for (nominal, reach) in both() {
        let m = random_machine(&nominal, 13);
        let set = poses(&m, reach, 0.0, 40, 17);
        let one = |p: &Pose<6>| {
            DMatrix::from_column_slice(6, 48, m.param_jacobian_chart(p).expect("regular").as_slice())
        };
        for columns in [42, 48] {
            assert_eq!(
                null_dimension(&stacked(&set, columns, one)).0,
                18,
                "{columns} parameters"
            );
        }
    }
}

#[test]
fn a_finite_rigid_motion_of_the_joints_moves_the_poses_by_it() {
    // Nonlinear check of the gauge directions: base joints moved by g give the poses g·T;
    // platform joints moved by h give T·h⁻¹.
    let m = Stewart::real_sized();
    let g_rot = exp_rotation(&Vector3::new(0.03, -0.05, 0.08));
    let g_t = Vector3::new(2.0, -1.0, 3.0);
    let moved = |joints: [[f64; 3]; 6]| joints.map(|j| g_rot * Vector3::from(j) + g_t - Vector3::from(j));
    let base_moved = ErrorParams {
        base: moved(m.geometry().base_joints()).map(Into::into),
        ..ErrorParams::default()
    };
    let platform_moved = ErrorParams {
        platform: moved(m.geometry().platform_joints()).map(Into::into),
        ..ErrorParams::default()
    };
    let (mb, mp) = (
        Stewart::new(*m.geometry(), base_moved).expect("valid"),
        Stewart::new(*m.geometry(), platform_moved).expect("valid"),
    );
    for pose in poses(&m, 30.0, 8.0, 20, 23) {
        let q = m.ideal_inverse(&pose).expect("finite");
        let (t, r) = (Vector3::new(pose[0], pose[1], pose[2]), rotation_of(&pose));
        let expected = pose_from(&(g_rot * t + g_t), &(g_rot * r));
        let found = mb.forward_from(&q, &expected).expect("fk");
        assert!(pose_error(&found, &expected).norm() < 1e-9);
        let expected = pose_from(&(t - r * g_rot.transpose() * g_t), &(r * g_rot.transpose()));
        let found = mp.forward_from(&q, &expected).expect("fk");
        assert!(pose_error(&found, &expected).norm() < 1e-9);
    }
}

fn violation(result: Result<(), KinematicsError>) -> (Limit, &'static str, String) {
    match result {
        Err(KinematicsError::OutsideWorkspace(v)) => (v.limit, v.quantity, v.to_string()),
        other => panic!("expected a limit, got {other:?}"),
    }
}

fn real_sized_with(max_angle: [f64; 2]) -> Stewart {
    let g = Geometry::real_sized();
    Stewart::nominal(
        Geometry::new(
            g.base_joints(),
            g.platform_joints(),
            g.leg_range(),
            max_angle,
            g.home().into(),
        )
        .expect("valid"),
    )
}

#[test]
fn pose_limits_are_named() {
    let m = Stewart::real_sized();
    let at = |d: [f64; 6]| m.geometry().home() + Pose::<6>::from(d);
    assert!(m.check_pose(&at([0.0; 6])).is_ok());
    let (limit, quantity, message) = violation(m.check_pose(&at([0.0, 0.0, 100.0, 0.0, 0.0, 0.0])));
    assert_eq!((limit, quantity), (Limit::StrokeMax, "l1"));
    assert!(
        message.contains("mm") && message.contains("stroke_max"),
        "{message}"
    );
    assert_eq!(
        violation(m.check_pose(&at([0.0, 0.0, -100.0, 0.0, 0.0, 0.0]))).0,
        Limit::StrokeMin
    );
    let (limit, quantity, _) = violation(m.check_pose(&at([0.0, 0.0, 0.0, 190.0, 0.0, 0.0])));
    assert_eq!((limit, quantity), (Limit::AngleRange, "a"));
    let (limit, quantity, _) = violation(m.check_pose(&at([0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0])));
    assert_eq!((limit, quantity), (Limit::Finite, "y"));
    // Joint cones of 35°: a sideways move bends a base joint first, a roll a platform joint.
    let tight = real_sized_with([35.0, 35.0]);
    let (limit, quantity, message) = violation(tight.check_pose(&at([60.0, 0.0, 0.0, 0.0, 0.0, 0.0])));
    assert_eq!(limit, Limit::JointAngle);
    assert!(quantity.starts_with("base_joint_"), "{quantity}");
    assert!(
        message.contains('°') && message.contains("joint_angle"),
        "{message}"
    );
    let tight_platform = real_sized_with([90.0, 35.0]);
    let (limit, quantity, _) = violation(tight_platform.check_pose(&at([0.0, 0.0, 0.0, 12.0, 0.0, 0.0])));
    assert_eq!(limit, Limit::JointAngle);
    assert!(quantity.starts_with("platform_joint_"), "{quantity}");
}

#[test]
fn the_singularity_margin_is_the_condition_number_and_is_named() {
    let m = Stewart::real_sized();
    let home = m.geometry().home();
    let at_home = m.condition_number(&home).expect("finite");
    assert!(at_home > 1.0 && at_home < DEFAULT_MAX_CONDITION, "{at_home}");
    // A large yaw drives a 6-6 hexapod towards its rotational singularity.
    let yawed = home + Pose::<6>::new(0.0, 0.0, 0.0, 0.0, 0.0, 40.0);
    let at_yaw = m.condition_number(&yawed).expect("finite");
    assert!(at_yaw > at_home, "{at_yaw} vs {at_home}");
    let margin = 0.5 * (at_home + at_yaw);
    let g = m
        .geometry()
        .with_max_condition(margin)
        .expect("home keeps its margin");
    let tight = Stewart::nominal(g);
    let (limit, quantity, message) = violation(tight.check_pose(&yawed));
    assert_eq!((limit, quantity), (Limit::Singularity, "cond(J)"));
    assert!(message.contains("singularity_margin"), "{message}");
    // The same through the commands.
    let q = tight.ideal_inverse(&yawed).expect("finite");
    assert_eq!(violation(tight.check_command(&q)).0, Limit::Singularity);
    let err = m
        .geometry()
        .with_max_condition(0.5 * (1.0 + at_home))
        .expect_err("home breaks it");
    assert_eq!(err.key, "max_condition");
}

#[test]
fn command_limits_are_named() {
    let m = Stewart::genhexkins();
    let home = m.ideal_inverse(&m.geometry().home()).expect("finite");
    assert!(m.check_command(&home).is_ok());
    let mut q = home;
    q[2] = 45.0;
    let (limit, quantity, _) = violation(m.check_command(&q));
    assert_eq!((limit, quantity), (Limit::StrokeMax, "l3"));
    q[2] = 10.0;
    assert_eq!(violation(m.check_command(&q)).0, Limit::StrokeMin);
    q[2] = f64::INFINITY;
    assert_eq!(violation(m.check_command(&q)).0, Limit::Finite);
}

fn refused(result: Result<Geometry, InvalidModel>, key: &str, words: &str) {
    let err = result.expect_err("must be refused");
    assert_eq!(err.key, key, "{err}");
    assert!(err.to_string().contains(words), "{err}");
}

#[test]
fn degenerate_geometries_are_refused_by_name() {
    let g = Geometry::real_sized();
    let (b, p, range, angle, home) = (
        g.base_joints(),
        g.platform_joints(),
        g.leg_range(),
        g.max_joint_angle_deg(),
        g.home().into(),
    );
    let new = |b, p, range, angle, home| Geometry::new(b, p, range, angle, home);
    let mut three = b;
    three[1] = b[0];
    three[2] = b[0];
    refused(
        new(three, p, range, angle, home),
        "base_joints",
        "legs 1, 2, 3 meet",
    );
    let mut three = p;
    three[4] = p[3];
    three[5] = p[3];
    refused(
        new(b, three, range, angle, home),
        "platform_joints",
        "legs 4, 5, 6 meet",
    );
    let line = core::array::from_fn(|i| [10.0 * i as f64, 5.0 * i as f64, 0.0]);
    refused(new(b, line, range, angle, home), "platform_joints", "collinear");
    refused(new(line, p, range, angle, home), "base_joints", "collinear");
    refused(
        new(b, p, [420.0, 480.0], angle, home),
        "leg_range",
        "excludes the home pose",
    );
    refused(new(b, p, [0.0, 480.0], angle, home), "leg_range", "positive");
    refused(new(b, p, [480.0, 330.0], angle, home), "leg_range", "empty");
    refused(new(b, p, range, [0.0, 55.0], home), "max_joint_angle_deg", "base");
    refused(
        new(b, p, range, [55.0, 181.0], home),
        "max_joint_angle_deg",
        "platform",
    );
    refused(new(b, p, range, [20.0, 55.0], home), "home", "joint_angle");
    let mut tilted = home;
    tilted[3] = 200.0;
    refused(new(b, p, range, angle, tilted), "home", "radians");
    let mut bad = b;
    bad[2][1] = f64::NAN;
    refused(new(bad, p, range, angle, home), "base_joints", "finite");
    // Two legs sharing a joint (6-3 designs) is legitimate.
    let mut pairs = b;
    pairs[1] = b[0];
    assert!(new(pairs, p, range, angle, home).is_ok());
    assert_eq!(
        Geometry::genhexkins().base_joints()[1],
        Geometry::genhexkins().base_joints()[2]
    );
}

#[test]
fn non_physical_errors_are_refused_by_name() {
    let g = Geometry::genhexkins();
    let mut e = ErrorParams::default();
    e.scale[3] = -1.0;
    assert_eq!(Stewart::new(g, e).expect_err("bad").key, "scale_4");
    let mut e = ErrorParams::default();
    e.platform[5][2] = f64::INFINITY;
    assert_eq!(Stewart::new(g, e).expect_err("bad").key, "platform_6_z");
}

#[test]
fn params_round_trip_through_with_params() {
    let m = random_machine(&Stewart::genhexkins(), 29);
    let p = m.params();
    assert_eq!(p.len(), m.param_names().len());
    assert_eq!(m.with_params(&p), m);
    assert_eq!(ErrorParams::from_array(&m.errors().to_array()), *m.errors());
    assert_eq!(PARAM_NAMES[17], "base_6_z");
    assert_eq!(PARAM_NAMES[18], "platform_1_x");
    assert_eq!(PARAM_NAMES[36], "leg_1");
    assert_eq!(PARAM_NAMES[47], "scale_6");
    // An offset is an offset of the physical leg: base_1_x moves only leg 1's base joint.
    assert_eq!(
        m.real_base_joints()[0][0],
        m.geometry().base_joints()[0][0] + m.errors().base[0][0]
    );
}
