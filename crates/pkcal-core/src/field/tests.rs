use nalgebra::SMatrix;

use super::*;
use crate::Pose;

/// A reproducible stream of numbers in [0, 1) (splitmix64).
struct Stream(u64);

impl Stream {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        (z ^ (z >> 31)) as f64 / 2f64.powi(64)
    }
}

/// A clamped cubic knot vector over [a, b] with the given interior knots.
fn clamped(a: f64, b: f64, interior: &[f64]) -> Vec<f64> {
    let mut k = vec![a; 4];
    k.extend_from_slice(interior);
    k.extend([b; 4]);
    k
}

/// B-spline N_{i,p}(x) by the Cox–de Boor recursion, written independently of the field
/// (half-open spans, the last one closed).
fn cox_de_boor(t: &[f64], i: usize, p: usize, x: f64) -> f64 {
    if p == 0 {
        let last = t[t.len() - 1];
        let inside = (t[i] <= x && x < t[i + 1]) || (x == last && t[i] < t[i + 1] && t[i + 1] == last);
        return if inside { 1.0 } else { 0.0 };
    }
    let mut v = 0.0;
    if t[i + p] > t[i] {
        v += (x - t[i]) / (t[i + p] - t[i]) * cox_de_boor(t, i, p - 1, x);
    }
    if t[i + p + 1] > t[i + 1] {
        v += (t[i + p + 1] - x) / (t[i + p + 1] - t[i + 1]) * cox_de_boor(t, i + 1, p - 1, x);
    }
    v
}

fn random_spline<const M: usize>(knots: Vec<Vec<f64>>, seed: u64) -> TensorSpline<M> {
    let count: usize = knots.iter().map(|k| k.len() - 4).product();
    let mut s = Stream(seed);
    let coefficients = (0..M)
        .map(|_| (0..count).map(|_| s.next() - 0.5).collect())
        .collect();
    TensorSpline::new(knots, coefficients).expect("valid")
}

fn three_axes() -> Vec<Vec<f64>> {
    vec![
        clamped(0.0, 10.0, &[2.0, 3.5, 7.0]),
        clamped(-5.0, 5.0, &[-1.0, 0.0, 1.0, 2.0]),
        clamped(100.0, 130.0, &[110.0, 120.0]),
    ]
}

fn random_pose<const M: usize>(s: &mut Stream, lower: [f64; M], upper: [f64; M]) -> Pose<M> {
    Pose::<M>::from_fn(|d, _| lower[d] + (upper[d] - lower[d]) * s.next())
}

#[test]
fn tensor_spline_matches_the_cox_de_boor_sum_in_three_dimensions() {
    let spline: TensorSpline<3> = random_spline(three_axes(), 7);
    let data = spline.to_data();
    let n: Vec<usize> = data.knots.iter().map(|k| k.len() - 4).collect();
    let mut s = Stream(3);
    for _ in 0..50 {
        let u = random_pose(&mut s, [0.0, -5.0, 100.0], [10.0, 5.0, 130.0]);
        let mut want = [0.0; 3];
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let b = cox_de_boor(&data.knots[0], i, 3, u[0])
                        * cox_de_boor(&data.knots[1], j, 3, u[1])
                        * cox_de_boor(&data.knots[2], k, 3, u[2]);
                    for (c, w) in want.iter_mut().enumerate() {
                        *w += b * data.coefficients[c][i + n[0] * (j + n[1] * k)];
                    }
                }
            }
        }
        let e = spline.error(&u);
        for c in 0..3 {
            assert!((e[c] - want[c]).abs() < 1e-14, "{u}: {e} vs {want:?}");
        }
    }
}

#[test]
fn greville_coefficients_reproduce_a_linear_field_inside_and_beyond_the_box() {
    // Σ ξᵢ Nᵢ(x) = x with ξᵢ the Greville abscissae (tᵢ₊₁ + tᵢ₊₂ + tᵢ₊₃)/3.
    let knots = vec![
        clamped(0.0, 10.0, &[1.0, 4.0, 6.5]),
        clamped(20.0, 26.0, &[21.0, 22.0, 23.0, 24.0, 25.0]),
    ];
    let greville = |t: &[f64]| -> Vec<f64> {
        (0..t.len() - 4)
            .map(|i| (t[i + 1] + t[i + 2] + t[i + 3]) / 3.0)
            .collect()
    };
    let (gx, gy) = (greville(&knots[0]), greville(&knots[1]));
    let (nx, ny) = (gx.len(), gy.len());
    // e = (2x − y + 1, 0.5 y).
    let c0 = (0..nx * ny)
        .map(|k| 2.0 * gx[k % nx] - gy[k / nx] + 1.0)
        .collect();
    let c1 = (0..nx * ny).map(|k| 0.5 * gy[k / nx]).collect();
    let spline = TensorSpline::<2>::new(knots, vec![c0, c1]).expect("valid");
    for (x, y) in [(0.0, 20.0), (3.3, 22.5), (10.0, 26.0), (-3.0, 19.0), (14.0, 30.0)] {
        let e = spline.error(&Pose::<2>::new(x, y));
        let want = [2.0 * x - y + 1.0, 0.5 * y];
        // Beyond the box the edge cubics amplify rounding by (distance/span)³.
        let tol = if spline.contains(&Pose::<2>::new(x, y)) {
            1e-13
        } else {
            1e-10
        };
        for c in 0..2 {
            assert!(
                (e[c] - want[c]).abs() < tol * (1.0 + want[c].abs()),
                "{x},{y}: {e}"
            );
        }
        let j = spline.jacobian(&Pose::<2>::new(x, y));
        let want = SMatrix::<f64, 2, 2>::new(2.0, -1.0, 0.0, 0.5);
        assert!((j - want).abs().max() < 1e-10, "{j}");
    }
    assert!(spline.contains(&Pose::<2>::new(10.0, 26.0)));
    assert!(!spline.contains(&Pose::<2>::new(10.0 + 1e-9, 26.0)));
    assert_eq!(
        spline.clamp(&Pose::<2>::new(-1.0, 30.0)),
        Pose::<2>::new(0.0, 26.0)
    );
}

/// Central differences of the error, step h along each coordinate.
fn numeric_jacobian<const M: usize>(
    f: impl Fn(&Pose<M>) -> Pose<M>,
    u: &Pose<M>,
    h: f64,
) -> SMatrix<f64, M, M> {
    let mut j = SMatrix::<f64, M, M>::zeros();
    for k in 0..M {
        let mut step = Pose::<M>::zeros();
        step[k] = h;
        j.set_column(k, &((f(&(u + step)) - f(&(u - step))) / (2.0 * h)));
    }
    j
}

#[test]
fn tensor_spline_jacobians_match_central_differences_in_one_to_three_dimensions() {
    let axes = three_axes();
    let s1: TensorSpline<1> = random_spline(vec![axes[0].clone()], 1);
    let s2: TensorSpline<2> = random_spline(axes[..2].to_vec(), 2);
    let s3: TensorSpline<3> = random_spline(axes, 3);
    let mut s = Stream(11);
    for _ in 0..40 {
        // Beyond the box too: the edge polynomial has the analytic derivative as well.
        let u = random_pose(&mut s, [-1.0, -6.0, 95.0], [11.0, 6.0, 135.0]);
        let u1 = Pose::<1>::new(u[0]);
        let u2 = Pose::<2>::new(u[0], u[1]);
        let d1 = s1.jacobian(&u1) - numeric_jacobian(|v| s1.error(v), &u1, 1e-5);
        let d2 = s2.jacobian(&u2) - numeric_jacobian(|v| s2.error(v), &u2, 1e-5);
        let d3 = s3.jacobian(&u) - numeric_jacobian(|v| s3.error(v), &u, 1e-5);
        assert!(
            d1.abs().max() < 1e-7 && d2.abs().max() < 1e-7 && d3.abs().max() < 1e-7,
            "{u}: {d1} {d2} {d3}"
        );
        let (e, j) = s3.error_and_jacobian(&u);
        assert_eq!((e, j), (s3.error(&u), s3.jacobian(&u)));
    }
}

#[test]
fn uniform_lattice_lookup_agrees_with_the_binary_search() {
    // Not-a-knot knots of 9 uniform nodes: end spans twice as wide, still on the lattice.
    let nodes: Vec<f64> = (0..9).map(|i| 150.0 + 50.0 * f64::from(i)).collect();
    let uniform = clamped(nodes[0], nodes[8], &nodes[2..7]);
    let spline: TensorSpline<1> = random_spline(vec![uniform.clone()], 5);
    assert!(spline.axes[0].lattice.is_some());
    // The same knots through the binary search.
    let mut binary = spline.clone();
    binary.axes[0].lattice = None;
    let mut s = Stream(9);
    for _ in 0..2000 {
        let v = 100.0 + 500.0 * s.next();
        let (a, b) = (spline.axes[0].span(v), binary.axes[0].span(v));
        assert_eq!(a, b, "v = {v}");
    }
    // Irregular knots take the binary search.
    let irregular: TensorSpline<1> = random_spline(vec![clamped(0.0, 1.0, &[0.3, 0.31])], 5);
    assert!(irregular.axes[0].lattice.is_none());
}

#[test]
fn tensor_spline_refuses_bad_parts_with_what_is_wrong() {
    let ok = || clamped(0.0, 1.0, &[0.5]);
    let coef = |n: usize| vec![vec![0.0; n]; 2];
    let err =
        |k: Vec<Vec<f64>>, c: Vec<Vec<f64>>| TensorSpline::<2>::new(k, c).expect_err("refused").to_string();
    assert!(err(vec![ok()], coef(25)).contains("`knots` has 1 entries where 2"));
    assert!(err(vec![ok(), clamped(0.0, 1.0, &[0.6, 0.4])], coef(30)).contains("not strictly increasing"));
    assert!(err(vec![ok(), vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0]], coef(20)).contains("clamped"));
    assert!(err(vec![ok(), clamped(0.0, f64::NAN, &[])], coef(20)).contains("not a finite number"));
    assert!(err(vec![ok(), ok()], coef(24)).contains("25"));
    let mut c = coef(25);
    c[1][7] = f64::INFINITY;
    assert!(err(vec![ok(), ok()], c).contains("entry 7"));
    assert_eq!(
        TensorSpline::<4>::new(vec![ok(); 4], vec![vec![0.0; 625]; 4]).expect_err("4-D"),
        FieldError::GridDimension(4)
    );
    assert_eq!(
        TensorSpline::<0>::new(vec![], vec![]).expect_err("0-D"),
        FieldError::Dimension(0)
    );
}

/// e(u) of a polyharmonic field computed from its plain form, independently: r from
/// `sqrt`, φ from `ln` and `powi`.
fn direct_rbf(data: &PolyharmonicData, u: &[f64]) -> Vec<f64> {
    let m = u.len();
    let factor = |d: usize| data.axis_scale.as_ref().map_or(1.0, |k| k[d]);
    let xi: Vec<f64> = (0..m)
        .map(|d| (u[d] - data.centre[d]) / (data.scale * factor(d)))
        .collect();
    (0..m)
        .map(|c| {
            let tail = data.tail[c][0] + (0..m).map(|d| data.tail[c][d + 1] * xi[d]).sum::<f64>();
            let kernel: f64 = data
                .points
                .iter()
                .zip(&data.weights)
                .map(|(p, w)| {
                    let r = (0..m).map(|d| (xi[d] - p[d]).powi(2)).sum::<f64>().sqrt();
                    let phi = match data.kernel {
                        Kernel::ThinPlate if r > 0.0 => r * r * r.ln(),
                        Kernel::ThinPlate => 0.0,
                        Kernel::Cubic => r.powi(3),
                    };
                    w[c] * phi
                })
                .sum();
            tail + kernel
        })
        .collect()
}

fn random_rbf<const M: usize>(kernel: Kernel, n: usize, seed: u64) -> PolyharmonicData {
    let mut s = Stream(seed);
    let mut r = |k: usize| (0..k).map(|_| s.next() - 0.5).collect::<Vec<f64>>();
    PolyharmonicData {
        kernel,
        centre: r(M).iter().map(|v| 100.0 * v).collect(),
        scale: 40.0,
        // From 4-D on, axes of two units: the last three 0.05 times as long (degrees).
        axis_scale: (M > 3).then(|| (0..M).map(|d| if d < 3 { 1.0 } else { 0.05 }).collect()),
        points: (0..n).map(|_| r(M)).collect(),
        weights: (0..n).map(|_| r(M)).collect(),
        tail: (0..M).map(|_| r(M + 1)).collect(),
        region: RegionData::Box {
            lower: vec![-60.0; M],
            upper: vec![60.0; M],
        },
    }
}

fn check_rbf<const M: usize>(kernel: Kernel, seed: u64) {
    let data = random_rbf::<M>(kernel, 30, seed);
    let field = Polyharmonic::<M>::new(data.clone()).expect("valid");
    assert_eq!(field.to_data(), data);
    let mut s = Stream(seed + 100);
    for _ in 0..30 {
        let u = random_pose(&mut s, [-80.0; M], [80.0; M]);
        let e = field.error(&u);
        let want = direct_rbf(&data, u.as_slice());
        for c in 0..M {
            assert!(
                (e[c] - want[c]).abs() < 1e-12 * (1.0 + want[c].abs()),
                "{kernel:?} {u}: {e} vs {want:?}"
            );
        }
        let (e2, j) = field.error_and_jacobian(&u);
        assert_eq!(e2, e);
        let d = j - numeric_jacobian(|v| field.error(v), &u, 1e-4);
        assert!(
            d.abs().max() < 1e-7 * (1.0 + j.abs().max()),
            "{kernel:?} {u}: {d}"
        );
    }
    // At a centre the kernel term has a zero gradient and the derivative stays finite.
    let lengths = field.axis_lengths();
    let at = Pose::<M>::from_fn(|d, _| data.centre[d] + lengths[d] * data.points[0][d]);
    assert!(field.jacobian(&at).iter().all(|v| v.is_finite()));
}

#[test]
fn polyharmonic_matches_the_direct_sum_and_central_differences() {
    for kernel in [Kernel::ThinPlate, Kernel::Cubic] {
        check_rbf::<1>(kernel, 1);
        check_rbf::<2>(kernel, 2);
        check_rbf::<3>(kernel, 3);
        check_rbf::<4>(kernel, 4);
        check_rbf::<6>(kernel, 6);
    }
}

#[test]
fn hull_region_contains_clamps_and_refuses_non_convex_polygons() {
    let mut data = random_rbf::<2>(Kernel::ThinPlate, 3, 4);
    data.region = RegionData::Hull {
        vertices: vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]],
    };
    let f = Polyharmonic::<2>::new(data.clone()).expect("valid");
    assert!(f.contains(&Pose::<2>::new(10.0, 5.0)));
    assert!(!f.contains(&Pose::<2>::new(10.1, 5.0)));
    assert_eq!(f.clamp(&Pose::<2>::new(12.0, 5.0)), Pose::<2>::new(10.0, 5.0));
    assert_eq!(f.clamp(&Pose::<2>::new(-2.0, -3.0)), Pose::<2>::new(0.0, 0.0));
    assert_eq!(f.clamp(&Pose::<2>::new(3.0, 4.0)), Pose::<2>::new(3.0, 4.0));
    // Clockwise, non-convex, and a hull in 3-D are refused.
    for vertices in [
        vec![[0.0, 0.0], [0.0, 10.0], [10.0, 10.0], [10.0, 0.0]],
        vec![[0.0, 0.0], [10.0, 0.0], [5.0, 2.0], [10.0, 10.0], [0.0, 10.0]],
    ] {
        data.region = RegionData::Hull { vertices };
        assert!(
            Polyharmonic::<2>::new(data.clone())
                .expect_err("refused")
                .to_string()
                .contains("convex")
        );
    }
    let mut d3 = random_rbf::<3>(Kernel::Cubic, 3, 4);
    d3.region = RegionData::Hull {
        vertices: vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
    };
    assert!(
        Polyharmonic::<3>::new(d3)
            .expect_err("refused")
            .to_string()
            .contains("2-D")
    );
}

#[test]
fn polyharmonic_refuses_bad_parts() {
    let base = random_rbf::<3>(Kernel::Cubic, 5, 6);
    let refuse = |f: &dyn Fn(&mut PolyharmonicData)| {
        let mut d = base.clone();
        f(&mut d);
        Polyharmonic::<3>::new(d).expect_err("refused").to_string()
    };
    assert!(refuse(&|d| d.scale = 0.0).contains("scale"));
    assert!(refuse(&|d| d.weights.pop().map(drop).unwrap_or(())).contains("`weights` has 4 entries where 5"));
    assert!(refuse(&|d| d.points[2][1] = f64::NAN).contains("not a finite number"));
    assert!(refuse(&|d| d.tail[0].pop().map(drop).unwrap_or(())).contains("tail"));
    assert!(
        refuse(&|d| d.region = RegionData::Box {
            lower: vec![1.0; 3],
            upper: vec![0.0; 3]
        })
        .contains("lower corner")
    );
    assert!(
        refuse(&|d| {
            d.points.clear();
            d.weights.clear();
        })
        .contains("at least one centre")
    );
    assert!(refuse(&|d| d.axis_scale = Some(vec![1.0, 0.0, 1.0])).contains("axis_scale entry 1"));
    assert!(refuse(&|d| d.axis_scale = Some(vec![1.0; 2])).contains("`axis_scale` has 2 entries where 3"));
    assert_eq!(
        Polyharmonic::<7>::new(random_rbf::<7>(Kernel::Cubic, 2, 1)).expect_err("7-D"),
        FieldError::Dimension(7)
    );
}

/// ∂clamp/∂u by central differences (h = 1e-6 mm).
fn numeric_clamp_jacobian<const M: usize>(
    clamp: impl Fn(&Pose<M>) -> Pose<M>,
    u: &Pose<M>,
) -> SMatrix<f64, M, M> {
    let h = 1e-6;
    let mut j = SMatrix::<f64, M, M>::zeros();
    for k in 0..M {
        let mut s = Pose::<M>::zeros();
        s[k] = h;
        j.set_column(k, &((clamp(&(u + s)) - clamp(&(u - s))) / (2.0 * h)));
    }
    j
}

#[test]
fn clamp_jacobians_match_central_differences_for_boxes_and_hulls() {
    let spline = Field::TensorSpline(random_spline::<3>(three_axes(), 8));
    // The box is [0, 10] × [-5, 5] × [100, 130]: inside, beyond one face, an edge, a corner.
    for u in [
        [4.0, 1.0, 115.0],
        [12.0, 1.0, 115.0],
        [-3.0, 7.0, 115.0],
        [11.0, -6.0, 140.0],
    ] {
        let u = Pose::<3>::from_column_slice(&u);
        let (c, j) = spline.clamp_and_jacobian(&u);
        assert_eq!(c, spline.clamp(&u));
        let numeric = numeric_clamp_jacobian(|v| spline.clamp(v), &u);
        assert!((j - numeric).abs().max() < 1e-8, "{u}: {j} vs {numeric}");
    }
    let mut data = random_rbf::<2>(Kernel::ThinPlate, 3, 4);
    data.region = RegionData::Hull {
        vertices: vec![[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]],
    };
    let rbf = Field::Polyharmonic(Polyharmonic::<2>::new(data).expect("valid"));
    // Inside, beyond the slanted edge, beyond a leg, beyond a vertex.
    for u in [[2.0, 3.0], [8.0, 8.0], [-2.0, 4.0], [-3.0, -2.0], [14.0, -1.0]] {
        let u = Pose::<2>::from_column_slice(&u);
        let (c, j) = rbf.clamp_and_jacobian(&u);
        assert_eq!(c, rbf.clamp(&u));
        let numeric = numeric_clamp_jacobian(|v| rbf.clamp(v), &u);
        assert!((j - numeric).abs().max() < 1e-8, "{u}: {j} vs {numeric}");
    }
    // Beyond the slanted edge the derivative is the projection onto it: d dᵀ / |d|².
    let (_, j) = rbf.clamp_and_jacobian(&Pose::<2>::new(8.0, 8.0));
    assert_eq!(j, SMatrix::<f64, 2, 2>::new(0.5, -0.5, -0.5, 0.5));
}

#[test]
fn a_loaded_field_compensates_so_that_the_prediction_is_the_target() {
    use crate::compensation::{Outside, compensate, predict};
    use crate::{Mechanism, Scissor};
    let model = Scissor::paper_2015().to_nominal();
    let knots = vec![
        clamped(150.0, 550.0, &[250.0, 350.0, 450.0]),
        clamped(200.0, 400.0, &[300.0]),
    ];
    let field = Field::TensorSpline(random_spline::<2>(knots, 9));
    for target in [[350.0, 300.0], [180.0, 390.0], [520.0, 210.0]] {
        let target = Pose::<2>::from_column_slice(&target);
        let q = compensate(&model, &field, &target, Outside::Refuse).expect("inside the map");
        let reached = predict(&model, &field, &q).expect("assembles");
        assert!((reached - target).norm() < 1e-9, "{target}: {reached}");
    }
    // Outside the map's box: refused, or the error of the nearest point of the box.
    let edge = Pose::<2>::new(130.0, 300.0);
    assert!(compensate(&model, &field, &edge, Outside::Refuse).is_err());
    let q = compensate(&model, &field, &edge, Outside::Clamp).expect("clamped");
    let nu = model.ideal_forward(&q).expect("fk");
    let reached = model.forward(&q).expect("fk") + field.error(&field.clamp(&nu));
    assert!((reached - edge).norm() < 1e-9, "{reached}");
}
