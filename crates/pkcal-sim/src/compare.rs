//! Parametric, non-parametric and hybrid calibration side by side on the same simulated
//! measurements, judged at held-out targets by the physical machine.

use pkcal_calib::ComponentStats;
use pkcal_calib::identify::{IdentifyError, IdentifyOptions, Loss, identify};
use pkcal_calib::maps::{MapError, Method, Sample, Smoothing, fit_map};
use pkcal_core::compensation::{CompensationError, Outside, compensate, solve_model_pose};
use pkcal_core::{Command, KinematicsError, Mechanism, Scissor};

use crate::instrument::VirtualInstrument;
use crate::paths::{grid, random_targets_where};
use crate::physical::PhysicalMachine;
use crate::scenario::Scenario;

/// The layout of a comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareOptions {
    /// Measured grid: nx × ny over `region`.
    pub grid: (usize, usize),
    /// Region of the measured grid, [x0, x1], [y0, y1], mm.
    pub region: ([f64; 2], [f64; 2]),
    /// Held-out targets, drawn in `target_region`.
    pub targets: usize,
    /// Region of the held-out targets (inside the measured region), mm.
    pub target_region: ([f64; 2], [f64; 2]),
    /// Seed of the held-out targets.
    pub target_seed: u64,
}

impl Default for CompareOptions {
    fn default() -> Self {
        Self {
            grid: (21, 21),
            region: ([150.0, 550.0], [200.0, 400.0]),
            targets: 200,
            target_region: ([160.0, 540.0], [210.0, 390.0]),
            target_seed: 7,
        }
    }
}

/// The error left by each method at the held-out targets, µm (Euclidean).
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// No calibration: the ideal inverse kinematics.
    pub uncalibrated: ComponentStats,
    /// Parametric: the identified model's inverse kinematics.
    pub parametric: ComponentStats,
    /// Non-parametric: a map on the nominal model.
    pub nonparametric: ComponentStats,
    /// Hybrid: a map on the residuals of the identified model.
    pub hybrid: ComponentStats,
    /// Measured poses.
    pub measured: usize,
    /// Held-out targets.
    pub targets: usize,
    /// The identification's residual after the fit, µm rms.
    pub identified_rms_um: f64,
}

/// Why a comparison fails.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CompareError {
    /// The kinematics failed.
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    /// A map could not be built.
    #[error(transparent)]
    Map(#[from] MapError),
    /// The identification failed.
    #[error(transparent)]
    Identify(#[from] IdentifyError),
    /// A target could not be compensated.
    #[error(transparent)]
    Compensation(#[from] CompensationError),
    /// The layout gives no target inside every map's region.
    #[error("no held-out target lies inside the measured region")]
    NoTargets,
}

/// Runs the comparison of a scenario (its machine, unmodelled errors and instrument).
///
/// # Errors
/// [`CompareError`] naming what failed.
pub fn compare(scenario: &Scenario, options: &CompareOptions) -> Result<Comparison, CompareError> {
    let nominal = scenario.machine.to_nominal();
    let mut physical = PhysicalMachine::new(scenario.machine, scenario.unmodelled);
    let mut instrument = VirtualInstrument::new(scenario.instrument, scenario.seed);
    let (nx, ny) = options.grid;
    let mut samples = Vec::with_capacity(nx * ny);
    for p in grid(options.region.0, options.region.1, nx, ny) {
        if nominal.check_pose(&p).is_err() {
            continue;
        }
        let command = nominal.ideal_inverse(&p)?;
        // One move, one measurement: the instrument itself averages its R readings.
        samples.push(Sample {
            command,
            measured: instrument.measure(&physical.move_to(&command)?),
        });
    }
    let id = identify(
        &nominal,
        &samples,
        &IdentifyOptions {
            free: (0..13).collect(),
            frame: false,
            loss: Loss::L2,
        },
    )?;
    let identified: Scissor = id.machine;
    let (map_nominal, _) = fit_map(&nominal, &samples, Method::Bicubic, Smoothing::Auto)?;
    let (map_hybrid, _) = fit_map(&identified, &samples, Method::Bicubic, Smoothing::Auto)?;
    let (tx, ty) = options.target_region;
    let targets = random_targets_where(tx, ty, options.targets, options.target_seed, |p| {
        nominal.check_pose(p).is_ok()
            && solve_model_pose(&nominal, &map_nominal, p, Outside::Refuse).is_ok()
            && solve_model_pose(&identified, &map_hybrid, p, Outside::Refuse).is_ok()
    });
    if targets.is_empty() {
        return Err(CompareError::NoTargets);
    }
    let mut run = |commands: &[Command<2>]| -> Result<ComponentStats, CompareError> {
        let mut errors = Vec::with_capacity(commands.len());
        for (q, p) in commands.iter().zip(&targets) {
            errors.push((physical.move_to(q)? - p).norm() * 1e3);
        }
        Ok(ComponentStats::of(errors))
    };
    let ideal: Vec<Command<2>> = targets
        .iter()
        .map(|p| nominal.ideal_inverse(p))
        .collect::<Result<_, _>>()?;
    let parametric: Vec<Command<2>> = targets
        .iter()
        .map(|p| identified.inverse(p))
        .collect::<Result<_, _>>()?;
    let nonparametric: Vec<Command<2>> = targets
        .iter()
        .map(|p| compensate(&nominal, &map_nominal, p, Outside::Refuse))
        .collect::<Result<_, _>>()?;
    let hybrid: Vec<Command<2>> = targets
        .iter()
        .map(|p| compensate(&identified, &map_hybrid, p, Outside::Refuse))
        .collect::<Result<_, _>>()?;
    Ok(Comparison {
        uncalibrated: run(&ideal)?,
        parametric: run(&parametric)?,
        nonparametric: run(&nonparametric)?,
        hybrid: run(&hybrid)?,
        measured: samples.len(),
        targets: targets.len(),
        identified_rms_um: id.rms_after_um,
    })
}
