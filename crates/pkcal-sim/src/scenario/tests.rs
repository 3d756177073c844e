//! The paper's simulation reproduced, checked against independent computations.

use super::*;
use pkcal_core::nalgebra::DVector;

fn run(iterations: usize) -> SimulationResult {
    simulate(&Scenario::paper_2015(), iterations).expect("the built-in scenario runs")
}

#[test]
fn before_errors_are_of_the_papers_size_and_first_order_predictable() {
    let result = run(1);
    let real = Scissor::paper_2015();
    let params = DVector::from_vec(real.params());
    for path in &result.paths {
        for (target, before) in path.targets.iter().zip(&path.before) {
            // First-order prediction from the analytic parameter Jacobian at the nominal
            // machine: independent of the circle-intersection chain that produced `before`.
            let q = real.ideal_inverse(target).expect("inside");
            let jp = real.to_nominal().param_jacobian(&q).expect("regular");
            let predicted = &jp * &params;
            let err = Pose::<2>::new(predicted[0], predicted[1]) - before;
            // Second order: |errors|² / l ≈ 3.8² / 200 mm would bound it crudely; the offsets
            // act almost linearly, so the mismatch is far smaller: 1 % of the error.
            assert!(
                err.norm() < 0.01 * before.norm(),
                "{target}: {before} vs {predicted}"
            );
        }
    }
    let x = &result.paths[0];
    let y = &result.paths[1];
    assert_eq!((x.name.as_str(), x.axis), ("x", Axis::X));
    // Along x: a few hundred µm, as in the paper (472 / 192 / 255).
    assert!(
        x.before_um.x.max > 100.0 && x.before_um.x.max < 1000.0,
        "{:?}",
        x.before_um.x
    );
    // Along y: about 3.8 mm, constant along the path. With s = γ = 0 the real machine is
    // invariant under a common shift of both sliders, so the error cannot vary along a
    // vertical path: any spread would be a bug.
    let e = real.errors();
    assert!(
        (y.before_um.y.mean - 1e3 * (e.e1 + e.e2) / 2.0).abs() < 50.0,
        "{:?}",
        y.before_um.y
    );
    assert!(
        y.before_um.y.max - y.before_um.y.min < 1e-6,
        "{:?}",
        y.before_um.y
    );
}

#[test]
fn one_step_is_sub_micrometre_and_three_reach_the_floor() {
    let one = run(1);
    for path in &one.paths {
        assert!(
            path.after_um.norm.max < 1.0,
            "{}: {:?}",
            path.name,
            path.after_um.norm
        );
        // A real improvement of orders of magnitude, not a rounding.
        assert!(path.after_um.norm.max < 1e-2 * path.before_um.norm.min);
    }
    let three = run(3);
    for path in &three.paths {
        assert!(
            path.after_um.norm.max <= 1e-5,
            "{}: {:?}",
            path.name,
            path.after_um.norm
        );
    }
}

#[test]
fn the_papers_table_is_quoted_for_both_paths() {
    assert_eq!(PAPER_TABLE_1.map(|r| r.path), ["x", "y"]);
    let names: Vec<_> = Scenario::paper_2015()
        .paths
        .iter()
        .map(|p| p.name.clone())
        .collect();
    assert_eq!(names, ["x", "y"]);
}

fn noisy(noise_um: f64, repeats: u32, seed: u64) -> SimulationResult {
    let mut scenario = Scenario::paper_2015();
    scenario.instrument = Instrument { noise_um, repeats };
    scenario.seed = seed;
    for path in &mut scenario.paths {
        path.points = 1500;
    }
    simulate(&scenario, 1).expect("runs")
}

#[test]
fn after_one_step_the_error_is_the_instruments_noise() {
    // The correction inherits the reading's noise: FK_real ∘ IK ≈ identity, so the error
    // left per axis is ≈ −noise, of standard deviation σ (rms over 3000 points: ±3 %).
    for seed in [3, 11] {
        let r = noisy(5.0, 1, seed);
        for path in &r.paths {
            for rms in [path.after_um.x.rms, path.after_um.y.rms] {
                assert!((rms - 5.0).abs() < 0.4, "seed {seed}, {}: rms {rms}", path.name);
            }
        }
    }
}

#[test]
fn averaging_r_readings_lowers_the_error_by_root_r() {
    let one = noisy(5.0, 1, 5);
    let four = noisy(5.0, 4, 5);
    let sixteen = noisy(5.0, 16, 5);
    for k in 0..2 {
        let r1 = one.paths[k].after_um.norm.rms;
        let r4 = four.paths[k].after_um.norm.rms;
        let r16 = sixteen.paths[k].after_um.norm.rms;
        assert!((r1 / r4 - 2.0).abs() < 0.2, "{r1} / {r4}");
        assert!((r1 / r16 - 4.0).abs() < 0.4, "{r1} / {r16}");
    }
}

#[test]
fn the_same_seed_gives_the_same_numbers() {
    assert_eq!(noisy(2.0, 2, 99), noisy(2.0, 2, 99));
    assert_ne!(noisy(2.0, 2, 99).paths[0].after, noisy(2.0, 2, 98).paths[0].after);
}

#[test]
fn a_path_point_outside_the_workspace_is_named_before_anything_runs() {
    let mut scenario = Scenario::paper_2015();
    scenario.paths[1].to = Pose::<2>::new(350.0, 590.0);
    match simulate(&scenario, 1) {
        Err(SimulationError::OutsideWorkspace { path, index, y, .. }) => {
            assert_eq!(path, "y");
            // y runs 200 → 590 in 41 points; the admissible y at x = 350 ends at
            // 600 − sqrt(200² − (350/3)²) = 437.5 mm: the first point beyond is index 24.
            let half = (200f64.powi(2) - (350.0f64 / 3.0).powi(2)).sqrt();
            let first = ((600.0 - half - 200.0) / (390.0 / 40.0)).floor() as usize + 1;
            assert_eq!(index, first);
            assert!(y > 600.0 - half);
        }
        other => panic!("{other:?}"),
    }
}
