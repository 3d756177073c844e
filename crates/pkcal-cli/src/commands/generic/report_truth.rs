//! `report --real REAL.toml`: the error field of a known real machine (a simulation's
//! truth) on dense grids over the slices, when the controller drives it with the nominal
//! kinematics, and after compensation: by a map ([`pkcal_core::compensation`]) or by the
//! identified model's real inverse kinematics (what `pkcal ik --real` commands).

use anyhow::{Context, Result};
use pkcal_core::compensation::{Outside, compensate};
use pkcal_core::{AnyMachine, Kind, Pose};
use pkcal_report::html::{Block, Section};
use pkcal_report::sampling::grid_slice;

use super::name;
use super::report::{
    LoadedMap, SliceSet, bed_height, checked_heights, default_heights, figures_of, load_the_map,
    same_machine, stats_table,
};
use crate::cli::ReportInputs;
use crate::commands::report::Named;

/// Cells per side of the heat maps' grids.
const HEAT_GRID: usize = 31;
/// Points per side of the vector plots' grids.
const VECTOR_GRID: usize = 15;

/// The figures and sections of a known-truth report.
pub fn gather<K: Kind<N, M>, const N: usize, const M: usize>(
    inputs: &ReportInputs,
    machine: &AnyMachine,
    m: &K,
) -> Result<(Vec<Named>, Vec<Section>)> {
    let real_path = inputs.real.as_deref().context("--real is needed")?;
    let real = same_machine("--real", real_path, machine, m)?;
    let heights = match &inputs.heights {
        Some(h) => checked_heights(m, h)?,
        None => default_heights(m),
    };
    let identified = inputs
        .identified
        .as_deref()
        .map(|p| same_machine("--identified", p, machine, m))
        .transpose()?;
    let map = load_the_map(inputs, machine, m, identified.as_ref())?;
    let angles = M > 3;
    let before = slices(m, &heights, "before calibration", |p| {
        let q = m.ideal_inverse(p).ok()?;
        error_at(&real, &q, p)
    });
    let what = format!(
        "the real machine ({}) driven by the nominal kinematics",
        name(real_path)
    );
    let mut figures = figures_of(&before, "", angles, &what);
    let mut sets = vec![before];
    let mut notes = Vec::new();
    if let Some(map) = &map {
        let set = slices(m, &heights, "after the map", |p| {
            let q = compensate(&map.model, &map.field, p, Outside::Refuse).ok()?;
            error_at(&real, &q, p)
        });
        figures.extend(figures_of(&set, "-after", angles, &map_what(map)));
        notes.push(format!(
            "After the map: the commands of `pkcal compensate` (the map's solve with the {} model); blank where a target needs the map outside its region.",
            if map.hybrid { "identified" } else { "nominal" }
        ));
        sets.push(set);
    }
    if let Some(id) = &identified {
        let set = slices(m, &heights, "after identification", |p| {
            let q = id.inverse(p).ok()?;
            error_at(&real, &q, p)
        });
        if map.is_none() {
            figures.extend(figures_of(
                &set,
                "-after",
                angles,
                "the real machine driven by the identified model's inverse kinematics",
            ));
        }
        notes.push(
            "After identification: the commands of `pkcal ik --real` with the identified machine.".into(),
        );
        sets.push(set);
    }
    let mut blocks = vec![Block::Text(format!(
        "The error of the real machine (reached pose − target, in the kind's pose-error chart) over horizontal slices of the workspace: a {HEAT_GRID} × {HEAT_GRID} grid for heat maps, {VECTOR_GRID} × {VECTOR_GRID} for vectors, only admissible targets.{}",
        if angles {
            " Targets at the home orientation."
        } else {
            ""
        }
    ))];
    blocks.extend(notes.into_iter().map(Block::Text));
    blocks.push(stats_table(&sets.iter().collect::<Vec<_>>()));
    let sections = vec![Section {
        heading: "Error of the real machine over slices of the workspace".into(),
        blocks,
    }];
    Ok((figures, sections))
}

fn map_what<K, const M: usize>(map: &LoadedMap<K, M>) -> String {
    format!(
        "the real machine at the map's commands ({} model)",
        if map.hybrid { "identified" } else { "nominal" }
    )
}

/// Where the real machine is at `q`, against the target `p`.
fn error_at<K: Kind<N, M>, const N: usize, const M: usize>(
    real: &K,
    q: &pkcal_core::Command<N>,
    p: &Pose<M>,
) -> Option<Pose<M>> {
    Some(real.pose_error(&real.forward(q).ok()?, p))
}

/// The slices of the error field `error`: the bed and each height.
fn slices<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    heights: &[f64],
    label: &str,
    mut error: impl FnMut(&Pose<M>) -> Option<Pose<M>>,
) -> SliceSet {
    SliceSet {
        label: label.into(),
        bed: bed_height(m).map(|z| grid_slice(m, z, HEAT_GRID, &mut error)),
        heat: heights
            .iter()
            .map(|z| grid_slice(m, *z, HEAT_GRID, &mut error))
            .collect(),
        vectors: heights
            .iter()
            .map(|z| grid_slice(m, *z, VECTOR_GRID, &mut error))
            .collect(),
    }
}
