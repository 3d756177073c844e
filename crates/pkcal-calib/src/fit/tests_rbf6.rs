//! The polyharmonic fit in six dimensions, with two unit groups (mm and degrees, the
//! Stewart platform's pose): accuracy against a known smooth function, interpolation,
//! agreement with the 3-D fit when three axes are constant, too few poses for the tail.

use pkcal_core::Pose;
use pkcal_core::field::Kernel;

use super::test_support::Stream;
use super::*;

/// x, y, z in mm, then a, b, c in degrees.
const GROUPS: [usize; 6] = [0, 0, 0, 1, 1, 1];

/// Poses uniformly in ±`mm` (position) and ±`deg` (angles) about a pose 350 mm up.
fn poses(n: usize, mm: f64, deg: f64, seed: u64) -> Vec<Pose<6>> {
    let mut s = Stream(seed);
    (0..n)
        .map(|_| {
            Pose::<6>::from_fn(|d, _| {
                let half = if d < 3 { mm } else { deg };
                let at = if d == 2 { 350.0 } else { 0.0 };
                at + half * (2.0 * s.next() - 1.0)
            })
        })
        .collect()
}

/// A smooth error of every component (mm on x, y, z; degrees on a, b, c), with curvature
/// along every axis: 20 µm and 5 mdeg amplitudes, lengths of 40 mm and 8°.
fn smooth(u: &Pose<6>) -> Pose<6> {
    let (x, y, z) = (u[0] / 40.0, u[1] / 40.0, (u[2] - 350.0) / 40.0);
    let (a, b, c) = (u[3] / 8.0, u[4] / 8.0, u[5] / 8.0);
    let wave = (x + 0.5 * b).sin() * (y - 0.3 * c).cos() + (z + a).sin() * (0.7 * x).cos();
    Pose::<6>::new(
        0.020 * wave,
        0.015 * (y + a * b).sin(),
        0.010 * (x * z + c).cos(),
        0.005 * (a - 0.5 * y).sin(),
        0.004 * (b + x * c).cos(),
        0.003 * wave,
    )
}

fn samples(poses: &[Pose<6>], f: impl Fn(&Pose<6>) -> Pose<6>) -> Vec<ErrorSample<6>> {
    poses
        .iter()
        .map(|p| ErrorSample {
            nominal: *p,
            error: f(p),
        })
        .collect()
}

/// Largest |field − f| per unit group over `at`: (mm, degrees).
fn worst(field: &Polyharmonic6, at: &[Pose<6>], f: impl Fn(&Pose<6>) -> Pose<6>) -> (f64, f64) {
    at.iter().fold((0.0_f64, 0.0_f64), |(p, o), u| {
        let d = field.error(u) - f(u);
        (
            p.max(d.fixed_rows::<3>(0).amax()),
            o.max(d.fixed_rows::<3>(3).amax()),
        )
    })
}

type Polyharmonic6 = pkcal_core::field::Polyharmonic<6>;

#[test]
fn a_6d_field_interpolates_its_data_and_reproduces_a_smooth_function() {
    // ±10 mm and ±3°: a hexapod's calibration region.
    let train = poses(400, 10.0, 3.0, 11);
    let fit = fit_polyharmonic_grouped(&samples(&train, smooth), Kernel::Cubic, Smoothing::Off, GROUPS)
        .expect("fits");
    assert_eq!(fit.lambda, [0.0; 6]);
    // At zero smoothing it interpolates: to rounding (the data are ~1e-2).
    let (at_data_mm, at_data_deg) = worst(&fit.field, &train, smooth);
    assert!(
        at_data_mm < 1e-10 && at_data_deg < 1e-10,
        "{at_data_mm:e} {at_data_deg:e}"
    );
    // Between the data, inside the inner 80 % of the region: the function (20 µm, 5 mdeg
    // amplitudes) to 0.1 µm and 0.04 mdeg (measured: 0.038 µm, 0.0125 mdeg).
    let held = poses(300, 8.0, 2.4, 12);
    let (mm, deg) = worst(&fit.field, &held, smooth);
    eprintln!(
        "6-D RBF, 400 poses: worst {:.3} µm, {:.4} mdeg between them",
        mm * 1e3,
        deg * 1e3
    );
    assert!(mm < 1e-4, "{mm}");
    assert!(deg < 0.04e-3, "{deg}");
    // The tail alone (no kernel) would be far off: the kernel does the work.
    let constant_only = held
        .iter()
        .map(|u| smooth(u).fixed_rows::<3>(0).amax())
        .fold(0.0, f64::max);
    assert!(mm < 0.1 * constant_only, "{mm} vs {constant_only}");
}

#[test]
fn each_unit_group_is_scaled_by_its_own_extent() {
    let train = poses(60, 10.0, 3.0, 13);
    let fit = fit_polyharmonic_grouped(&samples(&train, smooth), Kernel::Cubic, Smoothing::Auto, GROUPS)
        .expect("fits");
    let lengths = fit.field.axis_lengths();
    let centre: Pose<6> = train.iter().fold(Pose::<6>::zeros(), |a, p| a + p) / train.len() as f64;
    let radius = |axes: core::ops::Range<usize>| {
        train
            .iter()
            .map(|p| {
                axes.clone()
                    .map(|d| (p[d] - centre[d]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0, f64::max)
    };
    let (mm, deg) = (radius(0..3), radius(3..6));
    for d in 0..3 {
        assert_eq!(lengths[d], mm);
        assert!(
            (lengths[d + 3] - deg).abs() < 1e-12 * deg,
            "{} vs {deg}",
            lengths[d + 3]
        );
    }
    // About 10·√3 mm and 3·√3 degrees: the two units are not mixed.
    assert!(mm > 12.0 && mm < 17.4 && deg > 3.6 && deg < 5.2, "{mm} {deg}");
}

#[test]
fn with_three_constant_axes_the_6d_fit_is_the_3d_fit() {
    let mut s = Stream(21);
    let xyz: Vec<Pose<3>> = (0..50)
        .map(|_| {
            Pose::<3>::new(
                20.0 * s.next() - 10.0,
                20.0 * s.next() - 10.0,
                340.0 + 20.0 * s.next(),
            )
        })
        .collect();
    let (a, b, c) = (1.5, -0.5, 2.0);
    let lift = |p: &Pose<3>| Pose::<6>::new(p.x, p.y, p.z, a, b, c);
    let f3 = |p: &Pose<3>| {
        let e = smooth(&lift(p));
        Pose::<3>::new(e[0], e[1], e[2])
    };
    let f6 = |p: &Pose<6>| {
        let e = f3(&Pose::<3>::new(p[0], p[1], p[2]));
        Pose::<6>::new(e.x, e.y, e.z, 0.0, 0.0, 0.0)
    };
    let six: Vec<Pose<6>> = xyz.iter().map(lift).collect();
    let s3: Vec<ErrorSample<3>> = xyz
        .iter()
        .map(|p| ErrorSample {
            nominal: *p,
            error: f3(p),
        })
        .collect();
    for smoothing in [Smoothing::Off, Smoothing::Auto] {
        let fit3 = fit_polyharmonic(&s3, Kernel::Cubic, smoothing).expect("3-D fits");
        let sm6 = match smoothing {
            Smoothing::Off => Smoothing::Off,
            _ => Smoothing::Auto,
        };
        let fit6 =
            fit_polyharmonic_grouped(&samples(&six, f6), Kernel::Cubic, sm6, GROUPS).expect("6-D fits");
        assert_eq!(fit6.lambda[..3], fit3.lambda[..], "GCV chooses the same λ");
        let mut t = Stream(22);
        for _ in 0..50 {
            let p = Pose::<3>::new(
                16.0 * t.next() - 8.0,
                16.0 * t.next() - 8.0,
                342.0 + 16.0 * t.next(),
            );
            let (e3, j3) = fit3.field.error_and_jacobian(&p);
            let (e6, j6) = fit6.field.error_and_jacobian(&lift(&p));
            for k in 0..3 {
                assert!(
                    (e6[k] - e3[k]).abs() <= 1e-12 * (1.0 + e3[k].abs()),
                    "{p}: {e6} vs {e3}"
                );
                for l in 0..3 {
                    assert!((j6[(k, l)] - j3[(k, l)]).abs() <= 1e-12, "{p}: {j6} vs {j3}");
                }
            }
            // The angle components had zero data: the field is zero there, and flat along
            // the constant axes' tail.
            assert!(e6.fixed_rows::<3>(3).amax() < 1e-12, "{e6}");
        }
    }
}

#[test]
fn six_axes_need_eight_poses_and_a_6d_spread() {
    let few = poses(7, 10.0, 3.0, 31);
    let m = fit_polyharmonic_grouped(&samples(&few, smooth), Kernel::Cubic, Smoothing::Off, GROUPS)
        .expect_err("too few")
        .to_string();
    assert!(
        m.contains("in 6 dimensions needs at least 8 samples, got 7"),
        "{m}"
    );
    // Poses with b = a (a 5-D subspace of the varying axes): no tail can be fitted.
    let flat: Vec<Pose<6>> = poses(40, 10.0, 3.0, 32)
        .iter()
        .map(|p| Pose::<6>::new(p[0], p[1], p[2], p[3], p[3], p[5]))
        .collect();
    let m = fit_polyharmonic_grouped(&samples(&flat, smooth), Kernel::Cubic, Smoothing::Off, GROUPS)
        .expect_err("degenerate")
        .to_string();
    assert!(
        m.contains("span only 5 of the 6 dimensions (in a 5-D subspace)"),
        "{m}"
    );
}
