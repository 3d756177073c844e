//! The residual test, dropping and Huber's loss on simulated delta probes and distances
//! and Stewart full poses: gross errors found by index, clean data never flagged.

use pkcal_core::testing::{SplitMix, admissible_poses, random_machine};
use pkcal_core::{Command, Kind, LinearDelta, Mechanism, Pose, Stewart};

use super::{Treatment, identify_drop_then_huber, identify_robust, residual_test};

use crate::ident::{IdentOptions, Observation, identify};

/// σ of a probe height and of a tracker's position, mm.
const SIGMA_MM: f64 = 0.01;
/// σ of a tracker's angle, degrees.
const SIGMA_DEG: f64 = 0.001;

/// A standard Gaussian draw (Box–Muller).
fn gauss(rng: &mut SplitMix) -> f64 {
    let (u, v) = (rng.unit().max(1e-300), rng.unit());
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// Commands that reach admissible poses of the nominal machine.
fn commands<K: Kind<N, M>, const N: usize, const M: usize>(rng: &mut SplitMix, n: usize) -> Vec<Command<N>> {
    let nominal = K::default_machine();
    admissible_poses(&nominal, rng, n)
        .iter()
        .map(|p| nominal.ideal_inverse(p).expect("admissible"))
        .collect()
}

/// `n` probe heights (z alone) and `d` distances of the real delta, with noise.
fn delta_data(real: &LinearDelta, rng: &mut SplitMix, n: usize, d: usize) -> Vec<Observation<3, 3>> {
    let q = commands::<LinearDelta, 3, 3>(rng, n + 2 * d);
    let mut obs: Vec<Observation<3, 3>> = q[..n]
        .iter()
        .map(|c| {
            let mut p = real.forward(c).expect("reachable");
            p[2] += SIGMA_MM * gauss(rng);
            Observation::partial_pose(*c, p, &[2], SIGMA_MM)
        })
        .collect();
    for k in 0..d {
        let (from, to) = (q[n + 2 * k], q[n + 2 * k + 1]);
        let a = real.forward(&from).expect("reachable");
        let b = real.forward(&to).expect("reachable");
        obs.push(Observation::Distance {
            from,
            to,
            distance: (a - b).norm() + SIGMA_MM * gauss(rng),
            sigma: SIGMA_MM,
        });
    }
    obs
}

/// `n` full poses of the real Stewart platform, with noise.
fn stewart_data(real: &Stewart, rng: &mut SplitMix, n: usize) -> Vec<Observation<6, 6>> {
    let sigma = Pose::<6>::from_fn(|k, _| if k < 3 { SIGMA_MM } else { SIGMA_DEG });
    commands::<Stewart, 6, 6>(rng, n)
        .iter()
        .map(|c| {
            let p = real.forward(c).expect("reachable");
            Observation::Pose {
                command: *c,
                measured: p + Pose::<6>::from_fn(|k, _| sigma[k] * gauss(rng)),
                mask: [true; 6],
                sigma,
            }
        })
        .collect()
}

fn add_to_pose<const N: usize, const M: usize>(o: &mut Observation<N, M>, k: usize, by: f64) {
    match o {
        Observation::Pose { measured, .. } => measured[k] += by,
        Observation::Distance { distance, .. } => *distance += by,
        Observation::Inverse { .. } => unreachable!("not simulated here"),
    }
}

/// The observations found gross (one at a time, refitting in between), by index.
fn flagged<K: Kind<N, M>, const N: usize, const M: usize>(
    start: &K,
    obs: &[Observation<N, M>],
) -> Vec<usize> {
    let robust = identify_robust(start, obs, &IdentOptions::default(), Treatment::Test).expect("fits");
    assert!(robust.test.gross.is_empty(), "{:?}", robust.test);
    robust.dropped.iter().map(|g| g.index).collect()
}

#[test]
fn clean_data_of_twenty_random_deltas_is_never_flagged() {
    let mut rng = SplitMix::new(12);
    let nominal = <LinearDelta as Kind<3, 3>>::default_machine();
    for machine in 0..20 {
        let real: LinearDelta = random_machine(&mut rng, 1.0);
        let obs = delta_data(&real, &mut rng, 60, 12);
        assert_eq!(flagged(&nominal, &obs), Vec::<usize>::new(), "machine {machine}");
    }
}

#[test]
fn clean_full_poses_of_twenty_random_stewart_platforms_are_never_flagged() {
    let mut rng = SplitMix::new(13);
    let nominal = <Stewart as Kind<6, 6>>::default_machine();
    for machine in 0..20 {
        let real: Stewart = random_machine(&mut rng, 1.0);
        let obs = stewart_data(&real, &mut rng, 40);
        assert_eq!(flagged(&nominal, &obs), Vec::<usize>::new(), "machine {machine}");
    }
}

#[test]
fn a_probe_one_millimetre_off_is_found_by_index_and_dropped() {
    let mut rng = SplitMix::new(21);
    let nominal = <LinearDelta as Kind<3, 3>>::default_machine();
    let real: LinearDelta = random_machine(&mut rng, 1.0);
    let mut obs = delta_data(&real, &mut rng, 60, 12);
    add_to_pose(&mut obs[17], 2, 1.0);
    assert_eq!(flagged(&nominal, &obs), vec![17]);
    let options = IdentOptions::default();
    let robust = identify_robust(&nominal, &obs, &options, Treatment::Drop).expect("fits");
    let dropped: Vec<usize> = robust.dropped.iter().map(|g| g.index).collect();
    assert_eq!(dropped, vec![17]);
    // The reported residual is the deleted one: the −1 mm blunder (fit − measured) to a
    // few σ, where the fit's own residual there is smaller by its leverage.
    assert!(
        (robust.dropped[0].residual[0] + 1.0).abs() < 5.0 * SIGMA_MM,
        "{:?}",
        robust.dropped
    );
    assert!(robust.test.gross.is_empty(), "{:?}", robust.test);
    assert_eq!(robust.observations.len(), obs.len() - 1);
    assert_eq!(robust.weights[17], 0.0);
    // The refit is the fit of the clean observations.
    let clean: Vec<Observation<3, 3>> = (0..obs.len())
        .filter(|i| *i != 17)
        .map(|i| obs[i].clone())
        .collect();
    let reference = identify(&nominal, &clean, &options).expect("fits");
    for (a, b) in robust.identified.params.iter().zip(&reference.params) {
        assert!((a - b).abs() < 1e-9, "{a} against {b}");
    }
}

#[test]
fn a_distance_half_a_millimetre_off_is_found_by_index() {
    let mut rng = SplitMix::new(22);
    let nominal = <LinearDelta as Kind<3, 3>>::default_machine();
    let real: LinearDelta = random_machine(&mut rng, 1.0);
    let mut obs = delta_data(&real, &mut rng, 60, 12);
    add_to_pose(&mut obs[65], 0, 0.5);
    assert_eq!(flagged(&nominal, &obs), vec![65]);
}

#[test]
fn a_stewart_pose_off_by_half_a_degree_or_a_millimetre_is_found_by_index() {
    let mut rng = SplitMix::new(23);
    let nominal = <Stewart as Kind<6, 6>>::default_machine();
    let real: Stewart = random_machine(&mut rng, 1.0);
    let mut obs = stewart_data(&real, &mut rng, 40);
    add_to_pose(&mut obs[9], 4, 0.5);
    add_to_pose(&mut obs[30], 1, 1.0);
    assert_eq!(flagged(&nominal, &obs), vec![9, 30]);
}

#[test]
fn huber_down_weights_the_gross_probe_and_fits_the_others() {
    let mut rng = SplitMix::new(24);
    let nominal = <LinearDelta as Kind<3, 3>>::default_machine();
    let real: LinearDelta = random_machine(&mut rng, 1.0);
    let mut obs = delta_data(&real, &mut rng, 60, 12);
    add_to_pose(&mut obs[5], 2, 1.0);
    let options = IdentOptions::default();
    let robust = identify_robust(&nominal, &obs, &options, Treatment::Huber).expect("fits");
    let gross: Vec<usize> = robust.test.gross.iter().map(|g| g.index).collect();
    assert_eq!(gross, vec![5]);
    // Its weight is k/u with u ≈ 100 robust σ: about 1.345/100.
    assert!(robust.weights[5] < 0.03, "{}", robust.weights[5]);
    assert!(robust.passes > 1);
    // The fit's height predictions are those of a fit without the blunder, to well under
    // the noise.
    let clean: Vec<Observation<3, 3>> = (0..obs.len())
        .filter(|i| *i != 5)
        .map(|i| obs[i].clone())
        .collect();
    let reference = identify(&nominal, &clean, &options).expect("fits");
    let worst = obs[..60]
        .iter()
        .map(|o| {
            let q = o.commands()[0];
            let a = robust.identified.machine.forward(&q).expect("reachable");
            let b = reference.machine.forward(&q).expect("reachable");
            (a[2] - b[2]).abs()
        })
        .fold(0.0, f64::max);
    assert!(worst < 0.5 * SIGMA_MM, "{worst} mm");
}

#[test]
fn without_redundancy_no_observation_is_testable_and_none_is_called_gross() {
    // Seven full delta poses: 21 rows for 21 unknowns. Each observation's rows are needed
    // for the fit to pass through them (I − Hᵢᵢ singular): a blunder in one is absorbed,
    // its leave-one-out residual does not exist.
    let mut rng = SplitMix::new(25);
    let nominal = <LinearDelta as Kind<3, 3>>::default_machine();
    let real: LinearDelta = random_machine(&mut rng, 1.0);
    let mut obs: Vec<Observation<3, 3>> = commands::<LinearDelta, 3, 3>(&mut rng, 7)
        .iter()
        .map(|c| Observation::full_pose(*c, real.forward(c).expect("reachable"), SIGMA_MM))
        .collect();
    add_to_pose(&mut obs[3], 0, 1.0);
    let options = IdentOptions::default();
    let id = identify(&nominal, &obs, &options).expect("fits");
    assert_eq!(id.report.rank, 21);
    let test = residual_test(&id, &obs, &options).expect("tests");
    assert!(test.gross.is_empty(), "{test:?}");
    assert_eq!(test.untestable, (0..7).collect::<Vec<_>>());
}

#[test]
fn drop_then_huber_is_huber_on_the_observations_without_the_dropped_ones() {
    let mut rng = SplitMix::new(26);
    let nominal = <LinearDelta as Kind<3, 3>>::default_machine();
    let real: LinearDelta = random_machine(&mut rng, 1.0);
    let mut obs = delta_data(&real, &mut rng, 60, 12);
    add_to_pose(&mut obs[8], 2, 1.0);
    add_to_pose(&mut obs[64], 0, 0.5);
    let options = IdentOptions::default();
    let both = identify_drop_then_huber(&nominal, &obs, &options).expect("fits");
    let dropped: Vec<usize> = both.dropped.iter().map(|g| g.index).collect();
    assert_eq!(dropped, vec![8, 64]);
    let rest: Vec<Observation<3, 3>> = (0..obs.len())
        .filter(|i| !dropped.contains(i))
        .map(|i| obs[i].clone())
        .collect();
    let reference = identify_robust(&nominal, &rest, &options, Treatment::Huber).expect("fits");
    assert_eq!(both.identified.params, reference.identified.params, "bit for bit");
    assert_eq!(both.observations, reference.observations);
    assert_eq!((both.weights[8], both.weights[64]), (0.0, 0.0));
    let kept: Vec<f64> = (0..obs.len())
        .filter(|i| !dropped.contains(i))
        .map(|i| both.weights[i])
        .collect();
    assert_eq!(kept, reference.weights);
}
