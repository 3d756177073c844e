//! Maps against closed forms and the real machine.

use super::*;
use pkcal_core::Scissor;
use pkcal_core::compensation::{Outside, compensate};
use pkcal_core::nalgebra::{DMatrix, DVector};

#[test]
fn not_a_knot_slopes_are_exact_for_cubics() {
    let nodes = [0.0, 1.0, 2.5, 3.0, 4.5, 6.0];
    let f = |x: f64| 2.0 - x + 0.5 * x * x - 0.1 * x * x * x;
    let df = |x: f64| -1.0 + x - 0.3 * x * x;
    let op = spline_slope_operator(&nodes).expect("distinct nodes");
    let y = DVector::from_iterator(nodes.len(), nodes.iter().map(|x| f(*x)));
    let s = op * y;
    for (k, x) in nodes.iter().enumerate() {
        assert!((s[k] - df(*x)).abs() < 1e-12, "{x}: {} vs {}", s[k], df(*x));
    }
    // Three nodes: the parabola's slopes.
    let op3 = spline_slope_operator(&[0.0, 1.0, 3.0]).expect("distinct nodes");
    let g = |x: f64| 1.0 + 2.0 * x - x * x;
    let s3 = op3 * DVector::from_vec(vec![g(0.0), g(1.0), g(3.0)]);
    assert!((s3[2] - (2.0 - 6.0)).abs() < 1e-12);
}

#[test]
fn convex_hull_of_a_square_with_inner_points() {
    let pts = [
        (0.0, 0.0),
        (1.0, 0.0),
        (1.0, 1.0),
        (0.0, 1.0),
        (0.5, 0.5),
        (0.2, 0.7),
        (1.0, 0.5),
    ];
    let hull = convex_hull(&pts.map(|(x, y)| Pose::<2>::new(x, y)));
    assert_eq!(hull.len(), 4, "{hull:?}");
    // Counter-clockwise: positive area.
    let area: f64 = (0..4)
        .map(|k| hull[k].x * hull[(k + 1) % 4].y - hull[(k + 1) % 4].x * hull[k].y)
        .sum::<f64>()
        / 2.0;
    assert!((area - 1.0).abs() < 1e-12);
}

/// Noise-free samples of the paper's real machine at the ideal commands of `poses`.
fn samples(real: &Scissor, poses: &[Pose<2>]) -> Vec<Sample> {
    poses
        .iter()
        .map(|p| {
            let command = real.ideal_inverse(p).expect("inside");
            Sample {
                command,
                measured: real.forward(&command).expect("fk"),
            }
        })
        .collect()
}

fn grid(n: usize) -> Vec<Pose<2>> {
    let mut out = Vec::new();
    for j in 0..n {
        for i in 0..n {
            out.push(Pose::<2>::new(
                150.0 + 400.0 * i as f64 / (n - 1) as f64,
                200.0 + 200.0 * j as f64 / (n - 1) as f64,
            ));
        }
    }
    out
}

#[test]
fn a_bicubic_map_of_an_exactly_cubic_field_is_exact() {
    // A synthetic "machine" error that is a bicubic polynomial in the model pose: the
    // not-a-knot tensor spline must reproduce it to rounding between the nodes too.
    let model = Scissor::paper_2015().to_nominal();
    let e = |u: &Pose<2>| {
        let (x, y) = ((u.x - 350.0) / 200.0, (u.y - 300.0) / 100.0);
        Pose::<2>::new(0.1 * x * x * x - 0.02 * x * y + 0.3, 0.05 * y * y * y * x - 0.01)
    };
    let data: Vec<Sample> = grid(6)
        .iter()
        .map(|p| {
            let command = model.ideal_inverse(p).expect("inside");
            let u = model.forward(&command).expect("fk");
            Sample {
                command,
                measured: u + e(&u),
            }
        })
        .collect();
    let (field, report) = fit_map(&model, &data, Method::Bicubic, Smoothing::Off).expect("fits");
    for p in [
        Pose::<2>::new(163.0, 211.0),
        Pose::<2>::new(401.7, 333.3),
        Pose::<2>::new(549.0, 399.0),
    ] {
        assert!((field.error(&p) - e(&p)).norm() < 1e-12, "{p}");
    }
    assert!(report.residual_rms_um < 1e-9);
}

#[test]
fn grids_with_holes_or_too_few_lines_are_refused() {
    let real = Scissor::paper_2015();
    let model = real.to_nominal();
    let mut poses = grid(5);
    poses.remove(7);
    let err = fit_map(&model, &samples(&real, &poses), Method::Bicubic, Smoothing::Off).expect_err("hole");
    assert!(
        matches!(&err, MapError::NotAGrid { detail } if detail.contains("1 of the 5 × 5")),
        "{err}"
    );
    let err = fit_map(&model, &samples(&real, &grid(3)), Method::Bicubic, Smoothing::Off).expect_err("small");
    assert!(matches!(err, MapError::TooFew { .. }), "{err}");
    assert!(matches!(
        fit_map(
            &model,
            &samples(&real, &grid(5)),
            Method::Bicubic,
            Smoothing::Value(-1.0)
        ),
        Err(MapError::BadSmoothing(_))
    ));
    let mut dup = samples(&real, &grid(5));
    dup.push(dup[3]);
    assert!(matches!(
        fit_map(&model, &dup, Method::Scattered, Smoothing::Off),
        Err(MapError::Duplicate { first: 3, .. })
    ));
}

#[test]
fn compensation_with_a_map_beats_the_one_step_formula_between_measured_poses() {
    let real = Scissor::paper_2015();
    let model = real.to_nominal();
    let (field, report) = fit_map(
        &model,
        &samples(&real, &grid(11)),
        Method::Bicubic,
        Smoothing::Off,
    )
    .expect("fits");
    assert!(
        report.leave_out_rms_um.is_finite() && report.leave_out_rms_um < 10.0,
        "{report:?}"
    );
    for p in [
        Pose::<2>::new(170.0, 215.0),
        Pose::<2>::new(333.0, 350.0),
        Pose::<2>::new(520.0, 380.0),
    ] {
        let q = compensate(&model, &field, &p, Outside::Refuse).expect("inside");
        let err = (real.forward(&q).expect("fk") - p).norm();
        assert!(err < 1e-3, "{p}: {err} mm");
    }
}

#[test]
fn the_eigenbasis_smoother_is_the_whittaker_smoother() {
    // Independent: S = (I + λ DᵀD)⁻¹ by a direct inverse, D the third differences.
    let (nx, ny) = (9, 7);
    let xs: Vec<f64> = (0..nx).map(|i| i as f64).collect();
    let ys: Vec<f64> = (0..ny).map(|j| 2.0 * j as f64).collect();
    let direct = |n: usize, lambda: f64| {
        let mut d = DMatrix::<f64>::zeros(n - 3, n);
        for i in 0..n - 3 {
            for (k, c) in [1.0, -3.0, 3.0, -1.0].iter().enumerate() {
                d[(i, i + k)] = *c;
            }
        }
        (DMatrix::<f64>::identity(n, n) + d.transpose() * d * lambda)
            .try_inverse()
            .expect("invertible")
    };
    let z = [
        DMatrix::from_fn(ny, nx, |j, i| ((i * 7 + j * 3) % 5) as f64 - 2.0),
        DMatrix::from_fn(ny, nx, |j, i| (i as f64).sin() + j as f64),
    ];
    let fitter = GridFitter::new(&xs, &ys).expect("a grid");
    let lambda = GridLambda { x: 0.7, y: 3.0 };
    let (smoothed, trace) = fitter.smooth(&z, lambda);
    let (sx, sy) = (direct(nx, 0.7), direct(ny, 3.0));
    for c in 0..2 {
        let want = &sy * &z[c] * sx.transpose();
        assert!((&smoothed[c] - want).norm() < 1e-10);
    }
    assert!((trace - sx.trace() * sy.trace()).abs() < 1e-10);
    // Quadratics pass a strong smoother unchanged (the penalty is on third differences).
    let quad = [
        DMatrix::from_fn(ny, nx, |j, i| (i * i) as f64 + 0.5 * (j * j) as f64),
        DMatrix::zeros(ny, nx),
    ];
    let (q, _) = fitter.smooth(&quad, GridLambda { x: 1e6, y: 1e6 });
    assert!((&q[0] - &quad[0]).norm() < 1e-6);
}

#[test]
fn gcv_chooses_to_smooth_noisy_data_and_the_smoothed_field_is_closer_to_the_truth() {
    let n = 21;
    let nodes: Vec<f64> = (0..n).map(|i| 20.0 * i as f64).collect();
    let fitter = GridFitter::new(&nodes, &nodes).expect("a grid");
    let truth = |j: usize, i: usize| (0.01 * nodes[i]).sin() * 0.05 + 1e-4 * nodes[j];
    // A deterministic noise of σ ≈ 5 µm (uniform, half-width 8.66 µm).
    let mut state = 12_345u64;
    let mut noise = || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * 8.66e-3
    };
    let clean = DMatrix::from_fn(n, n, truth);
    let noisy = [
        DMatrix::from_fn(n, n, |j, i| truth(j, i) + noise()),
        DMatrix::from_fn(n, n, |_, _| noise()),
    ];
    let lambda = fitter.choose(&noisy);
    assert!(lambda.x > 0.0 && lambda.y > 0.0, "GCV did not smooth: {lambda:?}");
    let (smoothed, _) = fitter.smooth(&noisy, lambda);
    let (before, after) = ((&noisy[0] - &clean).norm(), (&smoothed[0] - &clean).norm());
    assert!(
        after < 0.6 * before,
        "smoothing did not bring the field closer to the truth: {after:e} vs {before:e}"
    );
    assert!(
        smoothed[1].norm() < 0.6 * noisy[1].norm(),
        "pure noise was not damped"
    );
}
