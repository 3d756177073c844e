//! Splitting checked against an independent dense sampling of the real motion: every
//! piece's commanded motion sampled at 400 fractions, each real pose's distance to the
//! target segment it belongs to found by a dense search along the segment.

use pkcal_core::nalgebra::UnitQuaternion;
use pkcal_core::{Kind, LinearDelta, Mechanism, Scissor, Stewart};

use super::*;

type Error = Box<dyn std::error::Error>;

/// A machine of kind K with every error parameter at `scale` × its typical value, signs
/// alternating, so that the real kinematics differ from the nominal.
fn real_machine<K: Kind<N, M>, const N: usize, const M: usize>(scale: f64) -> K {
    let params: Vec<f64> = K::INFO
        .params
        .iter()
        .enumerate()
        .map(|(i, p)| if i % 2 == 0 { scale } else { -scale } * p.typical)
        .collect();
    K::default_machine().try_with_params(&params).expect("ok")
}

/// A pose at fractions `f` (0..1, per axis) of the kind's pose box.
fn at<K: Kind<N, M>, const N: usize, const M: usize>(m: &K, f: [f64; M]) -> Pose<M> {
    let b = m.pose_bounds();
    Pose::<M>::from_fn(|k, _| b[k][0] + (b[k][1] - b[k][0]) * f[k])
}

/// The path through `poses` split for machine `m` commanded by its real inverse kinematics
/// (an identified machine commanded exactly).
fn split<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    poses: &[Pose<M>],
    tol: PathTolerance,
) -> Vec<(Pose<M>, Command<N>)> {
    let targets: Vec<(Pose<M>, Command<N>)> = poses.iter().map(|p| (*p, m.inverse(p).expect("ok"))).collect();
    let mut solve = |_: usize, p: &Pose<M>| -> Result<Command<N>, Error> { Ok(m.inverse(p)?) };
    let real = |q: &Command<N>| -> Result<Pose<M>, Error> { Ok(m.forward(q)?) };
    split_path(m, &targets, tol, &mut solve, &real).expect("ok")
}

/// Independent distance (mm) of `p` from the segment a → b: the smallest of
/// |Δposition| + lever · θ over the segment, with θ the angle of R_p·R_sᵀ from nalgebra's
/// roll-pitch-yaw quaternions (nalgebra: R = Rz(yaw)·Ry(pitch)·Rx(roll)) (for 6 coordinates; no angle for 2 or 3), found on 2001 points
/// and refined by a ternary search around the best one.
fn dense_distance<const M: usize>(p: &Pose<M>, a: &Pose<M>, b: &Pose<M>, lever_mm: f64) -> f64 {
    let rot = |v: &Pose<M>| {
        UnitQuaternion::from_euler_angles(v[3].to_radians(), v[4].to_radians(), v[5].to_radians())
    };
    let at = |t: f64| {
        let s = a + (b - a) * t;
        let dp: f64 = (0..M.min(3)).map(|k| (p[k] - s[k]).powi(2)).sum::<f64>().sqrt();
        let theta = if M == 6 {
            (rot(p) * rot(&s).inverse()).angle()
        } else {
            0.0
        };
        dp + lever_mm * theta
    };
    let n = 2000;
    let best =
        (0..=n).min_by(|i, j| at(f64::from(*i) / f64::from(n)).total_cmp(&at(f64::from(*j) / f64::from(n))));
    let t0 = f64::from(best.unwrap_or(0)) / f64::from(n);
    let (mut lo, mut hi) = (
        (t0 - 1.0 / f64::from(n)).max(0.0),
        (t0 + 1.0 / f64::from(n)).min(1.0),
    );
    for _ in 0..100 {
        let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
        if at(m1) <= at(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    at(0.5 * (lo + hi)).min(at(t0))
}

/// The largest dense distance of the real motion of the split path from the given path.
fn dense_worst<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    poses: &[Pose<M>],
    out: &[(Pose<M>, Command<N>)],
    lever_mm: f64,
) -> f64 {
    let mut segment = 0;
    let mut worst = 0.0f64;
    for w in out.windows(2) {
        for i in 0..=400 {
            let q = w[0].1 + (w[1].1 - w[0].1) * (f64::from(i) / 400.0);
            let p = m.forward(&q).expect("ok");
            worst = worst.max(dense_distance(&p, &poses[segment], &poses[segment + 1], lever_mm));
        }
        if w[1].0 == poses[segment + 1] {
            segment += 1;
        }
    }
    assert_eq!(
        segment,
        poses.len() - 1,
        "every given target is in the split path"
    );
    worst
}

fn delta_path(m: &LinearDelta) -> Vec<Pose<3>> {
    vec![
        at(m, [0.3, 0.5, 0.2]),
        at(m, [0.7, 0.5, 0.6]),
        at(m, [0.5, 0.75, 0.4]),
        at(m, [0.3, 0.3, 0.7]),
    ]
}

fn stewart_path(m: &Stewart) -> Vec<Pose<6>> {
    vec![
        at(m, [0.3, 0.5, 0.4, 0.5, 0.5, 0.5]),
        at(m, [0.7, 0.4, 0.6, 0.6, 0.4, 0.8]),
        at(m, [0.5, 0.7, 0.5, 0.3, 0.6, 0.2]),
    ]
}

#[test]
fn position_deviation_is_the_distance_to_the_segment() {
    let m = LinearDelta::default_machine();
    let (a, b) = (Pose::<3>::new(0.0, 0.0, 0.0), Pose::<3>::new(10.0, 0.0, 0.0));
    // Beside the middle: the perpendicular distance; beyond an end: the distance to it.
    assert!((deviation(&m, 0.0, &Pose::<3>::new(4.0, 3.0, 4.0), &a, &b) - 5.0).abs() < 1e-12);
    assert!((deviation(&m, 0.0, &Pose::<3>::new(13.0, 4.0, 0.0), &a, &b) - 5.0).abs() < 1e-12);
    let s = Scissor::paper_2015();
    let d = deviation(
        &s,
        0.0,
        &Pose::<2>::new(-3.0, -4.0),
        &Pose::<2>::new(0.0, 0.0),
        &Pose::<2>::new(0.0, 0.0),
    );
    assert!((d - 5.0).abs() < 1e-12);
}

#[test]
fn orientation_deviation_is_the_lever_times_the_rotation_angle() {
    let m = Stewart::default_machine();
    let (a, b) = (Pose::<6>::zeros(), Pose::<6>::new(10.0, 0.0, 0.0, 0.0, 0.0, 0.0));
    let p = Pose::<6>::new(5.0, 0.0, 0.0, 0.0, 0.0, 2.0);
    assert!((deviation(&m, 100.0, &p, &a, &b) - 100.0 * 2f64.to_radians()).abs() < 1e-9);
    // A tilted orientation: the angle of the relative rotation, not of the angle difference.
    let (a, p) = (
        Pose::<6>::new(0.0, 0.0, 0.0, 30.0, 20.0, 10.0),
        Pose::<6>::new(0.0, 0.0, 0.0, 33.0, 20.0, 10.0),
    );
    let rot = |v: &Pose<6>| {
        UnitQuaternion::from_euler_angles(v[3].to_radians(), v[4].to_radians(), v[5].to_radians())
    };
    let theta = (rot(&p) * rot(&a).inverse()).angle();
    assert!((deviation(&m, 50.0, &p, &a, &a) - 50.0 * theta).abs() < 1e-9);
    // Position and orientation add.
    let p = Pose::<6>::new(5.0, 3.0, 0.0, 0.0, 0.0, 1.0);
    assert!(
        (deviation(&m, 10.0, &p, &Pose::<6>::zeros(), &b) - (3.0 + 10.0 * 1f64.to_radians())).abs() < 1e-9
    );
}

#[test]
fn delta_split_path_stays_within_tolerance_by_dense_sampling() {
    let m: LinearDelta = real_machine(1.0);
    let poses = delta_path(&m);
    let mut pieces = Vec::new();
    for tol_um in [1.0, 10.0, 100.0] {
        let tol = PathTolerance {
            tolerance_mm: tol_um * 1e-3,
            lever_mm: 0.0,
        };
        let out = split(&m, &poses, tol);
        let worst = dense_worst(&m, &poses, &out, 0.0);
        assert!(
            worst <= tol.tolerance_mm,
            "{tol_um} µm: dense worst {} µm",
            worst * 1e3
        );
        pieces.push(out.len() - 1);
    }
    assert!(
        pieces[0] > pieces[1] && pieces[1] > pieces[2],
        "pieces {pieces:?}"
    );
    assert!(
        pieces[2] > poses.len() - 1,
        "the delta's motion is curved: {pieces:?}"
    );
}

#[test]
fn stewart_split_path_bounds_position_and_orientation_by_dense_sampling() {
    let m: Stewart = real_machine(1.0);
    let lever = default_lever_mm(&pkcal_core::AnyMachine::Stewart(m));
    assert!(lever > 10.0, "{lever}");
    let poses = stewart_path(&m);
    let mut pieces = Vec::new();
    for tol_um in [2.0, 20.0, 200.0] {
        let tol = PathTolerance {
            tolerance_mm: tol_um * 1e-3,
            lever_mm: lever,
        };
        let out = split(&m, &poses, tol);
        let worst = dense_worst(&m, &poses, &out, lever);
        assert!(
            worst <= tol.tolerance_mm,
            "{tol_um} µm: dense worst {} µm",
            worst * 1e3
        );
        pieces.push(out.len() - 1);
    }
    assert!(
        pieces[0] > pieces[1] && pieces[1] > pieces[2],
        "pieces {pieces:?}"
    );
}

#[test]
fn orientation_counts_in_the_split() {
    // A turn on the spot: split with rotations counted (the platform's radius as lever),
    // the real motion is within the tolerance in position and orientation; the split
    // that ignores rotations (lever 0) is never finer and is bounded in position only.
    let m: Stewart = real_machine(1.0);
    let lever = default_lever_mm(&pkcal_core::AnyMachine::Stewart(m));
    let poses = [
        at(&m, [0.5, 0.5, 0.5, 0.2, 0.3, 0.1]),
        at(&m, [0.5, 0.5, 0.5, 0.8, 0.7, 0.9]),
    ];
    let tol = |lever_mm| PathTolerance {
        tolerance_mm: 5e-3,
        lever_mm,
    };
    let with = split(&m, &poses, tol(lever));
    let without = split(&m, &poses, tol(0.0));
    assert!(with.len() >= without.len(), "{} vs {}", with.len(), without.len());
    assert!(dense_worst(&m, &poses, &with, lever) <= 5e-3);
    assert!(dense_worst(&m, &poses, &without, 0.0) <= 5e-3);
    assert!(dense_worst(&m, &poses, &without, lever) >= dense_worst(&m, &poses, &without, 0.0));
}

#[test]
fn a_motion_that_never_meets_the_line_is_refused_with_its_segment() {
    let m = LinearDelta::default_machine();
    let poses = delta_path(&m);
    let targets: Vec<(Pose<3>, Command<3>)> = poses.iter().map(|p| (*p, m.inverse(p).expect("ok"))).collect();
    let mut solve = |_: usize, p: &Pose<3>| -> Result<Command<3>, Error> { Ok(m.inverse(p)?) };
    // A real machine 0.1 mm off in z wherever it is commanded.
    let real =
        |q: &Command<3>| -> Result<Pose<3>, Error> { Ok(m.forward(q)? + Pose::<3>::new(0.0, 0.0, 0.1)) };
    let tol = PathTolerance {
        tolerance_mm: 0.05,
        lever_mm: 0.0,
    };
    let e = split_path(&m, &targets, tol, &mut solve, &real).expect_err("an error");
    let e = e.downcast::<OutOfTolerance>().expect("ok");
    assert_eq!((e.from, e.to), (0, 1));
    // 100 µm up to the round trip of the inverse and forward kinematics.
    assert!((e.deviation_um - 100.0).abs() < 1e-3, "{}", e.deviation_um);
    assert!(e.to_string().contains("50 µm"), "{e}");
}

#[test]
fn short_paths_and_bad_tolerances_are_refused() {
    let m = LinearDelta::default_machine();
    let p = delta_path(&m);
    let targets: Vec<(Pose<3>, Command<3>)> = p.iter().map(|p| (*p, m.inverse(p).expect("ok"))).collect();
    let mut solve = |_: usize, p: &Pose<3>| -> Result<Command<3>, Error> { Ok(m.inverse(p)?) };
    let real = |q: &Command<3>| -> Result<Pose<3>, Error> { Ok(m.forward(q)?) };
    let ok = PathTolerance {
        tolerance_mm: 1e-3,
        lever_mm: 0.0,
    };
    let e = split_path(&m, &targets[..1], ok, &mut solve, &real).expect_err("an error");
    assert_eq!(
        *e.downcast::<BadPath>().expect("ok"),
        BadPath::TooShort { count: 1 }
    );
    for (tolerance_mm, lever_mm) in [(0.0, 0.0), (f64::NAN, 0.0), (1e-3, -1.0), (1e-3, f64::INFINITY)] {
        let tol = PathTolerance {
            tolerance_mm,
            lever_mm,
        };
        let e = split_path(&m, &targets, tol, &mut solve, &real).expect_err("an error");
        assert!(e.downcast::<BadPath>().is_ok());
    }
}

#[test]
fn a_straight_motion_is_not_split() {
    // The scissor's nominal machine moves along the d-axes' images; a path of one target
    // repeated is already within any tolerance.
    let m = Scissor::paper_2015();
    let p = Pose::<2>::new(350.0, 300.0);
    let out = split(
        &m,
        &[p, p],
        PathTolerance {
            tolerance_mm: 1e-6,
            lever_mm: 0.0,
        },
    );
    assert_eq!(out.len(), 2);
}
