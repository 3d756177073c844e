//! `calibrate`: a compensation map fitted to measurements, after the plausibility and
//! gross-error checks, refused when it would make the machine worse at held-out poses.

use std::path::Path;

use anyhow::{Context, Result, bail, ensure};
use pkcal_calib::identify::Frame;
use pkcal_calib::maps::{FitReport, FittedField, Method, Outlier, Sample, Smoothing, fit_map};
use pkcal_core::{Mechanism, Pose, Scissor};
use pkcal_io::map::{MapFile, MapMeasurement};
use pkcal_io::points::{Measurement, parse_measurements};
use serde_json::json;

use super::checks::{at_worst_readings, check_plausible, map_error, outlier_error};
use super::name;
use crate::cli::{CalibrateArgs, MachineArg};
use crate::commands::{load_machine, read_text};
use crate::output::{ensure_distinct, finite, print_json, write_atomic};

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

pub fn calibrate(args: &CalibrateArgs) -> Result<()> {
    if let Some(other) = crate::commands::generic::other_kind(args.machine.as_deref())? {
        return crate::commands::generic::calibrate(args, &other);
    }
    let machine = calibration_model(args)?;
    let frame = match &args.frame {
        None => None,
        Some(path) => Some(pkcal_io::frame::parse_frame(&name(path), &read_text(path)?)?),
    };
    check_output(args)?;
    let method = if args.method == "scattered" {
        Method::Scattered
    } else {
        Method::Bicubic
    };
    let smoothing = parse_smoothing(&args.smoothing)?;
    let file = name(&args.measurements);
    let text = read_text(&args.measurements)?;
    let measurements = read_measurements(&machine, &file, &text)?;
    let to_machine = |p: Pose<2>| frame.map_or(p, |f: Frame| f.to_machine(&p));
    let mut samples: Vec<Sample> = measurements
        .iter()
        .map(|m| Sample {
            command: m.command,
            measured: to_machine(m.measured),
        })
        .collect();
    check_plausible(&machine, &file, &text, to_machine, false)?;
    let spin = crate::progress::spinner("checking for gross errors");
    let lines: Vec<usize> = measurements.iter().map(|m| m.line).collect();
    let outliers =
        pkcal_calib::maps::find_outliers(&machine, &samples).map_err(|e| outlier_error(&file, &lines, e))?;
    spin.finish_and_clear();
    let located = at_worst_readings(&file, &text, &measurements, &outliers, to_machine)?;
    let dropped = drop_outliers(args, &file, &measurements, &located, &outliers, &mut samples)?;
    let kept = Kept::new(method, &outliers, &samples, &measurements, &lines);
    let (field, report) = fit_guarded(&machine, &kept, method, smoothing, &file)?;
    write_map(args, &machine, kept, &field, &report, smoothing, dropped)?;
    warn_gaps(&report);
    let readings: usize = measurements.iter().map(|m| m.readings).sum();
    if args.json.json {
        print_json_report(method, &report, readings);
    } else {
        print_text_report(args, method, &report, readings);
    }
    Ok(())
}

/// The model the map corrects: `--machine`, or with `--base` the identified machine (a
/// hybrid calibration), which must have `--machine`'s geometry.
fn calibration_model(args: &CalibrateArgs) -> Result<Scissor> {
    let nominal = load_machine(
        &MachineArg {
            machine: args.machine.clone(),
        },
        "calibrate",
    )?;
    // Hybrid: the identified machine is the model the map corrects, and the one it belongs to.
    Ok(match &args.base {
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
    })
}

/// `-o` must not be one of the inputs.
fn check_output(args: &CalibrateArgs) -> Result<()> {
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
    Ok(())
}

/// The measurement file, every command checked against the machine's limits.
fn read_measurements(machine: &Scissor, file: &str, text: &str) -> Result<Vec<Measurement>> {
    let measurements = parse_measurements(file, text)?;
    for m in &measurements {
        machine.check_command(&m.command).with_context(|| {
            format!(
                "{file}:{}: command (d1, d2) = ({}, {})",
                m.line, m.command.x, m.command.y
            )
        })?;
    }
    Ok(measurements)
}

/// Refuses gross errors unless `--drop-outliers`; with it, warns, replaces each by the
/// prediction of the others (a grid needs every node) and returns the dropped readings.
fn drop_outliers(
    args: &CalibrateArgs,
    file: &str,
    measurements: &[Measurement],
    located: &[Measurement],
    outliers: &[Outlier],
    samples: &mut [Sample],
) -> Result<Vec<MapMeasurement>> {
    let mut dropped = Vec::new();
    if let Some(list) = crate::commands::outlier_list(file, measurements, located, outliers) {
        if !args.drop_outliers {
            bail!("{list}; check those readings, or pass --drop-outliers to leave them out");
        }
        errln!("warning: left out: {list}");
        for o in outliers {
            let s = &mut samples[o.index];
            dropped.push(MapMeasurement {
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
    Ok(dropped)
}

/// The samples the map is fitted to (a scattered map leaves the gross errors out), with
/// their readings and file lines.
struct Kept {
    samples: Vec<Sample>,
    readings: Vec<usize>,
    lines: Vec<usize>,
}

impl Kept {
    fn new(
        method: Method,
        outliers: &[Outlier],
        samples: &[Sample],
        measurements: &[Measurement],
        lines: &[usize],
    ) -> Self {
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
        Self {
            samples: fit_samples,
            readings,
            lines: fit_lines,
        }
    }
}

/// The map fit, refused when it predicts the held-out poses worse than no map at all.
fn fit_guarded(
    machine: &Scissor,
    kept: &Kept,
    method: Method,
    smoothing: Smoothing,
    file: &str,
) -> Result<(FittedField, FitReport)> {
    let fit_samples = &kept.samples;
    let spin = crate::progress::spinner("fitting the map");
    let (field, report) = fit_map(machine, fit_samples, method, smoothing)
        .map_err(|e| map_error(file, &kept.lines, method, e))?;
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
    Ok((field, report))
}

/// Writes the map file, with the dropped gross errors when there are any.
fn write_map(
    args: &CalibrateArgs,
    machine: &Scissor,
    kept: Kept,
    field: &FittedField,
    report: &FitReport,
    smoothing: Smoothing,
    dropped: Vec<MapMeasurement>,
) -> Result<()> {
    let with_readings: Vec<(Sample, usize)> = kept.samples.iter().copied().zip(kept.readings).collect();
    let mut map = MapFile::new(machine, &with_readings, field, report, smoothing);
    if !dropped.is_empty() {
        map.dropped_outliers = dropped;
        map.content_sha256 = map.content_digest();
    }
    for v in [report.residual_rms_um, report.lambda[0], report.lambda[1]] {
        finite("a fit statistic", v)?;
    }
    write_atomic(&args.output, map.to_json().as_bytes(), args.force)?;
    Ok(())
}

/// A warning for each place the measurements leave uncovered.
fn warn_gaps(report: &FitReport) {
    for gap in &report.gaps {
        errln!(
            "warning: the measurements leave a gap around (x, y) = ({:.1}, {:.1}) mm: {:.1} mm to the nearest measured pose (typical spacing {:.1} mm); the map is less accurate there",
            gap.at.x,
            gap.at.y,
            gap.radius,
            gap.typical
        );
    }
}

/// The `--json` summary of the fit.
fn print_json_report(method: Method, report: &FitReport, readings: usize) {
    print_json(&json!({
        "method": method.name(), "lambda": report.lambda, "samples": report.samples, "readings": readings,
        "residual_rms_um": report.residual_rms_um,
        "leave_out_rms_um": if report.leave_out_rms_um.is_finite() { json!(report.leave_out_rms_um) } else { json!(null) },
        "leave_out": report.leave_out,
        "noise_um": report.noise_um,
        "expected_accuracy_um": if report.leave_out_rms_um.is_finite() { json!(report.expected_accuracy_um()) } else { json!(null) },
        "gaps": report.gaps.iter().map(|g| json!({"x": g.at.x, "y": g.at.y, "radius_mm": g.radius})).collect::<Vec<_>>(),
    }));
}

/// The text summary of the fit.
fn print_text_report(args: &CalibrateArgs, method: Method, report: &FitReport, readings: usize) {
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
