//! `plan --optimal N --from candidates.csv` for any kind: the N candidate poses that are
//! D-optimal for identifying the machine's parameters ([`pkcal_calib::design`]), with the
//! determinant compared against evenly spaced candidates of the same number.

use anyhow::{Context, Result, ensure};
use pkcal_calib::design::{choose, log_det_of};
use pkcal_calib::ident::{IdentOptions, Observation};
use pkcal_core::{Kind, Pose};
use pkcal_io::samples::{parse_pose_set, write_pose_set};

use super::identify::SIGMA;
use super::{name, pose_text};
use crate::cli::PlanArgs;
use crate::commands::read_text;
use crate::output::write_atomic;

/// The candidates of `--from`, each inside the workspace, as full-pose observations at the
/// nominal commands (σ [`SIGMA`] per coordinate, as `identify` weighs them).
fn candidates<K: Kind<N, M>, const N: usize, const M: usize>(
    args: &PlanArgs,
    m: &K,
) -> Result<(Vec<Pose<M>>, Vec<Observation<N, M>>)> {
    let path = args
        .from
        .as_ref()
        .context("--optimal needs --from candidates.csv")?;
    let file = name(path);
    let rows = parse_pose_set::<M>(K::INFO, &file, &read_text(path)?)?;
    let mut poses = Vec::with_capacity(rows.len());
    let mut observations = Vec::with_capacity(rows.len());
    for (line, pose) in rows {
        let at = || {
            format!(
                "{file}:{line}: candidate {}",
                pose_text(K::INFO.pose_names(), pose.as_slice())
            )
        };
        m.check_pose(&pose).with_context(at)?;
        let command = m.ideal_inverse(&pose).with_context(at)?;
        let measured = m.forward(&command).with_context(at)?;
        observations.push(Observation::full_pose(command, measured, SIGMA));
        poses.push(pose);
    }
    Ok((poses, observations))
}

/// `plan --optimal` on a machine of any kind but the scissor (whose own planner stays).
pub fn plan_optimal<K: Kind<N, M>, const N: usize, const M: usize>(args: &PlanArgs, m: &K) -> Result<()> {
    let n = args.optimal.unwrap_or(0);
    let (poses, observations) = candidates(args, m)?;
    ensure!(
        n >= 1 && n <= poses.len(),
        "--optimal {n}: must be between 1 and the {} candidates",
        poses.len()
    );
    let options = IdentOptions::default();
    let design = choose(m, &observations, n, &options).map_err(|e| anyhow::anyhow!("plan --optimal: {e}"))?;
    let stride = poses.len() as f64 / n as f64;
    let even: Vec<_> = (0..n)
        .map(|k| observations[(k as f64 * stride) as usize].clone())
        .collect();
    let plain = log_det_of(m, &even, &options, &design.parameters)?;
    let chosen: Vec<Pose<M>> = design.chosen.iter().map(|k| poses[*k]).collect();
    let text = write_pose_set(K::INFO, &chosen)?;
    match &args.output {
        Some(path) => write_atomic(path, text.as_bytes(), args.force)?,
        None => out!("{text}"),
    }
    errln!(
        "plan --optimal: {n} of {} candidates, D-optimal for the {} parameters they can identify",
        poses.len(),
        design.parameters.len()
    );
    errln!("  ln det(JᵀJ) (columns scaled by each parameter's typical error, σ {SIGMA} per coordinate)");
    errln!("  {:<34}{:>14.4}", "optimal plan", design.log_det);
    errln!("  {:<34}{:>14.4}", format!("{n} evenly spaced candidates"), plain);
    Ok(())
}
