//! The polyharmonic fit: the tail, interpolation, accuracy, GCV against a direct
//! computation, degenerate layouts.

use pkcal_core::Pose;
use pkcal_core::field::Kernel;
use pkcal_core::nalgebra::{DMatrix, DVector};

use super::test_support::Stream;
use super::*;

fn random_poses<const M: usize>(n: usize, lo: [f64; M], hi: [f64; M], seed: u64) -> Vec<Pose<M>> {
    let mut s = Stream(seed);
    (0..n)
        .map(|_| Pose::<M>::from_fn(|d, _| lo[d] + (hi[d] - lo[d]) * s.next()))
        .collect()
}

fn samples<const M: usize>(poses: &[Pose<M>], mut f: impl FnMut(&Pose<M>) -> Pose<M>) -> Vec<ErrorSample<M>> {
    poses
        .iter()
        .map(|p| ErrorSample {
            nominal: *p,
            error: f(p),
        })
        .collect()
}

fn check_linear<const M: usize>(kernel: Kernel) {
    let linear = |u: &Pose<M>| {
        Pose::<M>::from_fn(|c, _| {
            0.01 * (c as f64 + 1.0)
                + (0..M)
                    .map(|d| 1e-4 * ((c + 2 * d) as f64 - 1.5) * u[d])
                    .sum::<f64>()
        })
    };
    let poses = random_poses::<M>(8 * M + 4, [0.0; M], [200.0; M], M as u64);
    let fit = fit_polyharmonic(&samples(&poses, linear), kernel, Smoothing::Off).expect("fits");
    for u in random_poses::<M>(50, [-50.0; M], [250.0; M], 9) {
        let d = (fit.field.error(&u) - linear(&u)).abs().max();
        assert!(d < 1e-12, "{M}-D {kernel:?} at {u}: {d:e}");
    }
    // With smoothing too: the tail is not penalised.
    let smooth =
        fit_polyharmonic(&samples(&poses, linear), kernel, Smoothing::Given([1.0; M])).expect("fits");
    assert!((smooth.field.error(&poses[0]) - linear(&poses[0])).abs().max() < 1e-12);
}

#[test]
fn linear_fields_are_reproduced_exactly_by_the_tail() {
    for kernel in [Kernel::ThinPlate, Kernel::Cubic] {
        check_linear::<1>(kernel);
        check_linear::<2>(kernel);
        check_linear::<3>(kernel);
    }
}

/// A smooth 3-D error field of a few tens of µm, mm.
fn smooth_field(u: &Pose<3>) -> Pose<3> {
    let (x, y, z) = (u.x / 80.0, u.y / 60.0, u.z / 100.0);
    Pose::<3>::new(
        0.03 * (x.sin() * y.cos() + 0.3 * z),
        0.02 * (x + y).cos() * (1.0 + 0.2 * z * z),
        0.01 * (y * z).sin() + 0.005 * x,
    )
}

const BOX: [f64; 3] = [200.0, 150.0, 100.0];

/// RMS of |fitted − truth| over random poses inside the box, mm.
fn held_out_rms(field: impl Fn(&Pose<3>) -> Pose<3>) -> f64 {
    let targets = random_poses::<3>(400, [10.0; 3], [BOX[0] - 10.0, BOX[1] - 10.0, BOX[2] - 10.0], 99);
    (targets
        .iter()
        .map(|u| (field(u) - smooth_field(u)).norm_squared())
        .sum::<f64>()
        / 400.0)
        .sqrt()
}

#[test]
fn noise_free_data_are_interpolated_and_a_smooth_3d_field_is_held_out() {
    let poses = random_poses::<3>(400, [0.0; 3], BOX, 5);
    let data = samples(&poses, smooth_field);
    let fit = fit_polyharmonic(&data, Kernel::Cubic, Smoothing::Off).expect("fits");
    let worst = data
        .iter()
        .map(|s| (fit.field.error(&s.nominal) - s.error).abs().max())
        .fold(0.0, f64::max);
    assert!(worst < 1e-12 * 0.05, "worst {worst:e}");
    let rms = held_out_rms(|u| fit.field.error(u));
    eprintln!(
        "3-D RBF r³, 400 random poses noise-free: held-out RMS {:.3} µm",
        rms * 1e3
    );
    assert!(rms < 0.5e-3, "{rms:e}");
    assert!(fit.field.contains(&Pose::<3>::new(100.0, 75.0, 50.0)));
    assert!(!fit.field.contains(&Pose::<3>::new(100.0, 75.0, 101.0)));
}

#[test]
fn gcv_smooths_noisy_data_per_component_below_the_noise() {
    let sigma = 2e-3;
    let poses = random_poses::<3>(400, [0.0; 3], BOX, 6);
    let mut s = Stream(61);
    let data = samples(&poses, |u| {
        smooth_field(u) + Pose::<3>::from_fn(|_, _| sigma * s.normal())
    });
    let errors: Vec<Pose<3>> = data.iter().map(|d| d.error).collect();
    let fitter = RbfFitter::new(&poses, Kernel::Cubic).expect("layout");
    let lambda = fitter.choose(&errors);
    let smoothed = fitter.solve(&errors, lambda).expect("solves");
    let raw = fitter.solve(&errors, [0.0; 3]).expect("solves");
    let (e_s, e_r) = (
        held_out_rms(|u| smoothed.error(u)),
        held_out_rms(|u| raw.error(u)),
    );
    eprintln!(
        "3-D RBF, σ = 2 µm: λ = {lambda:?}, held-out RMS {:.3} µm (interpolant {:.3} µm)",
        e_s * 1e3,
        e_r * 1e3
    );
    assert!(lambda.iter().all(|l| *l > 0.0), "{lambda:?}");
    assert!(e_s < 0.7 * 3f64.sqrt() * sigma, "{e_s:e}");
    assert!(e_s < 0.5 * e_r, "{e_s:e} vs {e_r:e}");
    // Noise-free, GCV smooths far less.
    let clean: Vec<Pose<3>> = poses.iter().map(smooth_field).collect();
    let lambda_clean = fitter.choose(&clean);
    assert!(
        (0..3).all(|c| lambda_clean[c] < 1e-2 * lambda[c]),
        "{lambda_clean:?} vs {lambda:?}"
    );
}

/// The GCV score of λ computed the long way: the influence matrix A from solving the full
/// saddle-point system for every unit vector, then (|(I − A)z|²/n)/(tr(I − A)/n)².
fn direct_gcv(points: &[Pose<2>], kernel: Kernel, z: &DVector<f64>, lambda: f64) -> (f64, DVector<f64>) {
    let n = points.len();
    let mut a = DMatrix::zeros(n + 3, n + 3);
    for i in 0..n {
        for j in 0..n {
            a[(i, j)] = kernel.value((points[i] - points[j]).norm_squared())
                + if i == j { n as f64 * lambda } else { 0.0 };
        }
        for (c, v) in [1.0, points[i].x, points[i].y].into_iter().enumerate() {
            a[(i, n + c)] = v;
            a[(n + c, i)] = v;
        }
    }
    let lu = a.lu();
    let mut rhs = DMatrix::zeros(n + 3, n + 1);
    for i in 0..n {
        rhs[(i, i)] = 1.0;
        rhs[(i, n)] = z[i];
    }
    let sol = lu.solve(&rhs).expect("regular");
    // Residual of the fit = nλ w; (I − A) e_i = nλ w(e_i).
    let trace: f64 = (0..n).map(|i| n as f64 * lambda * sol[(i, i)]).sum();
    let rss: f64 = (0..n).map(|i| (n as f64 * lambda * sol[(i, n)]).powi(2)).sum();
    (
        (rss / n as f64) / (trace / n as f64).powi(2),
        sol.column(n).rows(0, n).into_owned(),
    )
}

#[test]
fn gcv_and_weights_match_the_full_saddle_point_system() {
    let poses = random_poses::<2>(60, [0.0; 2], [1.0, 0.7], 8);
    let mut s = Stream(4);
    let z = DVector::from_fn(60, |i, _| (3.0 * poses[i].x).sin() + 0.1 * s.normal());
    for kernel in [Kernel::ThinPlate, Kernel::Cubic] {
        let fitter = RbfFitter::new(&poses, kernel).expect("layout");
        // The fitter works in scaled coordinates: give the direct solve the same.
        let centre = poses.iter().fold(Pose::<2>::zeros(), |a, p| a + p) / 60.0;
        let scale = poses.iter().map(|p| (p - centre).norm()).fold(0.0, f64::max);
        let xi: Vec<Pose<2>> = poses.iter().map(|p| (p - centre) / scale).collect();
        for lambda in [1e-6, 1e-4, 1e-2] {
            let (score, w) = direct_gcv(&xi, kernel, &z, lambda);
            let fast = fitter.gcv(&z, lambda);
            assert!(
                (fast - score).abs() < 1e-8 * score,
                "{kernel:?} λ {lambda}: {fast} vs {score}"
            );
            let errors: Vec<Pose<2>> = (0..60).map(|i| Pose::<2>::new(z[i], -z[i])).collect();
            let field = fitter.solve(&errors, [lambda, lambda]).expect("solves");
            let weights = field.to_data().weights;
            let dw = (0..60).map(|i| (weights[i][0] - w[i]).abs()).fold(0.0, f64::max);
            assert!(
                dw < 1e-8 * w.amax(),
                "{kernel:?} λ {lambda}: weights differ by {dw:e}"
            );
        }
    }
}

#[test]
fn degenerate_layouts_are_refused_with_what_is_wrong() {
    let msg = |r: Result<RbfFit<2>, FitError>| r.expect_err("refused").to_string();
    let on_line: Vec<Pose<2>> = (0..20)
        .map(|i| Pose::<2>::new(f64::from(i), 2.0 * f64::from(i) + 1.0))
        .collect();
    let m = msg(fit_polyharmonic(
        &samples(&on_line, |u| *u),
        Kernel::ThinPlate,
        Smoothing::Auto,
    ));
    assert!(m.contains("span only 1 of the 2 dimensions (on a line)"), "{m}");
    let plane: Vec<Pose<3>> = random_poses::<2>(30, [0.0; 2], [1.0; 2], 3)
        .iter()
        .map(|p| Pose::<3>::new(p.x, p.y, p.x - p.y))
        .collect();
    let m3 = fit_polyharmonic(&samples(&plane, |u| *u), Kernel::Cubic, Smoothing::Off)
        .expect_err("refused")
        .to_string();
    assert!(
        m3.contains("span only 2 of the 3 dimensions (in a plane)"),
        "{m3}"
    );
    let few = random_poses::<2>(3, [0.0; 2], [1.0; 2], 1);
    let m = msg(fit_polyharmonic(
        &samples(&few, |u| *u),
        Kernel::ThinPlate,
        Smoothing::Off,
    ));
    assert!(m.contains("needs at least 4 samples, got 3"), "{m}");
    let mut dup = random_poses::<2>(12, [0.0; 2], [10.0; 2], 2);
    dup[9] = dup[4];
    let m = msg(fit_polyharmonic(
        &samples(&dup, |u| *u),
        Kernel::ThinPlate,
        Smoothing::Off,
    ));
    assert!(m.contains("samples 4 and 9"), "{m}");
    let one = vec![Pose::<1>::new(2.0); 5];
    let m1 = fit_polyharmonic(&samples(&one, |u| *u), Kernel::Cubic, Smoothing::Off)
        .expect_err("refused")
        .to_string();
    assert!(
        m1.contains("span only 0 of the 1 dimensions (all at one pose)"),
        "{m1}"
    );
}

#[test]
fn the_2d_region_is_the_convex_hull_of_the_poses() {
    let poses = random_poses::<2>(200, [0.0; 2], [100.0, 50.0], 12);
    let fit =
        fit_polyharmonic(&samples(&poses, |u| *u * 1e-4), Kernel::ThinPlate, Smoothing::Off).expect("fits");
    assert!(poses.iter().all(|p| fit.field.contains(p)));
    // A corner of the box is outside the hull of random points and clamps onto it.
    let corner = Pose::<2>::new(-1.0, -1.0);
    assert!(!fit.field.contains(&corner));
    let c = fit.field.clamp(&corner);
    assert!(fit.field.contains(&c) && c.x >= 0.0 && c.y >= 0.0, "{c}");
}

#[test]
fn each_error_component_gets_its_own_smoothing_in_2d() {
    // x measured with 3 µm noise, y noise-free: GCV smooths x, leaves y nearly alone.
    let truth =
        |u: &Pose<2>| Pose::<2>::new(0.02 * (u.x / 90.0).sin(), 0.01 * (u.y / 60.0).cos() + 1e-4 * u.x);
    let poses = random_poses::<2>(300, [150.0, 200.0], [550.0, 400.0], 31);
    let mut s = Stream(32);
    let data = samples(&poses, |u| truth(u) + Pose::<2>::new(3e-3 * s.normal(), 0.0));
    let fit = fit_polyharmonic(&data, Kernel::ThinPlate, Smoothing::Auto).expect("fits");
    eprintln!("2-D thin-plate, noise on x only: λ = {:?}", fit.lambda);
    assert!(fit.lambda[0] > 1e4 * fit.lambda[1], "{:?}", fit.lambda);
    let inside = random_poses::<2>(2000, [150.0, 200.0], [550.0, 400.0], 33);
    let targets: Vec<Pose<2>> = inside
        .into_iter()
        .filter(|u| fit.field.contains(u))
        .take(300)
        .collect();
    let rms = |c: usize| {
        (targets
            .iter()
            .map(|u| (fit.field.error(u)[c] - truth(u)[c]).powi(2))
            .sum::<f64>()
            / 300.0)
            .sqrt()
    };
    eprintln!("held-out RMS x {:.3} µm, y {:.4} µm", rms(0) * 1e3, rms(1) * 1e3);
    assert!(rms(0) < 0.5 * 3e-3, "{}", rms(0));
    assert!(rms(1) < 0.05e-3, "{}", rms(1));
}
