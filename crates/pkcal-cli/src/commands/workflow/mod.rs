//! The measurement workflow: `plan`, `measure`, `calibrate`, `compensate`.
//!
//! `plan` and the helpers the commands share are here; `measure`, `calibrate` and
//! `compensate` have a file each, and `checks` holds the checks of a measurement file
//! that `calibrate` and `identify` share.

use std::path::Path;

use anyhow::{Result, ensure};
use pkcal_core::{Mechanism, Pose};
use pkcal_io::points::write_poses;
use pkcal_sim::paths::{grid, random_targets_where};

use super::load_machine;
use crate::cli::PlanArgs;
use crate::output::write_atomic;

fn name(path: &Path) -> String {
    path.display().to_string()
}

/// `X0,X1,Y0,Y1` → ([x0, x1], [y0, y1]).
fn parse_region(text: &str) -> Result<([f64; 2], [f64; 2])> {
    let v: Vec<f64> = text
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| anyhow::anyhow!("--region {text:?}: expected four numbers X0,X1,Y0,Y1 (mm)"))?;
    ensure!(
        v.len() == 4 && v.iter().all(|x| x.is_finite()),
        "--region {text:?}: expected four finite numbers X0,X1,Y0,Y1 (mm)"
    );
    ensure!(
        v[0] < v[1] && v[2] < v[3],
        "--region {text:?}: needs X0 < X1 and Y0 < Y1"
    );
    Ok(([v[0], v[1]], [v[2], v[3]]))
}

pub fn plan(args: &PlanArgs) -> Result<()> {
    if let (Some(machine), Some(out)) = (args.machine.machine.as_deref(), args.output.as_deref()) {
        crate::output::ensure_distinct(out, &[machine])?;
    }
    if let Some(other) = super::generic::other_kind(args.machine.machine.as_deref())? {
        return super::generic::plan(args, &other);
    }
    let machine = load_machine(&args.machine, "plan")?;
    if args.optimal.is_some() {
        return super::parametric::plan_optimal(args, &machine);
    }
    let g = machine.geometry();
    let (rx, ry) = match &args.region {
        Some(r) => parse_region(r)?,
        None => (g.x_range(), g.y_range()),
    };
    let m = args.margin;
    ensure!(
        m.is_finite() && m >= 0.0,
        "--margin {m}: must be a finite number ≥ 0 (mm)"
    );
    let admissible = |p: &Pose<2>| {
        [(0.0, 0.0), (m, 0.0), (-m, 0.0), (0.0, m), (0.0, -m)]
            .iter()
            .all(|(dx, dy)| machine.check_pose(&Pose::<2>::new(p.x + dx, p.y + dy)).is_ok())
    };
    let (poses, description) = if let Some(spec) = &args.grid {
        // The parser admits NXxNYxNZ for kinds with a third axis: not a scissor's (usage).
        let (nx, ny) = super::parse_grid(spec, 2).map_err(|e| crate::solve::UsageError(e.to_string()))?;
        let all = grid(rx, ry, nx, ny);
        let kept: Vec<Pose<2>> = all.iter().copied().filter(admissible).collect();
        let left_out = all.len() - kept.len();
        (
            kept,
            format!(
                "a {nx}×{ny} grid over [{}, {}] × [{}, {}] mm; {left_out} of its points outside the workspace (margin {m} mm) left out",
                rx[0], rx[1], ry[0], ry[1]
            ),
        )
    } else {
        let n = args.random.unwrap_or(0);
        ensure!(n >= 1, "--random {n}: at least one pose is needed");
        let poses = random_targets_where(rx, ry, n, args.seed, admissible);
        ensure!(
            poses.len() == n,
            "--region: only {} of {n} random poses fall inside the workspace (margin {m} mm) after {} draws",
            poses.len(),
            n * 1000
        );
        (
            poses,
            format!(
                "random in [{}, {}] × [{}, {}] mm, seed {}",
                rx[0], rx[1], ry[0], ry[1], args.seed
            ),
        )
    };
    ensure!(
        !poses.is_empty(),
        "--region: no pose of the plan lies inside the workspace (margin {m} mm)"
    );
    write_plan(args, &write_poses(&poses)?, poses.len(), &description)
}

/// Writes a plan of `count` poses (`text`, a pose file) to `-o` or standard output, and
/// says so with its `description`.
pub(crate) fn write_plan(args: &PlanArgs, text: &str, count: usize, description: &str) -> Result<()> {
    match &args.output {
        Some(path) => {
            write_atomic(path, text.as_bytes(), args.force)?;
            errln!("plan: wrote {count} poses to {} ({description})", path.display());
        }
        None => {
            out!("{text}");
            errln!("plan: {count} poses ({description})");
        }
    }
    Ok(())
}

/// `--noise-um` and `--repeats` of `measure`, checked.
pub(crate) fn check_instrument(noise_um: f64, repeats: u32) -> Result<()> {
    ensure!(
        noise_um.is_finite() && noise_um >= 0.0,
        "--noise-um {noise_um}: must be a finite number ≥ 0 (µm)"
    );
    ensure!(
        repeats >= 1,
        "--repeats {repeats}: at least one reading is needed"
    );
    Ok(())
}

mod calibrate;
mod checks;
mod compensate;
mod measure;

pub use calibrate::calibrate;
pub(crate) use checks::{at_worst_readings, check_plausible, outlier_error};
pub use compensate::compensate_cmd;
pub use measure::measure;
