//! `compensate`: the commands that put the calibrated machine at each target, or along a
//! path split so that the machine stays within the tolerance of the straight segments.

use std::path::Path;

use anyhow::{Context, Result};
use pkcal_calib::maps::FittedField;
use pkcal_core::compensation::{Outside, compensate, predict};
use pkcal_core::{Command, Mechanism, Pose, Scissor};
use pkcal_io::map::load_map;
use pkcal_io::points::{Located, parse_poses, write_commands};
use pkcal_sim::path_split::{PathTolerance, split_path};

use super::name;
use crate::cli::{CompensateArgs, MachineArg};
use crate::commands::{load_machine, read_text};
use crate::output::{ensure_distinct, finite, write_atomic};

/// A target and the command that reaches it.
type Row = (Pose<2>, Command<2>);

pub fn compensate_cmd(args: &CompensateArgs) -> Result<()> {
    if let Some(other) = crate::commands::generic::other_kind(args.machine.as_deref())? {
        return crate::commands::generic::compensate(args, &other);
    }
    let machine = load_machine(
        &MachineArg {
            machine: args.machine.clone(),
        },
        "compensate",
    )?;
    check_output(args)?;
    let outside = match args.outside.as_str() {
        "clamp" => Outside::Clamp,
        "extrapolate" => Outside::Extrapolate,
        _ => Outside::Refuse,
    };
    crate::commands::generic::refuse_v2_map(&args.map, &machine)?;
    let loaded = load_map(&name(&args.map), &read_text(&args.map)?, &machine)?;
    let (model, field) = (&loaded.machine, &loaded.field);
    let input = args
        .targets
        .as_ref()
        .or(args.path.as_ref())
        .context("--targets or --path is needed")?;
    let file = name(input);
    let points = parse_poses(&file, &read_text(input)?)?;
    let mut rows = compensate_targets(model, field, outside, &file, &points)?;
    if args.path.is_some() {
        rows = split_along_path(args, model, field, outside, &file, &points, &rows)?;
    }
    write_atomic(&args.output, write_commands(&rows)?.as_bytes(), args.force)?;
    if args.path.is_none() {
        errln!(
            "compensate: wrote {} commands to {}",
            rows.len(),
            args.output.display()
        );
    }
    Ok(())
}

/// `-o` must not be one of the inputs.
fn check_output(args: &CompensateArgs) -> Result<()> {
    let inputs: Vec<&Path> = [
        args.machine.as_deref(),
        Some(args.map.as_path()),
        args.targets.as_deref(),
        args.path.as_deref(),
    ]
    .into_iter()
    .flatten()
    .collect();
    ensure_distinct(&args.output, &inputs)?;
    Ok(())
}

/// Every target checked against the workspace first, then compensated in parallel
/// batches (bit-identical to one by one); a failure names the target's line.
fn compensate_targets(
    model: &Scissor,
    field: &FittedField,
    outside: Outside,
    file: &str,
    points: &[Located<Pose<2>>],
) -> Result<Vec<Row>> {
    for pt in points {
        let p = pt.value;
        model
            .check_pose(&p)
            .with_context(|| format!("{file}:{}: target (x, y) = ({}, {})", pt.line, p.x, p.y))?;
    }
    let xs: Vec<f64> = points.iter().map(|p| p.value.x).collect();
    let ys: Vec<f64> = points.iter().map(|p| p.value.y).collect();
    let (mut d1, mut d2) = (vec![0.0; xs.len()], vec![0.0; xs.len()]);
    if let Err(e) = pkcal_core::batch::par_compensate(model, field, outside, [&xs, &ys], [&mut d1, &mut d2]) {
        let pt = &points[e.index];
        return Err(anyhow::Error::new(e.source).context(format!(
            "{file}:{}: target (x, y) = ({}, {})",
            pt.line, pt.value.x, pt.value.y
        )));
    }
    let mut rows: Vec<Row> = Vec::with_capacity(points.len());
    for (k, pt) in points.iter().enumerate() {
        let q = Command::<2>::new(d1[k], d2[k]);
        let at = || {
            format!(
                "{file}:{}: target (x, y) = ({}, {})",
                pt.line, pt.value.x, pt.value.y
            )
        };
        model.check_command(&q).with_context(at)?;
        finite("d1", q.x)?;
        finite("d2", q.y)?;
        rows.push((pt.value, q));
    }
    Ok(rows)
}

/// `--path`: the compensated path points split into commands until the machine stays
/// within `--tolerance-um` of each straight segment.
fn split_along_path(
    args: &CompensateArgs,
    model: &Scissor,
    field: &FittedField,
    outside: Outside,
    file: &str,
    points: &[Located<Pose<2>>],
    rows: &[Row],
) -> Result<Vec<Row>> {
    let solve = |p: &Pose<2>, at: &dyn Fn() -> String| -> Result<Command<2>> {
        model.check_pose(p).with_context(at)?;
        let q = compensate(model, field, p, outside).with_context(at)?;
        model.check_command(&q).with_context(at)?;
        finite("d1", q.x)?;
        finite("d2", q.y)?;
        Ok(q)
    };
    let tol = PathTolerance {
        tolerance_mm: args.tolerance_um * 1e-3,
        lever_mm: 0.0,
    };
    let mut solve_at = |segment: usize, p: &Pose<2>| {
        let line = points.get(segment + 1).map_or(0, |pt| pt.line);
        let at = || format!("{file}:{line}: path point (x, y) = ({}, {})", p.x, p.y);
        solve(p, &at)
    };
    let real = |q: &Command<2>| -> Result<Pose<2>> { Ok(predict(model, field, q)?) };
    let out =
        split_path(model, rows, tol, &mut solve_at, &real).with_context(|| format!("{file}: --path"))?;
    errln!(
        "compensate: {} path points split into {} commands (tolerance {} µm)",
        rows.len(),
        out.len(),
        args.tolerance_um
    );
    Ok(out)
}
