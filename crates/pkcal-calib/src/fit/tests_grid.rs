//! The grid spline fit: polynomial reproduction, interpolation, accuracy, GCV.

use pkcal_core::Pose;
use pkcal_core::field::TensorSpline;

use super::test_support::Stream;
use super::*;

/// Samples of `f` on the grid with the given nodes per axis (axis 0 fastest).
fn grid_samples<const M: usize>(
    nodes: &[Vec<f64>; M],
    mut f: impl FnMut(&Pose<M>) -> Pose<M>,
) -> Vec<ErrorSample<M>> {
    let count: usize = nodes.iter().map(Vec::len).product();
    (0..count)
        .map(|mut k| {
            let nominal = Pose::<M>::from_fn(|d, _| {
                let i = k % nodes[d].len();
                k /= nodes[d].len();
                nodes[d][i]
            });
            ErrorSample {
                nominal,
                error: f(&nominal),
            }
        })
        .collect()
}

fn uneven(lo: f64, hi: f64, n: usize, seed: u64) -> Vec<f64> {
    let mut s = Stream(seed);
    let h = (hi - lo) / (n - 1) as f64;
    (0..n)
        .map(|i| {
            let jitter = if i == 0 || i == n - 1 {
                0.0
            } else {
                0.3 * h * (s.next() - 0.5)
            };
            lo + h * i as f64 + jitter
        })
        .collect()
}

fn uniform(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect()
}

fn random_inside<const M: usize>(s: &mut Stream, lo: [f64; M], hi: [f64; M]) -> Pose<M> {
    Pose::<M>::from_fn(|d, _| lo[d] + (hi[d] - lo[d]) * s.next())
}

/// A cubic along each axis, with cross terms: in the tensor-product cubic space.
fn tensor_cubic<const M: usize>(u: &Pose<M>) -> Pose<M> {
    let p = |t: f64, k: f64| 0.5 + k * t - 0.3 * t * t + 0.02 * k * t * t * t;
    let scaled = u / 100.0;
    Pose::<M>::from_fn(|c, _| {
        let product: f64 = (0..M).map(|d| p(scaled[d], (c + d + 1) as f64)).product();
        let sum: f64 = (0..M).map(|d| scaled[d].powi(3) * (d as f64 - c as f64)).sum();
        1e-2 * (product + sum)
    })
}

fn check_cubic_reproduction<const M: usize>(nodes: [Vec<f64>; M]) {
    let lo: [f64; M] = std::array::from_fn(|d| nodes[d][0]);
    let hi: [f64; M] = std::array::from_fn(|d| nodes[d][nodes[d].len() - 1]);
    let fit = fit_tensor_spline(&grid_samples(&nodes, tensor_cubic), Smoothing::Off).expect("fits");
    let mut s = Stream(5);
    for _ in 0..200 {
        let u = random_inside(&mut s, lo, hi);
        let (e, want) = (fit.spline.error(&u), tensor_cubic(&u));
        assert!((e - want).abs().max() < 1e-13, "{M}-D at {u}: {e} vs {want}");
    }
}

#[test]
fn cubics_along_each_axis_are_reproduced_exactly_in_one_to_three_dimensions() {
    check_cubic_reproduction([uneven(0.0, 300.0, 7, 1)]);
    check_cubic_reproduction([uneven(0.0, 300.0, 6, 2), uneven(-100.0, 50.0, 4, 3)]);
    check_cubic_reproduction([
        uneven(0.0, 300.0, 5, 4),
        uneven(-100.0, 50.0, 6, 5),
        uneven(10.0, 90.0, 4, 6),
    ]);
}

#[test]
fn strong_smoothing_keeps_quadratics_on_a_uniform_grid() {
    // Third differences vanish on quadratics sampled uniformly: the smoother leaves them.
    let quadratic = |u: &Pose<3>| {
        let v = u / 100.0;
        Pose::<3>::new(v.x * v.y - 0.5 * v.z * v.z, 1.0 + v.x * v.x * v.z, -v.y * v.y)
    };
    let nodes = [
        uniform(0.0, 200.0, 8),
        uniform(0.0, 100.0, 6),
        uniform(50.0, 150.0, 7),
    ];
    let fit = fit_tensor_spline(
        &grid_samples(&nodes, quadratic),
        Smoothing::Given([1e6, 1e3, 1e5]),
    )
    .expect("fits");
    let mut s = Stream(8);
    for _ in 0..100 {
        let u = random_inside(&mut s, [0.0, 0.0, 50.0], [200.0, 100.0, 150.0]);
        let d = (fit.spline.error(&u) - quadratic(&u)).abs().max();
        assert!(d < 1e-11, "{u}: {d:e}");
    }
    assert!(fit.trace < 27.5, "{}", fit.trace);
}

#[test]
fn without_smoothing_the_nodes_are_interpolated_to_1e_12() {
    let mut s = Stream(21);
    let nodes = [uneven(0.0, 400.0, 21, 7), uneven(0.0, 200.0, 17, 8)];
    let samples = grid_samples(&nodes, |_| Pose::<2>::new(s.next() - 0.5, s.next() - 0.5));
    let fit = fit_tensor_spline(&samples, Smoothing::Off).expect("fits");
    let worst = samples
        .iter()
        .map(|p| (fit.spline.error(&p.nominal) - p.error).abs().max())
        .fold(0.0, f64::max);
    assert!(worst < 1e-12 * 0.5, "worst {worst:e}");
    let mut s = Stream(22);
    let nodes3 = [
        uneven(0.0, 100.0, 9, 9),
        uneven(0.0, 100.0, 5, 10),
        uneven(0.0, 100.0, 8, 11),
    ];
    let samples3 = grid_samples(&nodes3, |_| Pose::<3>::new(s.next(), s.next(), s.next()));
    let fit3 = fit_tensor_spline(&samples3, Smoothing::Off).expect("fits");
    let worst3 = samples3
        .iter()
        .map(|p| (fit3.spline.error(&p.nominal) - p.error).abs().max())
        .fold(0.0, f64::max);
    assert!(worst3 < 1e-12, "worst {worst3:e}");
    assert_eq!(fit3.trace, 360.0);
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

/// RMS over random poses of the box of |fitted − truth|, mm.
fn held_out_rms(field: impl Fn(&Pose<3>) -> Pose<3>, seed: u64) -> f64 {
    let mut s = Stream(seed);
    let sum: f64 = (0..500)
        .map(|_| {
            let u = random_inside(&mut s, [0.0; 3], [200.0, 150.0, 100.0]);
            (field(&u) - smooth_field(&u)).norm_squared()
        })
        .sum();
    (sum / 500.0).sqrt()
}

fn smooth_grid() -> [Vec<f64>; 3] {
    [
        uniform(0.0, 200.0, 11),
        uniform(0.0, 150.0, 9),
        uniform(0.0, 100.0, 7),
    ]
}

#[test]
fn a_smooth_3d_field_is_held_out_to_a_fraction_of_a_micrometre() {
    let fit = fit_tensor_spline(&grid_samples(&smooth_grid(), smooth_field), Smoothing::Off).expect("fits");
    let rms = held_out_rms(|u| fit.spline.error(u), 3);
    eprintln!("3-D grid 11×9×7 noise-free: held-out RMS {:.4} µm", rms * 1e3);
    assert!(rms < 0.2e-3, "{rms:e}");
    // And the analytic derivative against the truth's, by central differences of it.
    let u = Pose::<3>::new(97.0, 71.0, 43.0);
    let h = 1e-3;
    let truth = Pose::<3>::from_fn(|k, _| 0.0 * k as f64);
    let mut want = pkcal_core::nalgebra::Matrix3::zeros();
    for k in 0..3 {
        let mut step = truth;
        step[k] = h;
        want.set_column(
            k,
            &((smooth_field(&(u + step)) - smooth_field(&(u - step))) / (2.0 * h)),
        );
    }
    assert!(
        (fit.spline.jacobian(&u) - want).abs().max() < 2e-5,
        "{}",
        fit.spline.jacobian(&u) - want
    );
}

#[test]
fn gcv_smooths_noisy_grid_data_below_the_noise() {
    let sigma = 2e-3;
    let mut s = Stream(41);
    let noisy = grid_samples(&smooth_grid(), |u| {
        smooth_field(u) + Pose::<3>::from_fn(|_, _| sigma * s.normal())
    });
    let fit = fit_tensor_spline(&noisy, Smoothing::Auto).expect("fits");
    let interpolant = fit_tensor_spline(&noisy, Smoothing::Off).expect("fits");
    let (smoothed, raw) = (
        held_out_rms(|u| fit.spline.error(u), 4),
        held_out_rms(|u| interpolant.spline.error(u), 4),
    );
    eprintln!(
        "3-D grid, σ = {} µm: λ = {:?}, held-out RMS {:.3} µm (interpolant {:.3} µm), tr S = {:.1}",
        sigma * 1e3,
        fit.lambda,
        smoothed * 1e3,
        raw * 1e3,
        fit.trace
    );
    assert!(fit.lambda.iter().all(|l| *l > 0.0), "{:?}", fit.lambda);
    // The Euclidean noise is √3 σ; the smoothed field is well inside it.
    assert!(smoothed < 0.5 * 3f64.sqrt() * sigma, "{smoothed:e}");
    assert!(smoothed < 0.6 * raw, "{smoothed:e} vs {raw:e}");
    // The same call to the chooser, directly.
    let fitter = TensorFitter::new(smooth_grid()).expect("grid");
    let z: [Vec<f64>; 3] = std::array::from_fn(|c| noisy.iter().map(|p| p.error[c]).collect());
    assert_eq!(fitter.choose(&z), fit.lambda);
}

#[test]
fn gcv_in_one_dimension_smooths_noise_and_leaves_clean_data_alone() {
    let truth = |u: &Pose<1>| Pose::<1>::new(0.02 * (u.x / 30.0).sin());
    let nodes = [uniform(0.0, 300.0, 61)];
    let clean = fit_tensor_spline(&grid_samples(&nodes, truth), Smoothing::Auto).expect("fits");
    let mut s = Stream(3);
    let noisy = grid_samples(&nodes, |u| truth(u) + Pose::<1>::new(1e-3 * s.normal()));
    let smooth = fit_tensor_spline(&noisy, Smoothing::Auto).expect("fits");
    eprintln!("1-D: λ clean {:?}, noisy {:?}", clean.lambda, smooth.lambda);
    assert!(
        smooth.lambda[0] > 1.0 && smooth.lambda[0] > 1e3 * clean.lambda[0],
        "{:?} {:?}",
        clean.lambda,
        smooth.lambda
    );
    let err = |f: &TensorSpline<1>| {
        (0..300)
            .map(|k| {
                (f.error(&Pose::<1>::new(k as f64 + 0.5)) - truth(&Pose::<1>::new(k as f64 + 0.5)))
                    .norm_squared()
            })
            .sum::<f64>()
            .sqrt()
            / 300f64.sqrt()
    };
    assert!(err(&smooth.spline) < 0.5e-3, "{}", err(&smooth.spline));
    assert!(err(&clean.spline) < 1e-6, "{}", err(&clean.spline));
}

#[test]
fn the_2d_fit_is_the_bicubic_map_of_the_2d_grid_fitter() {
    // Today's 2-D GridFitter (Hermite patches with not-a-knot slopes) and this B-spline
    // fit are the same spline with the same GCV: compare them on noisy data.
    use pkcal_core::ErrorField;
    use pkcal_core::nalgebra::DMatrix;
    let xs = uniform(150.0, 550.0, 13);
    let ys = uneven(200.0, 400.0, 9, 3);
    let mut s = Stream(77);
    let f = |u: &Pose<2>| {
        Pose::<2>::new(
            1e-2 * (u.x / 90.0).sin() * (u.y / 70.0).cos(),
            1e-4 * u.x - 3e-5 * u.y,
        )
    };
    let samples = grid_samples(&[xs.clone(), ys.clone()], |u| {
        f(u) + Pose::<2>::new(1e-3 * s.normal(), 1e-3 * s.normal())
    });
    let fit = fit_tensor_spline(&samples, Smoothing::Auto).expect("fits");
    let old = crate::maps::GridFitter::new(&xs, &ys).expect("a valid grid");
    let z = [
        DMatrix::from_fn(ys.len(), xs.len(), |j, i| samples[j * xs.len() + i].error.x),
        DMatrix::from_fn(ys.len(), xs.len(), |j, i| samples[j * xs.len() + i].error.y),
    ];
    let lambda = old.choose(&z);
    assert_eq!([lambda.x, lambda.y], fit.lambda);
    let bicubic = old.field(&old.smooth(&z, lambda).0);
    let mut r = Stream(78);
    for _ in 0..200 {
        let u = random_inside(&mut r, [150.0, 200.0], [550.0, 400.0]);
        let d = (bicubic.error(&u) - fit.spline.error(&u)).abs().max();
        assert!(d < 1e-14, "{u}: {d:e}");
    }
}

#[test]
fn grid_fits_refuse_what_is_not_a_grid() {
    let nodes = [uniform(0.0, 10.0, 5), uniform(0.0, 10.0, 4)];
    let samples = grid_samples(&nodes, |u| *u);
    let msg = |r: Result<GridFit<2>, FitError>| r.expect_err("refused").to_string();
    assert!(msg(fit_tensor_spline(&samples[1..], Smoothing::Off)).contains("19 samples for 20 nodes"));
    let mut dup = samples.clone();
    dup[3].nominal = dup[2].nominal;
    assert!(
        msg(fit_tensor_spline(&dup, Smoothing::Off))
            .contains("samples 2 and 3 (from 0) are at the same pose")
    );
    let small = grid_samples(&[uniform(0.0, 10.0, 5), uniform(0.0, 10.0, 3)], |u| *u);
    assert!(msg(fit_tensor_spline(&small, Smoothing::Off)).contains("axis 1 (from 0) has 3 nodes"));
    let mut nan = samples.clone();
    nan[7].error.y = f64::NAN;
    assert!(msg(fit_tensor_spline(&nan, Smoothing::Off)).contains("sample 7"));
    assert!(msg(fit_tensor_spline(&samples, Smoothing::Given([1.0, -1.0]))).contains("smoothing -1"));
    let mut moved = samples.clone();
    moved[5].nominal.x += 0.5;
    assert!(msg(fit_tensor_spline(&moved, Smoothing::Off)).contains("not a full grid"));
}
