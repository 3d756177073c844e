//! The checks of a measurement file shared by `calibrate` and `identify`: physical
//! plausibility, gross errors named at their worst reading, and fit failures named by the
//! file's 1-based lines instead of indices.

use anyhow::Result;
use pkcal_calib::maps::{MapError, Method};
use pkcal_calib::outliers::{Outlier, OutlierError};
use pkcal_core::{Command, Pose, Scissor};
use pkcal_io::points::Measurement;

/// The measurements with each gross error's line moved to its worst reading: a group of
/// repeated readings (one command) is named by the reading farthest from what the
/// neighbours predict, not by the group's first line. `to_samples` maps a reading into the
/// samples' frame.
pub(crate) fn at_worst_readings(
    file: &str,
    text: &str,
    measurements: &[Measurement],
    outliers: &[Outlier],
    to_samples: impl Fn(Pose<2>) -> Pose<2>,
) -> Result<Vec<Measurement>> {
    let mut out = measurements.to_vec();
    if outliers.iter().all(|o| measurements[o.index].readings < 2) {
        return Ok(out);
    }
    let rows = pkcal_io::table::read_table(file, text, &["d1", "d2", "x", "y"], &["x_target", "y_target"])?;
    for o in outliers.iter().filter(|o| measurements[o.index].readings > 1) {
        let m = &mut out[o.index];
        let off =
            |r: &pkcal_io::table::Row| (to_samples(Pose::<2>::new(r.get(2), r.get(3))) - o.predicted).norm();
        let worst = rows
            .iter()
            .filter(|r| r.get(0) == m.command.x && r.get(1) == m.command.y)
            .max_by(|a, b| off(a).total_cmp(&off(b)));
        if let Some(r) = worst {
            m.line = r.line;
        }
    }
    Ok(out)
}

/// A failure of the gross-error check, naming file lines (1-based) instead of indices.
pub(crate) fn outlier_error(file: &str, lines: &[usize], err: OutlierError) -> anyhow::Error {
    match err {
        OutlierError::Kinematics { index, source } => {
            anyhow::anyhow!(
                "{file}:{}: the model cannot place this command: {source}",
                line_of(lines, index)
            )
        }
        OutlierError::NotFinite { index, what } => {
            anyhow::anyhow!("{file}:{}: {what} is not finite", line_of(lines, index))
        }
        other => anyhow::Error::new(other).context(format!("{file}: cannot check the measurements")),
    }
}

/// The physical-plausibility check of the measurements (issue 11), before any fit: data
/// that cannot be this machine's poses at these commands are refused with the diagnosis.
/// Every reading is checked, not the means of repeated ones, so that a fault is named at
/// its own line. `to_machine` maps a reading into the machine's frame; `frame_free`: the
/// instrument's frame is identified with the machine.
pub(crate) fn check_plausible(
    machine: &Scissor,
    file: &str,
    text: &str,
    to_machine: impl Fn(Pose<2>) -> Pose<2>,
    frame_free: bool,
) -> Result<()> {
    use pkcal_calib::plausibility::{Options, Source, check};
    let rows = pkcal_io::table::read_table(file, text, &["d1", "d2", "x", "y"], &["x_target", "y_target"])?;
    let commands: Vec<Command<2>> = rows
        .iter()
        .map(|r| Command::<2>::new(r.get(0), r.get(1)))
        .collect();
    let measured: Vec<Pose<2>> = rows
        .iter()
        .map(|r| to_machine(Pose::<2>::new(r.get(2), r.get(3))))
        .collect();
    let lines: Vec<usize> = rows.iter().map(|r| r.line).collect();
    let source = Source { file, lines: &lines };
    check(machine, &commands, &measured, &source, Options { frame_free })
        .map_err(|e| anyhow::anyhow!("{e}; nothing was written"))?;
    Ok(())
}

/// The file line (1-based) of measurement `index` (0-based).
fn line_of(lines: &[usize], index: usize) -> usize {
    lines.get(index).copied().unwrap_or(0)
}

/// A failure of the map fit, naming file lines (1-based) instead of indices.
pub(super) fn map_error(file: &str, lines: &[usize], method: Method, err: MapError) -> anyhow::Error {
    match err {
        MapError::Duplicate { first, second } => anyhow::anyhow!(
            "{file}:{}: this measured pose and that of line {} are one pose of the map (their commands differ by less than 1 nm): measure each pose once",
            line_of(lines, second),
            line_of(lines, first)
        ),
        MapError::Kinematics { index, source } => {
            anyhow::anyhow!(
                "{file}:{}: the model cannot place this command: {source}",
                line_of(lines, index)
            )
        }
        other => anyhow::Error::new(other).context(format!("{file}: cannot build a {} map", method.name())),
    }
}
