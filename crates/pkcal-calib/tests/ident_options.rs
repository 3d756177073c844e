//! The engine's pieces against independent computations: the analytic weighted Jacobian
//! against central differences of residuals re-derived here, bounds that bind, fixed and
//! tied parameters, priors, parameters left undetermined at their prior value, and bad
//! input refused with what and where.

mod ident_support;

use ident_support::{full_poses, partial_poses};
use pkcal_calib::ident::{Bound, IdentError, IdentOptions, Observation, Prior, identify, weighted_jacobian};
use pkcal_core::testing::{SplitMix, admissible_poses, random_machine};
use pkcal_core::{Kind, LinearDelta, Mechanism, Pose, Scissor, Stewart};

/// r/σ of every observation, written out from the definitions.
fn residuals<K: Kind<N, M>, const N: usize, const M: usize>(m: &K, obs: &[Observation<N, M>]) -> Vec<f64> {
    let mut r = Vec::new();
    for o in obs {
        match o {
            Observation::Pose {
                command,
                measured,
                mask,
                sigma,
            } => {
                let e = m.pose_error(&m.forward(command).expect("fk"), measured);
                r.extend((0..M).filter(|k| mask[*k]).map(|k| e[k] / sigma[k]));
            }
            Observation::Distance {
                from,
                to,
                distance,
                sigma,
            } => {
                let (a, b) = (m.forward(from).expect("fk"), m.forward(to).expect("fk"));
                let d = (0..M.min(3)).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
                r.push((d - distance) / sigma);
            }
            Observation::Inverse {
                command,
                measured,
                sigma,
            } => {
                let needed = m.inverse(measured).expect("ik");
                r.extend((0..N).map(|k| (needed[k] - command[k]) / sigma[k]));
            }
        }
    }
    r
}

fn check_jacobian<K: Kind<N, M>, const N: usize, const M: usize>(m: &K, obs: &[Observation<N, M>]) {
    let j = weighted_jacobian(m, obs, &IdentOptions::default()).expect("jacobian");
    let p0 = m.params();
    for c in 0..p0.len() {
        let h = 1e-4 * j.typical[c];
        let (mut hi, mut lo) = (p0.clone(), p0.clone());
        hi[c] += h;
        lo[c] -= h;
        let (rh, rl) = (
            residuals(&m.with_params(&hi), obs),
            residuals(&m.with_params(&lo), obs),
        );
        for (row, (a, b)) in rh.iter().zip(&rl).enumerate() {
            let fd = (a - b) / (2.0 * h) * j.typical[c];
            let an = j.matrix[(row, c)];
            assert!(
                (fd - an).abs() <= 1e-5 * (1.0 + fd.abs()),
                "{} row {row}: analytic {an}, central differences {fd}",
                j.names[c]
            );
        }
    }
}

fn distance(
    truth: &impl Mechanism<6, 6>,
    from: pkcal_core::Command<6>,
    to: pkcal_core::Command<6>,
) -> Observation<6, 6> {
    let d =
        (truth.forward(&from).expect("fk").rows(0, 3) - truth.forward(&to).expect("fk").rows(0, 3)).norm();
    Observation::Distance {
        from,
        to,
        distance: d + 0.003,
        sigma: 0.02,
    }
}

#[test]
fn stewart_weighted_jacobian_of_mixed_observations_matches_central_differences() {
    let mut rng = SplitMix::new(3);
    let truth: Stewart = random_machine(&mut rng, 1.0);
    let poses = admissible_poses(&Stewart::default_machine(), &mut rng, 12);
    let sigma = Pose::<6>::new(0.01, 0.02, 0.03, 0.002, 0.003, 0.004);
    let mut obs = full_poses(&truth, &poses[..4], &sigma, &mut rng);
    obs.extend(partial_poses(
        &truth,
        &poses[4..8],
        &[true, true, true, false, false, false],
        &sigma,
        &mut rng,
    ));
    let q: Vec<_> = poses[8..]
        .iter()
        .map(|p| truth.ideal_inverse(p).expect("ik"))
        .collect();
    obs.push(distance(&truth, q[0], q[1]));
    obs.push(distance(&truth, q[2], q[3]));
    let model: Stewart = random_machine(&mut rng, 1.0);
    check_jacobian(&model, &obs);
}

#[test]
fn delta_weighted_jacobian_of_probes_and_xyz_matches_central_differences() {
    let mut rng = SplitMix::new(4);
    let truth: LinearDelta = random_machine(&mut rng, 1.0);
    let poses = admissible_poses(&LinearDelta::default_machine(), &mut rng, 10);
    let mut obs = partial_poses(
        &truth,
        &poses[..5],
        &[false, false, true],
        &Pose::<3>::repeat(0.01),
        &mut rng,
    );
    obs.extend(full_poses(
        &truth,
        &poses[5..],
        &Pose::<3>::repeat(0.01),
        &mut rng,
    ));
    let model: LinearDelta = random_machine(&mut rng, 1.0);
    check_jacobian(&model, &obs);
}

fn delta_xyz(seed: u64) -> (LinearDelta, Vec<Observation<3, 3>>) {
    let mut rng = SplitMix::new(seed);
    let truth: LinearDelta = random_machine(&mut rng, 1.0);
    let poses = admissible_poses(&LinearDelta::default_machine(), &mut rng, 60);
    let obs = full_poses(&truth, &poses, &Pose::<3>::repeat(0.01), &mut rng);
    (truth, obs)
}

#[test]
fn a_binding_bound_is_never_left_and_a_fixed_parameter_never_moves() {
    let (truth, obs) = delta_xyz(9);
    let i = LinearDelta::INFO.param_index("radius_a").expect("radius_a");
    let f = LinearDelta::INFO.param_index("arm_b").expect("arm_b");
    let t = truth.params()[i];
    let (lo, hi) = if t > 0.0 { (-0.5, 0.3 * t) } else { (0.3 * t, 0.5) };
    let options = IdentOptions {
        bounds: vec![Bound {
            name: "radius_a".into(),
            min: lo,
            max: hi,
        }],
        fix: vec!["arm_b".into()],
        ..IdentOptions::default()
    };
    let fit = identify(&LinearDelta::default_machine(), &obs, &options).expect("fit");
    let v = fit.params[i];
    assert!(
        (lo..=hi).contains(&v),
        "radius_a = {v} outside [{lo}, {hi}] (truth {t})"
    );
    assert_eq!(fit.params[f], 0.0, "a fixed parameter moved");
    assert!(!fit.report.names.iter().any(|n| n == "arm_b"));
}

#[test]
fn tied_parameters_move_together() {
    let (_, obs) = delta_xyz(10);
    let options = IdentOptions {
        free: Some(
            ["radius_a", "radius_b", "radius_c", "endstop_a"]
                .map(String::from)
                .to_vec(),
        ),
        tie: vec![["radius_a", "radius_b", "radius_c"].map(String::from).to_vec()],
        ..IdentOptions::default()
    };
    let fit = identify(&LinearDelta::default_machine(), &obs, &options).expect("fit");
    assert_eq!(fit.report.names, ["radius_a+radius_b+radius_c", "endstop_a"]);
    assert!(fit.params[0] != 0.0 && fit.params[0] == fit.params[1] && fit.params[1] == fit.params[2]);
}

#[test]
fn undetermined_parameters_stay_at_their_prior_value_with_no_standard_error() {
    let mut rng = SplitMix::new(11);
    let truth: LinearDelta = random_machine(&mut rng, 1.0);
    let start: LinearDelta = random_machine(&mut rng, 0.5);
    let poses = admissible_poses(&LinearDelta::default_machine(), &mut rng, 49);
    let poses: Vec<_> = poses.iter().map(|p| Pose::<3>::new(p[0], p[1], 0.0)).collect();
    let obs = partial_poses(
        &truth,
        &poses,
        &[false, false, true],
        &Pose::<3>::repeat(0.01),
        &mut rng,
    );
    let fit = identify(&start, &obs, &IdentOptions::default()).expect("fit");
    assert!(!fit.report.unseen.is_empty());
    for (k, name) in fit.report.names.iter().enumerate() {
        let i = LinearDelta::INFO.param_index(name).expect("name");
        if fit.report.standard_errors[k].is_none() {
            assert_eq!(
                fit.params[i],
                start.params()[i],
                "{name} moved though undetermined"
            );
        } else {
            assert!(
                fit.report.standard_errors[k].is_some_and(|s| s > 0.0),
                "{name}: a standard error of 0"
            );
        }
    }
}

#[test]
fn a_prior_pulls_a_parameter_towards_its_prior_value() {
    let (truth, obs) = delta_xyz(12);
    let i = LinearDelta::INFO.param_index("scale_a").expect("scale_a");
    let free = identify(&LinearDelta::default_machine(), &obs, &IdentOptions::default()).expect("fit");
    let tight = IdentOptions {
        priors: vec![Prior {
            name: "scale_a".into(),
            sigma: 1e-6,
        }],
        ..IdentOptions::default()
    };
    let pulled = identify(&LinearDelta::default_machine(), &obs, &tight).expect("fit");
    assert!(
        pulled.params[i].abs() < 0.05 * free.params[i].abs(),
        "prior 1e-6: {} vs free {} (truth {})",
        pulled.params[i],
        free.params[i],
        truth.params()[i]
    );
    let se = pulled.report.standard_errors[i].expect("determined by its prior");
    assert!(se <= 1e-6 * (1.0 + 1e-9), "standard error {se} above the prior σ");
}

#[test]
fn bad_options_and_observations_are_refused_naming_what_is_wrong() {
    let (_, mut obs) = delta_xyz(13);
    let start = LinearDelta::default_machine();
    let unknown = IdentOptions {
        fix: vec!["radius_d".into()],
        ..IdentOptions::default()
    };
    let e = identify(&start, &obs, &unknown).expect_err("unknown name");
    assert!(
        matches!(e, IdentError::Option { option: "fix", .. }) && e.to_string().contains("radius_d"),
        "{e}"
    );
    let bad_bound = IdentOptions {
        bounds: vec![Bound {
            name: "arm_a".into(),
            min: 1.0,
            max: 2.0,
        }],
        ..IdentOptions::default()
    };
    let e = identify(&start, &obs, &bad_bound).expect_err("bound excluding the start");
    assert!(e.to_string().contains("arm_a"), "{e}");
    let bad_prior = IdentOptions {
        priors: vec![Prior {
            name: "arm_a".into(),
            sigma: 0.0,
        }],
        ..IdentOptions::default()
    };
    assert!(identify(&start, &obs, &bad_prior).is_err());
    let q = obs[0].commands()[0];
    obs.push(Observation::Distance {
        from: q,
        to: q,
        distance: 1.0,
        sigma: 0.02,
    });
    let e = identify(&start, &obs, &IdentOptions::default()).expect_err("a distance to itself");
    assert!(matches!(e, IdentError::Observation { index: 60, .. }), "{e}");
    obs.pop();
    obs[3] = Observation::Pose {
        command: q,
        measured: Pose::<3>::zeros(),
        mask: [false, false, true],
        sigma: Pose::<3>::repeat(-1.0),
    };
    let e = identify(&start, &obs, &IdentOptions::default()).expect_err("negative sigma");
    assert!(
        matches!(e, IdentError::Observation { index: 3, .. }) && e.to_string().contains("-1"),
        "{e}"
    );
}

#[test]
fn scissor_distances_use_its_two_position_coordinates() {
    let mut rng = SplitMix::new(14);
    let truth: Scissor = random_machine(&mut rng, 1.0);
    let poses = admissible_poses(&Scissor::default_machine(), &mut rng, 8);
    let mut obs = full_poses(&truth, &poses[..4], &Pose::<2>::repeat(0.01), &mut rng);
    let q: Vec<_> = poses[4..]
        .iter()
        .map(|p| truth.ideal_inverse(p).expect("ik"))
        .collect();
    let d = (truth.forward(&q[0]).expect("fk") - truth.forward(&q[1]).expect("fk")).norm();
    obs.push(Observation::Distance {
        from: q[0],
        to: q[1],
        distance: d,
        sigma: 0.02,
    });
    let model: Scissor = random_machine(&mut rng, 1.0);
    check_jacobian(&model, &obs);
}
