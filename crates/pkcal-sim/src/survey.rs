//! Measurement plans and a virtual instrument for any mechanism kind ([`Kind`]): grids and
//! seeded random poses inside a kind's nominal workspace, and the instrument that reads a
//! real machine's poses with Gaussian noise of its own σ per pose axis.

use pkcal_core::{Command, Kind, KinematicsError, Pose};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A box of poses, `[min, max]` per pose axis (the pose axes' units).
pub type PoseBox<const M: usize> = [[f64; 2]; M];

/// Whether `pose` and its neighbours at ± `margin` along each position axis (the axes
/// flagged in `positions`) are all admissible: a pose kept at least `margin` inside the
/// nominal workspace along those axes.
pub fn admissible_with_margin<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    pose: &Pose<M>,
    positions: &[bool; M],
    margin: f64,
) -> bool {
    if machine.check_pose(pose).is_err() {
        return false;
    }
    if margin == 0.0 {
        return true;
    }
    (0..M).filter(|k| positions[*k]).all(|k| {
        [-margin, margin].iter().all(|d| {
            let mut p = *pose;
            p[k] += d;
            machine.check_pose(&p).is_ok()
        })
    })
}

/// A rectilinear grid of `counts[k]` evenly spaced values (both ends included) along each
/// of the first `counts.len()` pose axes of `region`, the remaining axes at the centre of
/// their range; the first axis varies fastest. Every count must be at least 2 and at most
/// M counts are used (the caller checks).
#[must_use]
pub fn grid<const M: usize>(region: &PoseBox<M>, counts: &[usize]) -> Vec<Pose<M>> {
    let dims = counts.len().min(M);
    let total: usize = counts[..dims].iter().product();
    let centre = Pose::<M>::from_fn(|k, _| 0.5 * (region[k][0] + region[k][1]));
    (0..total)
        .map(|flat| {
            let mut p = centre;
            let mut rest = flat;
            for k in 0..dims {
                let i = rest % counts[k];
                rest /= counts[k];
                let t = i as f64 / (counts[k] - 1) as f64;
                p[k] = region[k][0] + (region[k][1] - region[k][0]) * t;
            }
            p
        })
        .collect()
}

/// `n` poses drawn uniformly in `region` and kept when `keep` accepts them, reproducible
/// from `seed`. Gives up after 1000·n draws (returning fewer poses): only a region that
/// barely meets the workspace needs that many.
pub fn random<const M: usize>(
    region: &PoseBox<M>,
    n: usize,
    seed: u64,
    keep: impl Fn(&Pose<M>) -> bool,
) -> Vec<Pose<M>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(n);
    let mut draws = 0usize;
    while out.len() < n && draws < n.saturating_mul(1000) {
        draws += 1;
        let p = Pose::<M>::from_fn(|k, _| {
            let u: f64 = rng.random();
            region[k][0] + (region[k][1] - region[k][0]) * u
        });
        if keep(&p) {
            out.push(p);
        }
    }
    out
}

/// A virtual instrument for poses of M coordinates: each reading is the true pose plus
/// independent Gaussian noise of σ\[k\] on coordinate k (the pose axes' units; 0: exact),
/// reproducible from a seed (ChaCha8).
#[derive(Debug, Clone)]
pub struct PoseInstrument<const M: usize> {
    normals: [Option<Normal<f64>>; M],
    rng: ChaCha8Rng,
}

impl<const M: usize> PoseInstrument<M> {
    /// An instrument of σ per coordinate; a σ that is not a finite positive number reads
    /// that coordinate exactly (the caller refuses bad values).
    #[must_use]
    pub fn new(sigma: &Pose<M>, seed: u64) -> Self {
        let normals = core::array::from_fn(|k| {
            let s = sigma[k];
            (s.is_finite() && s > 0.0)
                .then(|| Normal::new(0.0, s).ok())
                .flatten()
        });
        Self {
            normals,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// One reading of `truth`.
    pub fn read(&mut self, truth: &Pose<M>) -> Pose<M> {
        let mut p = *truth;
        for (k, normal) in self.normals.iter().enumerate() {
            if let Some(n) = normal {
                p[k] += n.sample(&mut self.rng);
            }
        }
        p
    }
}

/// One reading of a measurement: the command, the pose read, the target if known.
pub type SurveyReading<const N: usize, const M: usize> = (Command<N>, Pose<M>, Option<Pose<M>>);

/// Measures `jobs` (command, target) on the real machine `real`: `repeats` readings each,
/// in order, every reading its own row.
///
/// # Errors
/// The index of the job (from 0) whose command the real machine cannot reach, with the
/// kinematic failure.
pub fn measure<K: Kind<N, M>, const N: usize, const M: usize>(
    real: &K,
    jobs: &[(Command<N>, Option<Pose<M>>)],
    instrument: &mut PoseInstrument<M>,
    repeats: u32,
) -> Result<Vec<SurveyReading<N, M>>, (usize, KinematicsError)> {
    let mut out = Vec::with_capacity(jobs.len() * repeats.max(1) as usize);
    for (i, (q, target)) in jobs.iter().enumerate() {
        let truth = real.forward(q).map_err(|e| (i, e))?;
        for _ in 0..repeats.max(1) {
            out.push((*q, instrument.read(&truth), *target));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use pkcal_core::{LinearDelta, Mechanism, Stewart};

    #[test]
    fn a_grid_spans_its_axes_first_fastest_and_centres_the_rest() {
        let region = [[0.0, 2.0], [10.0, 11.0], [-1.0, 1.0]];
        let g = grid(&region, &[3, 2]);
        assert_eq!(g.len(), 6);
        assert_eq!(g[1], Pose::<3>::new(1.0, 10.0, 0.0));
        assert_eq!(g[3], Pose::<3>::new(0.0, 11.0, 0.0));
        let g = grid(&region, &[2, 2, 2]);
        assert_eq!(g[7], Pose::<3>::new(2.0, 11.0, 1.0));
    }

    #[test]
    fn random_poses_are_admissible_and_reproducible() {
        let m = <LinearDelta as Kind<3, 3>>::default_machine();
        let region = m.pose_bounds();
        let keep = |p: &Pose<3>| m.check_pose(p).is_ok();
        let a = random(&region, 50, 4, keep);
        assert_eq!(a, random(&region, 50, 4, keep));
        assert_eq!(a.len(), 50);
        assert!(a.iter().all(keep));
        assert_ne!(a, random(&region, 50, 5, keep));
    }

    #[test]
    fn a_margin_keeps_poses_away_from_the_boundary() {
        let m = <LinearDelta as Kind<3, 3>>::default_machine();
        let region = m.pose_bounds();
        let positions = [true; 3];
        // The bounding box's corner in x is outside; its centre is inside with any small margin.
        let centre = Pose::<3>::from_fn(|k, _| 0.5 * (region[k][0] + region[k][1]));
        assert!(admissible_with_margin(&m, &centre, &positions, 1.0));
        let edge = Pose::<3>::new(region[0][1] - 0.5, 0.0, centre.z);
        let at_edge = admissible_with_margin(&m, &edge, &positions, 0.0);
        assert!(!(at_edge && admissible_with_margin(&m, &edge, &positions, 1.0)));
    }

    #[test]
    fn the_instrument_reads_the_real_machine_with_its_sigma_per_axis() {
        let s = <Stewart as Kind<6, 6>>::default_machine();
        let home = Pose::<6>::from_fn(|k, _| 0.5 * (s.pose_bounds()[k][0] + s.pose_bounds()[k][1]));
        let q = s.ideal_inverse(&home).expect("home");
        let exact = measure(
            &s,
            &[(q, Some(home))],
            &mut PoseInstrument::new(&Pose::zeros(), 1),
            2,
        )
        .expect("reachable");
        assert_eq!(exact.len(), 2);
        assert!((exact[0].1 - home).norm() < 1e-9, "{:?}", exact[0].1 - home);
        let sigma = Pose::<6>::new(0.01, 0.01, 0.01, 0.0, 0.0, 0.002);
        let mut inst = PoseInstrument::new(&sigma, 3);
        let n = 4000;
        let mut sq = Pose::<6>::zeros();
        for _ in 0..n {
            let d = inst.read(&home) - home;
            sq += d.component_mul(&d);
        }
        for k in 0..6 {
            let rms = (sq[k] / f64::from(n)).sqrt();
            assert!(
                (rms - sigma[k]).abs() <= 0.05 * sigma[k] + 1e-15,
                "axis {k}: {rms}"
            );
        }
    }
}
