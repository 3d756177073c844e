//! `ik`, `fk` and `workspace`.

use std::path::Path;

use anyhow::{Context, Result, bail};
use pkcal_core::{AnyMachine, Mechanism, Pose, Scissor};
use serde_json::json;

use crate::output::{finite, print_json, write_atomic};
use crate::solve;

/// `ik POSE…`: the ideal model's command for a target; with `--real`, the real machine's
/// (checked against the command limits, not the nominal workspace, which the real machine's
/// differs from). For the scissor, where several commands reach the target, the one nearest
/// the ideal command is printed, and the JSON says so and lists the others.
pub fn ik(machine: &AnyMachine, pose: &[f64], real: bool, json: bool) -> Result<()> {
    if let (AnyMachine::Scissor(scissor), true) = (machine, real) {
        let info = machine.info();
        solve::check_count("ik", info.name, info.pose_axes, pose.len())?;
        let target = Pose::<2>::new(pose[0], pose[1]);
        let context = || format!("target (x, y) = ({}, {})", pose[0], pose[1]);
        return real_ik(scissor, &target, json).with_context(context);
    }
    print_coordinates(&solve::inverse(machine, pose, real)?, json)
}

/// Prints coordinates as one line of numbers or one JSON object keyed by axis names.
fn print_coordinates(coordinates: &solve::Coordinates, json: bool) -> Result<()> {
    if json {
        outln!("{}", serde_json::to_string(coordinates)?);
    } else {
        outln!("{}", coordinates.to_line());
    }
    Ok(())
}

/// `ik --real`: every admissible command reaching the target, the nearest to the ideal
/// command printed.
fn real_ik(machine: &Scissor, target: &Pose<2>, json: bool) -> Result<()> {
    let found = machine.real_inverse_solutions(target);
    let Some(q) = found.commands.first() else {
        let nominal = machine
            .check_pose(target)
            .err()
            .map_or(String::new(), |e| format!(" (the nominal workspace: {e})"));
        bail!(
            "no command within the command limits puts the real machine there{nominal}; searched by damped Newton from the ideal command and from a grid over the admissible commands"
        );
    };
    let (d1, d2) = (finite("d1", q.x)?, finite("d2", q.y)?);
    let branch = if found.ideal.is_some() {
        "nearest the ideal command"
    } else {
        "best conditioned (the ideal model has no command for this target)"
    };
    let others: Vec<[f64; 2]> = found.commands[1..].iter().map(|c| [c.x, c.y]).collect();
    if json {
        print_json(&json!({
            "d1": d1,
            "d2": d2,
            "solutions": found.commands.len(),
            "branch": branch,
            "ideal": found.ideal.map(|i| [i.x, i.y]),
            "others": others,
        }));
    } else {
        outln!("{d1} {d2}");
        if !others.is_empty() {
            errln!(
                "ik: {} commands reach the target; printed the one {branch}; the others (d1, d2): {others:?}",
                found.commands.len()
            );
        }
    }
    Ok(())
}

/// `fk COMMAND…`: the pose of the machine at a command (from `guess` for the Stewart
/// platform).
pub fn fk(machine: &AnyMachine, command: &[f64], guess: Option<&[f64]>, json: bool) -> Result<()> {
    print_coordinates(&solve::forward(machine, command, guess)?, json)
}

/// `workspace`: its ranges and area, or the admissible points of a grid.
pub fn workspace(
    machine: &Scissor,
    grid: Option<usize>,
    output: Option<&Path>,
    force: bool,
    json: bool,
) -> Result<()> {
    let g = machine.geometry();
    let [x_min, x_max] = g.x_range();
    let [y_min, y_max] = g.y_range();
    if let Some(n) = grid {
        anyhow::ensure!(n >= 2, "--grid {n}: a grid needs at least 2 points per side");
        let points: Vec<Pose<2>> = pkcal_sim::paths::grid([x_min, x_max], [y_min, y_max], n, n)
            .into_iter()
            .filter(|p| machine.check_pose(p).is_ok())
            .collect();
        let kept = points.len();
        let csv = pkcal_io::points::write_poses(&points)?;
        match output {
            Some(path) => {
                write_atomic(path, csv.as_bytes(), force)?;
                errln!(
                    "wrote {kept} admissible points of the {n}×{n} grid to {}",
                    path.display()
                );
            }
            None => out!("{csv}"),
        }
        return Ok(());
    }
    let area = g.area();
    if json {
        print_json(&json!({
            "x_min": x_min, "x_max": x_max, "y_min": y_min, "y_max": y_max, "area_mm2": area,
        }));
    } else {
        outln!("x range: {x_min} .. {x_max} mm");
        outln!("y range: {y_min} .. {y_max} mm");
        outln!("area:    {area} mm²");
    }
    Ok(())
}
