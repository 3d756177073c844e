//! The D-optimal search against closed-form optimal designs, exhaustive enumeration, and
//! random plans of a hexapod.

use nalgebra::DMatrix;
use pkcal_core::testing::{SplitMix, admissible_poses, random_machine};
use pkcal_core::{Kind, Mechanism, Pose, Stewart};

use super::{choose, d_optimal, log_det};
use crate::ident::{IdentOptions, Observation, assess, weighted_jacobian};

/// Candidates x on [−1, 1] for the regression rows [1, x, …, x^degree].
fn polynomial(degree: usize, points: usize) -> (Vec<DMatrix<f64>>, DMatrix<f64>) {
    let blocks = (0..points)
        .map(|k| {
            let x = -1.0 + 2.0 * k as f64 / (points - 1) as f64;
            DMatrix::from_fn(1, degree + 1, |_, c| x.powi(c as i32))
        })
        .collect();
    (blocks, DMatrix::zeros(0, degree + 1))
}

fn subset_log_det(blocks: &[DMatrix<f64>], prior: &DMatrix<f64>, set: &[usize]) -> f64 {
    let mut a = prior.transpose() * prior;
    for &k in set {
        a += blocks[k].transpose() * &blocks[k];
    }
    log_det(&a)
}

#[test]
fn straight_line_and_parabola_get_their_classical_designs() {
    // Minimal D-optimal designs on [−1, 1]: the two ends for a line, the ends and the
    // middle for a parabola (Kiefer & Wolfowitz; the Legendre-point rule).
    let (line, none) = polynomial(1, 21);
    assert_eq!(d_optimal(&line, &none, 2).0, vec![0, 20]);
    let (parabola, none) = polynomial(2, 21);
    assert_eq!(d_optimal(&parabola, &none, 3).0, vec![0, 10, 20]);
}

/// All subsets of size n of 0..c, in lexicographic order.
fn subsets(c: usize, n: usize) -> Vec<Vec<usize>> {
    if n == 0 {
        return vec![vec![]];
    }
    (n - 1..c)
        .flat_map(|last| {
            subsets(last, n - 1).into_iter().map(move |mut s| {
                s.push(last);
                s
            })
        })
        .collect()
}

#[test]
fn no_single_swap_improves_and_the_optimum_is_nearly_reached_on_random_problems() {
    let mut rng = SplitMix::new(7);
    let (mut exact, trials) = (0, 20);
    for _ in 0..trials {
        let blocks: Vec<DMatrix<f64>> = (0..14)
            .map(|_| DMatrix::from_fn(2, 5, |_, _| rng.unit() * 2.0 - 1.0))
            .collect();
        let prior = DMatrix::zeros(0, 5);
        let (chosen, found) = d_optimal(&blocks, &prior, 5);
        assert!((found - subset_log_det(&blocks, &prior, &chosen)).abs() < 1e-9);
        for slot in 0..chosen.len() {
            for k in (0..blocks.len()).filter(|k| !chosen.contains(k)) {
                let mut swapped = chosen.clone();
                swapped[slot] = k;
                let d = subset_log_det(&blocks, &prior, &swapped);
                assert!(d <= found + 1e-9, "swap {slot}→{k}: {d} > {found}");
            }
        }
        let best = subsets(14, 5)
            .iter()
            .map(|s| subset_log_det(&blocks, &prior, s))
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(found <= best + 1e-9);
        // ln det within 0.1 of the optimum: the determinant within 10 %.
        assert!(found >= best - 0.1, "{found} vs the optimum {best}");
        exact += usize::from(found >= best - 1e-9);
    }
    assert!(
        exact >= trials / 2,
        "the optimum itself in only {exact} of {trials}"
    );
}

fn stewart_candidates(truth: &Stewart, rng: &mut SplitMix, count: usize) -> Vec<Observation<6, 6>> {
    let sigma = Pose::<6>::new(0.01, 0.01, 0.01, 0.002, 0.002, 0.002);
    admissible_poses(truth, rng, count)
        .into_iter()
        .map(|p| {
            let q = truth.ideal_inverse(&p).expect("admissible");
            Observation::Pose {
                command: q,
                measured: truth.forward(&q).expect("fk"),
                mask: [true; 6],
                sigma,
            }
        })
        .collect()
}

#[test]
fn a_hexapod_plan_beats_random_plans_of_the_same_size() {
    let mut rng = SplitMix::new(3);
    let machine: Stewart = random_machine(&mut rng, 1.0);
    let candidates = stewart_candidates(&machine, &mut rng, 240);
    let options = IdentOptions {
        fix: (1..=6).map(|i| format!("scale_{i}")).collect(),
        ..IdentOptions::default()
    };
    let design = choose(&machine, &candidates, 20, &options).expect("plan");
    assert_eq!(design.parameters.len(), 42);
    assert_eq!(design.chosen.len(), 20);
    // ln det of a plan computed independently: its own weighted Jacobian over the base set.
    let log_det_of = |set: &[usize]| {
        let obs: Vec<_> = set.iter().map(|k| candidates[*k].clone()).collect();
        let j = weighted_jacobian(&machine, &obs, &options).expect("jacobian");
        let cols: Vec<usize> = design
            .parameters
            .iter()
            .map(|n| j.names.iter().position(|m| m == n).expect("name"))
            .collect();
        let jb = DMatrix::from_fn(j.matrix.nrows(), cols.len(), |r, c| j.matrix[(r, cols[c])]);
        log_det(&(jb.transpose() * jb))
    };
    assert!((log_det_of(&design.chosen) - design.log_det).abs() < 1e-6 * design.log_det.abs());
    let chosen: Vec<_> = design.chosen.iter().map(|k| candidates[*k].clone()).collect();
    let public = super::log_det_of(&machine, &chosen, &options, &design.parameters).expect("ln det");
    assert!((public - design.log_det).abs() < 1e-6 * design.log_det.abs());
    for trial in 0..10 {
        let mut set: Vec<usize> = Vec::new();
        while set.len() < 20 {
            let k = (rng.unit() * candidates.len() as f64) as usize % candidates.len();
            if !set.contains(&k) {
                set.push(k);
            }
        }
        let random = log_det_of(&set);
        assert!(
            random < design.log_det,
            "random plan {trial}: {random} ≥ {}",
            design.log_det
        );
    }
    // The plan identifies all 42 parameters on its own.
    let obs: Vec<_> = design.chosen.iter().map(|k| candidates[*k].clone()).collect();
    assert_eq!(assess(&machine, &obs, &options).expect("assess").rank, 42);
}

#[test]
fn counts_out_of_range_and_too_few_rows_are_refused() {
    let mut rng = SplitMix::new(5);
    let machine = Stewart::default_machine();
    let candidates = stewart_candidates(&machine, &mut rng, 30);
    let options = IdentOptions::default();
    for n in [0, 31] {
        let e = choose(&machine, &candidates, n, &options).expect_err("count");
        assert!(e.to_string().contains("of 30 candidates"), "{e}");
    }
    // 48 parameters, 6 rows per pose: 7 poses are too few.
    let e = choose(&machine, &candidates, 7, &options).expect_err("rows");
    assert!(
        e.to_string()
            .contains("need more measured coordinates than 7 poses give (42)"),
        "{e}"
    );
}
