//! Target sets: straight paths, grids and seeded random targets in a workspace.

use pkcal_core::{Mechanism, Pose};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `n` evenly spaced points from `from` to `to`, both ends included (one point: `from`).
#[must_use]
pub fn line<const M: usize>(from: &Pose<M>, to: &Pose<M>, n: usize) -> Vec<Pose<M>> {
    match n {
        0 => Vec::new(),
        1 => vec![*from],
        _ => (0..n)
            .map(|i| {
                let t = i as f64 / (n - 1) as f64;
                from + (to - from) * t
            })
            .collect(),
    }
}

/// An `nx` × `ny` grid over the rectangle [x0, x1] × [y0, y1], row by row (x fastest).
#[must_use]
pub fn grid(x: [f64; 2], y: [f64; 2], nx: usize, ny: usize) -> Vec<Pose<2>> {
    let xs = line(&Pose::<1>::new(x[0]), &Pose::<1>::new(x[1]), nx);
    let ys = line(&Pose::<1>::new(y[0]), &Pose::<1>::new(y[1]), ny);
    ys.iter()
        .flat_map(|py| xs.iter().map(move |px| Pose::<2>::new(px.x, py.x)))
        .collect()
}

/// `n` targets drawn uniformly in the rectangle [x0, x1] × [y0, y1] and kept when the
/// mechanism admits them, reproducible from `seed`. Gives up (returning fewer targets)
/// after 1000·n draws, which only a region that barely meets the workspace needs.
pub fn random_targets<Mech: Mechanism<2, 2>>(
    mechanism: &Mech,
    x: [f64; 2],
    y: [f64; 2],
    n: usize,
    seed: u64,
) -> Vec<Pose<2>> {
    random_targets_where(x, y, n, seed, |p| mechanism.check_pose(p).is_ok())
}

/// As [`random_targets`], keeping the targets that `keep` accepts.
pub fn random_targets_where(
    x: [f64; 2],
    y: [f64; 2],
    n: usize,
    seed: u64,
    keep: impl Fn(&Pose<2>) -> bool,
) -> Vec<Pose<2>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(n);
    let mut draws = 0usize;
    while out.len() < n && draws < n.saturating_mul(1000) {
        draws += 1;
        let u: f64 = rng.random();
        let v: f64 = rng.random();
        let p = Pose::<2>::new(x[0] + (x[1] - x[0]) * u, y[0] + (y[1] - y[0]) * v);
        if keep(&p) {
            out.push(p);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use pkcal_core::Scissor;

    #[test]
    fn line_has_its_ends_and_even_steps() {
        let pts = line(&Pose::<2>::new(150.0, 300.0), &Pose::<2>::new(550.0, 300.0), 41);
        assert_eq!(pts.len(), 41);
        assert_eq!(pts[0], Pose::<2>::new(150.0, 300.0));
        assert_eq!(pts[40], Pose::<2>::new(550.0, 300.0));
        assert!((pts[1].x - 160.0).abs() < 1e-12);
        assert_eq!(line(&Pose::<2>::zeros(), &Pose::<2>::zeros(), 0).len(), 0);
    }

    #[test]
    fn grid_is_row_major() {
        let g = grid([0.0, 2.0], [10.0, 11.0], 3, 2);
        assert_eq!(g.len(), 6);
        assert_eq!(g[1], Pose::<2>::new(1.0, 10.0));
        assert_eq!(g[3], Pose::<2>::new(0.0, 11.0));
    }

    #[test]
    fn random_targets_are_admissible_and_reproducible() {
        let m = Scissor::paper_2015();
        let a = random_targets(&m, [0.0, 600.0], [0.0, 600.0], 200, 9);
        let b = random_targets(&m, [0.0, 600.0], [0.0, 600.0], 200, 9);
        assert_eq!(a.len(), 200);
        assert_eq!(a, b);
        assert!(a.iter().all(|p| m.check_pose(p).is_ok()));
    }
}
