//! A simulation scenario (a real machine, an instrument, target paths) and its run: the
//! paper's simulation (section 3.4 and Table 1; spec section 5).

use pkcal_calib::{ErrorStats, correct};
use pkcal_core::{Command, KinematicsError, Mechanism, Pose, Scissor};

use crate::instrument::{Instrument, VirtualInstrument};
use crate::paths::{filled_parallel, line, line_parallel};
use crate::physical::{PhysicalMachine, Unmodelled};

/// The error component that the paper reports for a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// |x_actual − x_target|.
    X,
    /// |y_actual − y_target|.
    Y,
}

impl Axis {
    /// `"x"` or `"y"`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Axis::X => "x",
            Axis::Y => "y",
        }
    }
}

/// A straight path of targets.
#[derive(Debug, Clone, PartialEq)]
pub struct PathSpec {
    /// The path's name in reports.
    pub name: String,
    /// First point, mm.
    pub from: Pose<2>,
    /// Last point, mm.
    pub to: Pose<2>,
    /// Number of evenly spaced points, ends included.
    pub points: usize,
    /// The component reported for this path.
    pub axis: Axis,
}

impl PathSpec {
    /// The targets of the path.
    #[must_use]
    pub fn targets(&self) -> Vec<Pose<2>> {
        if self.points <= CHUNK {
            line(&self.from, &self.to, self.points)
        } else {
            line_parallel(&self.from, &self.to, self.points)
        }
    }
}

/// A simulation: the real machine (its nominal model is what the controller uses), the
/// instrument, its seed, and the paths to calibrate.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The scenario's name.
    pub name: String,
    /// The real machine, errors included.
    pub machine: Scissor,
    /// Errors of the real machine that no parameter describes.
    pub unmodelled: Unmodelled,
    /// The instrument that measures the real machine.
    pub instrument: Instrument,
    /// Seed of the instrument's noise.
    pub seed: u64,
    /// The paths of targets.
    pub paths: Vec<PathSpec>,
}

impl Scenario {
    /// The built-in scenario "paper-2015" (spec section 5).
    #[must_use]
    pub fn paper_2015() -> Self {
        Self {
            name: "paper-2015".into(),
            machine: Scissor::paper_2015(),
            unmodelled: Unmodelled::default(),
            instrument: Instrument::default(),
            seed: 1,
            paths: vec![
                PathSpec {
                    name: "x".into(),
                    from: Pose::<2>::new(150.0, 300.0),
                    to: Pose::<2>::new(550.0, 300.0),
                    points: 41,
                    axis: Axis::X,
                },
                PathSpec {
                    name: "y".into(),
                    from: Pose::<2>::new(350.0, 200.0),
                    to: Pose::<2>::new(350.0, 400.0),
                    points: 41,
                    axis: Axis::Y,
                },
            ],
        }
    }
}

impl Scenario {
    /// The built-in comparison scenario "compare-2015": the paper's real machine measured
    /// with a 5 µm instrument, with an elastic sag of 30 µm at the far end of the workspace
    /// and a rail waviness of 10 µm amplitude and 300 mm wavelength.
    #[must_use]
    pub fn compare_2015() -> Self {
        Self {
            name: "compare-2015".into(),
            unmodelled: Unmodelled {
                sag_mm: 0.03,
                straightness_amplitude_mm: 0.01,
                straightness_wavelength_mm: 300.0,
                ..Unmodelled::default()
            },
            instrument: Instrument {
                noise_um: 5.0,
                repeats: 1,
            },
            ..Self::paper_2015()
        }
    }
}

/// One row of the paper's Table 1: position error of the end effector, µm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperRow {
    /// The path (`"x"`: along x, `"y"`: along y).
    pub path: &'static str,
    /// Before calibration: max, min, mean, µm.
    pub before: [f64; 3],
    /// After calibration: max, min, mean, µm.
    pub after: [f64; 3],
}

/// The paper's Table 1 (Li et al. 2015), quoted so that reports can show it beside ours.
pub const PAPER_TABLE_1: [PaperRow; 2] = [
    PaperRow {
        path: "x",
        before: [472.0, 192.3, 255.4],
        after: [0.36068, 0.12362, 0.17200],
    },
    PaperRow {
        path: "y",
        before: [3778.4, 3778.4, 3778.4],
        after: [11.3, 11.3, 11.3],
    },
];

/// What can stop a simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimulationError {
    /// A path point outside the workspace, found before anything runs.
    #[error("path `{path}`, point {index} (x = {x}, y = {y}): {source}")]
    OutsideWorkspace {
        /// The path's name.
        path: String,
        /// The point's index in the path, from 0.
        index: usize,
        /// The point, mm.
        x: f64,
        /// The point, mm.
        y: f64,
        /// The limit it breaks.
        source: KinematicsError,
    },
    /// A kinematics failure while running a point.
    #[error("path `{path}`, point {index} (x = {x}, y = {y}): {source}")]
    Kinematics {
        /// The path's name.
        path: String,
        /// The point's index, from 0.
        index: usize,
        /// The point, mm.
        x: f64,
        /// The point, mm.
        y: f64,
        /// What failed.
        source: KinematicsError,
    },
}

/// The calibration of one path.
#[derive(Debug, Clone, PartialEq)]
pub struct PathResult {
    /// The path's name.
    pub name: String,
    /// The component reported for it.
    pub axis: Axis,
    /// The targets, mm.
    pub targets: Vec<Pose<2>>,
    /// The compensated commands, mm.
    pub commands: Vec<Command<2>>,
    /// True error at the ideal command, actual − target, mm.
    pub before: Vec<Pose<2>>,
    /// True error at the compensated command, mm.
    pub after: Vec<Pose<2>>,
    /// Statistics of `before`, µm.
    pub before_um: ErrorStats,
    /// Statistics of `after`, µm.
    pub after_um: ErrorStats,
}

/// The result of [`simulate`].
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationResult {
    /// The scenario's name.
    pub scenario: String,
    /// Correction steps made per point.
    pub iterations: usize,
    /// The instrument used.
    pub instrument: Instrument,
    /// One result per path, in the scenario's order.
    pub paths: Vec<PathResult>,
}

/// Runs the paper's simulation: for each target of each path, command the ideal inverse
/// kinematics on the real machine, measure it with the virtual instrument, correct
/// (`iterations` steps, re-measuring after each), and record the true error before and
/// after. Errors are the real machine's true errors (not the instrument's readings).
///
/// Targets are independent of each other, so long paths run in parallel in fixed chunks of
/// [`CHUNK`] points, each with its own instrument stream (seeded from the scenario's seed,
/// the path and the chunk): the result does not depend on the number of threads. A machine
/// with backlash remembers its last move, so its paths run in order on one stream.
///
/// # Errors
/// [`SimulationError::OutsideWorkspace`] for the first path point outside the workspace
/// (checked before anything runs), or a kinematics failure naming the first point.
pub fn simulate(scenario: &Scenario, iterations: usize) -> Result<SimulationResult, SimulationError> {
    let path_targets: Vec<Vec<Pose<2>>> = scenario.paths.iter().map(PathSpec::targets).collect();
    let nominal = scenario.machine.to_nominal();
    for (spec, targets) in scenario.paths.iter().zip(&path_targets) {
        check_targets(&nominal, spec, targets)?;
    }
    let paths = scenario
        .paths
        .iter()
        .zip(path_targets)
        .enumerate()
        .map(|(k, (spec, targets))| simulate_path(scenario, k, spec, targets, iterations))
        .collect::<Result<_, _>>()?;
    Ok(SimulationResult {
        scenario: scenario.name.clone(),
        iterations,
        instrument: scenario.instrument,
        paths,
    })
}

/// Points per chunk of a parallel path run.
pub const CHUNK: usize = 4096;

fn check_targets(nominal: &Scissor, spec: &PathSpec, targets: &[Pose<2>]) -> Result<(), SimulationError> {
    use rayon::prelude::*;
    let outside = |p: &Pose<2>| nominal.check_pose(p).is_err();
    // The first failing point; on long paths found in parallel (`position_first` keeps the
    // lowest index). Short paths stay on this thread: waking the pool costs more than them.
    let first = if targets.len() <= CHUNK {
        targets.iter().position(outside)
    } else {
        targets.par_iter().position_first(outside)
    };
    let Some(index) = first else {
        return Ok(());
    };
    let p = targets[index];
    match nominal.check_pose(&p) {
        Err(source) => Err(SimulationError::OutsideWorkspace {
            path: spec.name.clone(),
            index,
            x: p.x,
            y: p.y,
            source,
        }),
        Ok(()) => Ok(()),
    }
}

/// The instrument stream of chunk `chunk` of path `path` (SplitMix64 finaliser of the three).
fn chunk_seed(seed: u64, path: usize, chunk: usize) -> u64 {
    let mut z = seed
        ^ (path as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (chunk as u64).wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Where a run of consecutive targets writes its commands and true errors (before, after).
struct RunOut<'a> {
    commands: &'a mut [Command<2>],
    before: &'a mut [Pose<2>],
    after: &'a mut [Pose<2>],
}

fn simulate_path(
    scenario: &Scenario,
    path: usize,
    spec: &PathSpec,
    targets: Vec<Pose<2>>,
    iterations: usize,
) -> Result<PathResult, SimulationError> {
    let n = targets.len();
    let (mut commands, mut before, mut after) = if n <= CHUNK {
        (
            vec![Command::<2>::zeros(); n],
            vec![Pose::<2>::zeros(); n],
            vec![Pose::<2>::zeros(); n],
        )
    } else {
        (
            filled_parallel(Command::<2>::zeros(), n),
            filled_parallel(Pose::<2>::zeros(), n),
            filled_parallel(Pose::<2>::zeros(), n),
        )
    };
    let run_chunk = |chunk: usize, points: &[Pose<2>], out: RunOut<'_>| {
        let instrument = VirtualInstrument::new(scenario.instrument, chunk_seed(scenario.seed, path, chunk));
        run_points(scenario, instrument, points, iterations, out).map_err(|(offset, source)| {
            let p = points[offset];
            SimulationError::Kinematics {
                path: spec.name.clone(),
                index: chunk * CHUNK + offset,
                x: p.x,
                y: p.y,
                source,
            }
        })
    };
    let stateful = scenario.unmodelled.backlash_mm.iter().any(|b| *b != 0.0);
    if stateful || n <= CHUNK {
        let out = RunOut {
            commands: &mut commands,
            before: &mut before,
            after: &mut after,
        };
        run_chunk(0, &targets, out)?;
    } else {
        use rayon::prelude::*;
        // Every chunk runs; the first failure by index is reported, as a serial run would.
        let results: Vec<Result<(), SimulationError>> = targets
            .par_chunks(CHUNK)
            .zip(commands.par_chunks_mut(CHUNK))
            .zip(before.par_chunks_mut(CHUNK).zip(after.par_chunks_mut(CHUNK)))
            .enumerate()
            .map(|(c, ((points, commands), (before, after)))| {
                run_chunk(
                    c,
                    points,
                    RunOut {
                        commands,
                        before,
                        after,
                    },
                )
            })
            .collect();
        results.into_iter().collect::<Result<(), _>>()?;
    }
    let (before_um, after_um) = if n <= CHUNK {
        (ErrorStats::of(&before), ErrorStats::of(&after))
    } else {
        rayon::join(|| ErrorStats::of(&before), || ErrorStats::of(&after))
    };
    Ok(PathResult {
        name: spec.name.clone(),
        axis: spec.axis,
        before_um: before_um.scaled(1e3),
        after_um: after_um.scaled(1e3),
        targets,
        commands,
        before,
        after,
    })
}

/// Runs consecutive targets on one physical machine and instrument, writing into `out`
/// (as long as `targets`); a failure gives the offset of its target.
fn run_points(
    scenario: &Scenario,
    mut instrument: VirtualInstrument,
    targets: &[Pose<2>],
    iterations: usize,
    out: RunOut<'_>,
) -> Result<(), (usize, KinematicsError)> {
    let real = &scenario.machine;
    let nominal = real.to_nominal();
    let mut physical = PhysicalMachine::new(*real, scenario.unmodelled);
    for (offset, target) in targets.iter().enumerate() {
        let (command, before, after) = run_point(
            (&nominal, real),
            &mut physical,
            &mut instrument,
            target,
            iterations,
        )
        .map_err(|e| (offset, e))?;
        out.commands[offset] = command;
        out.before[offset] = before - target;
        out.after[offset] = after - target;
    }
    Ok(())
}

/// One target: the ideal command, `iterations` corrections (each measured first), and the
/// true poses at the ideal command and at the final one. The two models are the nominal model (what the controller computes with) and the real one (that
/// of `physical`, for its limits). Shared with [`simulate_summary`].
fn run_point(
    (nominal, real): (&Scissor, &Scissor),
    physical: &mut PhysicalMachine,
    instrument: &mut VirtualInstrument,
    target: &Pose<2>,
    iterations: usize,
) -> Result<(Command<2>, Pose<2>, Pose<2>), KinematicsError> {
    let ideal = nominal.ideal_inverse(target)?;
    let (mut command, mut before) = (ideal, None);
    for _ in 0..iterations {
        real.check_command(&command)?;
        let truth = physical.move_to(&command)?;
        before.get_or_insert(truth);
        command = correct(nominal, &ideal, &command, &instrument.measure(&truth))?;
    }
    real.check_command(&command)?;
    let before = match before {
        Some(p) => p,
        None => physical.move_to(&ideal)?,
    };
    Ok((command, before, physical.move_to(&command)?))
}

mod summary;
pub use summary::{PathSummary, SimulationSummary, simulate_summary};

#[cfg(test)]
mod tests;
