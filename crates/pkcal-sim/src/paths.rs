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
        _ => (0..n).map(|i| line_point(from, to, i, n)).collect(),
    }
}

/// Point `i` of [`line`]`(from, to, n)`, for `n ≥ 2`.
pub(crate) fn line_point<const M: usize>(from: &Pose<M>, to: &Pose<M>, i: usize, n: usize) -> Pose<M> {
    let t = i as f64 / (n - 1) as f64;
    from + (to - from) * t
}

/// [`line`] computed on rayon's threads: the same points, bit for bit, each written (and
/// its memory first touched) by the thread that computes it. For paths of 10⁶ points,
/// where writing them on one thread is a serial step of the whole run.
#[must_use]
pub fn line_parallel<const M: usize>(from: &Pose<M>, to: &Pose<M>, n: usize) -> Vec<Pose<M>> {
    use rayon::prelude::*;
    if n < 2 {
        return line(from, to, n);
    }
    let mut points = Vec::with_capacity(n);
    (0..n)
        .into_par_iter()
        .map(|i| line_point(from, to, i, n))
        .collect_into_vec(&mut points);
    points
}

/// `n` copies of `value`, written on rayon's threads (so that the pages of a large output
/// are first touched, and zeroed by the kernel, on both cores rather than on one).
#[must_use]
pub fn filled_parallel<T: Copy + Send + Sync>(value: T, n: usize) -> Vec<T> {
    use rayon::prelude::*;
    let mut out = Vec::with_capacity(n);
    out.par_extend(rayon::iter::repeat_n(value, n));
    out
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
    fn the_parallel_line_is_the_serial_line_bit_for_bit() {
        let (from, to) = (
            Pose::<3>::new(-1.5, 300.0, 7.25),
            Pose::<3>::new(550.0, -2.0e-3, 1e6),
        );
        for n in [0, 1, 2, 3, 4097, 100_003] {
            let (serial, parallel) = (line(&from, &to, n), line_parallel(&from, &to, n));
            assert_eq!(serial.len(), n);
            let same = serial
                .iter()
                .zip(&parallel)
                .all(|(a, b)| a.iter().zip(b.iter()).all(|(u, v)| u.to_bits() == v.to_bits()));
            assert!(same && parallel.len() == n, "n = {n}");
        }
    }

    #[test]
    fn filled_parallel_holds_n_copies() {
        let v = filled_parallel(Pose::<2>::new(1.0, -0.0), 70_001);
        assert_eq!(v.len(), 70_001);
        assert!(
            v.iter()
                .all(|p| p.x == 1.0 && p.y.to_bits() == (-0.0f64).to_bits())
        );
        assert!(filled_parallel(0u8, 0).is_empty());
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
