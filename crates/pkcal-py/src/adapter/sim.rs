//! Simulation: `pkcal simulate`, its scenario and overrides, and its `--json` object.

use pkcal_calib::{ComponentSummary, ErrorSummary};
use pkcal_sim::{Scenario, SimulationSummary};
use serde_json::{Value, json};

use super::{Failure, chain, finite};

/// What a simulation overrides in its scenario (the CLI's `--noise-um`, `--repeats`,
/// `--seed`); `None` keeps the scenario's value.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Overrides {
    /// Instrument noise per axis, µm.
    pub noise_um: Option<f64>,
    /// Readings averaged per measurement.
    pub repeats: Option<u32>,
    /// Seed of the instrument's noise.
    pub seed: Option<u64>,
}

/// The scenario of a file's text (or the built-in paper-2015) with the overrides.
///
/// # Errors
/// [`Failure::Format`] for a bad file, [`Failure::Argument`] for a bad override.
pub fn load_scenario(source: Option<(&str, &str)>, o: &Overrides) -> Result<Scenario, Failure> {
    let mut scenario = match source {
        None => Scenario::paper_2015(),
        Some((file, text)) => pkcal_io::parse_scenario(file, text).map_err(|e| Failure::Format(chain(&e)))?,
    };
    if let Some(noise) = o.noise_um {
        if !(noise.is_finite() && noise >= 0.0) {
            return Err(Failure::Argument(format!(
                "noise_um={noise}: the noise must be a finite number ≥ 0 (µm)"
            )));
        }
        scenario.instrument.noise_um = noise;
    }
    if let Some(r) = o.repeats {
        if r < 1 {
            return Err(Failure::Argument(format!(
                "repeats={r}: at least one reading is needed"
            )));
        }
        scenario.instrument.repeats = r;
    }
    if let Some(seed) = o.seed {
        scenario.seed = seed;
    }
    Ok(scenario)
}

/// Runs the simulation and returns `pkcal simulate --json`'s object.
///
/// # Errors
/// [`Failure::Simulation`] naming the scenario and the failing point.
pub fn simulate(scenario: &Scenario, iterations: usize) -> Result<Value, Failure> {
    let result = pkcal_sim::simulate_summary(scenario, iterations)
        .map_err(|e| Failure::Simulation(format!("scenario `{}`: {}", scenario.name, chain(&e))))?;
    to_json(&result)
}

/// The built-in scenario as a scenario file.
#[must_use]
pub fn builtin_scenario_toml() -> String {
    pkcal_io::scenario_to_toml(&Scenario::paper_2015())
}

fn stats_json(s: &ComponentSummary) -> Result<Value, Failure> {
    Ok(json!({
        "max": finite("max", s.max)?, "min": finite("min", s.min)?,
        "mean": finite("mean", s.mean)?, "rms": finite("rms", s.rms)?,
    }))
}

fn error_stats_json(s: &ErrorSummary) -> Result<Value, Failure> {
    Ok(json!({ "x": stats_json(&s.x)?, "y": stats_json(&s.y)?, "norm": stats_json(&s.norm)? }))
}

fn to_json(r: &SimulationSummary) -> Result<Value, Failure> {
    let paths = r
        .paths
        .iter()
        .map(|p| {
            Ok(json!({
                "name": p.name, "axis": p.axis.name(), "points": p.points,
                "before_um": error_stats_json(&p.before_um)?, "after_um": error_stats_json(&p.after_um)?,
            }))
        })
        .collect::<Result<Vec<_>, Failure>>()?;
    Ok(json!({ "scenario": r.scenario, "iterations": r.iterations, "paths": paths }))
}

/// The layout of a plan of measurement poses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Layout {
    /// An nx × ny grid over the region, row by row (x fastest).
    Grid(usize, usize),
    /// n seeded random poses in the region.
    Random(usize, u64),
}

/// Measurement poses inside the workspace (at least `margin` mm inside), as `pkcal plan
/// --grid | --random`: row-major (n, 2) x, y in mm.
///
/// # Errors
/// [`Failure::Argument`] for a bad layout, region or margin, or a region without poses.
pub fn plan(
    machine: &super::Machine,
    layout: Layout,
    region: Option<([f64; 2], [f64; 2])>,
    margin: f64,
) -> Result<Vec<f64>, Failure> {
    use pkcal_core::{Mechanism, Pose};
    let m = super::maps::two_d(machine)?;
    let g = m.geometry();
    let (rx, ry) = region.unwrap_or((g.x_range(), g.y_range()));
    if !(rx.iter().chain(&ry).all(|v| v.is_finite()) && rx[0] < rx[1] && ry[0] < ry[1]) {
        return Err(Failure::Argument(format!(
            "region=({}, {}, {}, {}): expected four finite numbers X0 < X1, Y0 < Y1 (mm)",
            rx[0], rx[1], ry[0], ry[1]
        )));
    }
    if !(margin.is_finite() && margin >= 0.0) {
        return Err(Failure::Argument(format!(
            "margin={margin}: must be a finite number ≥ 0 (mm)"
        )));
    }
    let admissible = |p: &Pose<2>| {
        [
            (0.0, 0.0),
            (margin, 0.0),
            (-margin, 0.0),
            (0.0, margin),
            (0.0, -margin),
        ]
        .iter()
        .all(|(dx, dy)| m.check_pose(&Pose::<2>::new(p.x + dx, p.y + dy)).is_ok())
    };
    let poses: Vec<Pose<2>> = match layout {
        Layout::Grid(nx, ny) if nx >= 2 && ny >= 2 => {
            super::kind_sim::grid_size(&[nx, ny])?;
            pkcal_sim::paths::grid(rx, ry, nx, ny)
                .into_iter()
                .filter(|p| admissible(p))
                .collect()
        }
        Layout::Grid(nx, ny) => {
            return Err(Failure::Argument(format!(
                "grid=({nx}, {ny}): expected whole numbers of at least 2 each, e.g. (21, 21)"
            )));
        }
        Layout::Random(n, seed) => {
            super::kind_sim::random_size(n)?;
            let poses = pkcal_sim::paths::random_targets_where(rx, ry, n, seed, admissible);
            if poses.len() != n {
                return Err(Failure::Argument(format!(
                    "region: only {} of {n} random poses fall inside the workspace (margin {} mm) after {} draws",
                    poses.len(),
                    super::kinematics::number(margin),
                    n.saturating_mul(1000)
                )));
            }
            poses
        }
    };
    if poses.is_empty() {
        return Err(Failure::Argument(format!(
            "region: no pose of the plan lies inside the workspace (margin {} mm)",
            super::kinematics::number(margin)
        )));
    }
    Ok(poses.iter().flat_map(|p| [p.x, p.y]).collect())
}

/// The virtual instrument, as `pkcal measure --commands`: each command checked, run on the
/// real machine (without unmodelled errors) and read `repeats` times with Gaussian noise of
/// `noise_um` µm per axis, seeded by `seed`. Row-major (n·repeats, 2) readings, mm, the
/// readings of one command together.
///
/// # Errors
/// [`Failure::Argument`] for a bad noise or repeat count, [`Failure::Kinematics`] naming the
/// first command that is inadmissible or cannot be run.
pub fn measure(
    machine: &super::Machine,
    commands: numpy::ndarray::ArrayView2<'_, f64>,
    noise_um: f64,
    repeats: u32,
    seed: u64,
) -> Result<Vec<f64>, Failure> {
    use pkcal_core::{Command, Kind, Mechanism, Scissor};
    use pkcal_sim::{Instrument, PhysicalMachine, Unmodelled, VirtualInstrument};
    super::kind_sim::check_measure_args(noise_um, repeats, commands.nrows())?;
    let real = super::maps::two_d(machine)?;
    let fail = |k: usize, q: &Command<2>, e: &dyn std::error::Error| {
        super::kind_sim::command_failure(<Scissor as Kind<2, 2>>::INFO, k, q, e)
    };
    let jobs: Vec<Command<2>> = (0..commands.nrows())
        .map(|k| Command::<2>::new(commands[[k, 0]], commands[[k, 1]]))
        .collect();
    for (k, q) in jobs.iter().enumerate() {
        real.check_command(q).map_err(|e| fail(k, q, &e))?;
    }
    let mut instrument = VirtualInstrument::new(Instrument { noise_um, repeats: 1 }, seed);
    let mut physical = PhysicalMachine::new(*real, Unmodelled::default());
    let mut readings = Vec::with_capacity(2 * jobs.len() * repeats as usize);
    for (k, q) in jobs.iter().enumerate() {
        let truth = physical.move_to(q).map_err(|e| fail(k, q, &e))?;
        for _ in 0..repeats {
            let measured = instrument.measure(&truth);
            readings.extend_from_slice(&[
                finite("a measured coordinate", measured.x)?,
                finite("a measured coordinate", measured.y)?,
            ]);
        }
    }
    Ok(readings)
}
