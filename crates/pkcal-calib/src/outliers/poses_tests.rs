//! The N-D map-data test on simulated deltas and Stewart platforms drawn from their
//! tolerances: clean data never flagged, a 0.5 mm position error and a 0.5° orientation
//! error found by index; the local fit against an exact quadratic field.

use pkcal_core::testing::{SplitMix, admissible_poses, random_machine};
use pkcal_core::{Command, Kind, LinearDelta, Pose, Stewart};

use super::find_pose_outliers;
use super::local_nd::{Degree, Group, predict};

/// Noise of a tracker's position, mm, and of its angles, degrees.
const SIGMA_MM: f64 = 0.01;
const SIGMA_DEG: f64 = 0.001;

/// Random machines of each kind.
const MACHINES: u64 = 20;

fn gauss(rng: &mut SplitMix) -> f64 {
    let (u, v) = (rng.unit().max(1e-300), rng.unit());
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// `n` measured poses of a random machine (seed), commanded at admissible nominal poses,
/// with Gaussian noise scaled by `noise` (0: exact).
fn measured<K: Kind<N, M>, const N: usize, const M: usize>(
    seed: u64,
    n: usize,
    noise: f64,
) -> Vec<(Command<N>, Pose<M>)> {
    let mut rng = SplitMix::new(seed);
    let real: K = random_machine(&mut rng, 1.0);
    let nominal = K::default_machine();
    admissible_poses(&nominal, &mut rng, n)
        .iter()
        .filter_map(|p| {
            let q = nominal.ideal_inverse(p).ok()?;
            let mut m = real.forward(&q).ok()?;
            for (k, v) in m.iter_mut().enumerate() {
                let sigma = if k < 3 { SIGMA_MM } else { SIGMA_DEG };
                *v += noise * sigma * gauss(&mut rng);
            }
            Some((q, m))
        })
        .collect()
}

/// Outliers flagged on clean data of `MACHINES` random machines, noisy and exact.
fn false_alarms<K: Kind<N, M>, const N: usize, const M: usize>(n: usize) -> (usize, usize) {
    let nominal = K::default_machine();
    let mut counts = (0, 0);
    for seed in 0..MACHINES {
        for (noise, count) in [(1.0, &mut counts.0), (0.0, &mut counts.1)] {
            let data = measured::<K, N, M>(seed, n, noise);
            assert!(data.len() > n / 2, "{}: too few poses", K::INFO.name);
            let found = find_pose_outliers(&nominal, &data).expect("testable");
            *count += found.len();
        }
    }
    counts
}

#[test]
fn clean_deltas_and_stewarts_raise_no_alarm() {
    let delta = false_alarms::<LinearDelta, 3, 3>(150);
    let stewart = false_alarms::<Stewart, 6, 6>(200);
    assert_eq!(delta, (0, 0), "linear delta: false alarms (noisy, exact)");
    assert_eq!(stewart, (0, 0), "Stewart: false alarms (noisy, exact)");
}

/// For every machine: the measurement at `at` with `offset` added to pose axis `axis` is
/// the only one found.
fn planted<K: Kind<N, M>, const N: usize, const M: usize>(n: usize, at: usize, axis: usize, offset: f64) {
    let nominal = K::default_machine();
    let mut margin = f64::INFINITY;
    let mut worst_miss: f64 = 0.0;
    for seed in 100..100 + MACHINES {
        let mut data = measured::<K, N, M>(seed, n, 1.0);
        data[at].1[axis] += offset;
        let found = find_pose_outliers(&nominal, &data).expect("testable");
        let indices: Vec<usize> = found.iter().map(|o| o.index).collect();
        assert_eq!(
            indices,
            vec![at],
            "{} seed {seed}: axis {axis} +{offset}",
            K::INFO.name
        );
        let o = found[0];
        margin = margin.min(o.statistic / o.threshold);
        // What the neighbours miss by at a steep field (a random delta's error reaches
        // millimetres) is tens of µm: the blunder is told to a fifth.
        let seen = if axis < 3 {
            o.position_mm
        } else {
            o.orientation_deg.expect("angles")
        };
        worst_miss = worst_miss.max((seen - offset).abs());
        assert!((seen - offset).abs() < 0.2 * offset, "{o:?}");
    }
    eprintln!(
        "{}: +{offset} on axis {axis} at {at}: found in {MACHINES} of {MACHINES}, smallest statistic / threshold {margin:.2}, worst |found − planted| {worst_miss:.4}",
        K::INFO.name
    );
}

#[test]
fn a_half_millimetre_position_error_is_found_by_index() {
    planted::<LinearDelta, 3, 3>(150, 17, 0, 0.5);
    planted::<LinearDelta, 3, 3>(150, 60, 2, 0.5);
    planted::<Stewart, 6, 6>(200, 17, 1, 0.5);
}

#[test]
fn a_half_degree_orientation_error_is_found_by_index() {
    planted::<Stewart, 6, 6>(200, 33, 3, 0.5);
    planted::<Stewart, 6, 6>(200, 90, 5, 0.5);
}

#[test]
fn fewer_poses_than_a_local_fit_needs_are_not_tested() {
    let nominal = Stewart::default_machine();
    let mut data = measured::<Stewart, 6, 6>(7, 21, 1.0);
    data[3].1[0] += 5.0;
    assert!(find_pose_outliers(&nominal, &data).expect("testable").is_empty());
}

#[test]
fn a_non_finite_reading_is_named_by_index() {
    let nominal = LinearDelta::default_machine();
    let mut data = measured::<LinearDelta, 3, 3>(8, 40, 1.0);
    data[5].1[1] = f64::NAN;
    let e = find_pose_outliers(&nominal, &data).expect_err("NaN");
    assert!(e.to_string().contains("measurement 6"), "{e}");
}

#[test]
fn the_local_fit_reproduces_an_exact_quadratic_field() {
    let mut rng = SplitMix::new(11);
    // e(d) = 0.3 + 0.2 d₀ − 0.1 d₁d₂ + 0.05 d₂² (mm), the same on three axes scaled.
    let field = |d: &[f64]| 0.3 + 0.2 * d[0] - 0.1 * d[1] * d[2] + 0.05 * d[2] * d[2];
    let offsets: Vec<Vec<f64>> = (0..30)
        .map(|_| (0..3).map(|_| rng.range(-1.0, 1.0)).collect())
        .collect();
    let errors: Vec<Vec<f64>> = offsets
        .iter()
        .map(|d| (1..=3).map(|a| a as f64 * field(d)).collect())
        .collect();
    let own = [0.3 + 0.5, 0.6, 0.9];
    let groups = [Group {
        axes: vec![0, 1, 2],
        floor2: 1e-8,
    }];
    let j = predict(&offsets, &errors, &own, &groups, Degree::Quadratic, 1e-8).expect("fit");
    for a in 0..3 {
        let exact = (a + 1) as f64 * 0.3;
        assert!(
            (j.error[a] - exact).abs() < 1e-10,
            "axis {a}: {} against {exact}",
            j.error[a]
        );
    }
    // No misfit: s² is the floor alone, h₀ that of the centre; the statistic is 0.5²/(3·floor·(1+h₀)).
    assert!(j.statistics[0] > 0.25 / (3.0 * 1e-8 * 2.0), "{:?}", j.statistics);
    assert_eq!(j.dof, 30 - 10);
}
