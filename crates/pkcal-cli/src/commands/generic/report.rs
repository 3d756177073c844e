//! `report` and `plot` for the kinds whose pose starts with x, y, z (the linear delta, the
//! Stewart platform): figures of horizontal slices ([`pkcal_report::slices`]) of measured
//! data ([`super::report_measured`]) or of a known real machine ([`super::report_truth`]).

use std::path::Path;

use anyhow::{Result, ensure};
use pkcal_core::field::{Field, MAX_DIMENSION};
use pkcal_core::{AnyMachine, Kind};
use pkcal_io::survey::load_map;
use pkcal_report::Slice;
use pkcal_report::html::{Block, Section};
use pkcal_report::sampling::slice_is_reachable;
use pkcal_report::slices::{
    orientation_error_deg, orientation_error_figure, xy_error_figure, z_error_figure,
};

use super::name;
use crate::cli::{MachineArg, ReportInputs};
use crate::commands::read_text;
use crate::commands::report::{Named, um};

/// Cells per side of the grids on which reachability of a slice is checked.
const REACH_GRID: usize = 41;

/// The figures, the sections and the title of a report on a machine of a kind with a z
/// axis.
pub fn gather(inputs: &ReportInputs, machine: &AnyMachine) -> Result<(Vec<Named>, Vec<Section>, String)> {
    let info = machine.info();
    let axes: Vec<&str> = info.pose_names().take(3).collect();
    ensure!(
        axes == ["x", "y", "z"],
        "`pkcal report` draws slices of poses x, y, z; a {} pose is ({})",
        info.name,
        info.pose_names().collect::<Vec<_>>().join(", ")
    );
    pkcal_core::with_machine!(machine, m => gather_kind(inputs, machine, m))
}

fn gather_kind<K: Kind<N, M>, const N: usize, const M: usize>(
    inputs: &ReportInputs,
    machine: &AnyMachine,
    m: &K,
) -> Result<(Vec<Named>, Vec<Section>, String)> {
    let kind = K::INFO.name;
    let (figures, mut sections, title) = if inputs.real.is_some() {
        let (f, s) = super::report_truth::gather(inputs, machine, m)?;
        (f, s, format!("pkcal report: the error field of a known {kind}"))
    } else {
        let (f, s) = super::report_measured::gather(inputs, machine, m)?;
        (f, s, format!("pkcal report: measured data of a {kind}"))
    };
    let file = inputs.machine.as_deref().map(name).unwrap_or_default();
    sections.push(Section {
        heading: "Inputs".into(),
        blocks: vec![
            Block::Text(format!("The nominal machine ({file}), the controller's model:")),
            Block::Pre(pkcal_io::machine_file::any_machine_to_toml(machine)),
        ],
    });
    Ok((figures, sections, title))
}

/// The z range of a kind's pose bounds, mm.
fn z_range<K: Kind<N, M>, const N: usize, const M: usize>(m: &K) -> [f64; 2] {
    m.pose_bounds()[2]
}

/// The bed of a machine that positions a tool (a pose of x, y, z alone): the lowest z of
/// its workspace (a delta's `minimum_z_position`), when that slice holds admissible poses.
/// A pose with angles (a hexapod) has no bed.
pub fn bed_height<K: Kind<N, M>, const N: usize, const M: usize>(m: &K) -> Option<f64> {
    let z = z_range(m)[0];
    (M == 3 && slice_is_reachable(m, z, REACH_GRID)).then_some(z)
}

/// The default heights: those of the bounds' lowest z, a quarter and half way up (to the
/// millimetre) whose slice holds admissible poses (three quarters up too when fewer than two do).
pub fn default_heights<K: Kind<N, M>, const N: usize, const M: usize>(m: &K) -> Vec<f64> {
    let [lo, hi] = z_range(m);
    // Whole millimetres, inside the range.
    let at = |f: f64| (lo + f * (hi - lo)).round().clamp(lo, hi);
    let mut z: Vec<f64> = [at(0.0), at(0.25), at(0.5)]
        .into_iter()
        .filter(|z| slice_is_reachable(m, *z, REACH_GRID))
        .collect();
    if z.len() < 2 && slice_is_reachable(m, at(0.75), REACH_GRID) {
        z.push(at(0.75));
    }
    z
}

/// The heights of `--heights`, each checked: finite, inside the kind's z range, and its
/// slice holding admissible poses.
pub fn checked_heights<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    given: &[f64],
) -> Result<Vec<f64>> {
    let [lo, hi] = z_range(m);
    let kind = K::INFO.name;
    for z in given {
        ensure!(z.is_finite(), "--heights {z}: not a finite height (mm)");
        ensure!(
            (lo..=hi).contains(z),
            "--heights {z}: outside the {kind}'s workspace, whose z range is [{lo}, {hi}] mm; nothing was written"
        );
        ensure!(
            slice_is_reachable(m, *z, REACH_GRID),
            "--heights {z}: no admissible pose of the {kind} at z = {z} mm (the workspace's slice there is empty); nothing was written"
        );
    }
    ensure!(!given.is_empty(), "--heights: give at least one height (mm)");
    Ok(given.to_vec())
}

/// The machine of `path` as the concrete kind of `m`: same kind and same nominal geometry
/// (it is `m` with other errors), or an error naming the flag and the file.
pub fn same_machine<K: Kind<N, M>, const N: usize, const M: usize>(
    flag: &str,
    path: &Path,
    machine: &AnyMachine,
    m: &K,
) -> Result<K> {
    let other = crate::commands::load_any_machine(&MachineArg {
        machine: Some(path.to_path_buf()),
    })?;
    let file = name(path);
    ensure!(
        other.info().name == machine.info().name,
        "{flag} {file}: a {} machine; the --machine is {}",
        other.info().name,
        machine.info().name
    );
    ensure!(
        other.geometry_values() == machine.geometry_values(),
        "{flag} {file}: its [geometry] differs from the --machine's; it must be the same nominal {} with errors",
        machine.info().name
    );
    Ok(m.try_with_params(&other.params())?)
}

/// A compensation map and the model it belongs to.
pub struct LoadedMap<K, const M: usize> {
    /// The model: the --machine, or the --identified one for a hybrid map.
    pub model: K,
    /// Whether the model is the identified machine.
    pub hybrid: bool,
    /// The field.
    pub field: Field<M>,
}

/// The `--map` of the inputs, checked against the --machine (or, for a hybrid map built on
/// the identified machine, against --identified).
pub fn load_the_map<K: Kind<N, M>, const N: usize, const M: usize>(
    inputs: &ReportInputs,
    machine: &AnyMachine,
    m: &K,
    identified: Option<&K>,
) -> Result<Option<LoadedMap<K, M>>> {
    let Some(path) = &inputs.map else {
        return Ok(None);
    };
    let kind = K::INFO.name;
    ensure!(
        M <= MAX_DIMENSION,
        "--map {}: a {kind} pose has {M} coordinates and compensation maps at most {MAX_DIMENSION}; a {kind} is calibrated parametrically (--identified)",
        name(path)
    );
    let (file, text) = (name(path), read_text(path)?);
    let first = match load_map::<M>(&file, &text, machine) {
        Ok(field) => {
            return Ok(Some(LoadedMap {
                model: m.clone(),
                hybrid: false,
                field,
            }));
        }
        Err(e) => e,
    };
    if let Some(id) = identified {
        let any = AnyMachine::from_values(K::INFO, &id.geometry_values(), &id.params())?;
        if let Ok(field) = load_map::<M>(&file, &text, &any) {
            return Ok(Some(LoadedMap {
                model: id.clone(),
                hybrid: true,
                field,
            }));
        }
    }
    Err(anyhow::Error::new(first).context("--map: nothing was written"))
}

/// The slices of one error field: the bed, and at each height a fine one for the heat maps
/// and a coarse one for the vectors (the same slice for scattered data).
pub struct SliceSet {
    /// What the field is ("before", "after the map").
    pub label: String,
    /// The bed's slice.
    pub bed: Option<Slice>,
    /// One per height, for heat maps.
    pub heat: Vec<Slice>,
    /// One per height, for vectors.
    pub vectors: Vec<Slice>,
}

/// The figures of a slice set; `suffix` is "" (before) or "-after"; orientation figures
/// for poses with angles (`angles`).
pub fn figures_of(set: &SliceSet, suffix: &str, angles: bool, what: &str) -> Vec<Named> {
    let key = |base: &str| -> &'static str {
        match (base, suffix.is_empty()) {
            ("bed-error", true) => "bed-error",
            ("bed-error", false) => "bed-error-after",
            ("xy-error", true) => "xy-error",
            ("xy-error", false) => "xy-error-after",
            ("z-error", true) => "z-error",
            ("z-error", false) => "z-error-after",
            (_, true) => "orientation-error",
            (_, false) => "orientation-error-after",
        }
    };
    let label = &set.label;
    let mut out = Vec::new();
    let mut push = |base: &str, figure, caption: String| {
        out.push(Named {
            kind: key(base),
            path: None,
            figure,
            caption,
        });
    };
    if let Some(bed) = set.bed.as_ref().filter(|s| has_values(s)) {
        push(
            "bed-error",
            z_error_figure(&format!("Bed error {label}, z = {} mm", bed.z), bed),
            format!(
                "The z error at the bed (z = {} mm) {label}, µm: {what}; blank outside the workspace.",
                bed.z
            ),
        );
    }
    for (heat, vectors) in set.heat.iter().zip(&set.vectors) {
        let z = heat.z;
        if has_xy(vectors) {
            push(
                "xy-error",
                xy_error_figure(&format!("XY error {label}, z = {z} mm"), vectors),
                format!("XY error vectors at z = {z} mm {label} ({what})."),
            );
        }
        let at_bed = set.bed.as_ref().is_some_and(|b| b.z == z);
        if has_values(heat) && !at_bed {
            push(
                "z-error",
                z_error_figure(&format!("z error {label}, z = {z} mm"), heat),
                format!("The z error at z = {z} mm {label}, µm ({what})."),
            );
        }
        if angles && heat.values(orientation_error_deg).iter().any(Option::is_some) {
            push(
                "orientation-error",
                orientation_error_figure(&format!("Orientation error {label}, z = {z} mm"), heat),
                format!("The angle of the rotation error at z = {z} mm {label}, degrees ({what})."),
            );
        }
    }
    out
}

/// Whether some point has both x and y errors (a probe's file has neither).
fn has_xy(s: &Slice) -> bool {
    s.errors
        .iter()
        .flatten()
        .any(|e| e.len() >= 2 && e[0].is_finite() && e[1].is_finite())
}

fn has_values(s: &Slice) -> bool {
    s.errors
        .iter()
        .flatten()
        .any(|e| e.iter().take(3).any(|v| v.is_finite()))
}

/// One row per slice: max and rms of |position error| (µm, over the measured position
/// coordinates), of |z error| (µm) and the largest orientation error (degrees).
pub fn stats_rows(set: &SliceSet) -> Vec<Vec<String>> {
    let mut rows = Vec::new();
    let bed_z = set.bed.as_ref().map(|b| b.z);
    let heights = set.heat.iter().filter(|s| Some(s.z) != bed_z);
    let slices = set
        .bed
        .iter()
        .map(|s| (s, " (bed)"))
        .chain(heights.map(|s| (s, "")));
    for (s, tag) in slices {
        let present: Vec<&Vec<f64>> = s.errors.iter().flatten().collect();
        if present.is_empty() {
            continue;
        }
        let norm = |e: &Vec<f64>| {
            e.iter()
                .take(3)
                .filter(|v| v.is_finite())
                .map(|v| v * v)
                .sum::<f64>()
                .sqrt()
                * 1e3
        };
        let pos: Vec<f64> = present.iter().map(|e| norm(e)).collect();
        let z: Vec<f64> = present
            .iter()
            .filter_map(|e| e.get(2))
            .filter(|v| v.is_finite())
            .map(|v| v * 1e3)
            .collect();
        let angle: Vec<f64> = present
            .iter()
            .filter_map(|e| orientation_error_deg(e))
            .filter(|v| v.is_finite())
            .collect();
        let max = |v: &[f64]| v.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let rms = |v: &[f64]| {
            if v.is_empty() {
                0.0
            } else {
                (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
            }
        };
        rows.push(vec![
            format!("{}, z = {} mm{tag}", set.label, s.z),
            present.len().to_string(),
            um(max(&pos)),
            um(rms(&pos)),
            if z.is_empty() { "—".into() } else { um(max(&z)) },
            if z.is_empty() { "—".into() } else { um(rms(&z)) },
            if angle.is_empty() {
                "—".into()
            } else {
                format!("{:.6}", max(&angle))
            },
        ]);
    }
    rows
}

/// The table of [`stats_rows`] for several slice sets.
pub fn stats_table(sets: &[&SliceSet]) -> Block {
    let head = [
        "field, slice",
        "points",
        "max |e| (µm)",
        "rms |e| (µm)",
        "max |z error| (µm)",
        "rms z error (µm)",
        "max orientation error (°)",
    ];
    Block::Table(
        head.map(String::from).to_vec(),
        sets.iter().flat_map(|s| stats_rows(s)).collect(),
    )
}

/// Why `plot` finds no figure `kind` in the inputs, in a phrase.
#[must_use]
pub fn why_missing(kind: &str) -> &'static str {
    if kind == "error-map-after" {
        "a map or an identified machine may be needed"
    } else if kind.ends_with("-after") {
        "an -after figure needs --map or --identified"
    } else if kind.starts_with("orientation") {
        "orientation-error needs a pose with angles"
    } else if kind.starts_with("error-map") || matches!(kind, "workspace" | "path-error" | "singular-values")
    {
        "a scissor-2015 figure; kinds with a z axis draw bed-error, xy-error, z-error, orientation-error"
    } else if kind == "bed-error" {
        "a bed is the lowest slice of a machine that positions a tool (x, y, z alone)"
    } else {
        "slices are drawn for kinds with a z axis; check --heights and the measured coordinates"
    }
}
