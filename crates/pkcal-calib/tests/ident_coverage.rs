//! The reported standard errors are honest: at σ = 10 µm / 0.002° (a good tracker), the
//! 95 % intervals θ̂ ± 1.96·SE of the Stewart platform's 42 geometric parameters cover the
//! truth at the nominal rate, and the held-out position error stays within 2σ.
//!
//! Acceptance band, derived: with n intervals each covering with p = 0.95, the pooled
//! fraction has standard deviation sqrt(p(1 − p)/n_eff), where n_eff lies between the
//! number of seeds (the 42 intervals of a seed fully correlated, the worst case) and the
//! number of intervals (independent). For 40 seeds, n_eff ∈ [40, 1680] gives σ_frac ∈
//! [0.0053, 0.034]; the band [0.90, 0.99] is ≥ 1.2 σ_frac from 0.95 in the worst
//! case and ≥ 7.5 σ_frac if independent. The `#[ignore]`d version runs ≥ 100 seeds.

mod ident_support;

use ident_support::{full_poses, held_out_error};
use pkcal_calib::ident::{IdentOptions, identify};
use pkcal_core::testing::{SplitMix, admissible_poses, random_machine};
use pkcal_core::{Kind, Mechanism, Pose, Stewart};

const SIGMA: [f64; 6] = [0.01, 0.01, 0.01, 0.002, 0.002, 0.002];

fn geometric() -> IdentOptions {
    IdentOptions {
        fix: (1..=6).map(|i| format!("scale_{i}")).collect(),
        ..IdentOptions::default()
    }
}

/// (intervals covering, intervals, worst rms held-out position error in mm).
fn coverage(seeds: std::ops::Range<u64>) -> (usize, usize, f64) {
    let (mut covered, mut total, mut worst_rms) = (0, 0, 0.0_f64);
    let nominal = Stewart::default_machine();
    for seed in seeds {
        let mut rng = SplitMix::new(1000 + seed);
        let mut truth: Stewart = random_machine(&mut rng, 1.0);
        let mut p = truth.params();
        p[42..].iter_mut().for_each(|v| *v = 0.0);
        truth = truth.with_params(&p);
        let poses = admissible_poses(&nominal, &mut rng, 60);
        let obs = full_poses(&truth, &poses, &Pose::<6>::from(SIGMA), &mut rng);
        let fit = identify(&nominal, &obs, &geometric()).expect("identification");
        for (k, se) in fit.report.standard_errors.iter().enumerate() {
            let i = Stewart::INFO.param_index(&fit.report.names[k]).expect("name");
            let se = se.expect("every geometric parameter is determined by full poses");
            covered += usize::from((fit.params[i] - p[i]).abs() <= 1.96 * se);
            total += 1;
        }
        let held_out = admissible_poses(&nominal, &mut rng, 40);
        worst_rms = worst_rms.max(rms_position_error(&fit.machine, &truth, &held_out));
    }
    (covered, total, worst_rms)
}

fn rms_position_error(model: &Stewart, truth: &Stewart, poses: &[Pose<6>]) -> f64 {
    let sum: f64 = poses
        .iter()
        .map(|p| held_out_error(model, truth, std::slice::from_ref(p), 3).0.powi(2))
        .sum();
    (sum / poses.len() as f64).sqrt()
}

fn check(seeds: u64) {
    let (covered, total, worst_rms) = coverage(0..seeds);
    let fraction = covered as f64 / total as f64;
    eprintln!(
        "{seeds} seeds: {covered}/{total} = {fraction:.4} of 95 % intervals cover; worst rms held-out position error {:.2} µm",
        worst_rms * 1000.0
    );
    assert!((0.90..=0.99).contains(&fraction), "coverage {fraction}");
    assert!(worst_rms <= 2.0 * SIGMA[0], "held-out rms {worst_rms} mm > 2σ");
}

#[test]
fn stewart_95_percent_intervals_cover_over_40_seeds() {
    check(40);
}

#[test]
#[ignore = "≥ 100 seeds: run in release (cargo test --release -- --ignored)"]
fn stewart_95_percent_intervals_cover_over_120_seeds() {
    check(120);
}
