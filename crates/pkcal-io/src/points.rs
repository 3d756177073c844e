//! Pose, command and measurement files (CSV).
//!
//! - poses / targets / paths: `x,y` (mm);
//! - commands: `d1,d2` and optionally `x,y` targets (mm), such as `compensate` writes;
//! - measurements: `d1,d2,x,y` — the commanded slider inputs and the measured position —
//!   and optionally `x_target,y_target`. Rows with the same command are repeated readings
//!   and are averaged.

use std::collections::HashMap;

use pkcal_core::{Command, Pose};

use crate::FormatError;
use crate::table::{NonFinite, read_table, write_table};

/// A point read from a file, with its line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Located<T> {
    /// Line in the file, from 1.
    pub line: usize,
    /// The value.
    pub value: T,
}

/// Reads a pose file (`x,y`).
///
/// # Errors
/// [`FormatError`] naming the line and column.
pub fn parse_poses(file: &str, text: &str) -> Result<Vec<Located<Pose<2>>>, FormatError> {
    Ok(read_table(file, text, &["x", "y"], &[])?
        .into_iter()
        .map(|r| Located {
            line: r.line,
            value: Pose::<2>::new(r.get(0), r.get(1)),
        })
        .collect())
}

/// Writes a pose file.
///
/// # Errors
/// [`NonFinite`] for a NaN or an infinity.
pub fn write_poses(poses: &[Pose<2>]) -> Result<String, NonFinite> {
    write_table(&["x", "y"], poses.iter().map(|p| vec![p.x, p.y]))
}

/// A command with an optional target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandRow {
    /// The command, mm.
    pub command: Command<2>,
    /// The target it is meant to reach, mm.
    pub target: Option<Pose<2>>,
}

/// Reads a command file (`d1,d2[,x,y]`).
///
/// # Errors
/// [`FormatError`] naming the line and column; the columns `x` and `y` come together.
pub fn parse_commands(file: &str, text: &str) -> Result<Vec<Located<CommandRow>>, FormatError> {
    let rows = read_table(file, text, &["d1", "d2"], &["x", "y"])?;
    if rows[0].values[2].is_some() != rows[0].values[3].is_some() {
        return Err(FormatError::Syntax {
            file: file.to_owned(),
            line: 1,
            column: 1,
            message: "the target columns `x` and `y` must come together".into(),
        });
    }
    Ok(rows
        .into_iter()
        .map(|r| Located {
            line: r.line,
            value: CommandRow {
                command: Command::<2>::new(r.get(0), r.get(1)),
                target: r.values[2].zip(r.values[3]).map(|(x, y)| Pose::<2>::new(x, y)),
            },
        })
        .collect())
}

/// Writes a command file `x,y,d1,d2` (targets first, as `compensate` writes them).
///
/// # Errors
/// [`NonFinite`] for a NaN or an infinity.
pub fn write_commands(rows: &[(Pose<2>, Command<2>)]) -> Result<String, NonFinite> {
    write_table(
        &["x", "y", "d1", "d2"],
        rows.iter().map(|(p, q)| vec![p.x, p.y, q.x, q.y]),
    )
}

/// A measured pose: the mean of the readings taken at one command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// The command, mm.
    pub command: Command<2>,
    /// Mean of the measured positions, mm.
    pub measured: Pose<2>,
    /// The target of the command, when the file gives it, mm.
    pub target: Option<Pose<2>>,
    /// Number of readings averaged.
    pub readings: usize,
    /// Line of the first reading, from 1.
    pub line: usize,
    /// Line of the last reading, from 1 (`line` when there is one reading).
    pub last_line: usize,
}

/// Reads a measurement file and averages repeated readings (rows with the same command).
///
/// # Errors
/// [`FormatError`] naming the line and column; also for repeated readings of one command
/// with different targets, and for one target measured at different commands.
pub fn parse_measurements(file: &str, text: &str) -> Result<Vec<Measurement>, FormatError> {
    let rows = read_table(file, text, &["d1", "d2", "x", "y"], &["x_target", "y_target"])?;
    let bad = |line, message: String| {
        Err(FormatError::Syntax {
            file: file.to_owned(),
            line,
            column: 1,
            message,
        })
    };
    if rows[0].values[4].is_some() != rows[0].values[5].is_some() {
        return bad(
            1,
            "the columns `x_target` and `y_target` must come together".into(),
        );
    }
    let mut out: Vec<Measurement> = Vec::new();
    let mut by_command: HashMap<(u64, u64), usize> = HashMap::new();
    let mut by_target: HashMap<(u64, u64), usize> = HashMap::new();
    let bits = |a: f64, b: f64| ((a + 0.0).to_bits(), (b + 0.0).to_bits());
    for r in rows {
        let command = Command::<2>::new(r.get(0), r.get(1));
        let reading = Pose::<2>::new(r.get(2), r.get(3));
        let target = r.values[4].zip(r.values[5]).map(|(x, y)| Pose::<2>::new(x, y));
        match by_command.get(&bits(command.x, command.y)) {
            Some(&k) => {
                let m = &mut out[k];
                if m.target != target {
                    return bad(
                        r.line,
                        format!(
                            "the command (d1, d2) = ({}, {}) has another target on line {}",
                            command.x, command.y, m.line
                        ),
                    );
                }
                m.measured += reading; // summed here, divided below
                m.readings += 1;
                m.last_line = r.line;
            }
            None => {
                if let Some(t) = target {
                    if let Some(&k) = by_target.get(&bits(t.x, t.y)) {
                        return bad(
                            r.line,
                            format!(
                                "the target (x, y) = ({}, {}) has another command on line {}: one target, one command",
                                t.x, t.y, out[k].line
                            ),
                        );
                    }
                    by_target.insert(bits(t.x, t.y), out.len());
                }
                by_command.insert(bits(command.x, command.y), out.len());
                out.push(Measurement {
                    command,
                    measured: reading,
                    target,
                    readings: 1,
                    line: r.line,
                    last_line: r.line,
                });
            }
        }
    }
    for m in &mut out {
        m.measured /= m.readings as f64;
    }
    Ok(out)
}

/// One reading for a measurement file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// The command, mm.
    pub command: Command<2>,
    /// The measured position, mm.
    pub measured: Pose<2>,
    /// The target, mm.
    pub target: Option<Pose<2>>,
}

/// Writes a measurement file, one row per reading; with targets when every reading has one.
///
/// # Errors
/// [`NonFinite`] for a NaN or an infinity.
pub fn write_measurements(readings: &[Reading]) -> Result<String, NonFinite> {
    if readings.iter().all(|r| r.target.is_some()) {
        write_table(
            &["d1", "d2", "x", "y", "x_target", "y_target"],
            readings.iter().map(|r| {
                let t = r.target.unwrap_or_default();
                vec![r.command.x, r.command.y, r.measured.x, r.measured.y, t.x, t.y]
            }),
        )
    } else {
        write_table(
            &["d1", "d2", "x", "y"],
            readings
                .iter()
                .map(|r| vec![r.command.x, r.command.y, r.measured.x, r.measured.y]),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeated_readings_are_averaged() {
        let text = "d1,d2,x,y,x_target,y_target\n1,2,10,20,10,20\n1,2,12,22,10,20\n# c\n3,4,5,6,5,6\n";
        let m = parse_measurements("m.csv", text).expect("valid");
        assert_eq!(m.len(), 2);
        assert_eq!(m[0].readings, 2);
        assert_eq!(m[0].measured, Pose::<2>::new(11.0, 21.0));
        assert_eq!(m[1].line, 5);
    }

    #[test]
    fn conflicting_rows_are_refused_by_line() {
        let e = parse_measurements(
            "m.csv",
            "d1,d2,x,y,x_target,y_target\n1,2,10,20,10,20\n1,2,12,22,11,20\n",
        )
        .expect_err("bad");
        assert_eq!(e.line(), 3);
        let e = parse_measurements(
            "m.csv",
            "d1,d2,x,y,x_target,y_target\n1,2,10,20,10,20\n1,3,12,22,10,20\n",
        )
        .expect_err("bad");
        assert!(e.to_string().contains("another command on line 2"), "{e}");
        assert!(parse_measurements("m.csv", "d1,d2,x,y,x_target\n1,2,10,20,10\n").is_err());
    }

    #[test]
    fn files_round_trip() {
        let readings = [Reading {
            command: Command::<2>::new(1.5, 2.25),
            measured: Pose::<2>::new(0.1, 0.2),
            target: Some(Pose::<2>::new(3.0, 4.0)),
        }];
        let m = parse_measurements("m", &write_measurements(&readings).expect("finite")).expect("valid");
        assert_eq!(
            (m[0].command, m[0].measured, m[0].target),
            (readings[0].command, readings[0].measured, readings[0].target)
        );
        let c = parse_commands(
            "c",
            &write_commands(&[(Pose::<2>::new(1.0, 2.0), Command::<2>::new(3.0, 4.0))]).expect("finite"),
        )
        .expect("valid");
        assert_eq!(c[0].value.target, Some(Pose::<2>::new(1.0, 2.0)));
        let p = parse_poses("p", &write_poses(&[Pose::<2>::new(0.5, 7.0)]).expect("finite")).expect("valid");
        assert_eq!(p[0].value, Pose::<2>::new(0.5, 7.0));
    }
}
