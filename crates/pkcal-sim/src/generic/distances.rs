//! Distances in a simulated survey: a caliper on a printed object, a gauge block. Each is
//! the distance between the real machine's effector positions (the first min(M, 3) pose
//! coordinates, as identification compares them) at two nominal commands, plus N(0, σ).

use pkcal_calib::ident::Observation;
use pkcal_core::{Kind, Pose};

use super::DistancePlan;
use crate::survey::{PoseBox, PoseInstrument, random};

/// The measured distances of `plan`, and how many pairs the real machine could not reach.
/// Pairs are seeded random poses of `region`, kept when `admissible`, taken two by two.
pub(super) fn measure_distances<K: Kind<N, M>, const N: usize, const M: usize>(
    plan: &DistancePlan,
    region: &PoseBox<M>,
    (real, nominal): (&K, &K),
    admissible: impl Fn(&Pose<M>) -> bool,
) -> (Vec<Observation<N, M>>, usize) {
    let ends = random(region, 2 * plan.count, plan.seed, admissible);
    let mut caliper = PoseInstrument::<1>::new(&Pose::<1>::new(plan.sigma_mm), plan.seed ^ CALIPER_STREAM);
    let mut missed = plan.count - ends.len() / 2;
    let mut observations = Vec::with_capacity(plan.count);
    for pair in ends.chunks_exact(2) {
        let reached = |p: &Pose<M>| {
            let q = nominal.ideal_inverse(p).ok()?;
            real.forward(&q).ok().map(|t| (q, t))
        };
        let (Some((from, a)), Some((to, b))) = (reached(&pair[0]), reached(&pair[1])) else {
            missed += 1;
            continue;
        };
        let truth = position_distance(&a, &b);
        observations.push(Observation::Distance {
            from,
            to,
            distance: caliper.read(&Pose::<1>::new(truth)).x,
            sigma: plan.sigma_mm,
        });
    }
    (observations, missed)
}

/// Separates the caliper's noise stream from the pairs' draw with the same seed.
const CALIPER_STREAM: u64 = 0x5eed_d157;

/// |a − b| over the first min(M, 3) coordinates, mm.
fn position_distance<const M: usize>(a: &Pose<M>, b: &Pose<M>) -> f64 {
    (0..M.min(3)).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use pkcal_core::{LinearDelta, Mechanism};

    #[test]
    fn noise_free_distances_are_those_between_the_real_positions() {
        let nominal = LinearDelta::kossel_plus_2017();
        let mut errors = vec![0.0; nominal.param_names().len()];
        errors[0] = 0.4;
        errors[9] = -1.2;
        let real = nominal.with_params(&errors);
        let plan = DistancePlan {
            count: 5,
            sigma_mm: 0.0, // read exactly (the caliper draws no noise at σ = 0)
            seed: 9,
        };
        let region: PoseBox<3> = [[-60.0, 60.0], [-60.0, 60.0], [0.0, 100.0]];
        let (obs, missed) = measure_distances(&plan, &region, (&real, &nominal), |_| true);
        assert_eq!((obs.len(), missed), (5, 0));
        for o in &obs {
            let Observation::Distance {
                from, to, distance, ..
            } = o
            else {
                panic!("a distance");
            };
            let (a, b) = (
                real.forward(from).expect("reached"),
                real.forward(to).expect("reached"),
            );
            assert!((distance - (a - b).norm()).abs() < 1e-12);
            // Commanded to nominal positions: not the real ones.
            let n = nominal.forward(from).expect("reached");
            assert!((n - a).norm() > 1e-3);
        }
    }
}
