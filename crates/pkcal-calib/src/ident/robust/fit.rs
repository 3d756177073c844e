//! The identification with gross errors treated: tested and refused, left out and refitted,
//! or down-weighted by Huber's loss (iteratively reweighted least squares).

use pkcal_core::Kind;

use super::super::observation::Observation;
use super::super::problem::residuals_and_jacobian;
use super::super::solve::{Identified, identify};
use super::super::{IdentError, IdentOptions};
use super::{
    Gross, HUBER_K, HUBER_PASSES, MAX_DROPPED_FRACTION, ResidualTest, SCALE_FLOOR, blocks_of, huber_weight,
    mad_scale, residual_test, reweighted,
};

/// What to do with gross errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Treatment {
    /// Least squares; the gross errors are found as under [`Treatment::Drop`] (one at a
    /// time, the worst first, refitting in between: two blunders at once would otherwise
    /// make good neighbours look gross) and returned for the caller to refuse.
    #[default]
    Test,
    /// Leave the gross observations out and refit.
    Drop,
    /// Huber's loss by iteratively reweighted least squares (constant [`HUBER_K`] robust
    /// σ, the scissor's), from the least-squares fit.
    Huber,
}

/// An identification with its gross errors treated.
#[derive(Debug, Clone)]
pub struct Robust<K, const N: usize, const M: usize> {
    /// The final fit.
    pub identified: Identified<K>,
    /// The residual test at the final fit, over the observations it used (indices of the
    /// list given); under [`Treatment::Huber`] over every observation, unweighted: the
    /// gross errors the loss down-weighted.
    pub test: ResidualTest,
    /// Observations found gross one at a time and left out of the final fit
    /// ([`Treatment::Drop`] and [`Treatment::Test`]), in index order, each as the test
    /// found it in its round.
    pub dropped: Vec<Gross>,
    /// Huber's final weight of each observation (1 under the other treatments, 0 where
    /// dropped).
    pub weights: Vec<f64>,
    /// The observations of the final fit (without the dropped ones; σ divided by √w under
    /// Huber), for a held-out check of the same fit.
    pub observations: Vec<Observation<N, M>>,
    /// IRLS passes (Huber) or fit rounds (drop) used.
    pub passes: usize,
}

/// Identifies as [`identify`] and treats the gross errors as `treatment` says.
///
/// # Errors
/// As [`identify`], with indices of the list given.
pub fn identify_robust<K: Kind<N, M>, const N: usize, const M: usize>(
    start: &K,
    observations: &[Observation<N, M>],
    options: &IdentOptions,
    treatment: Treatment,
) -> Result<Robust<K, N, M>, IdentError> {
    match treatment {
        Treatment::Test | Treatment::Drop => drop_gross(start, observations, options),
        Treatment::Huber => huber(start, observations, options),
    }
}

/// The scissor's `--drop-outliers --loss huber`: the gross errors left out one at a time
/// as under [`Treatment::Drop`], then the observations kept fitted under Huber's loss as
/// under [`Treatment::Huber`] (what remains gross at that fit is down-weighted, not
/// refused). The same as [`identify_robust`] with [`Treatment::Huber`] on the observations
/// without the dropped ones, bit for bit, with indices of the list given.
///
/// # Errors
/// As [`identify`], with indices of the list given.
pub fn identify_drop_then_huber<K: Kind<N, M>, const N: usize, const M: usize>(
    start: &K,
    observations: &[Observation<N, M>],
    options: &IdentOptions,
) -> Result<Robust<K, N, M>, IdentError> {
    let dropped = drop_gross(start, observations, options)?;
    let kept: Vec<usize> = (0..observations.len())
        .filter(|i| dropped.weights[*i] > 0.0)
        .collect();
    let subset: Vec<Observation<N, M>> = kept.iter().map(|i| observations[*i].clone()).collect();
    let mut fit = huber(start, &subset, options).map_err(|e| renumber(e, &kept))?;
    for g in &mut fit.test.gross {
        g.index = kept[g.index];
    }
    for u in &mut fit.test.untestable {
        *u = kept[*u];
    }
    let mut weights = vec![0.0; observations.len()];
    for (i, w) in kept.iter().zip(&fit.weights) {
        weights[*i] = *w;
    }
    Ok(Robust {
        dropped: dropped.dropped,
        weights,
        passes: dropped.passes + fit.passes,
        ..fit
    })
}

/// An error's observation index mapped through `kept` (indices of the list given).
fn renumber(e: IdentError, kept: &[usize]) -> IdentError {
    match e {
        IdentError::Kinematics { index, source } => IdentError::Kinematics {
            index: kept.get(index).copied().unwrap_or(index),
            source,
        },
        IdentError::Observation { index, reason } => IdentError::Observation {
            index: kept.get(index).copied().unwrap_or(index),
            reason,
        },
        other => other,
    }
}

fn drop_gross<K: Kind<N, M>, const N: usize, const M: usize>(
    start: &K,
    observations: &[Observation<N, M>],
    options: &IdentOptions,
) -> Result<Robust<K, N, M>, IdentError> {
    let mut kept: Vec<usize> = (0..observations.len()).collect();
    let mut dropped: Vec<Gross> = Vec::new();
    let mut round = 0;
    loop {
        round += 1;
        let subset: Vec<Observation<N, M>> = kept.iter().map(|i| observations[*i].clone()).collect();
        let identified = identify(start, &subset, options).map_err(|e| renumber(e, &kept))?;
        let mut test = residual_test(&identified, &subset, options).map_err(|e| renumber(e, &kept))?;
        for g in &mut test.gross {
            g.index = kept[g.index];
        }
        for u in &mut test.untestable {
            *u = kept[*u];
        }
        let worst = test
            .gross
            .iter()
            .max_by(|a, b| (a.statistic / a.threshold).total_cmp(&(b.statistic / b.threshold)))
            .cloned();
        match worst {
            Some(w) if round <= max_rounds(observations.len()) => {
                kept.retain(|i| *i != w.index);
                dropped.push(w);
            }
            _ => {
                let mut weights = vec![0.0; observations.len()];
                for i in &kept {
                    weights[*i] = 1.0;
                }
                dropped.sort_by_key(|g| g.index);
                return Ok(Robust {
                    identified,
                    test,
                    dropped,
                    weights,
                    observations: subset,
                    passes: round,
                });
            }
        }
    }
}

/// Most observations left out, one a round: [`MAX_DROPPED_FRACTION`] of them, at least
/// one.
fn max_rounds(n: usize) -> usize {
    ((n as f64 * MAX_DROPPED_FRACTION) as usize).max(1)
}

/// Huber's weights of the observations at `machine`: from each observation's residual
/// norm ‖rᵢ/σᵢ‖ over the robust scale (the MAD of every row r/σ, floored at
/// [`SCALE_FLOOR`]).
fn huber_weights<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    observations: &[Observation<N, M>],
) -> Result<Vec<f64>, IdentError> {
    let theta = machine.params();
    let (r, _) = residuals_and_jacobian(machine, observations, &[], &theta, false)?;
    let scale = mad_scale(r.as_slice()).max(SCALE_FLOOR);
    Ok(blocks_of(observations)
        .iter()
        .map(|&(row, k)| huber_weight(r.rows(row, k).norm() / scale, HUBER_K))
        .collect())
}

fn huber<K: Kind<N, M>, const N: usize, const M: usize>(
    start: &K,
    observations: &[Observation<N, M>],
    options: &IdentOptions,
) -> Result<Robust<K, N, M>, IdentError> {
    let mut identified = identify(start, observations, options)?;
    let mut weights = vec![1.0; observations.len()];
    let mut used = observations.to_vec();
    let mut passes = 1;
    for _ in 0..HUBER_PASSES {
        let next = huber_weights(&identified.machine, observations)?;
        let change = next
            .iter()
            .zip(&weights)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        weights = next;
        if change < 1e-4 {
            break;
        }
        used = observations
            .iter()
            .zip(&weights)
            .map(|(o, w)| reweighted(o, *w))
            .collect();
        identified = identify(start, &used, options)?;
        passes += 1;
    }
    let test = residual_test(&identified, observations, options)?;
    Ok(Robust {
        identified,
        test,
        dropped: Vec::new(),
        weights,
        observations: used,
        passes,
    })
}
