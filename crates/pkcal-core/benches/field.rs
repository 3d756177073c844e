//! Evaluation of the N-dimensional fields: the error and the error with its Jacobian per
//! point, for 2-D and 3-D tensor splines and polyharmonic fields of 441 centres; and the
//! Stewart platform's 6-D polyharmonic maps (200 and 400 centres, mm and degrees scaled
//! apart): evaluation and compensation of a target through the nominal model and through
//! an identified (non-nominal) one, whose forward kinematics is a Newton solve.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use pkcal_core::compensation::compensate;
use pkcal_core::field::{Field, Kernel, Polyharmonic, PolyharmonicData, RegionData, TensorSpline};
use pkcal_core::{Kind, Mechanism, Outside, Pose, Stewart};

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

/// Not-a-knot knots of n uniform nodes over [lo, hi] (what a fitted grid has).
fn knots(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let node = |i: usize| lo + (hi - lo) * i as f64 / (n - 1) as f64;
    let mut k = vec![lo; 4];
    k.extend((2..n - 2).map(node));
    k.extend([hi; 4]);
    k
}

fn spline<const M: usize>(n: usize, s: &mut Stream) -> TensorSpline<M> {
    let axes: Vec<Vec<f64>> = (0..M)
        .map(|d| knots(100.0 * d as f64, 100.0 * d as f64 + 400.0, n))
        .collect();
    let count = n.pow(M as u32);
    let coefficients = (0..M)
        .map(|_| (0..count).map(|_| 1e-2 * s.next()).collect())
        .collect();
    TensorSpline::new(axes, coefficients).expect("valid")
}

fn rbf<const M: usize>(kernel: Kernel, s: &mut Stream) -> Polyharmonic<M> {
    let mut r = |k: usize| (0..k).map(|_| s.next() - 0.5).collect::<Vec<f64>>();
    Polyharmonic::new(PolyharmonicData {
        kernel,
        centre: vec![200.0; M],
        scale: 200.0,
        axis_scale: None,
        points: (0..441).map(|_| r(M)).collect(),
        weights: (0..441).map(|_| r(M)).collect(),
        tail: (0..M).map(|_| r(M + 1)).collect(),
        region: RegionData::Box {
            lower: vec![100.0; M],
            upper: vec![300.0; M],
        },
    })
    .expect("valid")
}

fn targets<const M: usize>(s: &mut Stream, lo: f64, hi: f64) -> Vec<Pose<M>> {
    (0..1024)
        .map(|_| Pose::<M>::from_fn(|d, _| lo + 100.0 * d as f64 + (hi - lo) * s.next()))
        .collect()
}

/// Benchmarks `f` over 1024 targets, cycling; criterion's time is per point.
fn per_point<const M: usize, T>(
    c: &mut Criterion,
    name: &str,
    points: &[Pose<M>],
    f: impl Fn(&Pose<M>) -> T,
) {
    let mut k = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            k = (k + 1) & 1023;
            black_box(f(black_box(&points[k])))
        });
    });
}

fn bench_fields(c: &mut Criterion) {
    let mut s = Stream(1);
    let s2 = spline::<2>(21, &mut s);
    let s3 = spline::<3>(11, &mut s);
    let t2 = targets::<2>(&mut s, 0.0, 400.0);
    let t3 = targets::<3>(&mut s, 0.0, 400.0);
    per_point(c, "tensor spline 2-D 21x21 error", &t2, |u| s2.error(u));
    per_point(c, "tensor spline 2-D 21x21 error+jacobian", &t2, |u| {
        s2.error_and_jacobian(u)
    });
    per_point(c, "tensor spline 3-D 11x11x11 error", &t3, |u| s3.error(u));
    per_point(c, "tensor spline 3-D 11x11x11 error+jacobian", &t3, |u| {
        s3.error_and_jacobian(u)
    });
    let r2 = rbf::<2>(Kernel::ThinPlate, &mut s);
    let r2c = rbf::<2>(Kernel::Cubic, &mut s);
    let r3 = rbf::<3>(Kernel::Cubic, &mut s);
    let u2 = targets::<2>(&mut s, 100.0, 300.0);
    let u3 = targets::<3>(&mut s, 100.0, 300.0);
    per_point(c, "polyharmonic 2-D r2 ln r 441 error", &u2, |u| r2.error(u));
    per_point(c, "polyharmonic 2-D r2 ln r 441 error+jacobian", &u2, |u| {
        r2.error_and_jacobian(u)
    });
    per_point(c, "polyharmonic 2-D r3 441 error", &u2, |u| r2c.error(u));
    per_point(c, "polyharmonic 2-D r3 441 error+jacobian", &u2, |u| {
        r2c.error_and_jacobian(u)
    });
    per_point(c, "polyharmonic 3-D r3 441 error", &u3, |u| r3.error(u));
    per_point(c, "polyharmonic 3-D r3 441 error+jacobian", &u3, |u| {
        r3.error_and_jacobian(u)
    });
}

/// A 6-D Stewart map of `n` centres over home ± (10 mm, 2°): errors of some 10 µm and
/// 2 mdeg, as a fitted map holds.
fn stewart_map(n: usize, s: &mut Stream) -> Field<6> {
    let mut r = |k: usize, size: f64| (0..k).map(|_| size * (s.next() - 0.5)).collect::<Vec<f64>>();
    let field = Polyharmonic::new(PolyharmonicData {
        kernel: Kernel::Cubic,
        centre: vec![0.0, 0.0, 350.0, 0.0, 0.0, 0.0],
        scale: 17.3,
        axis_scale: Some(vec![1.0, 1.0, 1.0, 0.2, 0.2, 0.2]),
        points: (0..n).map(|_| r(6, 1.2)).collect(),
        weights: (0..n).map(|_| r(6, 2e-5)).collect(),
        tail: (0..6).map(|_| r(7, 1e-2)).collect(),
        region: RegionData::Box {
            lower: vec![-10.0, -10.0, 340.0, -2.0, -2.0, -2.0],
            upper: vec![10.0, 10.0, 360.0, 2.0, 2.0, 2.0],
        },
    })
    .expect("valid");
    Field::Polyharmonic(field)
}

fn stewart_targets(s: &mut Stream) -> Vec<Pose<6>> {
    (0..1024)
        .map(|_| {
            Pose::<6>::from_fn(|d, _| {
                let half = if d < 3 { 9.0 } else { 1.8 };
                let at = if d == 2 { 350.0 } else { 0.0 };
                at + half * (2.0 * s.next() - 1.0)
            })
        })
        .collect()
}

fn bench_stewart(c: &mut Criterion) {
    let mut s = Stream(2);
    let targets = stewart_targets(&mut s);
    let nominal = <Stewart as Kind<6, 6>>::default_machine();
    let params: Vec<f64> = <Stewart as Kind<6, 6>>::INFO
        .params
        .iter()
        .map(|p| 0.5 * p.typical * (2.0 * s.next() - 1.0))
        .collect();
    let identified = nominal.try_with_params(&params).expect("valid");
    for n in [200, 400] {
        let map = stewart_map(n, &mut s);
        per_point(c, &format!("polyharmonic 6-D r3 {n} error"), &targets, |u| {
            map.error(u)
        });
        per_point(
            c,
            &format!("polyharmonic 6-D r3 {n} error+jacobian"),
            &targets,
            |u| map.error_and_jacobian(u),
        );
        per_point(
            c,
            &format!("stewart compensate, nominal model, 6-D map {n}"),
            &targets,
            |u| compensate(&nominal, &map, u, Outside::Refuse).expect("compensates"),
        );
        per_point(
            c,
            &format!("stewart compensate, identified model, 6-D map {n}"),
            &targets,
            |u| compensate(&identified, &map, u, Outside::Refuse).expect("compensates"),
        );
    }
    // The identified model's real IK alone (what identification without a map commands).
    per_point(c, "stewart identified inverse (no map)", &targets, |u| {
        identified.inverse(u).expect("inside")
    });
}

criterion_group!(benches, bench_fields, bench_stewart);
criterion_main!(benches);
