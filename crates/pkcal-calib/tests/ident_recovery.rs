//! Noise-free identification of each kind recovers the machine: held-out predictions
//! within 1e-6 mm (and 1e-6° for the Stewart platform's orientation), far from the
//! default machine (random machines at the kinds' typical errors).

mod ident_support;

use ident_support::{full_poses, held_out_error, partial_poses};
use pkcal_calib::ident::{IdentOptions, Observation, identify};
use pkcal_core::testing::{SplitMix, admissible_poses, random_machine};
use pkcal_core::{Kind, LinearDelta, Mechanism, Pose, Scissor, Stewart};

fn fit_full<K: Kind<N, M>, const N: usize, const M: usize>(
    seed: u64,
    count: usize,
    options: &IdentOptions,
) -> (K, K, Vec<Pose<M>>) {
    let mut rng = SplitMix::new(seed);
    let truth: K = random_machine(&mut rng, 1.0);
    let nominal = K::default_machine();
    let poses = admissible_poses(&nominal, &mut rng, count);
    assert_eq!(poses.len(), count, "{}: admissible poses", K::INFO.name);
    let obs = full_poses(&truth, &poses, &Pose::<M>::repeat(0.01), &mut rng);
    let obs: Vec<_> = obs.into_iter().map(|o| noise_free(&truth, o)).collect();
    let fit = identify(&nominal, &obs, options).expect("identification");
    let held_out = admissible_poses(&nominal, &mut rng, 40);
    (fit.machine, truth, held_out)
}

/// The same observation with the exact pose (σ kept as the weight).
fn noise_free<K: Kind<N, M>, const N: usize, const M: usize>(
    truth: &K,
    o: Observation<N, M>,
) -> Observation<N, M> {
    match o {
        Observation::Pose {
            command, mask, sigma, ..
        } => Observation::Pose {
            command,
            measured: truth.forward(&command).expect("truth"),
            mask,
            sigma,
        },
        other => other,
    }
}

#[test]
fn scissor_noise_free_full_poses_predict_held_out_poses() {
    for seed in [1, 2, 3] {
        let (fit, truth, held_out) = fit_full::<Scissor, 2, 2>(seed, 60, &IdentOptions::default());
        let (pos, _) = held_out_error(&fit, &truth, &held_out, 2);
        assert!(pos <= 1e-6, "seed {seed}: held-out error {pos:e} mm");
    }
}

#[test]
fn delta_noise_free_xyz_predict_held_out_positions() {
    for seed in [11, 12, 13] {
        let (fit, truth, held_out) = fit_full::<LinearDelta, 3, 3>(seed, 75, &IdentOptions::default());
        let (pos, _) = held_out_error(&fit, &truth, &held_out, 3);
        assert!(pos <= 1e-6, "seed {seed}: held-out error {pos:e} mm");
    }
}

fn geometric_only() -> IdentOptions {
    IdentOptions {
        fix: (1..=6).map(|i| format!("scale_{i}")).collect(),
        ..IdentOptions::default()
    }
}

#[test]
fn stewart_noise_free_full_poses_recover_the_42_parameters_and_predict() {
    for seed in [21, 22] {
        let mut options = geometric_only();
        options.fix.clear();
        let mut rng = SplitMix::new(seed);
        let mut truth: Stewart = random_machine(&mut rng, 1.0);
        let mut p = truth.params();
        for v in &mut p[42..] {
            *v = 0.0;
        }
        truth = truth.with_params(&p);
        let nominal = Stewart::default_machine();
        let poses = admissible_poses(&nominal, &mut rng, 60);
        assert_eq!(poses.len(), 60);
        let sigma = Pose::<6>::new(0.01, 0.01, 0.01, 0.002, 0.002, 0.002);
        let obs: Vec<_> = full_poses(&truth, &poses, &sigma, &mut rng)
            .into_iter()
            .map(|o| noise_free(&truth, o))
            .collect();
        let fit = identify(&nominal, &obs, &geometric_only()).expect("identification");
        assert_eq!(fit.report.rank, 42, "seed {seed}: rank");
        for (i, (a, b)) in fit.params.iter().zip(&p).enumerate() {
            assert!(
                (a - b).abs() <= 1e-7,
                "seed {seed}: {} = {a}, truth {b}",
                pkcal_core::stewart::PARAM_NAMES[i]
            );
        }
        let held_out = admissible_poses(&nominal, &mut rng, 40);
        let (pos, ang) = held_out_error(&fit.machine, &truth, &held_out, 3);
        assert!(
            pos <= 1e-6 && ang <= 1e-6,
            "seed {seed}: held-out {pos:e} mm, {ang:e} deg"
        );
    }
}

#[test]
fn stewart_single_reflector_positions_predict_held_out_positions() {
    let mut rng = SplitMix::new(31);
    let truth: Stewart = random_machine(&mut rng, 1.0);
    let nominal = Stewart::default_machine();
    let poses = admissible_poses(&nominal, &mut rng, 80);
    let mask = [true, true, true, false, false, false];
    let obs: Vec<_> = partial_poses(&truth, &poses, &mask, &Pose::<6>::repeat(0.01), &mut rng)
        .into_iter()
        .map(|o| noise_free(&truth, o))
        .collect();
    let fit = identify(&nominal, &obs, &IdentOptions::default()).expect("identification");
    let held_out = admissible_poses(&nominal, &mut rng, 40);
    let (pos, _) = held_out_error(&fit.machine, &truth, &held_out, 3);
    assert!(
        pos <= 1e-6,
        "held-out position error {pos:e} mm (rank {})",
        fit.report.rank
    );
}
