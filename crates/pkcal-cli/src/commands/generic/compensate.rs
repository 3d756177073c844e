//! `compensate` for the kinds other than the scissor: the commands that put the real
//! machine on each target according to a version-2 map (and, in a hybrid, the identified
//! machine it belongs to), for `--targets` one by one or for a `--path` split by
//! [`pkcal_sim::path_split`] so that the compensated motion stays within `--tolerance-um`
//! of its straight lines (on the Stewart platform, rotations count through the platform's
//! radius: see [`pkcal_sim::path_split::default_lever_mm`]).

use std::path::Path;

use anyhow::{Context, Result};
use pkcal_core::compensation::{compensate as solve, predict};
use pkcal_core::{AnyMachine, Command, ErrorField, Kind, Outside, Pose, with_machine};
use pkcal_io::samples::parse_pose_set;
use pkcal_io::survey::{load_map, with_kind_hint, write_command_set};
use pkcal_sim::path_split::{PathTolerance, default_lever_mm, split_path};

use super::{name, pose_text};
use crate::cli::CompensateArgs;
use crate::commands::read_text;
use crate::output::{ensure_distinct, finite, write_atomic};

/// `compensate` on a machine of another kind than the scissor.
///
/// # Errors
/// A file that cannot be read or parsed (file, line, column), a target the machine or
/// the map refuses (file, line, target), a path that cannot be kept within the tolerance.
pub fn compensate(args: &CompensateArgs, machine: &AnyMachine) -> Result<()> {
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
    with_machine!(machine, m => compensate_kind(args, machine, m))
}

fn outside_of(text: &str) -> Outside {
    match text {
        "clamp" => Outside::Clamp,
        "extrapolate" => Outside::Extrapolate,
        _ => Outside::Refuse,
    }
}

fn compensate_kind<K: Kind<N, M>, const N: usize, const M: usize>(
    args: &CompensateArgs,
    machine: &AnyMachine,
    m: &K,
) -> Result<()> {
    let info = K::INFO;
    let map = load_map::<M>(&name(&args.map), &read_text(&args.map)?, machine)?;
    let input = args
        .targets
        .as_ref()
        .or(args.path.as_ref())
        .context("--targets or --path is needed")?;
    let (file, text) = (name(input), read_text(input)?);
    let targets = parse_pose_set::<M>(info, &file, &text).map_err(|e| with_kind_hint(e, info, &text))?;
    let target = Target {
        m,
        map: &map,
        outside: outside_of(&args.outside),
        file: &file,
    };
    let mut rows: Vec<(Pose<M>, Command<N>)> = Vec::with_capacity(targets.len());
    for (line, p) in &targets {
        rows.push((*p, target.command(*line, "target", p)?));
    }
    let given = rows.len();
    if args.path.is_some() {
        rows = split(args, machine, &target, &targets, &rows)?;
        errln!(
            "compensate: {given} path points split into {} commands (tolerance {} µm{})",
            rows.len(),
            args.tolerance_um,
            lever_note(machine)
        );
    }
    write_atomic(
        &args.output,
        write_command_set(info, &rows)?.as_bytes(),
        args.force,
    )?;
    errln!(
        "compensate: wrote {} commands to {}",
        rows.len(),
        args.output.display()
    );
    Ok(())
}

/// How the orientation counts in the tolerance, for the message (empty without angles).
fn lever_note(machine: &AnyMachine) -> String {
    let lever = default_lever_mm(machine);
    if lever > 0.0 {
        format!(
            "; a rotation θ counts as {lever:.3} mm × θ [rad], the displacement of the platform's farthest joint"
        )
    } else {
        String::new()
    }
}

/// The compensated path split within `--tolerance-um`.
fn split<K: Kind<N, M>, const N: usize, const M: usize>(
    args: &CompensateArgs,
    machine: &AnyMachine,
    target: &Target<'_, K, N, M>,
    targets: &[(usize, Pose<M>)],
    rows: &[(Pose<M>, Command<N>)],
) -> Result<Vec<(Pose<M>, Command<N>)>> {
    let tol = PathTolerance {
        tolerance_mm: args.tolerance_um * 1e-3,
        lever_mm: default_lever_mm(machine),
    };
    let mut solve_at = |segment: usize, p: &Pose<M>| {
        let line = targets.get(segment + 1).map_or(0, |t| t.0);
        target.command(line, "a point of the path before this line", p)
    };
    let real = |q: &Command<N>| -> Result<Pose<M>> { Ok(predict(target.m, target.map, q)?) };
    split_path(target.m, rows, tol, &mut solve_at, &real).with_context(|| format!("{}: --path", target.file))
}

/// What a target needs: the machine, the map and where the targets come from.
struct Target<'a, K, const N: usize, const M: usize> {
    m: &'a K,
    map: &'a dyn ErrorField<M>,
    outside: Outside,
    file: &'a str,
}

impl<K: Kind<N, M>, const N: usize, const M: usize> Target<'_, K, N, M> {
    /// The command of pose `p` (from line `line` of the file), checked.
    fn command(&self, line: usize, what: &str, p: &Pose<M>) -> Result<Command<N>> {
        let at = || {
            format!(
                "{}:{line}: {what} {}",
                self.file,
                pose_text(K::INFO.pose_names(), p.as_slice())
            )
        };
        self.m.check_pose(p).with_context(at)?;
        let q = solve(self.m, self.map, p, self.outside).with_context(at)?;
        self.m.check_command(&q).with_context(at)?;
        for v in q.iter() {
            finite("a command", *v).with_context(at)?;
        }
        Ok(q)
    }
}
