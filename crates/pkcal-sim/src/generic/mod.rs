//! The simulation of any registered kind ([`AnyMachine`]): a real machine with errors, a
//! virtual instrument (σ per pose axis, optionally measuring only some axes, as a bed probe
//! measures `z` alone), a measurement plan, a calibration method, seeded held-out targets and
//! straight paths in pose space. [`run`] measures the plan on the real machine, calibrates,
//! and gives the error before and after calibration at the targets and along the paths,
//! per pose axis (µm, or degrees for angles) and for the position norm (µm). A target or a
//! calibration that fails is counted by cause, never skipped.
//!
//! The scissor's own simulation ([`crate::scenario`]) is the paper's and stays as it is.

mod bed;
mod distances;
mod montecarlo;
mod result;
mod run;

use pkcal_core::{AnyMachine, KindInfo};

pub use bed::{BedResult, BedWarp};
pub use montecarlo::{
    KindMonteCarlo, KindMonteCarloResult, KindTolerances, MachinePercentiles, SweepRow, run_montecarlo,
    run_sweep,
};
pub use result::{AxisStats, ErrorSummary, Failures, KindResult, SetResult};
pub use run::{KindSimError, MethodOutcome, compare_methods, run};

/// The virtual instrument of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseSensor {
    /// σ per pose axis, in the axis's unit (mm, degrees); 0 reads that axis exactly.
    pub sigma: Vec<f64>,
    /// Which pose axes are measured (a probe: only `z`); the others are not read.
    pub measured: Vec<bool>,
    /// Readings averaged per measured pose (≥ 1).
    pub repeats: u32,
    /// Seed of the noise (ChaCha8).
    pub seed: u64,
}

impl PoseSensor {
    /// An instrument measuring every pose axis of `info` with σ `sigma_um`·1e-3 in each
    /// axis's unit (mm on positions; on angles 1 µm counts as 0.001°), one reading a pose.
    #[must_use]
    pub fn uniform(info: &KindInfo, sigma_um: f64, seed: u64) -> Self {
        let m = info.pose_axes.len();
        Self {
            sigma: vec![sigma_um * 1e-3; m],
            measured: vec![true; m],
            repeats: 1,
            seed,
        }
    }

    /// Whether every pose axis is measured.
    #[must_use]
    pub fn is_full(&self) -> bool {
        self.measured.iter().all(|m| *m)
    }
}

/// Where the measured poses are.
#[derive(Debug, Clone, PartialEq)]
pub enum Layout {
    /// A rectilinear grid: `counts[k]` values along pose axis k (at most M counts; the
    /// remaining axes at the centre of the region).
    Grid(Vec<usize>),
    /// `count` seeded random admissible poses in the region.
    Random {
        /// How many poses.
        count: usize,
        /// Seed of the draw.
        seed: u64,
    },
}

/// The measurement plan: a layout inside a region of the pose space.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The layout.
    pub layout: Layout,
    /// `[min, max]` per pose axis (axis units); `None`: the kind's workspace bounding box,
    /// shrunk about its centre (by steps of 2 %) until every grid pose is admissible.
    pub region: Option<Vec<[f64; 2]>>,
}

/// The fitted field of a compensation map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapKind {
    /// A tensor-product cubic spline on the plan's grid (`bicubic` in 2-D, tricubic in 3-D).
    Bicubic,
    /// A polyharmonic RBF with a linear tail, any layout.
    Rbf,
}

impl MapKind {
    /// The name used in scenario files (`bicubic`, `rbf`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            MapKind::Bicubic => "bicubic",
            MapKind::Rbf => "rbf",
        }
    }
}

/// How the scenario calibrates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// A compensation map of the measured errors over the nominal model (kinds with at
    /// most 3 pose axes, every axis measured).
    Map(MapKind),
    /// Parametric: identify the error parameters, then command the identified model's
    /// real inverse kinematics.
    Identify,
    /// Identify, then a map of the residual errors over the identified model.
    Hybrid(MapKind),
}

impl Method {
    /// A label: `map (bicubic)`, `identify`, `hybrid (rbf)`.
    #[must_use]
    pub fn label(self) -> String {
        match self {
            Method::Map(k) => format!("map ({})", k.name()),
            Method::Identify => "identify".to_owned(),
            Method::Hybrid(k) => format!("hybrid (identify + {} map)", k.name()),
        }
    }
}

/// A straight path in pose space, `points` evenly spaced poses from `from` to `to` (both
/// included; axis units).
#[derive(Debug, Clone, PartialEq)]
pub struct PosePath {
    /// Its name.
    pub name: String,
    /// The first pose.
    pub from: Vec<f64>,
    /// The last pose.
    pub to: Vec<f64>,
    /// How many poses (≥ 2).
    pub points: usize,
}

/// A simulation of any kind.
#[derive(Debug, Clone, PartialEq)]
pub struct KindScenario {
    /// The scenario's name.
    pub name: String,
    /// The real machine (its errors are the truth the calibration must find).
    pub machine: AnyMachine,
    /// The instrument.
    pub sensor: PoseSensor,
    /// The measurement plan.
    pub plan: Plan,
    /// The calibration method.
    pub method: Method,
    /// Held-out targets: seeded random poses in the plan's region shrunk to 90 % about its
    /// centre (a map is only claimed inside what was measured), each at least 5 mm inside
    /// the nominal workspace along every position axis.
    pub targets: usize,
    /// Seed of the targets.
    pub target_seed: u64,
    /// Paths.
    pub paths: Vec<PosePath>,
    /// Distances measured between pairs of effector positions (a caliper on a printed
    /// object, a gauge block), used by identification; `None`: none.
    pub distances: Option<DistancePlan>,
    /// A warped bed under the probes (`None`: the bed is the plane z = 0).
    pub bed: Option<BedWarp>,
}

/// Distances between pairs of effector positions, each measured with σ `sigma_mm`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DistancePlan {
    /// Pairs: seeded random admissible poses of the plan's region, taken two by two.
    pub count: usize,
    /// σ of one measured distance, mm (> 0).
    pub sigma_mm: f64,
    /// Seed of the pairs and of the noise.
    pub seed: u64,
}

impl KindScenario {
    /// The default scenario of a kind: its default machine with a deterministic set of
    /// errors (each parameter ±0.5–1.5 of its typical error), the kind's defaults for the
    /// instrument, plan and method (see [`default_setup`]), 200 targets.
    #[must_use]
    pub fn default_of(info: &KindInfo) -> Option<Self> {
        let nominal = AnyMachine::default_of(info)?;
        let errors: Vec<f64> = info
            .params
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
                sign * p.typical * (0.5 + 0.5 * (i % 3) as f64)
            })
            .collect();
        let machine = nominal.try_with_params(&errors).ok()?;
        let (sensor, plan, method) = default_setup(info);
        Some(Self {
            name: format!("{}-default", info.name),
            machine,
            sensor,
            plan,
            method,
            targets: 200,
            target_seed: 3,
            paths: Vec::new(),
            distances: None,
            bed: None,
        })
    }
}

/// A kind's default instrument, plan and method: σ = 10 µm on every position axis (on angles
/// 0.002°, a good tracker), every axis measured; a bicubic grid map (7 per axis; 7×7×4 in 3-D: a spline needs 4 nodes an axis) for kinds
/// of at most 3 pose axes; 60 random poses and identification for larger poses (no grid
/// exists beyond 3-D; a scenario may ask for an rbf or hybrid map instead).
#[must_use]
pub fn default_setup(info: &KindInfo) -> (PoseSensor, Plan, Method) {
    use pkcal_core::kind::Unit;
    let m = info.pose_axes.len();
    let sigma = info
        .pose_axes
        .iter()
        .map(|a| if a.unit == Unit::Millimetre { 0.010 } else { 0.002 })
        .collect();
    let sensor = PoseSensor {
        sigma,
        measured: vec![true; m],
        repeats: 1,
        seed: 1,
    };
    if m <= pkcal_core::field::MAX_GRID_DIMENSION {
        let counts = if m == 3 { vec![7, 7, 4] } else { vec![7; m] };
        let plan = Plan {
            layout: Layout::Grid(counts),
            region: None,
        };
        (sensor, plan, Method::Map(MapKind::Bicubic))
    } else {
        let plan = Plan {
            layout: Layout::Random { count: 60, seed: 2 },
            region: None,
        };
        (sensor, plan, Method::Identify)
    }
}
