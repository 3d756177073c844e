//! Pose, command and measurement files of any kind, with headers from the kind's axis names
//! (`d1,d2,x,y` for the scissor, `a,b,c,x,y,z` for a delta, `l1..l6,x,y,z,a,b,c` for a
//! hexapod).
//!
//! A measurement file has every command column and any non-empty subset of the pose
//! columns: a bed probe measures `z` alone (`a,b,c,z`), a single tracker reflector on a
//! hexapod `x,y,z`. Optional `<axis>_target` columns give the intended pose. Rows with the
//! same command are repeated readings and are averaged; each keeps its own line.

use std::collections::HashMap;

use pkcal_core::KindInfo;
use pkcal_core::nalgebra::SVector;

use crate::FormatError;
use crate::table::{NonFinite, read_table, write_table};

/// The measurements of a file: which pose coordinates it measures, and the measured poses.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasurementSet<const N: usize, const M: usize> {
    /// Whether the file measures each pose coordinate (has its column).
    pub measured_axes: [bool; M],
    /// The measured poses, one per distinct command, in file order.
    pub rows: Vec<MeasuredPose<N, M>>,
}

/// The mean of the readings taken at one command.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredPose<const N: usize, const M: usize> {
    /// The command, in the kind's command units.
    pub command: SVector<f64, N>,
    /// Mean of the readings; 0 in the coordinates the file does not measure.
    pub measured: SVector<f64, M>,
    /// The intended pose, when the file gives every `<axis>_target` column.
    pub target: Option<SVector<f64, M>>,
    /// The line of each reading, from 1 (the first is the row's own line).
    pub lines: Vec<usize>,
}

fn syntax(file: &str, line: usize, message: String) -> FormatError {
    FormatError::Syntax {
        file: file.to_owned(),
        line,
        column: 1,
        message,
    }
}

/// Reads a measurement file of kind `info` (N command axes, M pose axes).
///
/// # Errors
/// [`FormatError`] naming line and column: a header without every command column or without
/// any pose column, an incomplete set of target columns, repeated readings with different
/// targets, one target measured at two commands, and every error of the CSV reader.
pub fn parse_measurement_set<const N: usize, const M: usize>(
    info: &KindInfo,
    file: &str,
    text: &str,
) -> Result<MeasurementSet<N, M>, FormatError> {
    let commands: Vec<&str> = info.command_names().collect();
    let poses: Vec<&str> = info.pose_names().collect();
    let targets: Vec<String> = poses.iter().map(|p| format!("{p}_target")).collect();
    let optional: Vec<&str> = poses
        .iter()
        .copied()
        .chain(targets.iter().map(String::as_str))
        .collect();
    let rows = read_table(file, text, &commands, &optional)?;
    let present = |k: usize| rows[0].values[N + k].is_some();
    let measured_axes: [bool; M] = core::array::from_fn(present);
    if !measured_axes.contains(&true) {
        return Err(syntax(
            file,
            1,
            format!(
                "no pose column: a measurement file needs at least one of {}",
                poses.join(",")
            ),
        ));
    }
    let with_targets = (0..M).filter(|k| present(M + k)).count();
    if with_targets != 0 && with_targets != M {
        return Err(syntax(
            file,
            1,
            format!("the target columns must come together: {}", targets.join(",")),
        ));
    }
    group_readings(
        file,
        measured_axes,
        rows.iter().map(|r| reading(r, with_targets == M)),
    )
}

/// One row as (line, command, reading, target).
type Reading<const N: usize, const M: usize> =
    (usize, SVector<f64, N>, SVector<f64, M>, Option<SVector<f64, M>>);

fn reading<const N: usize, const M: usize>(row: &crate::table::Row, targets: bool) -> Reading<N, M> {
    let value = |k: usize| row.values[k].unwrap_or(0.0);
    let target = targets.then(|| SVector::<f64, M>::from_fn(|k, _| value(N + M + k)));
    (
        row.line,
        SVector::from_fn(|k, _| value(k)),
        SVector::from_fn(|k, _| value(N + k)),
        target,
    )
}

fn bits<const D: usize>(v: &SVector<f64, D>) -> Vec<u64> {
    // + 0.0 maps −0 to +0, so that both spellings of zero name the same command.
    v.iter().map(|x| (x + 0.0).to_bits()).collect()
}

fn group_readings<const N: usize, const M: usize>(
    file: &str,
    measured_axes: [bool; M],
    readings: impl Iterator<Item = Reading<N, M>>,
) -> Result<MeasurementSet<N, M>, FormatError> {
    let mut rows: Vec<MeasuredPose<N, M>> = Vec::new();
    let (mut by_command, mut by_target) = (HashMap::new(), HashMap::new());
    for (line, command, value, target) in readings {
        if let Some(&k) = by_command.get(&bits(&command)) {
            let row: &mut MeasuredPose<N, M> = &mut rows[k];
            if row.target != target {
                return Err(syntax(
                    file,
                    line,
                    format!("this command has another target on line {}", row.lines[0]),
                ));
            }
            row.measured += value; // summed here, divided below
            row.lines.push(line);
            continue;
        }
        if let Some(t) = &target
            && let Some(k) = by_target.insert(bits(t), rows.len())
        {
            let first: &MeasuredPose<N, M> = &rows[k];
            return Err(syntax(
                file,
                line,
                format!(
                    "this target has another command on line {}: one target, one command",
                    first.lines[0]
                ),
            ));
        }
        by_command.insert(bits(&command), rows.len());
        rows.push(MeasuredPose {
            command,
            measured: value,
            target,
            lines: vec![line],
        });
    }
    for row in &mut rows {
        // A count of readings: exact in an f64.
        #[allow(clippy::cast_precision_loss)]
        let count = row.lines.len() as f64;
        row.measured /= count;
    }
    Ok(MeasurementSet { measured_axes, rows })
}

/// One reading to write: the command, the measured pose, the target if known.
pub type ReadingRow<const N: usize, const M: usize> =
    (SVector<f64, N>, SVector<f64, M>, Option<SVector<f64, M>>);

/// Writes one row per reading with the kind's headers: the command, the measured
/// coordinates (those of `measured_axes`) and, when every reading has one, the target.
///
/// # Errors
/// [`NonFinite`] for a NaN or an infinity.
pub fn write_readings<const N: usize, const M: usize>(
    info: &KindInfo,
    measured_axes: [bool; M],
    readings: &[ReadingRow<N, M>],
) -> Result<String, NonFinite> {
    let targets = !readings.is_empty() && readings.iter().all(|r| r.2.is_some());
    let poses: Vec<&str> = info.pose_names().collect();
    let target_names: Vec<String> = poses.iter().map(|p| format!("{p}_target")).collect();
    let mut header: Vec<&str> = info.command_names().collect();
    header.extend(
        poses
            .iter()
            .zip(measured_axes)
            .filter(|(_, m)| *m)
            .map(|(p, _)| *p),
    );
    if targets {
        header.extend(target_names.iter().map(String::as_str));
    }
    write_table(
        &header,
        readings.iter().map(|(command, measured, target)| {
            let mut row: Vec<f64> = command.iter().copied().collect();
            row.extend(
                measured
                    .iter()
                    .zip(measured_axes)
                    .filter(|(_, m)| *m)
                    .map(|(v, _)| *v),
            );
            row.extend(target.iter().flat_map(|t| t.iter().copied()));
            row
        }),
    )
}

/// Reads a pose file of kind `info` (every pose column; targets, plans, paths).
///
/// # Errors
/// [`FormatError`] naming line and column.
pub fn parse_pose_set<const M: usize>(
    info: &KindInfo,
    file: &str,
    text: &str,
) -> Result<Vec<(usize, SVector<f64, M>)>, FormatError> {
    let poses: Vec<&str> = info.pose_names().collect();
    let rows = read_table(file, text, &poses, &[])?;
    Ok(rows
        .iter()
        .map(|r| (r.line, SVector::from_fn(|k, _| r.get(k))))
        .collect())
}

/// Writes a pose file of kind `info`.
///
/// # Errors
/// [`NonFinite`] for a NaN or an infinity.
pub fn write_pose_set<const M: usize>(
    info: &KindInfo,
    poses: &[SVector<f64, M>],
) -> Result<String, NonFinite> {
    let header: Vec<&str> = info.pose_names().collect();
    write_table(&header, poses.iter().map(|p| p.iter().copied().collect()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use pkcal_core::find_kind;

    fn delta() -> &'static KindInfo {
        find_kind("linear-delta").expect("registered")
    }

    #[test]
    fn probe_files_measure_z_alone() {
        let text = "a,b,c,z\n10,10,10,0.02\n10,10,10,0.04\n# a comment\n20,21,22,-0.01\n";
        let set: MeasurementSet<3, 3> = parse_measurement_set(delta(), "probe.csv", text).expect("valid");
        assert_eq!(set.measured_axes, [false, false, true]);
        assert_eq!(set.rows.len(), 2);
        assert!((set.rows[0].measured.z - 0.03).abs() < 1e-15);
        assert_eq!(set.rows[0].lines, vec![2, 3]);
        assert_eq!(set.rows[1].lines, vec![5]);
    }

    #[test]
    fn files_round_trip_for_every_axis_subset() {
        let info = find_kind("stewart").expect("registered");
        let q = SVector::<f64, 6>::from_fn(|k, _| 400.0 + k as f64);
        let p = SVector::<f64, 6>::from_fn(|k, _| 0.1 * k as f64 - 0.2);
        let mask = [true, true, true, false, false, false];
        let text = write_readings(info, mask, &[(q, p, None)]).expect("finite");
        assert!(text.starts_with("l1,l2,l3,l4,l5,l6,x,y,z\n"), "{text}");
        let set: MeasurementSet<6, 6> = parse_measurement_set(info, "m.csv", &text).expect("valid");
        assert_eq!(set.measured_axes, mask);
        assert_eq!(set.rows[0].command, q);
        assert_eq!(&set.rows[0].measured.as_slice()[..3], &p.as_slice()[..3]);
        assert_eq!(&set.rows[0].measured.as_slice()[3..], &[0.0; 3]);
    }

    #[test]
    fn pose_files_use_the_kinds_axes() {
        let poses = [SVector::<f64, 3>::new(1.0, -2.5, 0.125)];
        let text = write_pose_set(delta(), &poses).expect("finite");
        assert!(text.starts_with("x,y,z\n"), "{text}");
        assert_eq!(
            parse_pose_set::<3>(delta(), "p.csv", &text).expect("valid"),
            vec![(2, poses[0])]
        );
        assert!(parse_pose_set::<3>(delta(), "p.csv", "x,y\n1,2\n").is_err());
    }

    #[test]
    fn refusals_name_the_line() {
        let bad = |text: &str| parse_measurement_set::<3, 3>(delta(), "m.csv", text).expect_err("refused");
        assert!(bad("a,b,c\n1,2,3\n").to_string().contains("no pose column"));
        assert!(bad("a,b,z\n1,2,3\n").to_string().contains("missing column `c`"));
        assert!(
            bad("a,b,c,z,z_target\n1,2,3,4,5\n")
                .to_string()
                .contains("must come together")
        );
        let e = bad("a,b,c,x,y,z,x_target,y_target,z_target\n1,2,3,0,0,0,0,0,0\n1,2,3,0,0,0,0,0,1\n");
        assert_eq!(e.line(), 3);
        let e = bad("a,b,c,z,x_target,y_target,z_target\n1,2,3,0,0,0,0\n1,2,4,0,0,0,0\n");
        assert!(e.to_string().contains("another command on line 2"), "{e}");
    }
}
