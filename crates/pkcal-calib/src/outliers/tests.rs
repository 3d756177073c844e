//! The pieces of the gross-error test against independent computations.

use super::local_fit::{f2_critical, f2_survival, predict};
use super::neighbours::Buckets;
use super::*;

/// A reproducible scatter (a linear congruential generator), unit square.
fn scatter(n: usize, seed: u64) -> Vec<Pose<2>> {
    let mut s = seed;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n).map(|_| Pose::<2>::new(next(), next())).collect()
}

#[test]
fn bucketed_neighbours_are_the_brute_force_ones() {
    for (n, seed) in [(50, 1), (500, 2), (2000, 3)] {
        let mut points = scatter(n, seed);
        // A cluster and a line as well as a scatter.
        points.extend((0..40).map(|k| Pose::<2>::new(0.5 + 1e-4 * f64::from(k), 0.25)));
        let buckets = Buckets::new(&points);
        for i in (0..points.len()).step_by(37) {
            let got = buckets.nearest(i, NEIGHBOURS);
            let mut all: Vec<(f64, usize)> = (0..points.len())
                .filter(|k| *k != i)
                .map(|k| ((points[k] - points[i]).norm(), k))
                .collect();
            all.sort_by(|a, b| a.0.total_cmp(&b.0));
            let dist = |k: usize| (points[k] - points[i]).norm();
            let want: Vec<f64> = all.iter().take(NEIGHBOURS).map(|(d, _)| *d).collect();
            let have: Vec<f64> = got.iter().map(|k| dist(*k)).collect();
            assert_eq!(have, want, "n = {n}, point {i}");
        }
    }
}

#[test]
fn neighbours_of_points_on_a_line_are_found() {
    let points: Vec<Pose<2>> = (0..100).map(|k| Pose::<2>::new(f64::from(k), 350.0)).collect();
    let buckets = Buckets::new(&points);
    let mut near = buckets.nearest(0, 5);
    near.sort_unstable();
    assert_eq!(near, vec![1, 2, 3, 4, 5]);
}

#[test]
fn the_f_critical_value_inverts_the_survival_function() {
    for d in [2.0, 10.0, 28.0, 200.0] {
        for p in [0.05, 1e-3, 1e-9] {
            let f = f2_critical(d, p);
            assert!((f2_survival(d, f) / p - 1.0).abs() < 1e-9, "d = {d}, p = {p}");
        }
    }
    // F(2, ∞) is χ²₂/2: P(> f) = e^(−f).
    assert!((f2_critical(1e9, 0.01) - 0.01f64.ln().abs()).abs() < 1e-5);
}

#[test]
fn a_quadratic_field_is_predicted_exactly_with_the_textbook_leverage() {
    // Neighbours on a 5×4 lattice around the origin (the origin left out).
    let offsets: Vec<Pose<2>> = (0..21)
        .map(|k| Pose::<2>::new(f64::from(k % 5) - 2.0, f64::from(k / 5) - 2.0) * 0.4)
        .filter(|p| p.norm() > 0.0)
        .collect();
    let field = |p: &Pose<2>| Pose::<2>::new(0.3 + p.x - 2.0 * p.x * p.y, -0.1 + p.y * p.y);
    let errors: Vec<Pose<2>> = offsets.iter().map(field).collect();
    let truth = field(&Pose::<2>::zeros());
    let spoilt = truth + Pose::<2>::new(0.01, 0.0);
    let p = predict(&offsets, &errors, spoilt, 1e-6, 1e-12).expect("fits");
    assert!((p.error - truth).norm() < 1e-12, "{:?}", p.error);
    assert_eq!(p.dof, offsets.len() - 6);
    // With RSS = 0 the statistic is |r|² / (2 floor (1 + h₀)), h₀ = e₀ᵀ(XᵀX)⁻¹e₀.
    let x = pkcal_core::nalgebra::DMatrix::from_fn(offsets.len(), 6, |r, c| {
        let d = offsets[r];
        [1.0, d.x, d.y, d.x * d.x, d.x * d.y, d.y * d.y][c]
    });
    let h0 = (x.transpose() * &x).try_inverse().expect("regular")[(0, 0)];
    let expected = 1e-4 / (2.0 * 1e-12 * (1.0 + h0));
    assert!(
        (p.statistic / expected - 1.0).abs() < 1e-6,
        "{} vs {expected}",
        p.statistic
    );
}

#[test]
fn a_neighbour_far_off_is_trimmed_from_the_prediction() {
    let offsets: Vec<Pose<2>> = (0..25)
        .map(|k| Pose::<2>::new(f64::from(k % 5) - 2.0, f64::from(k / 5) - 2.0) * 0.4)
        .filter(|p| p.norm() > 0.0)
        .collect();
    let mut errors: Vec<Pose<2>> = offsets.iter().map(|p| Pose::<2>::new(p.x * 1e-3, 0.0)).collect();
    // Noise-like wiggle so that s > 0, and one neighbour off by 1 mm.
    for (k, e) in errors.iter_mut().enumerate() {
        e.y += 1e-5 * ((k * 7 % 5) as f64 - 2.0);
    }
    errors[3].x += 1.0;
    let p = predict(&offsets, &errors, Pose::<2>::zeros(), 1e-6, 0.0).expect("fits");
    assert!(p.error.norm() < 1e-4, "{:?}", p.error);
}
