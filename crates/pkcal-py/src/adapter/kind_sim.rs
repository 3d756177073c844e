//! Simulation, plans and the virtual instrument of every kind through pkcal's generic
//! layers (`pkcal_sim::generic`, `pkcal_sim::survey`), as the CLI's `simulate`, `scenario
//! --kind`, `plan` and `measure` do for a scenario or machine of another kind than the
//! scissor (the scissor's own paths are in [`super::sim`]).

use numpy::ndarray::ArrayView2;
use pkcal_core::kind::Unit;
use pkcal_core::{Command, Kind, KindInfo, Pose};
use pkcal_sim::generic::{KindScenario, run};
use pkcal_sim::survey::{PoseBox, PoseInstrument, admissible_with_margin, grid, measure as read_all, random};
use serde_json::Value;

use super::sim::Overrides;
use super::{Failure, Machine, chain, finite, with_mechanism};

/// The most values along one side of a grid, and the most poses of a plan (the CLI's
/// `--grid` limits).
pub const MAX_GRID_SIDE: usize = 1000;
/// The most poses of a grid plan.
pub const MAX_POSES: usize = 1_000_000;
/// The most readings of one `measure` call (commands × repeats): more would be refused
/// only when the memory runs out, which aborts the interpreter.
pub const MAX_READINGS: usize = 100_000_000;
/// The most poses of a random plan (the CLI's `--random` limit): more would be refused
/// only when the memory runs out, which aborts the interpreter.
pub const MAX_RANDOM_POSES: usize = MAX_POSES;

/// The scenario of a file's text when it names a `kind` (`None`: a scissor scenario of
/// the paper's layout), with the overrides applied as `pkcal simulate` applies them.
///
/// # Errors
/// [`Failure::Format`] for a bad file, [`Failure::Argument`] for a bad override or
/// `iterations` other than 1 (a kind scenario compensates by a Newton solve).
pub fn load(
    file: &str,
    text: &str,
    o: &Overrides,
    iterations: usize,
) -> Result<Option<KindScenario>, Failure> {
    if pkcal_io::kind_scenario::scenario_kind(text).is_none() {
        return Ok(None);
    }
    let mut s =
        pkcal_io::kind_scenario::parse_kind_scenario(file, text).map_err(|e| Failure::Format(chain(&e)))?;
    if iterations != 1 {
        return Err(Failure::Argument(format!(
            "iterations={iterations}: correction steps are the scissor paper's method; a {} scenario compensates by a Newton solve (leave iterations out)",
            s.machine.info().name
        )));
    }
    if let Some(noise) = o.noise_um {
        if !(noise.is_finite() && noise >= 0.0) {
            return Err(Failure::Argument(format!(
                "noise_um={noise}: the noise must be a finite number ≥ 0 (µm)"
            )));
        }
        // µm on positions; on angles 1 µm counts as 0.001° (as the CLI's `--noise-um`).
        s.sensor.sigma.iter_mut().for_each(|v| *v = noise * 1e-3);
    }
    if let Some(r) = o.repeats {
        if r < 1 {
            return Err(Failure::Argument(format!(
                "repeats={r}: at least one reading is needed"
            )));
        }
        s.sensor.repeats = r;
    }
    if let Some(seed) = o.seed {
        s.sensor.seed = seed;
    }
    Ok(Some(s))
}

/// Runs a kind scenario and returns the object `pkcal simulate --json` prints for it.
///
/// # Errors
/// [`Failure::Simulation`] naming the scenario, with pkcal's reason.
pub fn simulate(s: &KindScenario) -> Result<Value, Failure> {
    let r = run(s).map_err(|e| Failure::Simulation(format!("scenario `{}`: {}", s.name, chain(&e))))?;
    serde_json::to_value(&r).map_err(|e| Failure::Simulation(format!("scenario `{}`: {e}", s.name)))
}

/// The commented default scenario of a kind, as `pkcal scenario --kind KIND`.
///
/// # Errors
/// [`Failure::Argument`] for an unknown kind (pkcal's message listing the known ones).
pub fn default_scenario_toml(kind: &str) -> Result<String, Failure> {
    let info = pkcal_core::find_kind(kind).map_err(|e| Failure::Argument(format!("kind={kind:?}: {e}")))?;
    let s = KindScenario::default_of(info)
        .ok_or_else(|| Failure::Argument(format!("kind={kind:?}: no default scenario")))?;
    Ok(pkcal_io::kind_scenario::kind_scenario_to_toml(&s))
}

/// The layout of a plan of any kind.
#[derive(Debug, Clone, PartialEq)]
pub enum KindLayout {
    /// Counts along the first pose axes (2 or 3 of them), the others at the region's centre.
    Grid(Vec<usize>),
    /// n seeded random poses.
    Random(usize, u64),
}

/// Measurement poses of any kind, as `pkcal plan --machine M --grid | --random`: row-major
/// (n, M) in the pose axes' units. `region` gives `[min, max]` of the leading pose axes
/// (pairs, flat), the others the kind's workspace bounding box.
///
/// # Errors
/// [`Failure::Argument`] for a bad layout, region or margin, or a plan without poses.
pub fn plan(
    machine: &Machine,
    layout: &KindLayout,
    region: Option<&[f64]>,
    margin: f64,
) -> Result<Vec<f64>, Failure> {
    with_mechanism!(machine, m => plan_kind(m, layout, region, margin))
}

fn positions<const M: usize>(info: &KindInfo) -> [bool; M] {
    core::array::from_fn(|k| info.pose_axes.get(k).is_some_and(|a| a.unit == Unit::Millimetre))
}

fn parse_region<const M: usize>(
    given: &[f64],
    bounds: PoseBox<M>,
    names: &[&str],
) -> Result<PoseBox<M>, Failure> {
    let shown: Vec<String> = given.iter().map(f64::to_string).collect();
    let form: Vec<String> = names.iter().map(|n| format!("{n}0, {n}1")).collect();
    let bad = |why: &str| {
        Failure::Argument(format!(
            "region=({}): {why}; expected ({}) or a leading part, in the axes' units",
            shown.join(", "),
            form.join(", ")
        ))
    };
    if given.len() % 2 != 0 || !(2..=2 * M).contains(&given.len()) || !given.iter().all(|v| v.is_finite()) {
        return Err(bad("expected pairs of finite numbers"));
    }
    let mut region = bounds;
    for (k, pair) in given.chunks(2).enumerate() {
        if pair[0] >= pair[1] {
            return Err(bad(&format!("needs {0}0 < {0}1", names[k])));
        }
        region[k] = [pair[0], pair[1]];
    }
    Ok(region)
}

fn check_grid(counts: &[usize], info: &KindInfo, m: usize) -> Result<(), Failure> {
    let shown: Vec<String> = counts.iter().map(usize::to_string).collect();
    let text = shown.join(", ");
    if !(2..=3).contains(&counts.len()) || counts.iter().any(|n| *n < 2) {
        return Err(Failure::Argument(format!(
            "grid=({text}): expected (nx, ny) or (nx, ny, nz) with whole numbers of at least 2 each, e.g. (6, 6, 4)"
        )));
    }
    if counts.len() > m {
        let names: Vec<&str> = info.pose_names().collect();
        return Err(Failure::Argument(format!(
            "grid=({text}): a {} pose has {m} axes ({})",
            info.name,
            names.join(", ")
        )));
    }
    grid_size(counts)
}

/// Refuses a grid of more than [`MAX_GRID_SIDE`] a side or [`MAX_POSES`] in all, before
/// anything is allocated.
///
/// # Errors
/// [`Failure::Argument`] naming the grid and both limits.
pub fn grid_size(counts: &[usize]) -> Result<(), Failure> {
    let total = counts.iter().try_fold(1usize, |a, n| a.checked_mul(*n));
    if counts.iter().any(|n| *n > MAX_GRID_SIDE) || total.is_none_or(|t| t > MAX_POSES) {
        let shown: Vec<String> = counts.iter().map(usize::to_string).collect();
        return Err(Failure::Argument(format!(
            "grid=({}): at most {MAX_GRID_SIDE} per side and {MAX_POSES} poses in all",
            shown.join(", ")
        )));
    }
    Ok(())
}

/// Refuses a random plan of no pose or of more than [`MAX_RANDOM_POSES`].
///
/// # Errors
/// [`Failure::Argument`] naming the count and the limit.
pub fn random_size(n: usize) -> Result<(), Failure> {
    if n < 1 {
        return Err(Failure::Argument(format!(
            "random={n}: at least one pose is needed"
        )));
    }
    if n > MAX_RANDOM_POSES {
        return Err(Failure::Argument(format!(
            "random={n}: at most {MAX_RANDOM_POSES} poses"
        )));
    }
    Ok(())
}

fn plan_kind<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    layout: &KindLayout,
    region: Option<&[f64]>,
    margin: f64,
) -> Result<Vec<f64>, Failure> {
    let info = K::INFO;
    let names: Vec<&str> = info.pose_names().collect();
    let region = match region {
        Some(r) => parse_region(r, m.pose_bounds(), &names)?,
        None => m.pose_bounds(),
    };
    if !(margin.is_finite() && margin >= 0.0) {
        return Err(Failure::Argument(format!(
            "margin={margin}: must be a finite number ≥ 0 (mm)"
        )));
    }
    let axes = positions::<M>(info);
    let keep = |p: &Pose<M>| admissible_with_margin(m, p, &axes, margin);
    let poses: Vec<Pose<M>> = match layout {
        KindLayout::Grid(counts) => {
            check_grid(counts, info, M)?;
            grid(&region, counts).into_iter().filter(|p| keep(p)).collect()
        }
        KindLayout::Random(n, seed) => random_poses(&region, *n, *seed, margin, keep)?,
    };
    if poses.is_empty() {
        return Err(Failure::Argument(format!(
            "region: no pose of the plan lies inside the workspace (margin {} mm)",
            super::kinematics::number(margin)
        )));
    }
    Ok(poses.iter().flat_map(|p| p.iter().copied()).collect())
}

fn random_poses<const M: usize>(
    region: &PoseBox<M>,
    n: usize,
    seed: u64,
    margin: f64,
    keep: impl Fn(&Pose<M>) -> bool,
) -> Result<Vec<Pose<M>>, Failure> {
    random_size(n)?;
    let poses = random(region, n, seed, keep);
    if poses.len() != n {
        return Err(Failure::Argument(format!(
            "region: only {} of {n} random poses fall inside the workspace (margin {} mm) after {} draws",
            poses.len(),
            super::kinematics::number(margin),
            n.saturating_mul(1000)
        )));
    }
    Ok(poses)
}

/// The virtual instrument of any kind, as `pkcal measure --machine M --commands FILE`: each
/// command (n, N) checked against the workspace, run on the real machine and read
/// `repeats` times with Gaussian noise of σ = `noise_um`·1e-3 on every pose axis (mm; on
/// angles 1 µm counts as 0.001°), seeded by `seed`. Row-major (n·repeats, M) readings, the
/// readings of one command together.
///
/// # Errors
/// [`Failure::Argument`] for a bad noise or repeat count, [`Failure::Kinematics`] naming the
/// first command that is inadmissible or cannot be run.
pub fn measure(
    machine: &Machine,
    commands: ArrayView2<'_, f64>,
    noise_um: f64,
    repeats: u32,
    seed: u64,
) -> Result<Vec<f64>, Failure> {
    check_measure_args(noise_um, repeats, commands.nrows())?;
    with_mechanism!(machine, m => measure_kind(m, commands, noise_um, repeats, seed))
}

/// Refuses a noise or a repeat count the virtual instruments cannot use (every kind's).
///
/// # Errors
/// [`Failure::Argument`] naming the value.
pub(super) fn check_measure_args(noise_um: f64, repeats: u32, rows: usize) -> Result<(), Failure> {
    if !(noise_um.is_finite() && noise_um >= 0.0) {
        return Err(Failure::Argument(format!(
            "noise_um={noise_um}: must be a finite number ≥ 0 (µm)"
        )));
    }
    if repeats < 1 {
        return Err(Failure::Argument(format!(
            "repeats={repeats}: at least one reading is needed"
        )));
    }
    if rows.saturating_mul(repeats as usize) > MAX_READINGS {
        return Err(Failure::Argument(format!(
            "repeats={repeats}: {rows} commands read {repeats} times make more than the {MAX_READINGS} readings a measurement may have"
        )));
    }
    Ok(())
}

/// Row `k`'s command `q` that cannot be run, named with its axes (every kind's message).
pub(super) fn command_failure<const N: usize>(
    info: &KindInfo,
    k: usize,
    q: &Command<N>,
    e: &dyn std::error::Error,
) -> Failure {
    let names: Vec<&str> = info.command_names().collect();
    let values: Vec<String> = q.iter().map(f64::to_string).collect();
    Failure::Kinematics {
        row: Some(k),
        message: format!(
            "row {k}: command ({}) = ({}): {}",
            names.join(", "),
            values.join(", "),
            chain(e)
        ),
    }
}

fn measure_kind<K: Kind<N, M>, const N: usize, const M: usize>(
    real: &K,
    commands: ArrayView2<'_, f64>,
    noise_um: f64,
    repeats: u32,
    seed: u64,
) -> Result<Vec<f64>, Failure> {
    let info = K::INFO;
    let jobs: Vec<(Command<N>, Option<Pose<M>>)> = commands
        .rows()
        .into_iter()
        .map(|r| (Command::<N>::from_fn(|k, _| r[k]), None))
        .collect();
    for (k, (q, _)) in jobs.iter().enumerate() {
        real.check_command(q)
            .map_err(|e| command_failure(info, k, q, &e))?;
    }
    let mut instrument = PoseInstrument::new(&Pose::<M>::repeat(noise_um * 1e-3), seed);
    let readings = read_all(real, &jobs, &mut instrument, repeats)
        .map_err(|(k, e)| command_failure(info, k, &jobs[k].0, &e))?;
    let mut values = Vec::with_capacity(readings.len() * M);
    for (_, pose, _) in &readings {
        for v in pose.iter() {
            values.push(finite("a measured coordinate", *v)?);
        }
    }
    Ok(values)
}
