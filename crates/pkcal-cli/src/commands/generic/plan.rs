//! `plan` for any kind: a grid or seeded random poses inside the nominal workspace.

use anyhow::{Result, ensure};
use pkcal_core::{AnyMachine, Kind, Pose, with_machine};
use pkcal_io::samples::write_pose_set;
use pkcal_sim::survey::{PoseBox, admissible_with_margin, grid, random};

use super::position_axes;
use crate::cli::PlanArgs;

/// `plan` on a machine of another kind than the scissor.
pub fn plan(args: &PlanArgs, machine: &AnyMachine) -> Result<()> {
    if let Some(path) = &args.object {
        let AnyMachine::LinearDelta(delta) = machine else {
            anyhow::bail!(
                "--object is for linear-delta machines; this machine is {}",
                machine.info().name
            );
        };
        let radius = delta.geometry().spec().print_radius;
        return super::object::plan_object(args, delta, path, radius);
    }
    if args.optimal.is_some() {
        return with_machine!(machine, m => super::optimal::plan_optimal(args, m));
    }
    with_machine!(machine, m => plan_kind(args, m))
}

/// `--region A0,A1,B0,B1[,…]`: `[min, max]` of the first pose axes, the others as `bounds`.
fn parse_region<const M: usize>(text: &str, bounds: PoseBox<M>, names: &[&str]) -> Result<PoseBox<M>> {
    let form = names
        .iter()
        .map(|n| format!("{}0,{}1", n.to_uppercase(), n.to_uppercase()))
        .collect::<Vec<_>>()
        .join(",");
    let v: Vec<f64> = text
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| {
            anyhow::anyhow!("--region {text:?}: expected pairs of numbers, {form} or a leading part")
        })?;
    ensure!(
        v.len() % 2 == 0 && (2..=2 * M).contains(&v.len()) && v.iter().all(|x| x.is_finite()),
        "--region {text:?}: expected pairs of finite numbers, {form} or a leading part"
    );
    let mut region = bounds;
    for (k, pair) in v.chunks(2).enumerate() {
        ensure!(
            pair[0] < pair[1],
            "--region {text:?}: needs {0}0 < {0}1",
            names[k].to_uppercase()
        );
        region[k] = [pair[0], pair[1]];
    }
    Ok(region)
}

fn plan_kind<K: Kind<N, M>, const N: usize, const M: usize>(args: &PlanArgs, m: &K) -> Result<()> {
    let info = K::INFO;
    let names: Vec<&str> = info.pose_names().collect();
    let region = match &args.region {
        Some(r) => parse_region(r, m.pose_bounds(), &names)?,
        None => m.pose_bounds(),
    };
    let margin = args.margin;
    ensure!(
        margin.is_finite() && margin >= 0.0,
        "--margin {margin}: must be a finite number ≥ 0 (mm)"
    );
    let positions = position_axes::<M>(info);
    let keep = |p: &Pose<M>| admissible_with_margin(m, p, &positions, margin);
    let span = region
        .iter()
        .zip(&names)
        .map(|(r, n)| format!("{n} ∈ [{}, {}]", r[0], r[1]))
        .collect::<Vec<_>>()
        .join(", ");
    let (poses, description) = if let Some(spec) = &args.grid {
        let counts =
            crate::cli::parse::grid_counts(spec, 2).map_err(|e| anyhow::anyhow!("--grid {spec:?}: {e}"))?;
        ensure!(
            counts.len() <= M,
            "--grid {spec:?}: a {} pose has {M} axes ({})",
            info.name,
            names.join(",")
        );
        let all = grid(&region, &counts);
        let kept: Vec<Pose<M>> = all.iter().copied().filter(keep).collect();
        let shown: Vec<String> = counts.iter().map(usize::to_string).collect();
        let description = format!(
            "a {} grid over {span} (the axes beyond the grid's at the centre of their range); {} of its points outside the workspace (margin {margin} mm) left out",
            shown.join("×"),
            all.len() - kept.len()
        );
        (kept, description)
    } else {
        let n = args.random.unwrap_or(0);
        ensure!(n >= 1, "--random {n}: at least one pose is needed");
        let poses = random(&region, n, args.seed, keep);
        ensure!(
            poses.len() == n,
            "--region: only {} of {n} random poses fall inside the workspace (margin {margin} mm) after {} draws",
            poses.len(),
            n * 1000
        );
        (poses, format!("random in {span}, seed {}", args.seed))
    };
    ensure!(
        !poses.is_empty(),
        "--region: no pose of the plan lies inside the workspace (margin {margin} mm)"
    );
    let text = write_pose_set(info, &poses)?;
    crate::commands::workflow::write_plan(args, &text, poses.len(), &description)
}
