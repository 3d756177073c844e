//! Monte Carlo tolerance analysis: how accurate is a batch of machines built to given
//! tolerances, before and after a non-parametric calibration, and how many poses must be
//! measured.
//!
//! Each machine draws its errors from its own random stream (ChaCha8, stream = machine
//! index), so the result is the same whatever the number of threads.

use pkcal_calib::maps::{GridFitter, GridLambda, MapError};
use pkcal_core::compensation::{CompensationError, Outside, compensate};
use pkcal_core::nalgebra::DMatrix;
use pkcal_core::{ErrorParams, Geometry, Mechanism, Pose, Scissor};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

use crate::paths::{grid, line};

/// The distribution of one error parameter over a batch of machines.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Tolerance {
    /// Always zero.
    #[default]
    Exact,
    /// Normal with mean 0 and this standard deviation.
    Normal(f64),
    /// Uniform within ± this half-width.
    Uniform(f64),
}

impl Tolerance {
    pub(crate) fn draw(self, rng: &mut ChaCha8Rng) -> f64 {
        match self {
            Tolerance::Exact => 0.0,
            Tolerance::Normal(s) => Normal::new(0.0, s).map_or(0.0, |n| n.sample(rng)),
            Tolerance::Uniform(h) => h * (2.0 * rng.random::<f64>() - 1.0),
        }
    }
}

/// A batch of machines: the nominal geometry and a tolerance per error parameter, in the
/// order of [`pkcal_core::scissor::PARAM_NAMES`].
#[derive(Debug, Clone, PartialEq)]
pub struct Tolerances {
    /// The nominal geometry.
    pub geometry: Geometry,
    /// One tolerance per error parameter.
    pub params: [Tolerance; 13],
}

/// The layout and instrument of a Monte Carlo run.
#[derive(Debug, Clone, PartialEq)]
pub struct MonteCarloOptions {
    /// Machines to draw.
    pub machines: usize,
    /// Measured grid nx × ny over `region`.
    pub grid: (usize, usize),
    /// Region of the measured grid, mm.
    pub region: ([f64; 2], [f64; 2]),
    /// Held-out targets per machine, drawn in `target_region`.
    pub targets: usize,
    /// Region of the held-out targets, mm.
    pub target_region: ([f64; 2], [f64; 2]),
    /// Instrument noise per axis, µm.
    pub noise_um: f64,
    /// Seed of the whole run.
    pub seed: u64,
}

impl Default for MonteCarloOptions {
    fn default() -> Self {
        Self {
            machines: 100,
            grid: (21, 21),
            region: ([150.0, 550.0], [200.0, 400.0]),
            targets: 200,
            target_region: ([160.0, 540.0], [210.0, 390.0]),
            noise_um: 0.0,
            seed: 1,
        }
    }
}

/// Percentiles of an error distribution, µm, and how many values they cover.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Percentiles {
    /// Number of values.
    pub count: usize,
    /// Mean.
    pub mean: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

impl Percentiles {
    /// Percentiles of `values` (sorted in place), nearest-rank; all zero with a count of 0
    /// when there are none.
    #[must_use]
    pub fn of(values: &mut [f64]) -> Self {
        if values.is_empty() {
            return Self::default();
        }
        values.sort_unstable_by(f64::total_cmp);
        let at = |q: f64| values[((q * values.len() as f64).ceil() as usize).clamp(1, values.len()) - 1];
        Self {
            count: values.len(),
            mean: values.iter().sum::<f64>() / values.len() as f64,
            p50: at(0.50),
            p95: at(0.95),
            p99: at(0.99),
            max: values[values.len() - 1],
        }
    }
}

/// Why a machine could not be calibrated, counted over a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MachineFailures {
    /// Drawn errors that do not describe a machine (the model refuses them).
    pub invalid: usize,
    /// A measured pose the machine cannot reach (its links cannot close there).
    pub unmeasurable: usize,
}

impl MachineFailures {
    /// All of them.
    #[must_use]
    pub fn total(&self) -> usize {
        self.invalid + self.unmeasurable
    }
}

/// Why a held-out target has no error after calibration, counted over a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TargetFailures {
    /// On a machine that could not be calibrated.
    pub machine_not_calibrated: usize,
    /// Its solution lies outside the measured map (refused).
    pub outside_map: usize,
    /// The compensation did not converge.
    pub no_convergence: usize,
    /// The real machine cannot reach the compensated command, or the target region gave
    /// no admissible target after 1000 draws per target.
    pub unreachable: usize,
}

impl TargetFailures {
    /// All of them.
    #[must_use]
    pub fn total(&self) -> usize {
        self.machine_not_calibrated + self.outside_map + self.no_convergence + self.unreachable
    }

    fn add(&mut self, other: &Self) {
        self.machine_not_calibrated += other.machine_not_calibrated;
        self.outside_map += other.outside_map;
        self.no_convergence += other.no_convergence;
        self.unreachable += other.unreachable;
    }
}

/// The result of one machine.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MachineResult {
    /// Errors at the held-out targets before calibration, µm (every target the real
    /// machine reaches with the ideal command).
    pub before_um: Vec<f64>,
    /// After, µm (every target compensated).
    pub after_um: Vec<f64>,
    /// The targets without an error after calibration, by cause.
    pub failures: TargetFailures,
    /// Why the machine could not be calibrated, if it could not.
    pub not_calibrated: Option<MachineFailure>,
}

/// Why one machine could not be calibrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MachineFailure {
    /// See [`MachineFailures::invalid`].
    Invalid,
    /// See [`MachineFailures::unmeasurable`].
    Unmeasurable,
}

/// The result of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct MonteCarloResult {
    /// Machines drawn.
    pub machines: usize,
    /// Machines calibrated.
    pub calibrated: usize,
    /// Machines not calibrated, by cause.
    pub machine_failures: MachineFailures,
    /// Held-out targets drawn, over all machines (calibrated or not).
    pub targets: usize,
    /// Targets without an error after calibration, by cause.
    pub target_failures: TargetFailures,
    /// Errors before calibration over every target drawn that the real machine reaches.
    pub before: Percentiles,
    /// Errors after calibration over every target compensated.
    pub after: Percentiles,
    /// The largest error after calibration of each machine drawn, µm, in machine order;
    /// `None` for a machine not calibrated or with a target that could not be compensated.
    pub machine_max_after_um: Vec<Option<f64>>,
}

impl MonteCarloResult {
    /// Share of all machines drawn whose largest error after calibration is within
    /// `spec_um`: a machine not calibrated, or with a target it could not compensate, is
    /// not within spec.
    #[must_use]
    pub fn share_within(&self, spec_um: f64) -> f64 {
        if self.machine_max_after_um.is_empty() {
            return 0.0;
        }
        let within = self
            .machine_max_after_um
            .iter()
            .filter(|m| m.is_some_and(|m| m <= spec_um))
            .count();
        within as f64 / self.machine_max_after_um.len() as f64
    }
}

/// Why a run has no result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MonteCarloError {
    /// No machine could be calibrated: there are no statistics after calibration.
    #[error(
        "none of the {machines} machines could be calibrated ({} with errors the model refuses, {} that cannot reach a measured pose): the tolerances are too wide for this geometry",
        failures.invalid,
        failures.unmeasurable
    )]
    NoMachineCalibrated {
        /// Machines drawn.
        machines: usize,
        /// Why, by cause.
        failures: MachineFailures,
    },
    /// The measured grid cannot carry a map.
    #[error("the measured grid: {0}")]
    Grid(#[from] MapError),
}

/// The drawn machine `index`, from its own stream.
fn draw_machine(
    t: &Tolerances,
    o: &MonteCarloOptions,
    index: usize,
) -> (Result<Scissor, MachineFailure>, ChaCha8Rng) {
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    rng.set_stream(index as u64);
    let mut e = [0.0; 13];
    for (k, tol) in t.params.iter().enumerate() {
        e[k] = tol.draw(&mut rng);
    }
    let real = Scissor::new(t.geometry, ErrorParams::from_array(e)).map_err(|_| MachineFailure::Invalid);
    (real, rng)
}

/// The measured grid's errors e = p_measured − p (noise included) of `real`.
fn measure_grid(
    real: &Scissor,
    o: &MonteCarloOptions,
    poses: &[Pose<2>],
    rng: &mut ChaCha8Rng,
) -> Option<[DMatrix<f64>; 2]> {
    let nominal = real.to_nominal();
    let noise = (o.noise_um > 0.0)
        .then(|| Normal::new(0.0, o.noise_um * 1e-3).ok())
        .flatten();
    let (nx, ny) = o.grid;
    let mut z = [DMatrix::zeros(ny, nx), DMatrix::zeros(ny, nx)];
    for (k, p) in poses.iter().enumerate() {
        let q = nominal.ideal_inverse(p).ok()?;
        let mut m = real.forward(&q).ok()?;
        if let Some(n) = &noise {
            m.x += n.sample(rng);
            m.y += n.sample(rng);
        }
        let err = m - p;
        z[0][(k / nx, k % nx)] = err.x;
        z[1][(k / nx, k % nx)] = err.y;
    }
    Some(z)
}

/// The held-out targets of a machine: drawn uniformly in the target region, keeping those
/// in the nominal workspace (which does not depend on the machine's errors).
fn draw_targets(o: &MonteCarloOptions, nominal: &Scissor, rng: &mut ChaCha8Rng) -> Vec<Pose<2>> {
    let (tx, ty) = o.target_region;
    let mut out = Vec::with_capacity(o.targets);
    let mut draws = 0;
    while out.len() < o.targets && draws < 1000 * o.targets {
        draws += 1;
        let p = Pose::<2>::new(
            tx[0] + (tx[1] - tx[0]) * rng.random::<f64>(),
            ty[0] + (ty[1] - ty[0]) * rng.random::<f64>(),
        );
        if nominal.check_pose(&p).is_ok() {
            out.push(p);
        }
    }
    out
}

/// Draws, measures, calibrates and evaluates machine `index`; every target drawn is
/// accounted for, in the errors or in the failures.
fn one_machine(
    t: &Tolerances,
    o: &MonteCarloOptions,
    fitter: &GridFitter,
    poses: &[Pose<2>],
    index: usize,
) -> MachineResult {
    let (real, mut rng) = draw_machine(t, o, index);
    let nominal =
        Scissor::new(t.geometry, ErrorParams::default()).unwrap_or_else(|_| unreachable!("a valid geometry"));
    let mut result = MachineResult::default();
    let real = match real {
        Ok(r) => r,
        Err(cause) => {
            result.not_calibrated = Some(cause);
            result.failures.machine_not_calibrated = o.targets;
            return result;
        }
    };
    let field = measure_grid(&real, o, poses, &mut rng).map(|z| {
        let lambda = if o.noise_um > 0.0 {
            fitter.choose(&z)
        } else {
            GridLambda { x: 0.0, y: 0.0 }
        };
        fitter.field(&fitter.smooth(&z, lambda).0)
    });
    let targets = draw_targets(o, &nominal, &mut rng);
    result.failures.unreachable += o.targets - targets.len();
    if field.is_none() {
        result.not_calibrated = Some(MachineFailure::Unmeasurable);
    }
    for p in &targets {
        let reached = |q: &pkcal_core::Command<2>| real.forward(q).ok().map(|r| (r - p).norm() * 1e3);
        let before = nominal.ideal_inverse(p).ok().and_then(|q| reached(&q));
        if let Some(b) = before {
            result.before_um.push(b);
        }
        let Some(field) = &field else {
            result.failures.machine_not_calibrated += 1;
            continue;
        };
        match compensate(&nominal, field, p, Outside::Refuse) {
            Ok(q) => match reached(&q) {
                Some(a) => result.after_um.push(a),
                None => result.failures.unreachable += 1,
            },
            Err(CompensationError::OutsideRegion { .. }) => result.failures.outside_map += 1,
            Err(CompensationError::NoConvergence { .. }) => result.failures.no_convergence += 1,
            Err(_) => result.failures.unreachable += 1,
        }
    }
    result
}

/// Runs the Monte Carlo analysis on the current rayon pool; `tick` is called once per
/// machine (for a progress bar).
///
/// # Errors
/// [`MonteCarloError::NoMachineCalibrated`] when no machine could be calibrated.
pub fn run(
    t: &Tolerances,
    o: &MonteCarloOptions,
    tick: &(dyn Fn() + Sync),
) -> Result<MonteCarloResult, MonteCarloError> {
    let (nx, ny) = o.grid;
    let xs: Vec<f64> = line(&Pose::<1>::new(o.region.0[0]), &Pose::<1>::new(o.region.0[1]), nx)
        .iter()
        .map(|p| p.x)
        .collect();
    let ys: Vec<f64> = line(&Pose::<1>::new(o.region.1[0]), &Pose::<1>::new(o.region.1[1]), ny)
        .iter()
        .map(|p| p.x)
        .collect();
    let fitter = GridFitter::new(&xs, &ys)?;
    let poses = grid(o.region.0, o.region.1, nx, ny);
    let results: Vec<MachineResult> = (0..o.machines)
        .into_par_iter()
        .map(|i| {
            let r = one_machine(t, o, &fitter, &poses, i);
            tick();
            r
        })
        .collect();
    let summary = summarise(results, o);
    if summary.calibrated == 0 {
        return Err(MonteCarloError::NoMachineCalibrated {
            machines: o.machines,
            failures: summary.machine_failures,
        });
    }
    Ok(summary)
}

fn summarise(results: Vec<MachineResult>, o: &MonteCarloOptions) -> MonteCarloResult {
    let mut before = Vec::with_capacity(o.machines * o.targets);
    let mut after = Vec::with_capacity(o.machines * o.targets);
    let mut machine_max_after_um = Vec::with_capacity(o.machines);
    let mut machine_failures = MachineFailures::default();
    let mut target_failures = TargetFailures::default();
    for m in results {
        match m.not_calibrated {
            Some(MachineFailure::Invalid) => machine_failures.invalid += 1,
            Some(MachineFailure::Unmeasurable) => machine_failures.unmeasurable += 1,
            None => {}
        }
        let complete = m.not_calibrated.is_none() && m.failures.total() == 0;
        machine_max_after_um.push(complete.then(|| m.after_um.iter().copied().fold(0.0, f64::max)));
        target_failures.add(&m.failures);
        before.extend(m.before_um);
        after.extend(m.after_um);
    }
    MonteCarloResult {
        machines: o.machines,
        calibrated: o.machines - machine_failures.total(),
        machine_failures,
        targets: o.machines * o.targets,
        target_failures,
        before: Percentiles::of(&mut before),
        after: Percentiles::of(&mut after),
        machine_max_after_um,
    }
}

#[cfg(test)]
mod tests;
