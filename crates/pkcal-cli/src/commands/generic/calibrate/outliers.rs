//! The gross errors of `calibrate`'s measurements for the kinds other than the scissor
//! (`pkcal_calib::outliers::find_pose_outliers`), named by file and 1-based line, with
//! the residual and the threshold; `--drop-outliers` leaves them out of a scattered map,
//! and stands the neighbours' prediction in for them on a grid (a grid needs every node),
//! as for the scissor.

use pkcal_calib::fit::ErrorSample;
use pkcal_calib::mapping::MapMethod;
use pkcal_calib::outliers::{OutlierError, PoseOutlier};
use pkcal_core::{Command, Pose};
use serde_json::{Value, json};

/// The line to name for measurement `index` (its first reading's).
fn first_line(groups: &[Vec<usize>], index: usize) -> usize {
    groups.get(index).and_then(|g| g.first()).copied().unwrap_or(0)
}

/// A failure of the gross-error check, naming file lines (1-based) instead of indices.
pub(super) fn outlier_error(file: &str, groups: &[Vec<usize>], err: OutlierError) -> anyhow::Error {
    match err {
        OutlierError::Kinematics { index, source } => anyhow::anyhow!(
            "{file}:{}: the model cannot place this command: {source}",
            first_line(groups, index)
        ),
        OutlierError::NotFinite { index, what } => {
            anyhow::anyhow!("{file}:{}: {what} is not finite", first_line(groups, index))
        }
        other => anyhow::Error::new(other).context(format!("{file}: cannot check the measurements")),
    }
}

/// One gross error in words: its place, how far off, the statistic and its threshold.
fn describe<const M: usize>(file: &str, group: &[usize], o: &PoseOutlier<M>) -> String {
    let line = group.first().copied().unwrap_or(0);
    let angle = o
        .orientation_deg
        .map_or(String::new(), |d| format!(", {:.1} mdeg", d * 1e3));
    let readings = match group {
        [_, .., last] => format!("; the mean of {} readings on lines {line} to {last}", group.len()),
        _ => String::new(),
    };
    format!(
        "{file}:{line} ({:.1} µm{angle} off; studentized residual {:.1} local σ, above the threshold {:.2}{readings})",
        o.position_mm * 1e3,
        o.statistic,
        o.threshold
    )
}

/// The gross errors as one line naming each by file and line, or `None`.
pub(super) fn outlier_list<const M: usize>(
    file: &str,
    groups: &[Vec<usize>],
    outliers: &[PoseOutlier<M>],
) -> Option<String> {
    if outliers.is_empty() {
        return None;
    }
    let rows: Vec<String> = outliers
        .iter()
        .map(|o| describe(file, groups.get(o.index).map_or(&[][..], |g| g.as_slice()), o))
        .collect();
    Some(format!(
        "{} gross error(s) among the measurements (robust residual test against the other measurements): {}",
        outliers.len(),
        rows.join(", ")
    ))
}

/// What `--drop-outliers` does to the measurements: which are left out of the fit, and
/// the errors that stand in for them on a grid.
pub(super) struct Dropped<const M: usize> {
    /// First line of each gross measurement.
    pub lines: Vec<usize>,
    /// The gross measurements for the map file's audit (line, command, measured pose).
    pub rows: Vec<Value>,
    /// Grid: (index among the measurements, the error the neighbours predict there).
    stand_ins: Vec<(usize, Pose<M>)>,
    /// Scattered: the indices left out.
    left_out: Vec<usize>,
}

impl<const M: usize> Dropped<M> {
    /// The treatment of `outliers` (empty when there are none) for a map of `method`.
    pub(super) fn new<const N: usize>(
        outliers: &[PoseOutlier<M>],
        method: MapMethod,
        data: &[(Command<N>, Pose<M>)],
        groups: &[Vec<usize>],
    ) -> Self {
        let rows = outliers
            .iter()
            .map(|o| {
                let (q, p) = &data[o.index];
                json!({"line": first_line(groups, o.index), "command": q.as_slice(), "measured": p.as_slice(),
                       "readings": groups.get(o.index).map_or(1, Vec::len)})
            })
            .collect();
        let grid = method == MapMethod::Grid;
        Self {
            lines: outliers.iter().map(|o| first_line(groups, o.index)).collect(),
            rows,
            stand_ins: if grid {
                outliers.iter().map(|o| (o.index, o.predicted_error)).collect()
            } else {
                Vec::new()
            },
            left_out: if grid {
                Vec::new()
            } else {
                outliers.iter().map(|o| o.index).collect()
            },
        }
    }

    /// The measurements and first lines the map is fitted to.
    pub(super) fn kept<const N: usize>(
        &self,
        data: &[(Command<N>, Pose<M>)],
        groups: &[Vec<usize>],
    ) -> (Vec<(Command<N>, Pose<M>)>, Vec<usize>) {
        (0..data.len())
            .filter(|i| !self.left_out.contains(i))
            .map(|i| (data[i], first_line(groups, i)))
            .unzip()
    }

    /// On a grid, the neighbours' predicted error in place of each gross one's (the
    /// pose-error chart the test predicts in is the map's for positions; grids have at
    /// most 3 pose coordinates, position only for the kinds registered).
    pub(super) fn stand_in(&self, samples: &mut [ErrorSample<M>]) {
        for (i, e) in &self.stand_ins {
            if let Some(s) = samples.get_mut(*i) {
                s.error = *e;
            }
        }
    }
}
