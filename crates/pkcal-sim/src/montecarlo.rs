//! Monte Carlo tolerance analysis: how accurate is a batch of machines built to given
//! tolerances, before and after a non-parametric calibration, and how many poses must be
//! measured.
//!
//! Each machine draws its errors from its own random stream (ChaCha8, stream = machine
//! index), so the result is the same whatever the number of threads.

use pkcal_calib::maps::{GridFitter, GridLambda};
use pkcal_core::compensation::{Outside, compensate};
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
    fn draw(self, rng: &mut ChaCha8Rng) -> f64 {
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

/// Percentiles of an error distribution, µm.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Percentiles {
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
    /// Percentiles of `values` (sorted in place), nearest-rank.
    #[must_use]
    pub fn of(values: &mut [f64]) -> Self {
        if values.is_empty() {
            return Self::default();
        }
        values.sort_unstable_by(f64::total_cmp);
        let at = |q: f64| values[((q * values.len() as f64).ceil() as usize).clamp(1, values.len()) - 1];
        Self {
            p50: at(0.50),
            p95: at(0.95),
            p99: at(0.99),
            max: values[values.len() - 1],
        }
    }
}

/// The result of one machine.
#[derive(Debug, Clone, PartialEq)]
pub struct MachineResult {
    /// Errors at the held-out targets before calibration, µm.
    pub before_um: Vec<f64>,
    /// After, µm.
    pub after_um: Vec<f64>,
}

/// The result of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct MonteCarloResult {
    /// Machines calibrated.
    pub machines: usize,
    /// Machines whose errors made a measured pose or a target unreachable (left out).
    pub failed: usize,
    /// Errors over all machines and targets before calibration.
    pub before: Percentiles,
    /// After.
    pub after: Percentiles,
    /// The largest error after calibration of each machine, µm, in machine order.
    pub machine_max_after_um: Vec<f64>,
}

impl MonteCarloResult {
    /// Share of the calibrated machines whose largest error after calibration is within
    /// `spec_um`.
    #[must_use]
    pub fn share_within(&self, spec_um: f64) -> f64 {
        if self.machine_max_after_um.is_empty() {
            return 0.0;
        }
        self.machine_max_after_um
            .iter()
            .filter(|m| **m <= spec_um)
            .count() as f64
            / self.machine_max_after_um.len() as f64
    }
}

/// Draws, measures, calibrates and evaluates machine `index`; `None` when its errors put a
/// measured pose or a target out of reach.
fn one_machine(
    t: &Tolerances,
    o: &MonteCarloOptions,
    fitter: &GridFitter,
    poses: &[Pose<2>],
    index: usize,
) -> Option<MachineResult> {
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    rng.set_stream(index as u64);
    let mut e = [0.0; 13];
    for (k, tol) in t.params.iter().enumerate() {
        e[k] = tol.draw(&mut rng);
    }
    let real = Scissor::new(t.geometry, ErrorParams::from_array(e)).ok()?;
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
            m.x += n.sample(&mut rng);
            m.y += n.sample(&mut rng);
        }
        let err = m - p;
        z[0][(k / nx, k % nx)] = err.x;
        z[1][(k / nx, k % nx)] = err.y;
    }
    let lambda = if noise.is_some() {
        fitter.choose(&z)
    } else {
        GridLambda { x: 0.0, y: 0.0 }
    };
    let field = fitter.field(&fitter.smooth(&z, lambda).0);
    let (tx, ty) = o.target_region;
    let mut before_um = Vec::with_capacity(o.targets);
    let mut after_um = Vec::with_capacity(o.targets);
    let mut draws = 0;
    while after_um.len() < o.targets && draws < 100 * o.targets {
        draws += 1;
        let p = Pose::<2>::new(
            tx[0] + (tx[1] - tx[0]) * rng.random::<f64>(),
            ty[0] + (ty[1] - ty[0]) * rng.random::<f64>(),
        );
        if nominal.check_pose(&p).is_err() {
            continue;
        }
        let Ok(q) = compensate(&nominal, &field, &p, Outside::Refuse) else {
            continue;
        };
        let q0 = nominal.ideal_inverse(&p).ok()?;
        before_um.push((real.forward(&q0).ok()? - p).norm() * 1e3);
        after_um.push((real.forward(&q).ok()? - p).norm() * 1e3);
    }
    (after_um.len() == o.targets).then_some(MachineResult { before_um, after_um })
}

/// Runs the Monte Carlo analysis on the current rayon pool; `tick` is called once per
/// machine (for a progress bar).
///
/// # Panics
/// Never on input: a machine whose errors are out of reach is counted as failed.
pub fn run(t: &Tolerances, o: &MonteCarloOptions, tick: &(dyn Fn() + Sync)) -> MonteCarloResult {
    let (nx, ny) = o.grid;
    let xs: Vec<f64> = line(&Pose::<1>::new(o.region.0[0]), &Pose::<1>::new(o.region.0[1]), nx)
        .iter()
        .map(|p| p.x)
        .collect();
    let ys: Vec<f64> = line(&Pose::<1>::new(o.region.1[0]), &Pose::<1>::new(o.region.1[1]), ny)
        .iter()
        .map(|p| p.x)
        .collect();
    let fitter = GridFitter::new(&xs, &ys);
    let poses = grid(o.region.0, o.region.1, nx, ny);
    let results: Vec<Option<MachineResult>> = (0..o.machines)
        .into_par_iter()
        .map(|i| {
            let r = one_machine(t, o, &fitter, &poses, i);
            tick();
            r
        })
        .collect();
    let mut before = Vec::with_capacity(o.machines * o.targets);
    let mut after = Vec::with_capacity(o.machines * o.targets);
    let mut machine_max_after_um = Vec::with_capacity(o.machines);
    let mut failed = 0;
    for r in results {
        match r {
            Some(m) => {
                machine_max_after_um.push(m.after_um.iter().copied().fold(0.0, f64::max));
                before.extend(m.before_um);
                after.extend(m.after_um);
            }
            None => failed += 1,
        }
    }
    MonteCarloResult {
        machines: machine_max_after_um.len(),
        failed,
        before: Percentiles::of(&mut before),
        after: Percentiles::of(&mut after),
        machine_max_after_um,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tolerances() -> Tolerances {
        let mut params = [Tolerance::Exact; 13];
        params[0] = Tolerance::Normal(0.05);
        params[1] = Tolerance::Normal(0.05);
        params[2] = Tolerance::Uniform(2.0);
        params[3] = Tolerance::Uniform(2.0);
        for p in &mut params[7..13] {
            *p = Tolerance::Normal(0.05);
        }
        Tolerances {
            geometry: Geometry::paper_2015(),
            params,
        }
    }

    fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
    }

    #[test]
    fn same_result_with_one_and_two_threads() {
        let o = MonteCarloOptions {
            machines: 24,
            targets: 50,
            noise_um: 3.0,
            ..MonteCarloOptions::default()
        };
        let t = tolerances();
        let one = pool(1).install(|| run(&t, &o, &|| {}));
        let two = pool(2).install(|| run(&t, &o, &|| {}));
        assert_eq!(one, two);
        assert_eq!(one.machines + one.failed, 24);
    }

    #[test]
    fn calibration_brings_every_machine_within_a_micrometre_noise_free() {
        let o = MonteCarloOptions {
            machines: 20,
            targets: 50,
            ..MonteCarloOptions::default()
        };
        let r = run(&tolerances(), &o, &|| {});
        assert_eq!(r.failed, 0);
        assert!(r.before.p50 > 100.0, "{r:?}");
        assert!(r.after.max < 1.0, "{r:?}");
        assert_eq!(r.share_within(1.0), 1.0);
        assert!(r.before.p50 <= r.before.p95 && r.before.p95 <= r.before.p99 && r.before.p99 <= r.before.max);
    }

    #[test]
    fn percentiles_by_nearest_rank() {
        let mut v: Vec<f64> = (1..=100).map(f64::from).collect();
        let p = Percentiles::of(&mut v);
        assert_eq!((p.p50, p.p95, p.p99, p.max), (50.0, 95.0, 99.0, 100.0));
    }
}
