//! `identify` and `identify --analyze` for the scissor: the error parameters (and the
//! instrument's frame) identified from measured poses, after the plausibility and
//! gross-error checks, refused when the identified model predicts held-out poses worse.

use std::path::Path;

use anyhow::{Context, Result, bail, ensure};
use pkcal_calib::identify::{
    Frame, Identification, IdentifyError, IdentifyOptions, Loss, analyze, identify, residual_jacobian,
};
use pkcal_calib::maps::Sample;
use pkcal_core::{Command, Mechanism, Scissor};
use pkcal_io::points::{Measurement, parse_measurements, parse_poses};

use super::report::{print_identify_json, print_identify_text};
use super::{analysis_json, frame_file_name, free_params, print_analysis};
use crate::cli::{IdentifyArgs, MachineArg};
use crate::commands::workflow::{at_worst_readings, check_plausible, outlier_error};
use crate::commands::{load_machine, read_text};
use crate::output::{ensure_distinct, finite, print_json, write_atomic};

pub fn identify_cmd(args: &IdentifyArgs) -> Result<()> {
    if let Some(other) = crate::commands::generic::other_kind(args.machine.as_deref())? {
        return crate::commands::generic::identify(args, &other);
    }
    crate::commands::generic::klipper_weights::refuse_kind(args, "scissor-2015")?;
    refuse_other_kinds_flags(args)?;
    let machine = load_machine(
        &MachineArg {
            machine: args.machine.clone(),
        },
        "identify",
    )?;
    let free = free_params(&args.params, args.fix.as_deref())?;
    if let Some(poses_path) = &args.analyze {
        return analyze_plan(args, &machine, &free, poses_path);
    }
    let meas_path = args
        .measurements
        .as_ref()
        .context("--measurements or --analyze is needed")?;
    let output = args
        .output
        .as_ref()
        .context("-o FILE is needed: where to write the identified machine")?;
    let frame_path = frame_file_name(output);
    check_outputs(args, meas_path, output, &frame_path)?;
    let file = meas_path.display().to_string();
    let text = read_text(meas_path)?;
    let measurements = parse_measurements(&file, &text)?;
    let samples: Vec<Sample> = measurements
        .iter()
        .map(|m| Sample {
            command: m.command,
            measured: m.measured,
        })
        .collect();
    check_plausible(&machine, &file, &text, |p| p, args.frame)?;
    let loss = if args.loss == "huber" {
        Loss::Huber
    } else {
        Loss::L2
    };
    let (samples, lines) = screen_outliers(args, &machine, &file, &text, &measurements, samples, loss)?;
    let options = IdentifyOptions {
        free,
        frame: args.frame,
        loss,
    };
    let spin = crate::progress::spinner("identifying");
    let id = identify(&machine, &samples, &options).map_err(|e| identify_error(&file, &lines, e))?;
    held_out_guard(&machine, &samples, &lines, &options, &file)?;
    spin.finish_and_clear();
    write_identified(args, &id, output, &frame_path)?;
    let outlier_rows: Vec<usize> = id.outliers.iter().map(|k| lines[*k]).collect();
    if args.json.json {
        print_identify_json(&id, &outlier_rows);
    } else {
        print_identify_text(args, &id, samples.len(), output, &frame_path, &outlier_rows);
    }
    Ok(())
}

/// Refuses the flags that only the linear delta and the Stewart platform take.
fn refuse_other_kinds_flags(args: &IdentifyArgs) -> Result<()> {
    anyhow::ensure!(
        args.bounds.is_none() && args.tolerances.is_none(),
        "`pkcal identify --bounds` and `--tolerances` are for the linear delta and the Stewart platform; the scissor-2015 identification takes --params and --fix"
    );
    anyhow::ensure!(
        args.residuals == "pose",
        "`pkcal identify --residuals ik` is for the linear delta and the Stewart platform; the scissor-2015 identification compares poses"
    );
    anyhow::ensure!(
        args.distances.is_none(),
        "`pkcal identify --distances` is for the linear delta and the Stewart platform; a scissor-2015 is identified from measured poses (--measurements)"
    );
    anyhow::ensure!(
        args.sigma_um == crate::cli::DEFAULT_SIGMA_UM
            && args.sigma_deg == crate::cli::DEFAULT_SIGMA_DEG
            && args.distance_sigma_um == crate::cli::DEFAULT_DISTANCE_SIGMA_UM,
        "`pkcal identify --sigma-um`, `--sigma-deg` and `--distance-sigma-um` are for the linear delta and the Stewart platform; the scissor-2015 identification estimates its noise from the residuals (--loss huber for gross errors)"
    );
    Ok(())
}

/// `identify --analyze`: the identifiability of the parameters from planned poses, before
/// anything is measured.
fn analyze_plan(args: &IdentifyArgs, machine: &Scissor, free: &[usize], poses_path: &Path) -> Result<()> {
    let file = poses_path.display().to_string();
    let commands: Vec<Command<2>> = parse_poses(&file, &read_text(poses_path)?)?
        .iter()
        .map(|p| {
            let at = || {
                format!(
                    "{file}:{}: target (x, y) = ({}, {})",
                    p.line, p.value.x, p.value.y
                )
            };
            machine.check_pose(&p.value).with_context(at)?;
            machine.ideal_inverse(&p.value).with_context(at)
        })
        .collect::<Result<_>>()?;
    let (j, names) = residual_jacobian(machine, &commands, free, args.frame)?;
    let a = analyze(&j, &names);
    if args.json.json {
        print_json(&analysis_json(&a));
    } else {
        println!(
            "identify --analyze: {} planned poses, {} parameters",
            commands.len(),
            names.len()
        );
        print_analysis(&a, "of the planned poses");
    }
    Ok(())
}

/// Every output (the machine, and with `--frame` the frame file) is checked before any
/// is written (and before the work): not an input, and not there already unless `--force`.
fn check_outputs(args: &IdentifyArgs, meas_path: &Path, output: &Path, frame_path: &Path) -> Result<()> {
    let inputs: Vec<&Path> = [args.machine.as_deref(), Some(meas_path)]
        .into_iter()
        .flatten()
        .collect();
    ensure_distinct(output, &inputs)?;
    let outputs: Vec<&Path> = if args.frame {
        vec![output, frame_path]
    } else {
        vec![output]
    };
    // Every output is checked before any is written (and before the work).
    for out in &outputs {
        ensure_distinct(out, &inputs)?;
        ensure!(
            args.force || !out.exists(),
            "{} exists already: pass --force to overwrite it; nothing was written",
            out.display()
        );
    }
    Ok(())
}

/// Gross errors first, against the other measurements (not against a model that is
/// still to be identified): refused, left out with `--drop-outliers`, or down-weighted by
/// `--loss huber`. Returns the samples to identify from and their file lines.
fn screen_outliers(
    args: &IdentifyArgs,
    machine: &Scissor,
    file: &str,
    text: &str,
    measurements: &[Measurement],
    samples: Vec<Sample>,
    loss: Loss,
) -> Result<(Vec<Sample>, Vec<usize>)> {
    // The frame case compares in the tracker's frame: a rigid transform does not change
    // which readings disagree with their neighbours.
    let mut lines: Vec<usize> = measurements.iter().map(|m| m.line).collect();
    let outliers = if args.frame {
        Vec::new()
    } else {
        pkcal_calib::maps::find_outliers(machine, &samples).map_err(|e| outlier_error(file, &lines, e))?
    };
    let mut samples = samples;
    let located = at_worst_readings(file, text, measurements, &outliers, |p| p)?;
    if let Some(list) = crate::commands::outlier_list(file, measurements, &located, &outliers) {
        if !args.drop_outliers && loss != Loss::Huber {
            bail!(
                "{list}; check those readings, pass --drop-outliers to leave them out, or --loss huber to down-weight them"
            );
        }
        if args.drop_outliers {
            errln!("warning: left out: {list}");
            let drop: Vec<usize> = outliers.iter().map(|o| o.index).collect();
            samples = samples
                .iter()
                .enumerate()
                .filter(|(i, _)| !drop.contains(i))
                .map(|(_, s)| *s)
                .collect();
            lines = lines
                .iter()
                .enumerate()
                .filter(|(i, _)| !drop.contains(i))
                .map(|(_, l)| *l)
                .collect();
        } else {
            errln!("warning: down-weighted by the Huber loss: {list}");
        }
    }
    Ok((samples, lines))
}

/// The guard: identify again without every fifth pose and compare, at those poses, the
/// identified model's prediction with the starting model's. A model that predicts them
/// worse would make the machine worse: refuse it.
fn held_out_guard(
    machine: &Scissor,
    samples: &[Sample],
    lines: &[usize],
    options: &IdentifyOptions,
    file: &str,
) -> Result<()> {
    let held: Vec<Sample> = samples
        .iter()
        .copied()
        .enumerate()
        .filter(|(i, _)| i % 5 == 0)
        .map(|(_, s)| s)
        .collect();
    let train: Vec<Sample> = samples
        .iter()
        .copied()
        .enumerate()
        .filter(|(i, _)| i % 5 != 0)
        .map(|(_, s)| s)
        .collect();
    if train.len() >= 10 && !held.is_empty() {
        let train_lines: Vec<usize> = lines
            .iter()
            .copied()
            .enumerate()
            .filter(|(i, _)| i % 5 != 0)
            .map(|(_, l)| l)
            .collect();
        let check = identify(machine, &train, options).map_err(|e| {
            identify_error(file, &train_lines, e).context("identification of the held-in poses")
        })?;
        let rms = |m: &Scissor, f: &Frame| -> Result<f64> {
            let mut sq = 0.0;
            for s in &held {
                sq += (f.to_instrument(&m.forward(&s.command)?) - s.measured).norm_squared();
            }
            Ok((sq / held.len() as f64).sqrt() * 1e3)
        };
        let start_frame = if options.frame {
            check.frame
        } else {
            Frame::default()
        };
        let (with, without) = (rms(&check.machine, &check.frame)?, rms(machine, &start_frame)?);
        ensure!(
            with < without,
            "{file}: refused: the identified model predicts poses held out of the fit worse than the starting model ({with:.4} µm rms against {without:.4} µm); nothing was written"
        );
    }
    Ok(())
}

/// Writes the identified machine to `output` and, with `--frame`, the frame to
/// `frame_path`, once every identified value is finite.
fn write_identified(
    args: &IdentifyArgs,
    id: &Identification<Scissor>,
    output: &Path,
    frame_path: &Path,
) -> Result<()> {
    for v in id.values.iter().chain(id.std_errors.iter().flatten()) {
        finite("an identified value", *v)?;
    }
    write_atomic(
        output,
        pkcal_io::machine_to_toml(&id.machine).as_bytes(),
        args.force,
    )?;
    if args.frame {
        write_atomic(
            frame_path,
            pkcal_io::frame::frame_to_toml(&id.frame).as_bytes(),
            args.force,
        )?;
    }
    Ok(())
}

/// An identification failure, naming file lines (1-based) instead of indices.
fn identify_error(file: &str, lines: &[usize], err: IdentifyError) -> anyhow::Error {
    match err {
        IdentifyError::Kinematics { index, source } => anyhow::anyhow!(
            "{file}:{}: the model cannot place this command during identification: {source}",
            lines.get(index).copied().unwrap_or(0)
        ),
        other => anyhow::Error::new(other).context(format!("{file}: identification failed")),
    }
}
