//! IK residuals (measured pose → the command the model needs, against the command given):
//! their Jacobian against central differences of an independent evaluation, and
//! noise-free identification of each kind from them alone.

mod ident_support;

use ident_support::{command_for, held_out_error};
use pkcal_calib::ident::{IdentError, IdentOptions, Observation, identify, weighted_jacobian};
use pkcal_core::testing::{SplitMix, admissible_poses, random_machine};
use pkcal_core::{Command, Kind, LinearDelta, Mechanism, Pose, Scissor, Stewart};

/// IK-residual observations of `truth` at the nominal commands for `targets`, exact poses.
fn inverse_observations<K: Kind<N, M>, const N: usize, const M: usize>(
    truth: &K,
    targets: &[Pose<M>],
    sigma: f64,
) -> Vec<Observation<N, M>> {
    let nominal = truth.nominal_model().expect("nominal");
    targets
        .iter()
        .map(|t| {
            let command = command_for(&nominal, t);
            let measured = truth.forward(&command).expect("truth reaches the command");
            Observation::inverse_residual(command, measured, sigma)
        })
        .collect()
}

/// The residuals (inverse_θ(measured) − command)/σ computed directly from the kind's inverse.
fn direct_residuals<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    observations: &[(Command<N>, Pose<M>)],
    sigma: f64,
) -> Vec<f64> {
    observations
        .iter()
        .flat_map(|(q, p)| {
            let needed = machine.inverse(p).expect("inverse");
            (0..N).map(move |k| (needed[k] - q[k]) / sigma)
        })
        .collect()
}

fn check_jacobian<K: Kind<N, M>, const N: usize, const M: usize>(seed: u64, tolerance: f64) {
    let mut rng = SplitMix::new(seed);
    let truth: K = random_machine(&mut rng, 1.0);
    let model: K = random_machine(&mut rng, 1.0);
    let poses = admissible_poses(&K::default_machine(), &mut rng, 6);
    let sigma = 0.01;
    let obs = inverse_observations(&truth, &poses, sigma);
    let pairs: Vec<(Command<N>, Pose<M>)> = obs
        .iter()
        .map(|o| match o {
            Observation::Inverse {
                command, measured, ..
            } => (*command, *measured),
            _ => unreachable!("only IK residuals here"),
        })
        .collect();
    let scaled = weighted_jacobian(&model, &obs, &IdentOptions::default()).expect("jacobian");
    let theta = model.params();
    assert_eq!(
        scaled.names.len(),
        theta.len(),
        "{}: one unknown per parameter",
        K::INFO.name
    );
    for (j, typical) in scaled.typical.iter().enumerate() {
        let h = 1e-4 * typical;
        let at = |s: f64| {
            let mut t = theta.clone();
            t[j] += s * h;
            direct_residuals(&model.with_params(&t), &pairs, sigma)
        };
        let (hi, lo) = (at(1.0), at(-1.0));
        for (row, (a, b)) in hi.iter().zip(&lo).enumerate() {
            let fd = (a - b) / (2.0 * h) * typical;
            let analytic = scaled.matrix[(row, j)];
            assert!(
                (fd - analytic).abs() <= tolerance * (1.0 + fd.abs()),
                "{} seed {seed}: row {row}, {}: analytic {analytic}, differences {fd}",
                K::INFO.name,
                scaled.names[j]
            );
        }
    }
}

#[test]
fn the_jacobian_of_ik_residuals_matches_central_differences_for_every_kind() {
    for seed in [1, 2] {
        check_jacobian::<Scissor, 2, 2>(seed, 1e-5);
        check_jacobian::<LinearDelta, 3, 3>(seed, 1e-5);
        check_jacobian::<Stewart, 6, 6>(seed, 1e-5);
    }
}

#[test]
fn stewart_noise_free_ik_residuals_recover_the_42_parameters_and_predict() {
    let options = IdentOptions {
        fix: (1..=6).map(|i| format!("scale_{i}")).collect(),
        ..IdentOptions::default()
    };
    for seed in [41, 42] {
        let mut rng = SplitMix::new(seed);
        let mut p = random_machine::<Stewart, 6, 6>(&mut rng, 1.0).params();
        p[42..].fill(0.0);
        let truth = Stewart::default_machine().with_params(&p);
        let nominal = Stewart::default_machine();
        let poses = admissible_poses(&nominal, &mut rng, 60);
        let obs = inverse_observations(&truth, &poses, 0.01);
        let fit = identify(&nominal, &obs, &options).expect("identification");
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
fn delta_and_scissor_noise_free_ik_residuals_predict_held_out_poses() {
    fn run<K: Kind<N, M>, const N: usize, const M: usize>(seed: u64, count: usize) {
        let mut rng = SplitMix::new(seed);
        let truth: K = random_machine(&mut rng, 1.0);
        let nominal = K::default_machine();
        let poses = admissible_poses(&nominal, &mut rng, count);
        let obs = inverse_observations(&truth, &poses, 0.01);
        let fit = identify(&nominal, &obs, &IdentOptions::default()).expect("identification");
        let held_out = admissible_poses(&nominal, &mut rng, 40);
        let (pos, _) = held_out_error(&fit.machine, &truth, &held_out, M.min(3));
        assert!(
            pos <= 1e-6,
            "{} seed {seed}: held-out error {pos:e} mm",
            K::INFO.name
        );
    }
    run::<Scissor, 2, 2>(51, 60);
    run::<LinearDelta, 3, 3>(52, 75);
}

#[test]
fn a_non_positive_actuator_sigma_is_refused_by_index() {
    let m = Stewart::default_machine();
    let home = m.geometry().home();
    let q = m.ideal_inverse(&home).expect("home");
    let mut obs = vec![Observation::inverse_residual(q, home, 0.01)];
    if let Observation::Inverse { sigma, .. } = &mut obs[0] {
        sigma[3] = 0.0;
    }
    match identify(&m, &obs, &IdentOptions::default()) {
        Err(IdentError::Observation { index: 0, reason }) => {
            assert!(reason.contains("sigma of command 3 is 0"), "{reason}");
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
}
