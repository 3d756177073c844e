//! Monte Carlo tolerance analysis of any kind: machines drawn to tolerances given by
//! parameter name, each measured and calibrated by a [`KindScenario`]'s method, and the
//! percentiles of their held-out error over ALL machines drawn. A machine whose errors the
//! model refuses, that cannot be measured or calibrated, or with a target that fails after
//! calibration counts with an infinite error (shown as failed), never dropped.
//!
//! Machine i draws its errors from its own ChaCha8 stream (seed, stream i) and its noise
//! from seed + i, so a run is reproducible whatever the number of threads.

use pkcal_core::AnyMachine;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use super::{KindScenario, KindSimError, Layout, Method, run};
use crate::montecarlo::{Percentiles, Tolerance};

/// A batch of machines: a nominal machine and a tolerance per error parameter (in the
/// kind's parameter order; names resolved by the file reader).
#[derive(Debug, Clone, PartialEq)]
pub struct KindTolerances {
    /// The nominal machine.
    pub nominal: AnyMachine,
    /// One tolerance per error parameter.
    pub params: Vec<Tolerance>,
}

/// A Monte Carlo run: the scenario each machine goes through (its machine is replaced by
/// the drawn one; its instrument's seed by seed + i) and how many machines.
#[derive(Debug, Clone, PartialEq)]
pub struct KindMonteCarlo {
    /// The template scenario.
    pub scenario: KindScenario,
    /// Machines to draw.
    pub machines: usize,
    /// Seed of the run.
    pub seed: u64,
}

/// Percentiles over all machines, µm; `None` where the value is a failure (∞).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MachinePercentiles {
    /// Median.
    pub p50: Option<f64>,
    /// 95th percentile.
    pub p95: Option<f64>,
    /// 99th percentile.
    pub p99: Option<f64>,
    /// Largest.
    pub max: Option<f64>,
}

impl MachinePercentiles {
    fn of(values: &[f64]) -> Self {
        let p = Percentiles::of(&mut values.to_vec());
        let finite = |v: f64| v.is_finite().then_some(v);
        Self {
            p50: finite(p.p50),
            p95: finite(p.p95),
            p99: finite(p.p99),
            max: finite(p.max),
        }
    }
}

/// The outcome of [`run_montecarlo`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KindMonteCarloResult {
    /// The kind.
    pub kind: &'static str,
    /// The method.
    pub method: String,
    /// Machines drawn.
    pub machines: usize,
    /// Machines calibrated with every held-out target compensated.
    pub succeeded: usize,
    /// Drawn errors the model refused.
    pub invalid: usize,
    /// Machines whose measurement or calibration failed.
    pub not_calibrated: usize,
    /// Machines calibrated but with at least one target that failed after calibration.
    pub target_failures: usize,
    /// Per machine, the largest held-out position error before calibration, µm.
    pub before_max_um: MachinePercentiles,
    /// Per machine, the largest held-out position error after calibration, µm.
    pub after_max_um: MachinePercentiles,
    /// Per machine, the rms held-out position error after calibration, µm.
    pub after_rms_um: MachinePercentiles,
    /// Per machine (in draw order), the largest held-out position error after calibration,
    /// µm; `None` for a machine that failed (see the counts above).
    #[serde(skip)]
    pub machine_after_max_um: Vec<Option<f64>>,
}

impl KindMonteCarloResult {
    /// The share (0..1) of ALL machines drawn whose largest held-out error after
    /// calibration is within `spec_um`: a machine that failed (errors the model refuses,
    /// not calibrated, a target not compensated) is out of spec. 0 for no machines.
    #[must_use]
    pub fn share_within(&self, spec_um: f64) -> f64 {
        if self.machine_after_max_um.is_empty() {
            return 0.0;
        }
        let within = self
            .machine_after_max_um
            .iter()
            .filter(|m| m.is_some_and(|m| m <= spec_um))
            .count();
        within as f64 / self.machine_after_max_um.len() as f64
    }
}

/// One grid of a sweep and its Monte Carlo result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepRow {
    /// Counts per pose axis.
    pub grid: Vec<usize>,
    /// Poses measured per machine (the product of the counts).
    pub poses: usize,
    /// The run on this grid.
    pub result: KindMonteCarloResult,
}

/// [`run_montecarlo`] once per grid (each with its method), the same machines drawn for
/// every grid (same seed): how the error after calibration falls with the poses measured.
///
/// # Errors
/// The first error of [`run_montecarlo`].
pub fn run_sweep(
    t: &KindTolerances,
    mc: &KindMonteCarlo,
    grids: &[(Vec<usize>, Method)],
) -> Result<Vec<SweepRow>, KindSimError> {
    grids
        .iter()
        .map(|(counts, method)| {
            let mut one = mc.clone();
            one.scenario.plan.layout = Layout::Grid(counts.clone());
            one.scenario.method = *method;
            Ok(SweepRow {
                grid: counts.clone(),
                poses: counts.iter().product(),
                result: run_montecarlo(t, &one)?,
            })
        })
        .collect()
}

/// One machine: (before max, after max, after rms) µm, ∞ on failure, and its outcome.
type Machine = ([f64; 3], Outcome);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outcome {
    Ok,
    Invalid,
    NotCalibrated,
    TargetFailed,
}

fn one_machine(t: &KindTolerances, mc: &KindMonteCarlo, i: usize) -> Result<Machine, KindSimError> {
    let mut rng = ChaCha8Rng::seed_from_u64(mc.seed);
    rng.set_stream(i as u64);
    let params: Vec<f64> = t.params.iter().map(|d| d.draw(&mut rng)).collect();
    let failed = [f64::INFINITY; 3];
    let Ok(machine) = t.nominal.try_with_params(&params) else {
        return Ok((failed, Outcome::Invalid));
    };
    let mut s = mc.scenario.clone();
    s.machine = machine;
    s.sensor.seed = mc.seed.wrapping_add(i as u64);
    s.paths.clear();
    let r = run(&s)?;
    let held = &r.sets[0];
    let before = if held.before.failures.total() > 0 {
        f64::INFINITY
    } else {
        held.before.position.max
    };
    if r.calibration_failure.is_some() {
        return Ok(([before, f64::INFINITY, f64::INFINITY], Outcome::NotCalibrated));
    }
    if held.after.failures.total() > 0 {
        return Ok(([before, f64::INFINITY, f64::INFINITY], Outcome::TargetFailed));
    }
    let a = &held.after.position;
    Ok(([before, a.max, a.rms], Outcome::Ok))
}

/// Draws `mc.machines` machines to `t`, measures and calibrates each with the scenario's
/// method, and gives the percentiles over all of them (failures as ∞).
///
/// # Errors
/// [`KindSimError`] when the scenario does not fit the kind or its method does not apply.
pub fn run_montecarlo(t: &KindTolerances, mc: &KindMonteCarlo) -> Result<KindMonteCarloResult, KindSimError> {
    if t.params.len() != t.nominal.params().len() {
        return Err(KindSimError::Invalid(format!(
            "{} tolerances for {} error parameters",
            t.params.len(),
            t.nominal.params().len()
        )));
    }
    let machines: Vec<Machine> = (0..mc.machines)
        .into_par_iter()
        .map(|i| one_machine(t, mc, i))
        .collect::<Result<_, _>>()?;
    let column = |k: usize| machines.iter().map(|m| m.0[k]).collect::<Vec<f64>>();
    let count = |o: Outcome| machines.iter().filter(|m| m.1 == o).count();
    Ok(KindMonteCarloResult {
        kind: t.nominal.info().name,
        method: mc.scenario.method.label(),
        machines: mc.machines,
        succeeded: count(Outcome::Ok),
        invalid: count(Outcome::Invalid),
        not_calibrated: count(Outcome::NotCalibrated),
        target_failures: count(Outcome::TargetFailed),
        before_max_um: MachinePercentiles::of(&column(0)),
        after_max_um: MachinePercentiles::of(&column(1)),
        after_rms_um: MachinePercentiles::of(&column(2)),
        machine_after_max_um: column(1)
            .into_iter()
            .map(|v| v.is_finite().then_some(v))
            .collect(),
    })
}

#[cfg(test)]
mod tests;
