//! The measurement workflow (`plan`, `measure`, `calibrate`, `compensate`, `identify`)
//! for the kinds other than the scissor, through the generic layers: each command's
//! scissor path stays as it was and hands a machine of another kind to these.

mod calibrate;
mod compensate;
mod frame;
mod identify;
mod identify_print;
pub mod klipper_weights;
mod measure;
pub mod montecarlo;
mod object;
mod observations;
mod optimal;
mod plan;
pub mod report;
mod report_measured;
mod report_truth;
mod robust;
pub mod simulate;

use std::path::Path;

use anyhow::Result;
use pkcal_core::kind::Unit;
use pkcal_core::{AnyMachine, KindInfo, Pose};

use crate::cli::MachineArg;

pub use calibrate::calibrate;
pub use compensate::compensate;
pub use identify::identify;
pub use measure::measure;
pub use plan::plan;

/// The machine of `path` when it is of a kind other than the scissor; `None` for a
/// scissor file or no file (the built-in scissor).
pub fn other_kind(path: Option<&Path>) -> Result<Option<AnyMachine>> {
    let Some(path) = path else { return Ok(None) };
    let arg = MachineArg {
        machine: Some(path.to_path_buf()),
    };
    Ok(match super::load_any_machine(&arg)? {
        AnyMachine::Scissor(_) => None,
        other => Some(other),
    })
}

fn name(path: &Path) -> String {
    path.display().to_string()
}

/// Which pose axes are positions (mm).
fn position_axes<const M: usize>(info: &KindInfo) -> [bool; M] {
    core::array::from_fn(|k| info.pose_axes.get(k).is_some_and(|a| a.unit == Unit::Millimetre))
}

/// σ per pose axis of an instrument of `noise_um` µm: `noise_um`·1e-3 in each axis's unit
/// (mm on positions; on angles 1 µm counts as 0.001°, a tracker's usual ratio).
fn sigma_of<const M: usize>(noise_um: f64) -> Pose<M> {
    Pose::<M>::repeat(noise_um * 1e-3)
}

/// `(x, y, z) = (1, 2, 3)` for the axes of `names`.
fn pose_text(names: impl Iterator<Item = &'static str>, values: &[f64]) -> String {
    let names: Vec<&str> = names.collect();
    let values: Vec<String> = values.iter().map(f64::to_string).collect();
    format!("({}) = ({})", names.join(", "), values.join(", "))
}

/// An error naming the map's kind and line when `map` is a version-2 map (of another
/// kind: the scissor's maps are version 1) handed to the scissor's `compensate`.
pub fn refuse_v2_map(map: &Path, machine: &pkcal_core::Scissor) -> Result<()> {
    let text = super::read_text(map)?;
    if pkcal_core::field::file::MapFile::from_json(&text).is_err() {
        return Ok(());
    }
    let machine = AnyMachine::Scissor(*machine);
    pkcal_io::survey::load_map::<2>(&name(map), &text, &machine)?;
    anyhow::bail!(
        "{}: a version-2 map; scissor-2015 machines use version-1 maps (`pkcal calibrate` writes them)",
        name(map)
    )
}

/// The physical plausibility of measured poses before any fit
/// ([`pkcal_calib::plausibility`]): an instrument that is stuck, swapped columns, another
/// frame or unit, "no reading" codes. Only for files that measure every pose coordinate
/// (a probe's `z` alone has no pose to align); each pose named at its first reading's line.
fn check_plausible<K: pkcal_core::Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    file: &str,
    set: &pkcal_io::samples::MeasurementSet<N, M>,
) -> Result<()> {
    use pkcal_calib::plausibility::{Options, Source, check};
    if set.measured_axes.contains(&false) {
        return Ok(());
    }
    let commands: Vec<_> = set.rows.iter().map(|r| r.command).collect();
    let measured: Vec<_> = set.rows.iter().map(|r| r.measured).collect();
    let lines: Vec<usize> = set.rows.iter().map(|r| r.lines[0]).collect();
    let source = Source { file, lines: &lines };
    check(
        machine,
        &commands,
        &measured,
        &source,
        Options { frame_free: false },
    )
    .map_err(|e| anyhow::anyhow!("{e}; nothing was written"))?;
    Ok(())
}
