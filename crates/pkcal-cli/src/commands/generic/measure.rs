//! `measure` for any kind: the virtual instrument on the real machine of `--machine`.

use std::path::Path;

use anyhow::{Context, Result};
use pkcal_calib::ComponentStats;
use pkcal_core::kind::Unit;
use pkcal_core::{AnyMachine, Command, Kind, Pose, with_machine};
use pkcal_io::samples::{parse_pose_set, write_readings};
use pkcal_io::survey::{parse_command_set, with_kind_hint};
use pkcal_sim::survey::{PoseInstrument, SurveyReading, measure as read_all};
use serde_json::json;

use super::{name, pose_text, sigma_of};
use crate::cli::MeasureArgs;
use crate::commands::read_text;
use crate::output::{ensure_distinct, finite, print_json, write_atomic};

/// `measure` on a real machine of another kind than the scissor.
pub fn measure(args: &MeasureArgs, real: &AnyMachine) -> Result<()> {
    let noise_um = args.noise_um.unwrap_or(0.0);
    let repeats = args.repeats.unwrap_or(1);
    crate::commands::workflow::check_instrument(noise_um, repeats)?;
    let inputs: Vec<&Path> = [
        args.machine.as_deref(),
        args.poses.as_deref(),
        args.commands.as_deref(),
    ]
    .into_iter()
    .flatten()
    .collect();
    if let Some(out) = &args.output {
        ensure_distinct(out, &inputs)?;
    }
    with_machine!(real, m => measure_kind(args, m, noise_um, repeats))
}

/// (command, target) per pose and where each comes from, all checked before measuring.
type Jobs<const N: usize, const M: usize> = (Vec<(Command<N>, Option<Pose<M>>)>, Vec<String>);

fn jobs_of<K: Kind<N, M>, const N: usize, const M: usize>(
    args: &MeasureArgs,
    real: &K,
) -> Result<Jobs<N, M>> {
    let info = K::INFO;
    let (mut jobs, mut places) = (Vec::new(), Vec::new());
    if let Some(path) = &args.poses {
        let (file, text) = (name(path), read_text(path)?);
        let poses = parse_pose_set::<M>(info, &file, &text).map_err(|e| with_kind_hint(e, info, &text))?;
        for (line, p) in poses {
            let at = format!(
                "{file}:{line}: target {}",
                pose_text(info.pose_names(), p.as_slice())
            );
            real.check_pose(&p).with_context(|| at.clone())?;
            let q = real.ideal_inverse(&p).with_context(|| at.clone())?;
            real.check_command(&q).with_context(|| at.clone())?;
            jobs.push((q, Some(p)));
            places.push(at);
        }
    } else if let Some(path) = &args.commands {
        let (file, text) = (name(path), read_text(path)?);
        for (line, q, target) in parse_command_set::<N, M>(info, &file, &text)? {
            let at = format!(
                "{file}:{line}: command {}",
                pose_text(info.command_names(), q.as_slice())
            );
            real.check_command(&q).with_context(|| at.clone())?;
            jobs.push((q, target));
            places.push(at);
        }
    }
    Ok((jobs, places))
}

fn measure_kind<K: Kind<N, M>, const N: usize, const M: usize>(
    args: &MeasureArgs,
    real: &K,
    noise_um: f64,
    repeats: u32,
) -> Result<()> {
    let info = K::INFO;
    let (jobs, places) = jobs_of(args, real)?;
    let mut instrument = PoseInstrument::new(&sigma_of::<M>(noise_um), args.seed);
    let readings = read_all(real, &jobs, &mut instrument, repeats)
        .map_err(|(i, e)| anyhow::Error::new(e).context(places[i].clone()))?;
    for r in &readings {
        for v in r.1.iter() {
            finite("a measured coordinate", *v)?;
        }
    }
    let text = write_readings(info, [true; M], &readings)?;
    match &args.output {
        Some(path) => {
            write_atomic(path, text.as_bytes(), args.force)?;
            errln!(
                "measure: wrote {} readings of {} poses to {}",
                readings.len(),
                jobs.len(),
                path.display()
            );
        }
        None if args.poses.is_some() => out!("{text}"),
        None => {}
    }
    if args.commands.is_some() {
        report_verification(real, &readings, repeats, args.json.json)?;
    }
    Ok(())
}

/// The error of the mean reading against the target per command: the position part
/// (Euclidean over the mm axes, µm) and, for kinds with angles, the largest angle error.
fn report_verification<K: Kind<N, M>, const N: usize, const M: usize>(
    real: &K,
    readings: &[SurveyReading<N, M>],
    repeats: u32,
    json: bool,
) -> Result<()> {
    let units: Vec<Unit> = K::INFO.pose_axes.iter().map(|a| a.unit).collect();
    let (mut position_um, mut angle_deg) = (Vec::new(), 0.0f64);
    for group in readings.chunks(repeats.max(1) as usize) {
        let Some(target) = group[0].2 else { continue };
        let mean = group.iter().fold(Pose::<M>::zeros(), |a, r| a + r.1) / group.len() as f64;
        let e = real.pose_error(&mean, &target);
        let pos: f64 = (0..M)
            .filter(|k| units[*k] == Unit::Millimetre)
            .map(|k| e[k] * e[k])
            .sum();
        position_um.push(pos.sqrt() * 1e3);
        for k in (0..M).filter(|k| units[*k] != Unit::Millimetre) {
            angle_deg = angle_deg.max(e[k].abs());
        }
    }
    if position_um.is_empty() {
        errln!(
            "measure: {} commands measured; the file gives no targets, so there is no error to report",
            readings.len() / repeats.max(1) as usize
        );
        return Ok(());
    }
    let s = ComponentStats::of(position_um.iter().copied());
    let angles = units.iter().any(|u| *u != Unit::Millimetre);
    if json {
        let mut v = json!({
            "points": position_um.len(),
            "max_um": finite("max", s.max)?, "mean_um": finite("mean", s.mean)?,
            "rms_um": finite("rms", s.rms)?, "p95_um": finite("p95", s.p95)?,
        });
        if angles {
            v["max_angle_deg"] = json!(finite("angle", angle_deg)?);
        }
        print_json(&v);
    } else {
        outln!(
            "position error at {} targets (measured − target, Euclidean), µm:",
            position_um.len()
        );
        outln!(
            "  max {:.4}  mean {:.4}  rms {:.4}  P95 {:.4}",
            s.max,
            s.mean,
            s.rms,
            s.p95
        );
        if angles {
            outln!("  largest orientation error: {angle_deg:.6}°");
        }
    }
    Ok(())
}
