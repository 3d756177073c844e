//! The observations of `pkcal identify` for any kind, each with its own σ: measured poses
//! (`--measurements`, any pose columns: a bed probe's `a,b,c,z`) at `--sigma-um`, and
//! distances between two effector positions (`--distances`, columns the command names with
//! `1` and `2` and `distance`: `a1,b1,c1,a2,b2,c2,distance` for a delta, the format `pkcal
//! import klipper` writes) at `--distance-sigma-um`. Refused before any fit, with file,
//! line and value: a distance between identical commands, a probe height far from the
//! others' (a missed trigger), fewer measured values than free parameters.

use std::path::Path;

use anyhow::{Result, bail, ensure};
use pkcal_calib::ident::Observation;
use pkcal_core::kind::Unit;
use pkcal_core::{Command, Kind, Pose};
use pkcal_io::samples::{MeasurementSet, parse_measurement_set};
use pkcal_io::survey::with_kind_hint;
use pkcal_io::table::read_table;

use super::name;
use crate::commands::read_text;

/// A probe height (a file measuring `z` without `x` and `y`) farther than this (mm) from
/// the median of the file's heights, both taken relative to the start model's z at each
/// command, is a missed trigger: a homed printer's errors (switches within ±2 mm, towers and
/// arms within tenths of a millimetre) bend its bed by a few millimetres at most.
pub const MISSED_TRIGGER_MM: f64 = 5.0;

/// The observations and where each comes from.
pub struct Loaded<const N: usize, const M: usize> {
    /// Poses first (file order), then distances.
    pub observations: Vec<Observation<N, M>>,
    /// (file, 1-based line) of each observation.
    pub origin: Vec<(String, usize)>,
    /// The pose file's measured axes, if a pose file was given.
    pub measured_axes: Option<[bool; M]>,
    /// How many distances.
    pub distances: usize,
}

impl<const N: usize, const M: usize> Loaded<N, M> {
    /// `file:line` of observation `index`.
    pub fn at(&self, index: usize) -> String {
        self.origin
            .get(index)
            .map_or_else(|| "?".to_owned(), |(f, l)| format!("{f}:{l}"))
    }

    /// How many measured values (residual rows).
    pub fn rows(&self) -> usize {
        self.observations.iter().map(Observation::rows).sum()
    }
}

/// σ in mm from a per-file option in µm, checked.
pub fn sigma_mm(flag: &str, um: f64) -> Result<f64> {
    ensure!(
        um.is_finite() && um > 0.0,
        "{flag} {um}: must be a finite number > 0 (µm)"
    );
    Ok(um * 1e-3)
}

/// σ in degrees from `--sigma-deg`, checked.
pub fn sigma_deg(deg: f64) -> Result<f64> {
    ensure!(
        deg.is_finite() && deg > 0.0,
        "--sigma-deg {deg}: must be a finite number > 0 (degrees)"
    );
    Ok(deg)
}

/// σ of each pose coordinate of kind `K`: `sigma_deg` on the axes in degrees, `sigma` (mm)
/// on the others.
pub fn pose_sigma<K: Kind<N, M>, const N: usize, const M: usize>(sigma: f64, sigma_deg: f64) -> Pose<M> {
    Pose::<M>::from_fn(|d, _| match K::INFO.pose_axes.get(d).map(|a| a.unit) {
        Some(Unit::Degree) => sigma_deg,
        _ => sigma,
    })
}

/// Reads `--measurements` (σ `sigma` per coordinate, in each axis' unit) and `--distances`
/// (σ `distance_sigma` mm), as given.
pub fn load<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    measurements: Option<&Path>,
    distances: Option<&Path>,
    sigma: Pose<M>,
    distance_sigma: f64,
) -> Result<Loaded<N, M>> {
    let mut loaded = Loaded {
        observations: Vec::new(),
        origin: Vec::new(),
        measured_axes: None,
        distances: 0,
    };
    if let Some(path) = measurements {
        let (file, text) = (name(path), read_text(path)?);
        let info = K::INFO;
        let set =
            parse_measurement_set::<N, M>(info, &file, &text).map_err(|e| with_kind_hint(e, info, &text))?;
        super::check_plausible(machine, &file, &set)?;
        check_probe_heights(machine, &file, &set)?;
        loaded.measured_axes = Some(set.measured_axes);
        for r in &set.rows {
            loaded.observations.push(Observation::Pose {
                command: r.command,
                measured: r.measured,
                mask: set.measured_axes,
                sigma,
            });
            loaded.origin.push((file.clone(), r.lines[0]));
        }
    }
    if let Some(path) = distances {
        let (file, text) = (name(path), read_text(path)?);
        for (line, from, to, d) in parse_distances::<K, N, M>(&file, &text)? {
            loaded.observations.push(Observation::Distance {
                from,
                to,
                distance: d,
                sigma: distance_sigma,
            });
            loaded.origin.push((file.clone(), line));
            loaded.distances += 1;
        }
    }
    ensure!(
        !loaded.observations.is_empty(),
        "--measurements or --distances (or --analyze) is needed"
    );
    Ok(loaded)
}

/// The distance file's columns: each command name with `1`, then with `2`, then `distance`.
pub fn distance_columns(info: &pkcal_core::KindInfo) -> Vec<String> {
    let names: Vec<&str> = info.command_names().collect();
    let mut cols: Vec<String> = names.iter().map(|n| format!("{n}1")).collect();
    cols.extend(names.iter().map(|n| format!("{n}2")));
    cols.push("distance".to_owned());
    cols
}

/// (line, first command, second command, distance mm) of each row of a distance file.
fn parse_distances<K: Kind<N, M>, const N: usize, const M: usize>(
    file: &str,
    text: &str,
) -> Result<Vec<(usize, Command<N>, Command<N>, f64)>> {
    let cols = distance_columns(K::INFO);
    let required: Vec<&str> = cols.iter().map(String::as_str).collect();
    let rows = read_table(file, text, &required, &[])?;
    let mut out = Vec::with_capacity(rows.len());
    for row in rows {
        let from = Command::<N>::from_fn(|k, _| row.get(k));
        let to = Command::<N>::from_fn(|k, _| row.get(N + k));
        let d = row.get(2 * N);
        if from == to {
            let shown: Vec<String> = from.iter().map(f64::to_string).collect();
            bail!(
                "{file}:{}: a distance between identical positions ({} at both ends); nothing was written",
                row.line,
                shown.join(",")
            );
        }
        ensure!(
            d > 0.0,
            "{file}:{}: column `distance`: {d} mm; a distance between two positions must be > 0; nothing was written",
            row.line
        );
        out.push((row.line, from, to, d));
    }
    Ok(out)
}

/// Refuses a probe file (z measured, x and y not) with a height more than
/// [`MISSED_TRIGGER_MM`] from the median of the others, each taken relative to the start
/// model's z at its command.
fn check_probe_heights<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    file: &str,
    set: &MeasurementSet<N, M>,
) -> Result<()> {
    let z = M.min(3) - 1;
    let probes = set.measured_axes[z] && !set.measured_axes[..z].contains(&true);
    if !probes || set.rows.len() < 3 {
        return Ok(());
    }
    let mut offsets = Vec::with_capacity(set.rows.len());
    for r in &set.rows {
        let Ok(p) = machine.forward(&r.command) else {
            return Ok(()); // the fit names the command it cannot place
        };
        offsets.push(r.measured[z] - p[z]);
    }
    let mut sorted = offsets.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    for (r, e) in set.rows.iter().zip(&offsets) {
        if (e - median).abs() > MISSED_TRIGGER_MM {
            bail!(
                "{file}:{}: column `z`: probe height {} mm is {:+.3} mm off the other probes (each relative to the model's z at its command; the limit is {MISSED_TRIGGER_MM} mm): a missed trigger? Probe there again or delete the line; nothing was written",
                r.lines[0],
                r.measured[z],
                e - median
            );
        }
    }
    Ok(())
}
