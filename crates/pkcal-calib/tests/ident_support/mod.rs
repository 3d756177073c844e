//! Helpers shared by the identification tests: virtual measurements of a true machine.
#![allow(dead_code)]

use pkcal_calib::ident::Observation;
use pkcal_core::testing::SplitMix;
use pkcal_core::{Command, Kind, Pose};

/// A standard normal draw (Box–Muller).
pub fn normal(rng: &mut SplitMix) -> f64 {
    let u1 = rng.unit().max(1e-300);
    let u2 = rng.unit();
    (-2.0 * u1.ln()).sqrt() * (2.0 * core::f64::consts::PI * u2).cos()
}

/// The command a controller using the nominal model sends for `target`.
pub fn command_for<K: Kind<N, M>, const N: usize, const M: usize>(
    nominal: &K,
    target: &Pose<M>,
) -> Command<N> {
    nominal
        .ideal_inverse(target)
        .expect("target inside the nominal domain")
}

/// Full poses of `truth` at the nominal commands for `targets`, with Gaussian noise of σ
/// `sigma[k]` per coordinate (added in the coordinates themselves).
pub fn full_poses<K: Kind<N, M>, const N: usize, const M: usize>(
    truth: &K,
    targets: &[Pose<M>],
    sigma: &Pose<M>,
    rng: &mut SplitMix,
) -> Vec<Observation<N, M>> {
    partial_poses(truth, targets, &[true; M], sigma, rng)
}

/// As [`full_poses`], measuring only the coordinates of `mask`.
pub fn partial_poses<K: Kind<N, M>, const N: usize, const M: usize>(
    truth: &K,
    targets: &[Pose<M>],
    mask: &[bool; M],
    sigma: &Pose<M>,
    rng: &mut SplitMix,
) -> Vec<Observation<N, M>> {
    let nominal = truth.nominal_model().expect("nominal");
    targets
        .iter()
        .map(|t| {
            let command = command_for(&nominal, t);
            let pose = truth.forward(&command).expect("truth reaches the command");
            let noise = Pose::<M>::from_fn(|k, _| sigma[k] * normal(rng));
            Observation::Pose {
                command,
                measured: pose + noise,
                mask: *mask,
                sigma: *sigma,
            }
        })
        .collect()
}

/// The largest held-out error (position norm of the first `axes` coordinates, and the
/// norm of the remaining ones) of `model` against `truth` at the nominal commands for
/// `targets`, in the kind's pose-error chart.
pub fn held_out_error<K: Kind<N, M>, const N: usize, const M: usize>(
    model: &K,
    truth: &K,
    targets: &[Pose<M>],
    axes: usize,
) -> (f64, f64) {
    let nominal = truth.nominal_model().expect("nominal");
    let mut worst = (0.0_f64, 0.0_f64);
    for t in targets {
        let q = command_for(&nominal, t);
        let e = truth.pose_error(
            &model.forward(&q).expect("model"),
            &truth.forward(&q).expect("truth"),
        );
        let pos = e.rows(0, axes).norm();
        let rest = if M > axes {
            e.rows(axes, M - axes).norm()
        } else {
            0.0
        };
        worst = (worst.0.max(pos), worst.1.max(rest));
    }
    worst
}
