//! `calibrate` for the kinds other than the scissor: a version-2 map (N-D field); its
//! commands come from `compensate` (compensate.rs). A grid (`--method bicubic`) has at most 3 pose
//! coordinates; the Stewart platform's six take `--method rbf` (a polyharmonic RBF on
//! scattered poses). `--base IDENTIFIED.toml` is the hybrid, as for the scissor: the map
//! is fitted to the residuals of the identified machine and belongs to it. Gross errors
//! are tested first, against the other measurements (`calibrate/outliers.rs`), and refused
//! unless `--drop-outliers`, as for the scissor.

use std::path::Path;

use anyhow::{Context, Result, bail, ensure};
use pkcal_calib::fit::{FitError, Smoothing};
use pkcal_calib::ident::RigidFrame;
use pkcal_calib::mapping::{MapFit, MapMethod, error_samples, fit_map, unit_groups};
use pkcal_calib::outliers::find_pose_outliers;
use pkcal_core::field::MAX_GRID_DIMENSION;
use pkcal_core::{AnyMachine, Command, Kind, KindInfo, Pose, with_machine};
use pkcal_io::samples::parse_measurement_set;
use pkcal_io::survey::{map_to_json, with_kind_hint};
use serde_json::json;

use super::{name, pose_text};
use crate::cli::{CalibrateArgs, MachineArg};
use crate::commands::read_text;
use crate::output::{ensure_distinct, finite, print_json, write_atomic};

mod outliers;
use outliers::{Dropped, outlier_error, outlier_list};

/// An error unless a kind's pose fits a grid map (at most [`MAX_GRID_DIMENSION`]
/// coordinates), saying why and what to use instead.
fn check_grid(info: &KindInfo) -> Result<()> {
    let n = info.pose_axes.len();
    if n <= MAX_GRID_DIMENSION {
        return Ok(());
    }
    let axes: Vec<&str> = info.pose_names().collect();
    bail!(
        "`pkcal calibrate --method bicubic` (the default): a {} pose has {n} coordinates ({}); a grid map has at most {MAX_GRID_DIMENSION}, because a grid in {n}-D is out of reach (7 nodes per axis would be {} poses to measure): pass `--method rbf`, a polyharmonic RBF on scattered poses (`pkcal plan` chooses them), with `--base IDENTIFIED.toml` for the hybrid; or calibrate a {} parametrically with `pkcal identify --machine NOMINAL.toml --measurements M.csv -o IDENTIFIED.toml`, then command the identified machine's real inverse kinematics (`pkcal ik --real --machine IDENTIFIED.toml …`)",
        info.name,
        axes.join(","),
        7usize.pow(u32::try_from(n).unwrap_or(u32::MAX)),
        info.name
    )
}

/// The identified machine of `--base`: of the same kind and geometry as `machine`.
fn load_base(path: &Path, machine: &AnyMachine) -> Result<AnyMachine> {
    let base = super::super::load_any_machine(&MachineArg {
        machine: Some(path.to_path_buf()),
    })?;
    let (kind, base_kind) = (machine.info().name, base.info().name);
    ensure!(
        kind == base_kind,
        "--base {}: a {base_kind} machine, and --machine is {kind}: a base must be identified from that machine",
        path.display()
    );
    ensure!(
        base.geometry_values() == machine.geometry_values(),
        "--base {}: its geometry differs from --machine's; a base must be identified from that machine",
        path.display()
    );
    Ok(base)
}

/// `calibrate` on a machine of another kind than the scissor.
pub fn calibrate(args: &CalibrateArgs, machine: &AnyMachine) -> Result<()> {
    if args.method == "bicubic" {
        check_grid(machine.info())?;
    }
    let inputs: Vec<&Path> = [
        args.machine.as_deref(),
        args.base.as_deref(),
        Some(args.measurements.as_path()),
        args.frame.as_deref(),
    ]
    .into_iter()
    .flatten()
    .collect();
    ensure_distinct(&args.output, &inputs)?;
    // Hybrid: the identified machine is the model the map corrects, and the one it belongs to.
    let model = match &args.base {
        None => machine.clone(),
        Some(path) => load_base(path, machine)?,
    };
    // Measurements in the instrument's frame are brought into the machine's first.
    let frame = match &args.frame {
        Some(path) => Some(super::frame::load_frame(path, machine.info())?),
        None => None,
    };
    with_machine!(&model, m => calibrate_kind(args, &model, m, frame.as_ref()))
}

fn smoothing_of<const M: usize>(text: &str) -> Result<Smoothing<M>> {
    Ok(match text {
        "auto" => Smoothing::Auto,
        "off" => Smoothing::Off,
        other => match other.parse::<f64>() {
            Ok(v) if v.is_finite() && v >= 0.0 => Smoothing::Given([v; M]),
            _ => bail!("--smoothing {other:?}: expected `auto`, `off` or a number ≥ 0"),
        },
    })
}

/// Measured (command, pose) pairs, the lines of each (a repeated command's readings are
/// averaged into one pose), and the count of readings.
type Measured<const N: usize, const M: usize> = (Vec<(Command<N>, Pose<M>)>, Vec<Vec<usize>>, usize);

/// The measured (command, pose) pairs of a file, each with its first line, checked.
fn measurements_of<K: Kind<N, M>, const N: usize, const M: usize>(
    file: &str,
    text: &str,
    m: &K,
    frame: Option<&RigidFrame>,
) -> Result<Measured<N, M>> {
    let info = K::INFO;
    let mut set =
        parse_measurement_set::<N, M>(info, file, text).map_err(|e| with_kind_hint(e, info, text))?;
    if let Some(k) = set.measured_axes.iter().position(|m| !m) {
        bail!(
            "{file}:1: the file does not measure {} (a map needs every pose coordinate, {}); partial measurements such as bed probes calibrate parametrically: `pkcal identify`",
            info.pose_axes[k].name,
            info.pose_names().collect::<Vec<_>>().join(",")
        );
    }
    if let Some(f) = frame {
        for r in &mut set.rows {
            r.measured = f.to_machine(&r.measured);
        }
    }
    super::check_plausible(m, file, &set)?;
    let mut data = Vec::with_capacity(set.rows.len());
    let mut lines = Vec::with_capacity(set.rows.len());
    let mut readings = 0;
    for r in &set.rows {
        m.check_command(&r.command).with_context(|| {
            format!(
                "{file}:{}: command {}",
                r.lines[0],
                pose_text(info.command_names(), r.command.as_slice())
            )
        })?;
        data.push((r.command, r.measured));
        lines.push(r.lines.clone());
        readings += r.lines.len();
    }
    Ok((data, lines, readings))
}

fn fit_error(file: &str, lines: &[usize], method: MapMethod, e: FitError) -> anyhow::Error {
    let line = |i: usize| lines.get(i).copied().unwrap_or(0);
    match e {
        FitError::Duplicate { first, second } => anyhow::anyhow!(
            "{file}:{}: this pose and that of line {} are one pose of the map: measure each pose once",
            line(second),
            line(first)
        ),
        FitError::NotFinite { index } => anyhow::anyhow!("{file}:{}: a value is not finite", line(index)),
        other => anyhow::Error::new(other).context(format!(
            "{file}: cannot build a {} map{}",
            method.name(),
            if method == MapMethod::Grid {
                " (`--method bicubic`)"
            } else {
                ""
            }
        )),
    }
}

/// The gross errors among the measurements, against the other measurements (before any
/// fit, as for the scissor): an error naming each unless `--drop-outliers`, then what it
/// does to them.
fn gross_errors<K: Kind<N, M>, const N: usize, const M: usize>(
    args: &CalibrateArgs,
    m: &K,
    file: &str,
    data: &[(Command<N>, Pose<M>)],
    groups: &[Vec<usize>],
    method: MapMethod,
) -> Result<Dropped<M>> {
    let outliers = find_pose_outliers(m, data).map_err(|e| outlier_error(file, groups, e))?;
    if let Some(list) = outlier_list(file, groups, &outliers) {
        ensure!(
            args.drop_outliers,
            "{list}; check those readings, or pass --drop-outliers to leave them out; nothing was written"
        );
        errln!("warning: left out: {list}");
    }
    Ok(Dropped::new(&outliers, method, data, groups))
}

fn calibrate_kind<K: Kind<N, M>, const N: usize, const M: usize>(
    args: &CalibrateArgs,
    machine: &AnyMachine,
    m: &K,
    frame: Option<&RigidFrame>,
) -> Result<()> {
    // `--method rbf` arrives as `scattered` (cli.rs).
    let method = if args.method == "scattered" {
        MapMethod::Scattered
    } else {
        MapMethod::Grid
    };
    let smoothing = smoothing_of::<M>(&args.smoothing)?;
    let (file, text) = (name(&args.measurements), read_text(&args.measurements)?);
    let (data, groups, readings) = measurements_of(&file, &text, m, frame)?;
    let dropped = gross_errors(args, m, &file, &data, &groups, method)?;
    let (data, lines) = dropped.kept(&data, &groups);
    let mut samples = error_samples(m, &data).map_err(|(i, e)| {
        anyhow::Error::new(e).context(format!(
            "{file}:{}: the model cannot place this command",
            lines[i]
        ))
    })?;
    dropped.stand_in(&mut samples);
    let fit = fit_map(&samples, method, smoothing, unit_groups::<M>(K::INFO))
        .map_err(|e| fit_error(&file, &lines, method, e))?;
    check_held_out(&file, &fit)?;
    for v in fit.lambda.iter().chain([&fit.residual_rms_um]) {
        finite("a fit statistic", *v)?;
    }
    let orientation = fit.orientation_mdeg.map(|o| {
        json!({"residual_rms_mdeg": o.residual_rms, "before_rms_mdeg": o.before_rms, "leave_out_rms_mdeg": o.leave_out_rms})
    });
    let mut report = json!({
        "method": method.name(), "lambda": fit.lambda.to_vec(), "samples": fit.samples, "readings": readings,
        "residual_rms_um": fit.residual_rms_um, "before_rms_um": fit.before_rms_um,
        "leave_out_rms_um": fit.leave_out_rms_um,
        "hybrid": args.base.is_some(),
        "dropped_lines": dropped.lines,
    });
    if let (Some(o), Some(map)) = (orientation, report.as_object_mut()) {
        map.insert("orientation".into(), o);
    }
    let measured: Vec<_> = data
        .iter()
        .map(|(q, p)| json!({"command": q.as_slice(), "measured": p.as_slice()}))
        .collect();
    let mut audit = json!({"measurements": measured, "fit": report});
    if !dropped.rows.is_empty() {
        audit["dropped_outliers"] = json!(dropped.rows);
    }
    write_atomic(
        &args.output,
        map_to_json(machine, &fit.field, audit).as_bytes(),
        args.force,
    )?;
    if args.json.json {
        print_json(&report);
        return Ok(());
    }
    print_summary(args, &fit, readings);
    Ok(())
}

/// Errors below this (µm, mdeg) are rounding, not the machine's: a model that leaves no
/// more (an exact identification, as a hybrid's base can be) has nothing for the
/// held-out guard to protect.
const NEGLIGIBLE: f64 = 1e-3;

/// An error when the map would make the machine worse at the poses held out of a refit,
/// in position (µm) or, for a kind with angles, in orientation (mdeg).
fn check_held_out<const M: usize>(file: &str, fit: &MapFit<M>) -> Result<()> {
    if let Some(held) = fit.leave_out_rms_um {
        ensure!(
            held < fit.before_rms_um || fit.before_rms_um < NEGLIGIBLE,
            "{file}: refused: the map would make the machine worse at poses held out of the fit ({held:.4} µm rms with the map, {:.4} µm without); nothing was written",
            fit.before_rms_um
        );
    }
    if let Some(o) = fit.orientation_mdeg
        && let Some(held) = o.leave_out_rms
    {
        ensure!(
            held < o.before_rms || o.before_rms < NEGLIGIBLE,
            "{file}: refused: the map would make the orientation worse at poses held out of the fit ({held:.4} mdeg rms with the map, {:.4} mdeg without); nothing was written",
            o.before_rms
        );
    }
    Ok(())
}

fn print_summary<const M: usize>(args: &CalibrateArgs, fit: &MapFit<M>, readings: usize) {
    outln!(
        "calibrate: {} map{} from {} measured poses ({readings} readings) -> {}",
        fit.method.name(),
        if args.base.is_some() {
            " of the identified machine's residuals (hybrid)"
        } else {
            ""
        },
        fit.samples,
        args.output.display()
    );
    outln!("  smoothing λ = {:?} [{}]", fit.lambda, args.smoothing);
    let o = fit.orientation_mdeg;
    let deg = |v: Option<f64>| v.map_or(String::new(), |v| format!(", {v:.4} mdeg"));
    outln!(
        "  error without a map: {:.4} µm rms{}",
        fit.before_rms_um,
        deg(o.map(|o| o.before_rms))
    );
    outln!(
        "  residual at the measured poses: {:.4} µm rms{}",
        fit.residual_rms_um,
        deg(o.map(|o| o.residual_rms))
    );
    match fit.leave_out_rms_um {
        Some(v) => outln!(
            "  leave-out check (every fifth pose held out of a refit): {v:.4} µm rms{}",
            deg(o.and_then(|o| o.leave_out_rms))
        ),
        None => outln!(
            "  leave-out check: not made (a grid with poses left out is no grid, or fewer than 20 poses)"
        ),
    }
}
