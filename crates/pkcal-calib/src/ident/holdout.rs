//! The held-out guard of an identification: fit without every fifth observation and
//! compare, at those, the refitted model's prediction with the starting model's. A model
//! that predicts unseen observations worse than the start would make the machine worse.

use super::observation::Observation;
use super::problem::residuals_and_jacobian;
use super::{IdentError, IdentOptions, identify};
use pkcal_core::Kind;

/// The weighted RMS residual (r/σ, dimensionless) at the held-out observations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldOut {
    /// How many observations were held out.
    pub held: usize,
    /// RMS of r/σ at them for the model fitted to the others.
    pub fitted_rms: f64,
    /// RMS of r/σ at them for the starting model.
    pub start_rms: f64,
}

/// Fewest observations kept for the fit before the guard runs (below it: `None`).
pub const HOLDOUT_MIN_TRAIN: usize = 10;

fn weighted_rms<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    observations: &[Observation<N, M>],
) -> Result<f64, IdentError> {
    let theta = machine.params();
    let (r, _) = residuals_and_jacobian(machine, observations, &[], &theta, false)?;
    Ok((r.norm_squared() / r.len().max(1) as f64).sqrt())
}

/// Identifies from the observations whose index is not a multiple of five and evaluates
/// both models at the others; `None` when fewer than [`HOLDOUT_MIN_TRAIN`] remain to fit.
///
/// # Errors
/// As [`identify`]; indices in a kinematic error are those of the list given.
pub fn held_out_check<K: Kind<N, M>, const N: usize, const M: usize>(
    start: &K,
    observations: &[Observation<N, M>],
    options: &IdentOptions,
) -> Result<Option<HeldOut>, IdentError> {
    let (mut train, mut held, mut train_index) = (Vec::new(), Vec::new(), Vec::new());
    for (i, o) in observations.iter().enumerate() {
        if i % 5 == 0 {
            held.push(o.clone());
        } else {
            train.push(o.clone());
            train_index.push(i);
        }
    }
    if train.len() < HOLDOUT_MIN_TRAIN || held.is_empty() {
        return Ok(None);
    }
    let fitted = identify(start, &train, options).map_err(|e| match e {
        IdentError::Kinematics { index, source } => IdentError::Kinematics {
            index: train_index[index],
            source,
        },
        other => other,
    })?;
    let renumber = |e: IdentError| match e {
        IdentError::Kinematics { index, source } => IdentError::Kinematics {
            index: 5 * index,
            source,
        },
        other => other,
    };
    Ok(Some(HeldOut {
        held: held.len(),
        fitted_rms: weighted_rms(&fitted.machine, &held).map_err(renumber)?,
        start_rms: weighted_rms(start, &held).map_err(renumber)?,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use pkcal_core::{Command, LinearDelta, Mechanism, Pose};

    #[test]
    fn a_fit_to_noise_free_data_predicts_held_out_probes_better_than_the_start() {
        let nominal = <LinearDelta as Kind<3, 3>>::default_machine();
        let info = <LinearDelta as Kind<3, 3>>::INFO;
        let mut p = vec![0.0; info.params.len()];
        p[info.param_index("endstop_a").expect("param")] = 0.4;
        p[info.param_index("radius_b").expect("param")] = -0.2;
        let real = nominal.try_with_params(&p).expect("valid");
        let b = nominal.pose_bounds();
        let z0 = b[2][0] + 5.0;
        let obs: Vec<Observation<3, 3>> = (0..40)
            .map(|k| {
                let t = f64::from(k) * 2.399_963;
                let r = 0.6 * b[0][1] * (f64::from(k) / 40.0).sqrt();
                let target = Pose::<3>::new(r * t.cos(), r * t.sin(), z0);
                let q: Command<3> = nominal.ideal_inverse(&target).expect("inside");
                let measured = real.forward(&q).expect("reachable");
                Observation::partial_pose(q, measured, &[2], 0.01)
            })
            .collect();
        let h = held_out_check(&nominal, &obs, &IdentOptions::default())
            .expect("fits")
            .expect("enough observations");
        assert_eq!(h.held, 8);
        assert!(h.start_rms > 1.0, "{h:?}");
        assert!(h.fitted_rms < 1e-4 * h.start_rms, "{h:?}");
    }
}
