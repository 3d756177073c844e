//! `workspace` for the kinds beyond the scissor: the bounding box, the reachable positions
//! (at a fixed orientation, for kinds that have one) and the reachable orientations (at a
//! fixed position), estimated on grids of cells by `pkcal_sim::reach`.

use std::path::Path;

use anyhow::{Result, bail, ensure};
use pkcal_core::kind::Unit;
use pkcal_core::{AnyMachine, Kind, Pose, with_machine};
use pkcal_sim::reach::{Reach, Section, reach_enclosed};
use serde::Serialize;

use crate::output::{print_json, write_atomic};
use crate::solve::{self, Bounds};

/// What `workspace` was asked, for a kind beyond the scissor.
#[derive(Debug, Clone, Copy)]
pub struct Request<'a> {
    /// `--grid N`: write the admissible cell centres of an N-per-axis grid as CSV.
    pub grid: Option<usize>,
    /// `-o FILE` for `--grid`.
    pub output: Option<&'a Path>,
    /// `--force`.
    pub force: bool,
    /// `--json`.
    pub json: bool,
    /// `--orientation A,B,C`: the orientation of the position section (degrees).
    pub orientation: Option<&'a [f64]>,
    /// `--position X,Y,Z`: the position of the orientation section (mm).
    pub position: Option<&'a [f64]>,
    /// `--cells N`: cells per axis of the volume estimates.
    pub cells: usize,
}

/// One estimated region, labelled for text and JSON.
#[derive(Debug, Clone, Serialize)]
struct Region {
    /// `positions` or `orientations`.
    of: &'static str,
    /// The varied axes' names.
    axes: Vec<&'static str>,
    /// The unit of the volume (`mm³`, `deg³`).
    volume_unit: String,
    /// The held coordinates: name and value.
    held: Vec<(&'static str, f64)>,
    /// The box the cells cover, `[min, max]` per varied axis.
    ranges: Vec<[f64; 2]>,
    cells_per_axis: usize,
    cell_size: Vec<f64>,
    admissible_cells: usize,
    total_cells: usize,
    volume: f64,
    boundary_band: f64,
    touches_box: bool,
    extent: Vec<Option<[f64; 2]>>,
}

#[derive(Debug, Clone, Serialize)]
struct Report {
    #[serde(flatten)]
    bounds: Bounds,
    regions: Vec<Region>,
}

/// Runs `workspace` for a machine of any kind but the scissor.
pub fn workspace(machine: &AnyMachine, request: &Request<'_>) -> Result<()> {
    ensure!(
        (2..=pkcal_sim::reach::MAX_CELLS_PER_AXIS).contains(&request.cells),
        "--cells {}: between 2 and {} cells per axis",
        request.cells,
        pkcal_sim::reach::MAX_CELLS_PER_AXIS
    );
    with_machine!(machine, m => run(m, machine, request))
}

fn run<K, const N: usize, const M: usize>(m: &K, any: &AnyMachine, request: &Request<'_>) -> Result<()>
where
    K: Kind<N, M> + Sync,
{
    let mut enclosed = Vec::new();
    for (axes, section, of) in sections(m, any, request)? {
        let (section, region) = enclose(m, any, &section)?;
        enclosed.push((axes, section, of, region));
    }
    if let Some(n) = request.grid {
        let Some((axes, section, _, _)) = enclosed.into_iter().next() else {
            bail!("--grid: no section to write");
        };
        return write_grid(m, &axes, Section { cells: n, ..section }, request);
    }
    let regions = enclosed
        .iter()
        .map(|(axes, section, of, r)| region(of, axes, section, r, any))
        .collect();
    let report = Report {
        bounds: solve::pose_bounds(any),
        regions,
    };
    if request.json {
        print_json(&serde_json::to_value(&report)?);
    } else {
        print_text(&report);
    }
    Ok(())
}

/// Rounds of widening the box until it holds the region (each by half its width).
const ENCLOSING_ROUNDS: usize = 8;

/// The region of `section`, its box widened from the kind's pose box until it holds the
/// region (angles never beyond ±180°).
fn enclose<K, const N: usize, const M: usize>(
    m: &K,
    any: &AnyMachine,
    section: &Section<M>,
) -> Result<(Section<M>, Reach)>
where
    K: Kind<N, M> + Sync,
{
    let info = any.info();
    let limits: Vec<[f64; 2]> = section
        .axes
        .iter()
        .map(|&k| match info.pose_axes[k].unit {
            Unit::Degree => [-180.0, 180.0],
            _ => [f64::NEG_INFINITY, f64::INFINITY],
        })
        .collect();
    Ok(reach_enclosed(m, section, &limits, ENCLOSING_ROUNDS)?)
}

/// The pose axes of a unit: (index, name).
fn axes_of(any: &AnyMachine, unit: Unit) -> Vec<(usize, &'static str)> {
    let info = any.info();
    info.pose_axes
        .iter()
        .enumerate()
        .filter(|(_, a)| a.unit == unit)
        .map(|(k, a)| (k, a.name))
        .collect()
}

type Planned<const M: usize> = (Vec<&'static str>, Section<M>, &'static str);

/// The sections asked for: the positions (at `--orientation` or the box's centre) unless
/// `--position` is given; the orientations (at `--position` or the box's centre) for kinds
/// with angles, unless `--orientation` is given.
fn sections<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    any: &AnyMachine,
    request: &Request<'_>,
) -> Result<Vec<Planned<M>>> {
    let bounds = m.pose_bounds();
    let centre = Pose::<M>::from_fn(|k, _| 0.5 * (bounds[k][0] + bounds[k][1]));
    let positions = axes_of(any, Unit::Millimetre);
    let angles = axes_of(any, Unit::Degree);
    let name = any.info().name;
    if angles.is_empty() && (request.orientation.is_some() || request.position.is_some()) {
        bail!("--orientation and --position are for kinds whose pose has angles; {name} has none");
    }
    let orientation_held = hold(
        centre,
        &angles,
        request.orientation,
        "--orientation",
        MAX_ANGLE_DEG,
    )?;
    let position_held = hold(centre, &positions, request.position, "--position", f64::INFINITY)?;
    let mut out = Vec::new();
    if request.position.is_none() {
        out.push(plan(
            &positions,
            &bounds,
            orientation_held,
            request.cells,
            "positions",
        ));
    }
    if !angles.is_empty() && (request.orientation.is_none() || request.position.is_some()) {
        out.push(plan(
            &angles,
            &bounds,
            position_held,
            request.cells,
            "orientations",
        ));
    }
    Ok(out)
}

/// The largest size of a held roll-pitch-yaw angle, degrees (every orientation has angles
/// within it; 1e308° gave an empty section of 0 mm³ instead of a refusal).
const MAX_ANGLE_DEG: f64 = 180.0;

/// `centre` with the coordinates of `axes` set to `values` (when given), each finite and
/// at most `most` in size.
fn hold<const M: usize>(
    centre: Pose<M>,
    axes: &[(usize, &'static str)],
    values: Option<&[f64]>,
    flag: &str,
    most: f64,
) -> Result<Pose<M>> {
    let mut pose = centre;
    let Some(values) = values else { return Ok(pose) };
    let names: Vec<&str> = axes.iter().map(|(_, n)| *n).collect();
    ensure!(
        values.len() == axes.len(),
        "{flag}: {} values expected ({}), got {}",
        axes.len(),
        names.join(","),
        values.len()
    );
    for ((k, n), v) in axes.iter().zip(values) {
        ensure!(v.is_finite(), "{flag}: {n} = {v} is not a finite number");
        let shown = if v.abs() < 1e16 {
            v.to_string()
        } else {
            format!("{v:e}")
        };
        ensure!(
            v.abs() <= most,
            "{flag}: {n} = {shown} is outside ±{most} (degrees)"
        );
        pose[*k] = *v;
    }
    Ok(pose)
}

fn plan<const M: usize>(
    axes: &[(usize, &'static str)],
    bounds: &[[f64; 2]; M],
    fixed: Pose<M>,
    cells: usize,
    of: &'static str,
) -> Planned<M> {
    let section = Section {
        axes: axes.iter().map(|(k, _)| *k).collect(),
        ranges: axes.iter().map(|(k, _)| bounds[*k]).collect(),
        cells,
        fixed,
    };
    (axes.iter().map(|(_, n)| *n).collect(), section, of)
}

fn region<const M: usize>(
    of: &'static str,
    axes: &[&'static str],
    section: &Section<M>,
    r: &Reach,
    any: &AnyMachine,
) -> Region {
    let info = any.info();
    let unit = info.pose_axes[section.axes[0]].unit.symbol();
    let power = ["", "", "²", "³"][section.axes.len().min(3)];
    let held = (0..M)
        .filter(|k| !section.axes.contains(k))
        .map(|k| (info.pose_axes[k].name, section.fixed[k]))
        .collect();
    Region {
        of,
        axes: axes.to_vec(),
        volume_unit: format!("{unit}{power}"),
        held,
        ranges: section.ranges.clone(),
        cells_per_axis: r.cells,
        cell_size: r.cell_size.clone(),
        admissible_cells: r.admissible,
        total_cells: r.total,
        volume: r.volume,
        boundary_band: r.boundary_band,
        touches_box: r.touches_box,
        extent: r.extent.clone(),
    }
}

fn print_text(report: &Report) {
    outln!(
        "pose box of the nominal {} workspace (where plans and random poses are drawn by default):",
        report.bounds.kind
    );
    for r in &report.bounds.bounding_box {
        outln!("{} range: {} .. {} {}", r.axis, r.min, r.max, r.unit);
    }
    for region in &report.regions {
        print_region(region);
    }
}

fn print_region(r: &Region) {
    let held: Vec<String> = r.held.iter().map(|(n, v)| format!("{n} = {v}")).collect();
    let at = if held.is_empty() {
        String::new()
    } else {
        format!(" at {}", held.join(", "))
    };
    let cell: Vec<String> = r.cell_size.iter().map(|c| format!("{c:.4}")).collect();
    let over: Vec<String> = r
        .axes
        .iter()
        .zip(&r.ranges)
        .map(|(n, [a, b])| format!("{n} ∈ [{a:.4}, {b:.4}]"))
        .collect();
    outln!(
        "reachable {}{at}: {:.6e} {} ({} of {} cells of {} per axis over {}, cell {}; \
         the boundary lies in a band of {:.3e} {}{})",
        r.of,
        r.volume,
        r.volume_unit,
        r.admissible_cells,
        r.total_cells,
        r.cells_per_axis,
        over.join(" × "),
        cell.join(" × "),
        r.boundary_band,
        r.volume_unit,
        if r.touches_box {
            "; the region reaches the box's edge, so it may extend beyond"
        } else {
            ""
        }
    );
    if r.of == "orientations" {
        outln!("  (a measure of the roll-pitch-yaw box, not of the rotation group)");
    }
    for (name, e) in r.axes.iter().zip(&r.extent) {
        match e {
            Some([lo, hi]) => outln!("  {name}: {lo:.4} .. {hi:.4} (admissible cell centres)"),
            None => outln!("  {name}: no admissible cell"),
        }
    }
}

/// `--grid N`: the admissible cell centres of the first section as CSV.
fn write_grid<K, const N: usize, const M: usize>(
    m: &K,
    axes: &[&'static str],
    section: Section<M>,
    request: &Request<'_>,
) -> Result<()>
where
    K: Kind<N, M> + Sync,
{
    let inside = pkcal_sim::reach::admissible_cells(m, &section)?;
    let rows = (0..section.len()).filter(|&c| inside[c]).map(|c| {
        let p = section.centre(c);
        section.axes.iter().map(|&k| p[k]).collect::<Vec<f64>>()
    });
    let csv = pkcal_io::table::write_table(axes, rows)?;
    let kept = inside.iter().filter(|&&a| a).count();
    match request.output {
        Some(path) if path != Path::new("-") => {
            write_atomic(path, csv.as_bytes(), request.force)?;
            let n = section.cells;
            errln!(
                "wrote {kept} admissible cell centres of the {n}-per-axis grid over {} to {}",
                axes.join(","),
                path.display()
            );
        }
        _ => out!("{csv}"),
    }
    Ok(())
}
