//! The measurement workflow: `plan`, `measure`, `calibrate`, `compensate`.

use std::path::Path;

use anyhow::{Context, Result, bail, ensure};
use pkcal_calib::ComponentStats;
use pkcal_calib::maps::{MapError, Method, Sample, Smoothing, fit_map};
use pkcal_calib::outliers::{Outlier, OutlierError};
use pkcal_core::compensation::{Outside, compensate, predict};
use pkcal_core::{Command, Mechanism, Pose, Scissor};
use pkcal_io::map::{MapFile, load_map};
use pkcal_io::points::{
    Measurement, Reading, parse_commands, parse_measurements, parse_poses, write_commands,
    write_measurements, write_poses,
};
use pkcal_sim::path_split::{PathTolerance, split_path};
use pkcal_sim::paths::{grid, random_targets_where};
use pkcal_sim::{Instrument, PhysicalMachine, Unmodelled, VirtualInstrument};
use serde_json::json;

use super::{load_machine, read_text};
use crate::cli::{CalibrateArgs, CompensateArgs, MachineArg, MeasureArgs, PlanArgs};
use crate::output::{ensure_distinct, finite, print_json, write_atomic};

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
pub(super) fn write_plan(args: &PlanArgs, text: &str, count: usize, description: &str) -> Result<()> {
    match &args.output {
        Some(path) => {
            write_atomic(path, text.as_bytes(), args.force)?;
            eprintln!("plan: wrote {count} poses to {} ({description})", path.display());
        }
        None => {
            out!("{text}");
            eprintln!("plan: {count} poses ({description})");
        }
    }
    Ok(())
}

/// `--noise-um` and `--repeats` of `measure`, checked.
pub(super) fn check_instrument(noise_um: f64, repeats: u32) -> Result<()> {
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

pub fn measure(args: &MeasureArgs) -> Result<()> {
    if let Some(other) = super::generic::other_kind(args.machine.as_deref())? {
        return super::generic::measure(args, &other);
    }
    let (real, unmodelled, instrument) = match &args.scenario {
        Some(path) => {
            let s = pkcal_io::parse_scenario(&name(path), &read_text(path)?)?;
            (s.machine, s.unmodelled, s.instrument)
        }
        None => (
            load_machine(
                &MachineArg {
                    machine: args.machine.clone(),
                },
                "measure",
            )?,
            Unmodelled::default(),
            Instrument::default(),
        ),
    };
    let noise_um = args.noise_um.unwrap_or(instrument.noise_um);
    let repeats = args.repeats.unwrap_or(instrument.repeats);
    check_instrument(noise_um, repeats)?;
    let inputs: Vec<&Path> = [
        args.machine.as_deref(),
        args.scenario.as_deref(),
        args.poses.as_deref(),
        args.commands.as_deref(),
    ]
    .into_iter()
    .flatten()
    .collect();
    if let Some(out) = &args.output {
        ensure_distinct(out, &inputs)?;
    }
    let mut instrument = VirtualInstrument::new(Instrument { noise_um, repeats: 1 }, args.seed);
    let mut physical = PhysicalMachine::new(real, unmodelled);
    // (command, target, place) per pose, all checked before anything is measured.
    let mut jobs: Vec<(Command<2>, Option<Pose<2>>, String)> = Vec::new();
    if let Some(path) = &args.poses {
        for p in parse_poses(&name(path), &read_text(path)?)? {
            let at = format!(
                "{}:{}: target (x, y) = ({}, {})",
                path.display(),
                p.line,
                p.value.x,
                p.value.y
            );
            real.check_pose(&p.value).with_context(|| at.clone())?;
            let q = real.ideal_inverse(&p.value).with_context(|| at.clone())?;
            real.check_command(&q).with_context(|| at.clone())?;
            jobs.push((q, Some(p.value), at));
        }
    } else if let Some(path) = &args.commands {
        for c in parse_commands(&name(path), &read_text(path)?)? {
            let q = c.value.command;
            let at = format!(
                "{}:{}: command (d1, d2) = ({}, {})",
                path.display(),
                c.line,
                q.x,
                q.y
            );
            real.check_command(&q).with_context(|| at.clone())?;
            jobs.push((q, c.value.target, at));
        }
    }
    let mut readings = Vec::with_capacity(jobs.len() * repeats as usize);
    let mut errors_um = Vec::new();
    for (q, target, at) in &jobs {
        let truth = physical.move_to(q).with_context(|| at.clone())?;
        let mut sum = Pose::<2>::zeros();
        for _ in 0..repeats {
            let measured = instrument.measure(&truth);
            finite("a measured coordinate", measured.x + measured.y)?;
            sum += measured;
            readings.push(Reading {
                command: *q,
                measured,
                target: *target,
            });
        }
        if let Some(t) = target {
            errors_um.push((sum / f64::from(repeats) - t).norm() * 1e3);
        }
    }
    let text = write_measurements(&readings)?;
    match &args.output {
        Some(path) => {
            write_atomic(path, text.as_bytes(), args.force)?;
            eprintln!(
                "measure: wrote {} readings of {} poses to {}",
                readings.len(),
                jobs.len(),
                path.display()
            );
        }
        None if args.poses.is_some() => print!("{text}"),
        None => {}
    }
    if args.commands.is_some() {
        report_verification(&errors_um, jobs.len(), args.json.json)?;
    }
    Ok(())
}

fn report_verification(errors_um: &[f64], commands: usize, json: bool) -> Result<()> {
    if errors_um.is_empty() {
        eprintln!(
            "measure: {commands} commands measured; the file gives no targets, so there is no error to report"
        );
        return Ok(());
    }
    let s = ComponentStats::of(errors_um.iter().copied());
    if json {
        print_json(&json!({
            "points": errors_um.len(),
            "max_um": finite("max", s.max)?, "mean_um": finite("mean", s.mean)?,
            "rms_um": finite("rms", s.rms)?, "p95_um": finite("p95", s.p95)?,
        }));
    } else {
        println!(
            "position error at {} targets (measured − target, Euclidean), µm:",
            errors_um.len()
        );
        println!(
            "  max {:.4}  mean {:.4}  rms {:.4}  P95 {:.4}",
            s.max, s.mean, s.rms, s.p95
        );
    }
    Ok(())
}

fn parse_smoothing(text: &str) -> Result<Smoothing> {
    Ok(match text {
        "auto" => Smoothing::Auto,
        "off" => Smoothing::Off,
        other => match other.parse::<f64>() {
            Ok(v) if v.is_finite() && v >= 0.0 => Smoothing::Value(v),
            _ => bail!("--smoothing {other:?}: expected `auto`, `off` or a number ≥ 0"),
        },
    })
}

/// The measurements with each gross error's line moved to its worst reading: a group of
/// repeated readings (one command) is named by the reading farthest from what the
/// neighbours predict, not by the group's first line. `to_samples` maps a reading into the
/// samples' frame.
pub(super) fn at_worst_readings(
    file: &str,
    text: &str,
    measurements: &[Measurement],
    outliers: &[Outlier],
    to_samples: impl Fn(Pose<2>) -> Pose<2>,
) -> Result<Vec<Measurement>> {
    let mut out = measurements.to_vec();
    if outliers.iter().all(|o| measurements[o.index].readings < 2) {
        return Ok(out);
    }
    let rows = pkcal_io::table::read_table(file, text, &["d1", "d2", "x", "y"], &["x_target", "y_target"])?;
    for o in outliers.iter().filter(|o| measurements[o.index].readings > 1) {
        let m = &mut out[o.index];
        let off =
            |r: &pkcal_io::table::Row| (to_samples(Pose::<2>::new(r.get(2), r.get(3))) - o.predicted).norm();
        let worst = rows
            .iter()
            .filter(|r| r.get(0) == m.command.x && r.get(1) == m.command.y)
            .max_by(|a, b| off(a).total_cmp(&off(b)));
        if let Some(r) = worst {
            m.line = r.line;
        }
    }
    Ok(out)
}

/// A failure of the gross-error check, naming file lines (1-based) instead of indices.
pub(super) fn outlier_error(file: &str, lines: &[usize], err: OutlierError) -> anyhow::Error {
    match err {
        OutlierError::Kinematics { index, source } => {
            anyhow::anyhow!(
                "{file}:{}: the model cannot place this command: {source}",
                line_of(lines, index)
            )
        }
        OutlierError::NotFinite { index, what } => {
            anyhow::anyhow!("{file}:{}: {what} is not finite", line_of(lines, index))
        }
        other => anyhow::Error::new(other).context(format!("{file}: cannot check the measurements")),
    }
}

/// The physical-plausibility check of the measurements (issue 11), before any fit: data
/// that cannot be this machine's poses at these commands are refused with the diagnosis.
/// Every reading is checked, not the means of repeated ones, so that a fault is named at
/// its own line. `to_machine` maps a reading into the machine's frame; `frame_free`: the
/// instrument's frame is identified with the machine.
pub(super) fn check_plausible(
    machine: &Scissor,
    file: &str,
    text: &str,
    to_machine: impl Fn(Pose<2>) -> Pose<2>,
    frame_free: bool,
) -> Result<()> {
    use pkcal_calib::plausibility::{Options, Source, check};
    let rows = pkcal_io::table::read_table(file, text, &["d1", "d2", "x", "y"], &["x_target", "y_target"])?;
    let commands: Vec<Command<2>> = rows
        .iter()
        .map(|r| Command::<2>::new(r.get(0), r.get(1)))
        .collect();
    let measured: Vec<Pose<2>> = rows
        .iter()
        .map(|r| to_machine(Pose::<2>::new(r.get(2), r.get(3))))
        .collect();
    let lines: Vec<usize> = rows.iter().map(|r| r.line).collect();
    let source = Source { file, lines: &lines };
    check(machine, &commands, &measured, &source, Options { frame_free })
        .map_err(|e| anyhow::anyhow!("{e}; nothing was written"))?;
    Ok(())
}

/// The file line (1-based) of measurement `index` (0-based).
fn line_of(lines: &[usize], index: usize) -> usize {
    lines.get(index).copied().unwrap_or(0)
}

/// A failure of the map fit, naming file lines (1-based) instead of indices.
fn map_error(file: &str, lines: &[usize], method: Method, err: MapError) -> anyhow::Error {
    match err {
        MapError::Duplicate { first, second } => anyhow::anyhow!(
            "{file}:{}: this measured pose and that of line {} are one pose of the map (their commands differ by less than 1 nm): measure each pose once",
            line_of(lines, second),
            line_of(lines, first)
        ),
        MapError::Kinematics { index, source } => {
            anyhow::anyhow!(
                "{file}:{}: the model cannot place this command: {source}",
                line_of(lines, index)
            )
        }
        other => anyhow::Error::new(other).context(format!("{file}: cannot build a {} map", method.name())),
    }
}

pub fn calibrate(args: &CalibrateArgs) -> Result<()> {
    if let Some(other) = super::generic::other_kind(args.machine.as_deref())? {
        return super::generic::calibrate(args, &other);
    }
    let nominal = load_machine(
        &MachineArg {
            machine: args.machine.clone(),
        },
        "calibrate",
    )?;
    // Hybrid: the identified machine is the model the map corrects, and the one it belongs to.
    let machine = match &args.base {
        None => nominal,
        Some(path) => {
            let base = load_machine(
                &MachineArg {
                    machine: Some(path.clone()),
                },
                "calibrate",
            )?;
            ensure!(
                args.machine.is_none() || base.geometry() == nominal.geometry(),
                "--base {}: its geometry differs from --machine's; a base must be identified from that machine",
                path.display()
            );
            base
        }
    };
    let frame = match &args.frame {
        None => None,
        Some(path) => Some(pkcal_io::frame::parse_frame(&name(path), &read_text(path)?)?),
    };
    let inputs: Vec<&Path> = [
        args.machine.as_deref(),
        args.base.as_deref(),
        args.frame.as_deref(),
        Some(args.measurements.as_path()),
    ]
    .into_iter()
    .flatten()
    .collect();
    ensure_distinct(&args.output, &inputs)?;
    let method = if args.method == "scattered" {
        Method::Scattered
    } else {
        Method::Bicubic
    };
    let smoothing = parse_smoothing(&args.smoothing)?;
    let file = name(&args.measurements);
    let text = read_text(&args.measurements)?;
    let measurements = parse_measurements(&file, &text)?;
    for m in &measurements {
        machine.check_command(&m.command).with_context(|| {
            format!(
                "{file}:{}: command (d1, d2) = ({}, {})",
                m.line, m.command.x, m.command.y
            )
        })?;
    }
    let mut samples: Vec<Sample> = measurements
        .iter()
        .map(|m| Sample {
            command: m.command,
            measured: frame.map_or(m.measured, |f| f.to_machine(&m.measured)),
        })
        .collect();
    check_plausible(
        &machine,
        &file,
        &text,
        |p| frame.map_or(p, |f| f.to_machine(&p)),
        false,
    )?;
    let spin = crate::progress::spinner("checking for gross errors");
    let lines: Vec<usize> = measurements.iter().map(|m| m.line).collect();
    let outliers =
        pkcal_calib::maps::find_outliers(&machine, &samples).map_err(|e| outlier_error(&file, &lines, e))?;
    spin.finish_and_clear();
    let mut dropped = Vec::new();
    let located = at_worst_readings(&file, &text, &measurements, &outliers, |p| {
        frame.map_or(p, |f| f.to_machine(&p))
    })?;
    if let Some(list) = super::outlier_list(&file, &measurements, &located, &outliers) {
        if !args.drop_outliers {
            bail!("{list}; check those readings, or pass --drop-outliers to leave them out");
        }
        eprintln!("warning: left out: {list}");
        for o in &outliers {
            let s = &mut samples[o.index];
            dropped.push(pkcal_io::map::MapMeasurement {
                d1: s.command.x,
                d2: s.command.y,
                x: s.measured.x,
                y: s.measured.y,
                readings: measurements[o.index].readings,
            });
            // A grid needs every node: there the prediction of the others stands in.
            s.measured = o.predicted;
        }
    }
    let keep: Vec<bool> = (0..samples.len())
        .map(|i| method == Method::Bicubic || !outliers.iter().any(|o| o.index == i))
        .collect();
    let fit_samples: Vec<Sample> = samples
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(s, _)| *s)
        .collect();
    let readings: Vec<usize> = measurements
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(m, _)| m.readings)
        .collect();
    let fit_lines: Vec<usize> = lines
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(l, _)| *l)
        .collect();
    let spin = crate::progress::spinner("fitting the map");
    let (field, report) = fit_map(&machine, &fit_samples, method, smoothing)
        .map_err(|e| map_error(&file, &fit_lines, method, e))?;
    spin.finish_and_clear();
    // The guard: a map that predicts the held-out poses worse than no map at all would make
    // the machine worse there. Refuse it.
    let before_rms_um = {
        let sq: f64 = fit_samples
            .iter()
            .map(|s| Ok((s.measured - machine.forward(&s.command)?).norm_squared()))
            .sum::<Result<f64, pkcal_core::KinematicsError>>()?;
        (sq / fit_samples.len() as f64).sqrt() * 1e3
    };
    if report.leave_out_rms_um.is_finite() && report.leave_out_rms_um >= before_rms_um {
        bail!(
            "{file}: refused: the map would make the machine worse at poses held out of the fit ({:.4} µm rms with the map, {:.4} µm without); nothing was written",
            report.leave_out_rms_um,
            before_rms_um
        );
    }
    let with_readings: Vec<(Sample, usize)> = fit_samples.iter().copied().zip(readings).collect();
    let mut map = MapFile::new(&machine, &with_readings, &field, &report, smoothing);
    if !dropped.is_empty() {
        map.dropped_outliers = dropped;
        map.content_sha256 = map.content_digest();
    }
    for v in [report.residual_rms_um, report.lambda[0], report.lambda[1]] {
        finite("a fit statistic", v)?;
    }
    write_atomic(&args.output, map.to_json().as_bytes(), args.force)?;
    for gap in &report.gaps {
        eprintln!(
            "warning: the measurements leave a gap around (x, y) = ({:.1}, {:.1}) mm: {:.1} mm to the nearest measured pose (typical spacing {:.1} mm); the map is less accurate there",
            gap.at.x, gap.at.y, gap.radius, gap.typical
        );
    }
    let readings: usize = measurements.iter().map(|m| m.readings).sum();
    if args.json.json {
        print_json(&json!({
            "method": method.name(), "lambda": report.lambda, "samples": report.samples, "readings": readings,
            "residual_rms_um": report.residual_rms_um,
            "leave_out_rms_um": if report.leave_out_rms_um.is_finite() { json!(report.leave_out_rms_um) } else { json!(null) },
            "leave_out": report.leave_out,
            "noise_um": report.noise_um,
            "expected_accuracy_um": if report.leave_out_rms_um.is_finite() { json!(report.expected_accuracy_um()) } else { json!(null) },
            "gaps": report.gaps.iter().map(|g| json!({"x": g.at.x, "y": g.at.y, "radius_mm": g.radius})).collect::<Vec<_>>(),
        }));
    } else {
        println!(
            "calibrate: {} map from {} measured poses ({readings} readings) -> {}",
            method.name(),
            report.samples,
            args.output.display()
        );
        println!(
            "  smoothing λ = {:e} (x), {:e} (y) [{}]",
            report.lambda[0], report.lambda[1], args.smoothing
        );
        println!(
            "  residual at the measured poses: {:.4} µm rms",
            report.residual_rms_um
        );
        if let Some(noise) = report.noise_um {
            println!("  measurement noise estimated from the residuals: {noise:.4} µm per axis");
        }
        if report.leave_out_rms_um.is_finite() {
            println!(
                "  leave-out check: {:.4} µm rms ({})",
                report.leave_out_rms_um, report.leave_out
            );
            println!(
                "  expected accuracy between measured poses: {:.4} µm rms (the leave-out error less the measurement noise; pessimistic: the refit has fewer poses)",
                report.expected_accuracy_um()
            );
        }
    }
    Ok(())
}

pub fn compensate_cmd(args: &CompensateArgs) -> Result<()> {
    if let Some(other) = super::generic::other_kind(args.machine.as_deref())? {
        return super::generic::compensate(args, &other);
    }
    let machine = load_machine(
        &MachineArg {
            machine: args.machine.clone(),
        },
        "compensate",
    )?;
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
    let outside = match args.outside.as_str() {
        "clamp" => Outside::Clamp,
        "extrapolate" => Outside::Extrapolate,
        _ => Outside::Refuse,
    };
    super::generic::refuse_v2_map(&args.map, &machine)?;
    let loaded = load_map(&name(&args.map), &read_text(&args.map)?, &machine)?;
    let (model, field) = (&loaded.machine, &loaded.field);
    let input = args
        .targets
        .as_ref()
        .or(args.path.as_ref())
        .context("--targets or --path is needed")?;
    let file = name(input);
    let points = parse_poses(&file, &read_text(input)?)?;
    let solve = |p: &Pose<2>, at: &dyn Fn() -> String| -> Result<Command<2>> {
        model.check_pose(p).with_context(at)?;
        let q = compensate(model, field, p, outside).with_context(at)?;
        model.check_command(&q).with_context(at)?;
        finite("d1", q.x)?;
        finite("d2", q.y)?;
        Ok(q)
    };
    // Every target checked against the workspace first, then compensated in parallel
    // batches (bit-identical to one by one); a failure names the target's line.
    for pt in &points {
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
    let mut rows: Vec<(Pose<2>, Command<2>)> = Vec::with_capacity(points.len());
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
    if args.path.is_some() {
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
            split_path(model, &rows, tol, &mut solve_at, &real).with_context(|| format!("{file}: --path"))?;
        eprintln!(
            "compensate: {} path points split into {} commands (tolerance {} µm)",
            rows.len(),
            out.len(),
            args.tolerance_um
        );
        rows = out;
    }
    write_atomic(&args.output, write_commands(&rows)?.as_bytes(), args.force)?;
    if args.path.is_none() {
        eprintln!(
            "compensate: wrote {} commands to {}",
            rows.len(),
            args.output.display()
        );
    }
    Ok(())
}
