//! `measure`: the virtual instrument reads the real machine at planned poses or given
//! commands; with commands and their targets, the position error left at each target.

use std::path::Path;

use anyhow::{Context, Result};
use pkcal_calib::ComponentStats;
use pkcal_core::{Command, Mechanism, Pose, Scissor};
use pkcal_io::points::{Reading, parse_commands, parse_poses, write_measurements};
use pkcal_sim::{Instrument, PhysicalMachine, Unmodelled, VirtualInstrument};
use serde_json::json;

use super::{check_instrument, name};
use crate::cli::{MachineArg, MeasureArgs};
use crate::commands::{load_machine, read_text};
use crate::output::{ensure_distinct, finite, print_json, write_atomic};

/// One pose to measure: its command, its target (when known) and where it was given
/// (file, line and values) for messages.
type Job = (Command<2>, Option<Pose<2>>, String);

pub fn measure(args: &MeasureArgs) -> Result<()> {
    if let Some(other) = crate::commands::generic::other_kind(args.machine.as_deref())? {
        return crate::commands::generic::measure(args, &other);
    }
    let (real, unmodelled, instrument) = measured_setup(args)?;
    let noise_um = args.noise_um.unwrap_or(instrument.noise_um);
    let repeats = args.repeats.unwrap_or(instrument.repeats);
    check_instrument(noise_um, repeats)?;
    check_output(args)?;
    let mut instrument = VirtualInstrument::new(Instrument { noise_um, repeats: 1 }, args.seed);
    let mut physical = PhysicalMachine::new(real, unmodelled);
    let jobs = measure_jobs(args, &real)?;
    let (readings, errors_um) = take_readings(&jobs, &mut physical, &mut instrument, repeats)?;
    write_readings(args, &readings, jobs.len())?;
    if args.commands.is_some() {
        report_verification(&errors_um, jobs.len(), args.json.json)?;
    }
    Ok(())
}

/// The real machine, its unmodelled errors and the instrument: from `--scenario`, or the
/// machine file with neither.
fn measured_setup(args: &MeasureArgs) -> Result<(Scissor, Unmodelled, Instrument)> {
    Ok(match &args.scenario {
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
    })
}

/// `-o` must not be one of the inputs.
fn check_output(args: &MeasureArgs) -> Result<()> {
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
    Ok(())
}

/// (command, target, place) per pose, all checked before anything is measured.
fn measure_jobs(args: &MeasureArgs, real: &Scissor) -> Result<Vec<Job>> {
    let mut jobs: Vec<Job> = Vec::new();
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
    Ok(jobs)
}

/// `repeats` readings per job, and the error of each mean against its target (µm), for
/// the jobs with one.
fn take_readings(
    jobs: &[Job],
    physical: &mut PhysicalMachine,
    instrument: &mut VirtualInstrument,
    repeats: u32,
) -> Result<(Vec<Reading>, Vec<f64>)> {
    let mut readings = Vec::with_capacity(jobs.len() * repeats as usize);
    let mut errors_um = Vec::new();
    for (q, target, at) in jobs {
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
    Ok((readings, errors_um))
}

/// The measurement file to `-o`, or to standard output for planned poses.
fn write_readings(args: &MeasureArgs, readings: &[Reading], poses: usize) -> Result<()> {
    let text = write_measurements(readings)?;
    match &args.output {
        Some(path) => {
            write_atomic(path, text.as_bytes(), args.force)?;
            errln!(
                "measure: wrote {} readings of {} poses to {}",
                readings.len(),
                poses,
                path.display()
            );
        }
        None if args.poses.is_some() => print!("{text}"),
        None => {}
    }
    Ok(())
}

fn report_verification(errors_um: &[f64], commands: usize, json: bool) -> Result<()> {
    if errors_um.is_empty() {
        errln!(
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
