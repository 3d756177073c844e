//! Tests of the fields and the Newton solve.

use super::*;
use crate::Scissor;

/// A bicubic field that holds the bicubic polynomial g exactly (its node derivatives).
fn polynomial_field() -> (BicubicField, impl Fn(f64, f64) -> [f64; 2]) {
    let g = |x: f64, y: f64| {
        [
            1e-3 * (x * x * y - 2.0 * y * y * y) * 1e-4 + 0.01,
            2e-3 + 1e-5 * x * y,
        ]
    };
    let gx = |x: f64, y: f64| [1e-7 * 2.0 * x * y, 1e-5 * y];
    let gy = |x: f64, y: f64| [1e-7 * (x * x - 6.0 * y * y), 1e-5 * x];
    let gxy = |x: f64, _y: f64| [1e-7 * 2.0 * x, 1e-5];
    let xs = vec![100.0, 130.0, 170.0, 200.0];
    let ys = vec![200.0, 250.0, 300.0];
    let mut nodes = Vec::new();
    for &y in &ys {
        for &x in &xs {
            let (f, fx, fy, fxy) = (g(x, y), gx(x, y), gy(x, y), gxy(x, y));
            nodes.push([[f[0], fx[0], fy[0], fxy[0]], [f[1], fx[1], fy[1], fxy[1]]]);
        }
    }
    (BicubicField::new(xs, ys, nodes).expect("valid"), g)
}

#[test]
fn bicubic_patches_reproduce_a_bicubic_polynomial() {
    let (field, g) = polynomial_field();
    for (x, y) in [
        (100.0, 200.0),
        (115.3, 287.0),
        (199.9, 201.0),
        (170.0, 250.0),
        (140.0, 299.0),
    ] {
        let e = field.error(&Pose::<2>::new(x, y));
        let want = g(x, y);
        assert!(
            (e.x - want[0]).abs() < 1e-13 && (e.y - want[1]).abs() < 1e-13,
            "({x}, {y}): {e} vs {want:?}"
        );
    }
    assert!(field.contains(&Pose::<2>::new(150.0, 250.0)));
    assert!(!field.contains(&Pose::<2>::new(99.0, 250.0)));
    assert_eq!(
        field.clamp(&Pose::<2>::new(99.0, 400.0)),
        Pose::<2>::new(100.0, 300.0)
    );
    assert!(BicubicField::new(vec![1.0, 1.0], vec![0.0, 1.0], vec![[[0.0; 4]; 2]; 4]).is_none());
}

#[test]
fn compensation_solves_the_fixed_point_and_refuses_outside() {
    let (field, _) = polynomial_field();
    let target = Pose::<2>::new(150.0, 260.0);
    let model = Scissor::paper_2015().to_nominal();
    let u = solve_model_pose(&model, &field, &target, Outside::Refuse).expect("inside");
    assert!((u + field.error(&u) - target).norm() < 1e-12 * (1.0 + target.norm()));
    let q = compensate(&model, &field, &target, Outside::Refuse).expect("inside");
    assert!((model.ideal_forward(&q).expect("fk") - u).norm() < 1e-9);
    assert!((predict(&model, &field, &q).expect("fk") - target).norm() < 1e-9);
    // With a model that has errors of its own, the prediction still lands on target.
    let real = Scissor::paper_2015();
    let q = compensate(&real, &field, &target, Outside::Refuse).expect("inside");
    assert!((predict(&real, &field, &q).expect("fk") - target).norm() < 1e-9);
    let far = Pose::<2>::new(300.0, 260.0);
    assert!(matches!(
        solve_model_pose(&model, &field, &far, Outside::Refuse),
        Err(CompensationError::OutsideRegion { .. })
    ));
    assert!(solve_model_pose(&model, &field, &far, Outside::Clamp).is_ok());
    assert!(solve_model_pose(&model, &field, &far, Outside::Extrapolate).is_ok());
}

#[test]
fn thin_plate_hull_contains_and_clamps() {
    let hull = vec![
        Pose::<2>::new(0.0, 0.0),
        Pose::<2>::new(10.0, 0.0),
        Pose::<2>::new(10.0, 10.0),
        Pose::<2>::new(0.0, 10.0),
    ];
    let f = ThinPlateField::new(
        Pose::<2>::zeros(),
        1.0,
        vec![Pose::<2>::zeros()],
        vec![[0.0, 0.0]],
        [[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]],
        hull,
    )
    .expect("valid");
    assert!(f.contains(&Pose::<2>::new(5.0, 5.0)));
    assert!(f.contains(&Pose::<2>::new(10.0, 5.0)));
    assert!(!f.contains(&Pose::<2>::new(10.1, 5.0)));
    assert_eq!(f.clamp(&Pose::<2>::new(12.0, 5.0)), Pose::<2>::new(10.0, 5.0));
    assert_eq!(f.error(&Pose::<2>::new(3.0, 4.0)), Pose::<2>::new(0.5, 0.0));
}

/// A deterministic pseudo-random sequence in [0, 1) (a Weyl sequence on k).
fn weyl(k: usize, a: f64) -> f64 {
    (k as f64 * a + 0.123) % 1.0
}

/// A thin-plate field with 30 centres of arbitrary weights over a 40 × 30 mm region.
fn thin_plate_field() -> ThinPlateField {
    let centre = Pose::<2>::new(120.0, 80.0);
    let scale = 25.0;
    let points: Vec<Pose<2>> = (0..30)
        .map(|k| Pose::<2>::new(1.6 * weyl(k, 0.618) - 0.8, 1.2 * weyl(k, 0.414) - 0.6))
        .collect();
    let weights = (0..30)
        .map(|k| [0.02 * (weyl(k, 0.732) - 0.5), 0.03 * (weyl(k, 0.236) - 0.5)])
        .collect();
    let hull = vec![
        Pose::<2>::new(100.0, 65.0),
        Pose::<2>::new(140.0, 65.0),
        Pose::<2>::new(140.0, 95.0),
        Pose::<2>::new(100.0, 95.0),
    ];
    ThinPlateField::new(
        centre,
        scale,
        points,
        weights,
        [[0.1, 0.02, -0.01], [0.2, 0.005, 0.03]],
        hull,
    )
    .expect("valid")
}

/// ∂f/∂u by central differences with step h (mm).
fn central<const M: usize>(f: impl Fn(&Pose<M>) -> Pose<M>, u: &Pose<M>, h: f64) -> PoseJacobian<M> {
    let mut j = PoseJacobian::<M>::zeros();
    for l in 0..M {
        let mut du = Pose::<M>::zeros();
        du[l] = h;
        j.set_column(l, &((f(&(u + du)) - f(&(u - du))) / (2.0 * h)));
    }
    j
}

#[test]
fn analytic_field_derivatives_match_central_differences() {
    let (bicubic, _) = polynomial_field();
    let thin = thin_plate_field();
    for k in 0..200 {
        // Inside, on the cell boundaries' neighbourhoods and beyond the edges.
        let u = Pose::<2>::new(90.0 + 120.0 * weyl(k, 0.618), 190.0 + 120.0 * weyl(k, 0.414));
        let (value, j) = bicubic.error_and_jacobian(&u);
        assert_eq!(value, bicubic.error(&u));
        let fd = central(|v| bicubic.error(v), &u, 1e-4);
        assert!(
            (j - fd).amax() <= 1e-9 * (1.0 + fd.amax()),
            "bicubic at {u}: {j} vs {fd}"
        );
        let w = Pose::<2>::new(95.0 + 50.0 * weyl(k, 0.618), 60.0 + 40.0 * weyl(k, 0.414));
        let (value, j) = thin.error_and_jacobian(&w);
        assert!((value - thin.error(&w)).amax() < 1e-15);
        let fd = central(|v| thin.error(v), &w, 1e-4);
        assert!(
            (j - fd).amax() <= 1e-8 * (1.0 + fd.amax()),
            "thin plate at {w}: {j} vs {fd}"
        );
    }
}

#[test]
fn clamp_derivatives_match_central_differences() {
    let (bicubic, _) = polynomial_field();
    let thin = thin_plate_field();
    for k in 0..200 {
        let u = Pose::<2>::new(80.0 + 140.0 * weyl(k, 0.618), 180.0 + 140.0 * weyl(k, 0.414));
        let (c, j) = bicubic.clamp_and_jacobian(&u);
        assert_eq!(c, bicubic.clamp(&u));
        assert!((j - central(|v| bicubic.clamp(v), &u, 1e-6)).amax() < 1e-6, "{u}");
        let w = Pose::<2>::new(85.0 + 70.0 * weyl(k, 0.618), 50.0 + 60.0 * weyl(k, 0.414));
        let (c, j) = thin.clamp_and_jacobian(&w);
        assert_eq!(c, thin.clamp(&w));
        assert!(
            (j - central(|v| thin.clamp(v), &w, 1e-6)).amax() < 1e-6,
            "{w}: {j}"
        );
    }
}

#[test]
fn small_solves_and_right_inverses_agree_with_nalgebra() {
    let a = nalgebra::Matrix3::new(0.0, 2.0, 1.0, 1.0, -1.0, 4.0, 3.0, 0.5, -2.0);
    let b = nalgebra::Vector3::new(1.0, -2.0, 0.5);
    let want = a.lu().solve(&b).expect("regular");
    let got = solve_small(a, b).expect("regular");
    assert!((got - want).amax() < 1e-14);
    assert!(
        solve_small(
            nalgebra::Matrix2::new(1.0, 2.0, 2.0, 4.0),
            nalgebra::Vector2::new(1.0, 1.0)
        )
        .is_none()
    );
    let j = nalgebra::Matrix2x3::new(1.0, 0.5, -0.2, 0.3, 2.0, 0.7);
    let r = right_inverse(&j).expect("full rank");
    assert!((j * r - nalgebra::Matrix2::identity()).amax() < 1e-14);
    let sq = nalgebra::Matrix2::new(1.5, 0.2, -0.4, 0.9);
    let inv = right_inverse(&sq).expect("regular");
    assert!((inv - sq.try_inverse().expect("regular")).amax() < 1e-14);
}

/// A uniform 9 × 7 bicubic field over [100, 500] × [150, 450] that holds the linear field
/// e(u) = s·(u − c) + e0, whatever the slope matrix s.
fn linear_field(s: [[f64; 2]; 2], e0: [f64; 2]) -> BicubicField {
    let xs: Vec<f64> = (0..9).map(|i| 100.0 + 50.0 * f64::from(i)).collect();
    let ys: Vec<f64> = (0..7).map(|j| 150.0 + 50.0 * f64::from(j)).collect();
    let (cx, cy) = (300.0, 300.0);
    let mut nodes = Vec::new();
    for y in &ys {
        for x in &xs {
            let comp = |k: usize| {
                [
                    e0[k] + s[k][0] * (x - cx) + s[k][1] * (y - cy),
                    s[k][0],
                    s[k][1],
                    0.0,
                ]
            };
            nodes.push([comp(0), comp(1)]);
        }
    }
    BicubicField::new(xs, ys, nodes).expect("valid")
}

#[test]
fn newton_converges_where_the_fixed_point_crawls_or_diverges() {
    // Slopes of 0.9 (the fixed point contracts by 0.9 a step: 250 steps to 1e-12) and of
    // −1.6 (it diverges): the solution exists and is unique, and Newton finds it.
    for s in [
        [[0.9, 0.0], [0.0, 0.9]],
        [[-1.6, 0.3], [0.2, -1.7]],
        [[0.05, 0.04], [-0.03, 0.06]],
    ] {
        let field = linear_field(s, [1.5, -2.0]);
        let model = Scissor::paper_2015().to_nominal();
        for k in 0..50 {
            let target = Pose::<2>::new(200.0 + 200.0 * weyl(k, 0.618), 220.0 + 160.0 * weyl(k, 0.414));
            let u = solve_model_pose(&model, &field, &target, Outside::Extrapolate)
                .unwrap_or_else(|e| panic!("slope {s:?}, target {target}: {e}"));
            // Independent check: the linear system (I + s) u = p − e0 + s c.
            let a = nalgebra::Matrix2::new(1.0 + s[0][0], s[0][1], s[1][0], 1.0 + s[1][1]);
            let rhs = target - Pose::<2>::new(1.5, -2.0)
                + nalgebra::Matrix2::new(s[0][0], s[0][1], s[1][0], s[1][1]) * Pose::<2>::new(300.0, 300.0);
            let want = a.lu().solve(&rhs).expect("regular");
            assert!((u - want).norm() < 1e-9, "slope {s:?}: {u} vs {want}");
        }
    }
}

#[test]
fn newton_with_a_model_of_its_own_lands_on_target() {
    // The hybrid case: an identified model with errors, and a steep residual map.
    let field = linear_field([[0.3, -0.1], [0.2, 0.4]], [0.5, 0.7]);
    let real = Scissor::paper_2015();
    for k in 0..50 {
        let target = Pose::<2>::new(200.0 + 200.0 * weyl(k, 0.618), 220.0 + 160.0 * weyl(k, 0.414));
        let q = compensate(&real, &field, &target, Outside::Extrapolate)
            .unwrap_or_else(|e| panic!("target {target}: {e}"));
        let p = predict(&real, &field, &q).expect("fk");
        assert!((p - target).norm() < 1e-9, "{p} vs {target}");
    }
}

#[test]
fn clamped_solves_converge_beyond_the_region() {
    let field = linear_field([[0.2, 0.1], [-0.1, 0.3]], [0.5, 0.7]);
    let model = Scissor::paper_2015().to_nominal();
    for target in [
        Pose::<2>::new(560.0, 300.0),
        Pose::<2>::new(520.0, 470.0),
        Pose::<2>::new(90.0, 140.0),
    ] {
        let u = solve_model_pose(&model, &field, &target, Outside::Clamp).expect("converges");
        let residual = u + field.error(&field.clamp(&u)) - target;
        assert!(residual.norm() < 1e-9, "{target}: residual {residual}");
    }
}

#[test]
fn a_field_without_a_unique_solution_is_reported_not_looped() {
    // e(u) = −(u − c): u + e(u) is constant, so no target other than c is reachable.
    let field = linear_field([[-1.0, 0.0], [0.0, -1.0]], [0.0, 0.0]);
    let model = Scissor::paper_2015().to_nominal();
    let r = solve_model_pose(
        &model,
        &field,
        &Pose::<2>::new(310.0, 300.0),
        Outside::Extrapolate,
    );
    assert!(matches!(r, Err(CompensationError::NoConvergence { .. })), "{r:?}");
}

#[test]
fn the_fixed_point_prefix_takes_exactly_the_general_loops_steps() {
    // The general loop alone (from the start, no prefix) must give the same bits, on
    // gentle fields (all prefix), steep ones (handed over at once) and in between, for the
    // nominal model and a model of its own.
    let real = Scissor::paper_2015();
    let nominal = real.to_nominal();
    for s in [
        [[1e-3, -2e-3], [5e-4, 1e-3]],
        [[0.011, 0.0], [0.0, 0.009]],
        [[0.3, -0.1], [0.2, 0.4]],
        [[-1.6, 0.3], [0.2, -1.7]],
    ] {
        let field = linear_field(s, [0.5, -0.7]);
        for model in [&nominal, &real] {
            for k in 0..40 {
                let target = Pose::<2>::new(200.0 + 200.0 * weyl(k, 0.618), 220.0 + 160.0 * weyl(k, 0.414));
                let g = Residual {
                    model,
                    commands: core::marker::PhantomData,
                    field: &field,
                    target,
                    outside: Outside::Extrapolate,
                    nominal: model.is_nominal(),
                };
                let tolerance = 1e-12 * (1.0 + target.norm());
                let start = State {
                    u: target,
                    r: g.residual(&target).expect("inside"),
                    step_sq: f64::INFINITY,
                    previous_sq: f64::INFINITY,
                    iterations: 0,
                };
                let general = damped_newton(&g, start, tolerance * tolerance).expect("converges");
                let solved =
                    solve_model_pose(model, &field, &target, Outside::Extrapolate).expect("converges");
                assert_eq!(
                    [solved.x.to_bits(), solved.y.to_bits()],
                    [general.x.to_bits(), general.y.to_bits()],
                    "slope {s:?}, target {target}"
                );
            }
        }
    }
}

#[test]
fn every_outside_policy_takes_the_general_loops_steps() {
    // The solve dispatches on the model (nominal or not) before iterating: under each
    // policy, for targets inside and beyond the region, its bits are the general loop's.
    let real = Scissor::paper_2015();
    let nominal = real.to_nominal();
    for s in [
        [[1e-3, -2e-3], [5e-4, 1e-3]],
        [[0.3, -0.1], [0.2, 0.4]],
        [[-1.6, 0.3], [0.2, -1.7]],
    ] {
        let field = linear_field(s, [0.5, -0.7]);
        for model in [&nominal, &real] {
            for outside in [Outside::Refuse, Outside::Clamp, Outside::Extrapolate] {
                for k in 0..30 {
                    // [60, 540] × [110, 490]: beyond [100, 500] × [150, 450] on every side.
                    let target =
                        Pose::<2>::new(60.0 + 480.0 * weyl(k, 0.618), 110.0 + 380.0 * weyl(k, 0.414));
                    let g = Residual {
                        model,
                        commands: core::marker::PhantomData,
                        field: &field,
                        target,
                        outside,
                        nominal: model.is_nominal(),
                    };
                    let tolerance = 1e-12 * (1.0 + target.norm());
                    let general = g
                        .residual(&target)
                        .map_err(CompensationError::from)
                        .and_then(|r| {
                            let start = State {
                                u: target,
                                r,
                                step_sq: f64::INFINITY,
                                previous_sq: f64::INFINITY,
                                iterations: 0,
                            };
                            damped_newton(&g, start, tolerance * tolerance)
                        });
                    let general = general.and_then(|u| {
                        if outside == Outside::Refuse && !field.contains(&u) {
                            Err(CompensationError::outside(&u))
                        } else {
                            Ok(u)
                        }
                    });
                    let solved = solve_model_pose(model, &field, &target, outside);
                    let bits = |r: &Result<Pose<2>, CompensationError>| {
                        r.as_ref()
                            .map(|u| [u.x.to_bits(), u.y.to_bits()])
                            .map_err(Clone::clone)
                    };
                    assert_eq!(
                        bits(&solved),
                        bits(&general),
                        "slope {s:?}, {outside:?}, target {target}"
                    );
                }
            }
        }
    }
}
