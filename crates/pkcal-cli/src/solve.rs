//! Inverse and forward kinematics of a machine of any registered kind, by the kind's axis
//! names: the work of `pkcal ik` and `pkcal fk`, unit-tested here; the commands only print.
//! Numbers are in the axes' units (mm; degrees for the Stewart platform's angles).

use std::fmt;

use anyhow::{Context, Result};
use pkcal_core::kind::{Axis, Kind};
use pkcal_core::{AnyMachine, Command, Mechanism, Pose, with_machine};
use serde::ser::{Serialize, SerializeMap, Serializer};

use crate::output::finite;

/// Named coordinates (a command or a pose) in the kind's axis order; serialised as one JSON
/// object whose keys are the axis names, in axis order.
#[derive(Debug, Clone, PartialEq)]
pub struct Coordinates {
    /// The axis names (`d1`, `x`, `l1`, …).
    pub names: Vec<&'static str>,
    /// The values, in the axes' units.
    pub values: Vec<f64>,
}

impl Coordinates {
    /// Named finite coordinates of `axes`.
    ///
    /// # Errors
    /// A value that is not finite, by axis name.
    fn new(axes: &[Axis], values: &[f64]) -> Result<Self> {
        let values = axes
            .iter()
            .zip(values)
            .map(|(a, v)| finite(a.name, *v))
            .collect::<Result<Vec<f64>>>()?;
        Ok(Self {
            names: axes.iter().map(|a| a.name).collect(),
            values,
        })
    }

    /// The values separated by spaces, as `ik` and `fk` print them.
    #[must_use]
    pub fn to_line(&self) -> String {
        let text: Vec<String> = self.values.iter().map(f64::to_string).collect();
        text.join(" ")
    }
}

impl Serialize for Coordinates {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(self.names.len()))?;
        for (name, value) in self.names.iter().zip(&self.values) {
            map.serialize_entry(name, value)?;
        }
        map.end()
    }
}

/// A command line that does not fit the machine (a count of numbers that is not the kind's
/// number of axes, a flag the kind does not take): a usage error, exit code 2.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UsageError(pub String);

impl fmt::Display for UsageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// Checks that `given` numbers were given for the `axes` of a kind.
///
/// # Errors
/// [`UsageError`] naming the command, the kind, its axes and the count given.
pub fn check_count(command: &str, kind: &str, axes: &[Axis], given: usize) -> Result<(), UsageError> {
    if given == axes.len() {
        return Ok(());
    }
    Err(UsageError(format!(
        "`pkcal {command}` on a {kind} machine takes {} numbers ({}), got {given}",
        axes.len(),
        axis_list(axes, " ")
    )))
}

/// The names of axes joined by `separator`.
fn axis_list(axes: &[Axis], separator: &str) -> String {
    axes.iter().map(|a| a.name).collect::<Vec<_>>().join(separator)
}

/// `(x, y) = (350, -5)`: named values for messages.
fn describe(axes: &[Axis], values: &[f64]) -> String {
    let text: Vec<String> = values.iter().map(f64::to_string).collect();
    format!("({}) = ({})", axis_list(axes, ", "), text.join(", "))
}

/// The command that puts the machine at `pose` (one number per pose axis): the ideal
/// model's, inside the nominal workspace, or with `real` the real machine's (Newton's
/// method from the ideal command), checked against the command limits.
///
/// # Errors
/// [`UsageError`] for a wrong count; otherwise the workspace or command limit broken, or
/// the solver's failure, with the target named.
pub fn inverse(machine: &AnyMachine, pose: &[f64], real: bool) -> Result<Coordinates> {
    with_machine!(machine, m => inverse_of(m, pose, real))
}

fn inverse_of<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    pose: &[f64],
    real: bool,
) -> Result<Coordinates> {
    let info = K::INFO;
    check_count("ik", info.name, info.pose_axes, pose.len())?;
    let target = Pose::<M>::from_column_slice(pose);
    let context = || format!("target {}", describe(info.pose_axes, pose));
    let q = if real {
        machine.inverse(&target).with_context(context)?
    } else {
        machine.check_pose(&target).with_context(context)?;
        machine.ideal_inverse(&target).with_context(context)?
    };
    machine.check_command(&q).with_context(|| {
        format!(
            "the command {} for {}",
            describe(info.command_axes, q.as_slice()),
            context()
        )
    })?;
    Coordinates::new(info.command_axes, q.as_slice())
}

/// The pose of the real machine at `command` (one number per command axis), checked
/// against the command limits. `guess` (a pose) starts the forward solve of kinds whose
/// forward kinematics is iterative from a pose (the Stewart platform; default: its home).
///
/// # Errors
/// [`UsageError`] for a wrong count or a guess given to a kind that takes none; otherwise
/// the command limit broken or the solver's failure, with the command named.
pub fn forward(machine: &AnyMachine, command: &[f64], guess: Option<&[f64]>) -> Result<Coordinates> {
    let Some(guess) = guess else {
        return with_machine!(machine, m => forward_of(m, command, |m, q| m.forward(q)));
    };
    let AnyMachine::Stewart(stewart) = machine else {
        return Err(UsageError(format!(
            "--guess applies to kinds whose forward kinematics starts from a pose (stewart); this machine is {}",
            machine.info().name
        ))
        .into());
    };
    let info = machine.info();
    check_count("fk --guess", info.name, info.pose_axes, guess.len())?;
    let start = Pose::<6>::from_column_slice(guess);
    forward_of(stewart, command, |m, q| m.forward_from(q, &start))
}

fn forward_of<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    command: &[f64],
    solve: impl Fn(&K, &Command<N>) -> Result<Pose<M>, pkcal_core::KinematicsError>,
) -> Result<Coordinates> {
    let info = K::INFO;
    check_count("fk", info.name, info.command_axes, command.len())?;
    let q = Command::<N>::from_column_slice(command);
    let context = || format!("command {}", describe(info.command_axes, command));
    machine.check_command(&q).with_context(context)?;
    let p = solve(machine, &q).with_context(context)?;
    Coordinates::new(info.pose_axes, p.as_slice())
}

/// The range of one pose axis over the nominal workspace's bounding box.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AxisRange {
    /// The axis name (`x`, `a`).
    pub axis: &'static str,
    /// The smallest value, in the axis' unit.
    pub min: f64,
    /// The largest value, in the axis' unit.
    pub max: f64,
    /// The unit's symbol (`mm`, `deg`).
    pub unit: &'static str,
}

/// The bounding box of a machine's nominal workspace ([`Kind::pose_bounds`]), labelled:
/// every admissible pose lies inside it, not every pose inside it is admissible.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Bounds {
    /// The kind's name.
    pub kind: &'static str,
    /// One range per pose axis, in axis order.
    pub bounding_box: Vec<AxisRange>,
}

/// The bounding box of a machine's nominal workspace, per pose axis in axis order.
#[must_use]
pub fn pose_bounds(machine: &AnyMachine) -> Bounds {
    let info = machine.info();
    let bounds: Vec<[f64; 2]> = with_machine!(machine, m => Kind::pose_bounds(m).to_vec());
    let bounding_box = info
        .pose_axes
        .iter()
        .zip(bounds)
        .map(|(axis, [min, max])| AxisRange {
            axis: axis.name,
            min,
            max,
            unit: axis.unit.symbol(),
        })
        .collect();
    Bounds {
        kind: info.name,
        bounding_box,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pkcal_core::KINDS;

    fn defaults() -> Vec<AnyMachine> {
        KINDS
            .iter()
            .map(|k| AnyMachine::default_of(k).expect("registered"))
            .collect()
    }

    /// A pose inside the bounding box, a fraction of the way from its centre.
    fn inner_pose(machine: &AnyMachine, t: f64) -> Vec<f64> {
        pose_bounds(machine)
            .bounding_box
            .iter()
            .map(|r| 0.5 * (r.min + r.max) + t * 0.1 * (r.max - r.min))
            .collect()
    }

    #[test]
    fn forward_undoes_inverse_for_every_kind() {
        for machine in defaults() {
            for t in [-1.0, -0.3, 0.0, 0.4, 1.0] {
                let pose = inner_pose(&machine, t);
                let q = inverse(&machine, &pose, false).expect("inside");
                let back = forward(&machine, &q.values, None).expect("fk");
                assert_eq!(back.names, machine.info().pose_names().collect::<Vec<_>>());
                for (a, b) in back.values.iter().zip(&pose) {
                    assert!((a - b).abs() < 1e-9, "{}: {a} vs {b}", machine.info().name);
                }
            }
        }
    }

    #[test]
    fn real_forward_undoes_real_inverse_on_machines_with_errors() {
        for nominal in defaults() {
            let info = nominal.info();
            let errors: Vec<f64> = info
                .params
                .iter()
                .enumerate()
                .map(|(i, p)| p.typical * if i % 3 == 0 { -0.7 } else { 0.4 })
                .collect();
            let machine = nominal.try_with_params(&errors).expect("valid errors");
            for t in [-0.8, 0.0, 0.6] {
                let pose = inner_pose(&machine, t);
                let real = inverse(&machine, &pose, true).expect("real ik");
                let ideal = inverse(&machine, &pose, false).expect("ideal ik");
                let moved = real.values.iter().zip(&ideal.values).map(|(a, b)| (a - b).abs());
                assert!(
                    moved.fold(0.0, f64::max) > 1e-6,
                    "{}: the errors move nothing",
                    info.name
                );
                let back = forward(&machine, &real.values, None).expect("fk");
                for (a, b) in back.values.iter().zip(&pose) {
                    assert!((a - b).abs() < 1e-9, "{}: {a} vs {b}", info.name);
                }
            }
        }
    }

    #[test]
    fn wrong_counts_are_usage_errors_naming_the_axes() {
        for machine in defaults() {
            let info = machine.info();
            let e = inverse(&machine, &[1.0; 7], false).expect_err("count");
            let usage = e.downcast_ref::<UsageError>().expect("usage error");
            assert!(usage.0.contains(info.name), "{usage}");
            assert!(usage.0.contains(&axis_list(info.pose_axes, " ")), "{usage}");
            let e = forward(&machine, &[1.0], None).expect_err("count");
            assert!(e.downcast_ref::<UsageError>().is_some(), "{e}");
        }
    }

    #[test]
    fn a_guess_is_refused_by_kinds_that_take_none_and_used_by_the_stewart() {
        for machine in defaults() {
            let pose = inner_pose(&machine, 0.2);
            let q = inverse(&machine, &pose, false).expect("inside").values;
            let e = forward(&machine, &q, Some(&pose));
            if let AnyMachine::Stewart(_) = machine {
                let p = e.expect("stewart takes a guess");
                assert!(p.values.iter().zip(&pose).all(|(a, b)| (a - b).abs() < 1e-9));
            } else {
                assert!(e.expect_err("no guess").downcast_ref::<UsageError>().is_some());
            }
        }
    }

    #[test]
    fn coordinates_serialise_in_axis_order() {
        let c = Coordinates {
            names: vec!["x", "y", "z", "a"],
            values: vec![1.0, -2.5, 3.0, 0.0],
        };
        let text = serde_json::to_string(&c).expect("json");
        assert_eq!(text, r#"{"x":1.0,"y":-2.5,"z":3.0,"a":0.0}"#);
        assert_eq!(c.to_line(), "1 -2.5 3 0");
    }
}
