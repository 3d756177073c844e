//! `report --machine NOMINAL.toml --measurements FILE`: measured errors at the measured
//! poses, by slice. Before: measured − the nominal machine's prediction; after: measured −
//! the identified machine's prediction, or the map's residual (measured − the map's
//! prediction, [`pkcal_core::compensation::predict`]). Partial measurements (a probe's z
//! alone) show the coordinates they have.

use anyhow::{Context, Result};
use pkcal_core::compensation::predict;
use pkcal_core::kind::Unit;
use pkcal_core::{AnyMachine, Command, Kind, KinematicsError, Pose};
use pkcal_io::samples::{MeasurementSet, parse_measurement_set};
use pkcal_io::survey::with_kind_hint;
use pkcal_report::html::{Block, Section};
use pkcal_report::sampling::{outline, scattered_slice};

use super::report::{
    SliceSet, bed_height, checked_heights, default_heights, figures_of, load_the_map, same_machine,
    stats_table,
};
use super::{name, pose_text};
use crate::cli::ReportInputs;
use crate::commands::read_text;
use crate::commands::report::{Named, um};

/// The widest half-thickness of a slice of scattered poses, mm.
const MAX_TOLERANCE_MM: f64 = 10.0;
/// At most this many distinct measured z levels become the default heights.
const MAX_LEVELS: usize = 6;

/// A measured pose: its nominal pose (where the model puts the command) and the error
/// vector, NaN in the coordinates not measured.
type Sample = (Vec<f64>, Vec<f64>);

/// The figures and sections of a measured-data report.
pub fn gather<K: Kind<N, M>, const N: usize, const M: usize>(
    inputs: &ReportInputs,
    machine: &AnyMachine,
    m: &K,
) -> Result<(Vec<Named>, Vec<Section>)> {
    let path = inputs
        .measurements
        .as_deref()
        .context("--measurements is needed")?;
    let (file, text) = (name(path), read_text(path)?);
    let set = parse_measurement_set::<N, M>(K::INFO, &file, &text)
        .map_err(|e| with_kind_hint(e, K::INFO, &text))?;
    let nominal = nominal_poses(m, &file, &set)?;
    let identified = inputs
        .identified
        .as_deref()
        .map(|p| same_machine("--identified", p, machine, m))
        .transpose()?;
    let map = load_the_map(inputs, machine, m, identified.as_ref())?;
    let before = samples(m, &set, &nominal, |q| m.forward(q));
    let mut sources = vec![("before: measured − nominal model", before)];
    if let Some(id) = &identified {
        sources.push((
            "identified model: measured − predicted",
            samples(m, &set, &nominal, |q| id.forward(q)),
        ));
    }
    if let Some(map) = &map {
        sources.push((
            "the map: measured − predicted",
            samples(m, &set, &nominal, |q| predict(&map.model, &map.field, q)),
        ));
    }
    let heights = match &inputs.heights {
        Some(h) => checked_heights(m, h)?,
        None => measured_levels(&nominal).unwrap_or_else(|| default_heights(m)),
    };
    let bed = bed_height(m);
    let tolerance = tolerance(bed, &heights);
    let sets: Vec<SliceSet> = sources
        .iter()
        .map(|(label, s)| slice_set(m, label, s, bed, &heights, tolerance))
        .collect();
    let what = format!("the {} measured poses of {file}", set.rows.len());
    let angles = M > 3;
    let mut figures = figures_of(&sets[0], "", angles, &what);
    if let Some(after) = sets.get(1) {
        figures.extend(figures_of(after, "-after", angles, &what));
    }
    let sections = vec![
        Section {
            heading: "Residuals at the measured poses, rms per measured coordinate".into(),
            blocks: vec![overall_table::<K, N, M>(&sources, &set.measured_axes)],
        },
        Section {
            heading: "Residuals by slice".into(),
            blocks: vec![
                Block::Text(format!(
                    "Each slice holds the measured poses whose nominal z is within ±{tolerance} mm of its height; each point is drawn at its nominal (x, y)."
                )),
                stats_table(&sets.iter().collect::<Vec<_>>()),
            ],
        },
    ];
    Ok((figures, sections))
}

/// Where the nominal model puts each measured command, or an error naming the line.
fn nominal_poses<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    file: &str,
    set: &MeasurementSet<N, M>,
) -> Result<Vec<Pose<M>>> {
    set.rows
        .iter()
        .map(|r| {
            m.ideal_forward(&r.command).with_context(|| {
                format!(
                    "{file}:{}: the nominal model cannot place command {}",
                    r.lines[0],
                    pose_text(K::INFO.command_names(), r.command.as_slice())
                )
            })
        })
        .collect()
}

/// The error of each measured pose against `predicted(command)`, NaN in the coordinates
/// the file does not measure (all angles when one is missing: a rotation error needs
/// every angle). A pose the prediction cannot place is left out.
fn samples<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    set: &MeasurementSet<N, M>,
    nominal: &[Pose<M>],
    predicted: impl Fn(&Command<N>) -> Result<Pose<M>, KinematicsError>,
) -> Vec<Sample> {
    let axes = set.measured_axes;
    let angles_missing = (3..M).any(|k| !axes[k]);
    set.rows
        .iter()
        .zip(nominal)
        .filter_map(|(r, u)| {
            let p = predicted(&r.command).ok()?;
            let full = Pose::<M>::from_fn(|k, _| if axes[k] { r.measured[k] } else { p[k] });
            let e = m.pose_error(&full, &p);
            let masked = (0..M)
                .map(|k| {
                    if !axes[k] || (k >= 3 && angles_missing) {
                        f64::NAN
                    } else {
                        e[k]
                    }
                })
                .collect();
            Some((u.iter().copied().collect(), masked))
        })
        .collect()
}

/// The distinct nominal z levels (to 0.1 mm) when there are at most [`MAX_LEVELS`].
fn measured_levels<const M: usize>(nominal: &[Pose<M>]) -> Option<Vec<f64>> {
    // `+ 0.0` turns a rounded −0 into 0.
    let mut levels: Vec<f64> = nominal
        .iter()
        .map(|p| (p[2] * 10.0).round() / 10.0 + 0.0)
        .collect();
    levels.sort_by(f64::total_cmp);
    levels.dedup();
    (!levels.is_empty() && levels.len() <= MAX_LEVELS).then_some(levels)
}

/// Half the smallest gap between the slices' heights, at most [`MAX_TOLERANCE_MM`].
fn tolerance(bed: Option<f64>, heights: &[f64]) -> f64 {
    let mut z: Vec<f64> = bed.into_iter().chain(heights.iter().copied()).collect();
    z.sort_by(f64::total_cmp);
    z.dedup();
    z.windows(2)
        .map(|w| 0.5 * (w[1] - w[0]))
        .fold(MAX_TOLERANCE_MM, f64::min)
}

fn slice_set<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    label: &str,
    samples: &[Sample],
    bed: Option<f64>,
    heights: &[f64],
    tolerance: f64,
) -> SliceSet {
    let at = |z: f64| scattered_slice(z, tolerance, samples, outline(m, z));
    let label = label.split(':').next().unwrap_or(label).to_owned();
    let heat: Vec<_> = heights.iter().map(|z| at(*z)).collect();
    SliceSet {
        label,
        bed: bed.map(at),
        vectors: heat.clone(),
        heat,
    }
}

/// The rms of each measured coordinate (µm for mm, degrees for angles) for each source.
fn overall_table<K: Kind<N, M>, const N: usize, const M: usize>(
    sources: &[(&str, Vec<Sample>)],
    axes: &[bool; M],
) -> Block {
    let info = K::INFO;
    let shown: Vec<usize> = (0..M).filter(|k| axes[*k]).collect();
    let mut head = vec!["what".to_string(), "poses".to_string()];
    head.extend(shown.iter().map(|k| {
        let a = &info.pose_axes[*k];
        if a.unit == Unit::Millimetre {
            format!("{} rms (µm)", a.name)
        } else {
            format!("{} rms ({})", a.name, a.unit.symbol())
        }
    }));
    let rows = sources
        .iter()
        .map(|(label, s)| {
            let mut row = vec![(*label).to_string(), s.len().to_string()];
            for k in &shown {
                let v: Vec<f64> = s.iter().map(|(_, e)| e[*k]).filter(|v| v.is_finite()).collect();
                let rms = (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
                let mm = info.pose_axes[*k].unit == Unit::Millimetre;
                row.push(if mm { um(rms * 1e3) } else { format!("{rms:.6}") });
            }
            row
        })
        .collect();
    Block::Table(head, rows)
}
