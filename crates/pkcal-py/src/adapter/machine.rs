//! Machines: their files (TOML), their construction from keyword arguments, their axes and
//! error parameters.

use std::fmt::Write as _;

use pkcal_core::{ErrorParams, Geometry, Mechanism, Scissor};
use pkcal_io::FormatError;

use super::{Failure, Machine, chain, with_mechanism};

/// A geometry value given as a keyword argument: a number or a list of numbers.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A number (mm, or degrees for `*_deg` keys).
    Number(f64),
    /// A list of numbers (mm).
    List(Vec<f64>),
}

impl Machine {
    /// The canonical kind name.
    #[must_use]
    pub fn kind(&self) -> &'static str {
        match self {
            Machine::Scissor(_) => "scissor-2015",
        }
    }

    /// Names of the actuator inputs (the columns of a command array).
    #[must_use]
    pub fn command_axes(&self) -> &'static [&'static str] {
        match self {
            Machine::Scissor(_) => &["d1", "d2"],
        }
    }

    /// Names of the pose coordinates (the columns of a pose array).
    #[must_use]
    pub fn pose_axes(&self) -> &'static [&'static str] {
        match self {
            Machine::Scissor(_) => &["x", "y"],
        }
    }

    /// Names of the error parameters, in order.
    #[must_use]
    pub fn param_names(&self) -> &'static [&'static str] {
        with_mechanism!(self, m => m.param_names())
    }

    /// Values of the error parameters, in the order of [`Machine::param_names`].
    #[must_use]
    pub fn params(&self) -> Vec<f64> {
        with_mechanism!(self, m => m.params())
    }

    /// The nominal geometry as (machine-file key, value) pairs.
    #[must_use]
    pub fn geometry(&self) -> Vec<(&'static str, Value)> {
        match self {
            Machine::Scissor(m) => scissor_geometry(m.geometry()),
        }
    }

    /// The same machine without errors: what its controller computes with.
    #[must_use]
    pub fn to_nominal(&self) -> Machine {
        match self {
            Machine::Scissor(m) => Machine::Scissor(m.to_nominal()),
        }
    }

    /// The same nominal machine with other error parameters, validated.
    ///
    /// # Errors
    /// [`Failure::Argument`] for a wrong count, [`Failure::InvalidModel`] for values that do
    /// not describe a physical machine.
    pub fn with_params(&self, values: &[f64]) -> Result<Machine, Failure> {
        let names = self.param_names();
        if values.len() != names.len() {
            return Err(Failure::Argument(format!(
                "the {} mechanism has {} error parameters ({}), got {} values",
                self.kind(),
                names.len(),
                names.join(", "),
                values.len()
            )));
        }
        match self {
            Machine::Scissor(m) => {
                let mut array = [0.0; 13];
                array.copy_from_slice(values);
                Scissor::new(*m.geometry(), ErrorParams::from_array(array))
                    .map(Machine::Scissor)
                    .map_err(|e| Failure::InvalidModel(chain(&e)))
            }
        }
    }

    /// The machine file (TOML) that [`from_toml`] reads back exactly.
    #[must_use]
    pub fn to_toml(&self) -> String {
        match self {
            Machine::Scissor(m) => pkcal_io::machine_to_toml(m),
        }
    }
}

fn scissor_geometry(g: &Geometry) -> Vec<(&'static str, Value)> {
    vec![
        ("link_length", Value::Number(g.link_length())),
        ("stroke", Value::List(g.stroke().to_vec())),
        ("min_gap", Value::Number(g.min_gap())),
        (
            "min_link_angle_deg",
            Value::Number(g.min_link_angle().to_degrees()),
        ),
    ]
}

/// The nominal machine of a kind with the built-in geometry (paper-2015 for the scissor).
///
/// # Errors
/// [`Failure::Argument`] for an unknown kind.
pub fn default_machine(kind: &str) -> Result<Machine, Failure> {
    match super::canonical_kind(kind)? {
        "scissor-2015" => Ok(Machine::Scissor(Scissor::nominal(Geometry::paper_2015()))),
        other => Err(Failure::Argument(format!(
            "no default machine for kind {other:?}"
        ))),
    }
}

/// A machine from its file's text; `file` names it in messages.
///
/// # Errors
/// [`Failure::Format`] naming the line, column, key and value (pkcal-io's message).
pub fn from_toml(file: &str, text: &str) -> Result<Machine, Failure> {
    pkcal_io::parse_machine(file, text)
        .map(Machine::Scissor)
        .map_err(|e| Failure::Format(chain(&e)))
}

/// A machine of `kind` from keyword arguments: geometry keys (missing ones take the
/// built-in geometry's values) and error parameters by name (missing ones are 0).
///
/// # Errors
/// [`Failure::InvalidModel`] naming the key, the value and the limit; [`Failure::Argument`]
/// for an unknown kind or key.
pub fn from_keywords(
    kind: &str,
    geometry: &[(String, Value)],
    errors: &[(String, f64)],
) -> Result<Machine, Failure> {
    let base = default_machine(kind)?;
    let mut values = base.geometry();
    for (key, value) in geometry {
        match values.iter_mut().find(|(k, _)| k == key) {
            Some(slot) => slot.1 = value.clone(),
            None => {
                let known: Vec<&str> = values.iter().map(|(k, _)| *k).collect();
                return Err(Failure::Argument(format!(
                    "unknown geometry key `{key}` for the {} mechanism; the keys are {}",
                    base.kind(),
                    known.join(", ")
                )));
            }
        }
    }
    let text = keywords_toml(&values, errors);
    let label = format!("pkcal.Machine({:?}, ...)", base.kind());
    pkcal_io::parse_machine(&label, &text)
        .map(Machine::Scissor)
        .map_err(|e| Failure::InvalidModel(format!("{label}: {}", without_place(&e))))
}

/// The message of a format error without its place (the text was generated here).
fn without_place(e: &FormatError) -> String {
    match e {
        FormatError::Value {
            key, value, reason, ..
        } => format!("`{key}` = {value}: {reason}"),
        FormatError::Syntax { message, .. } => message.clone(),
        other => other.to_string(),
    }
}

fn toml_number(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else {
        format!("{v:?}")
    }
}

fn keywords_toml(geometry: &[(&str, Value)], errors: &[(String, f64)]) -> String {
    let mut out = String::from("[geometry]\n");
    for (key, value) in geometry {
        let text = match value {
            Value::Number(v) => toml_number(*v),
            Value::List(vs) => {
                let items: Vec<String> = vs.iter().map(|v| toml_number(*v)).collect();
                format!("[{}]", items.join(", "))
            }
        };
        let _ = writeln!(out, "{key} = {text}");
    }
    out.push_str("[errors]\n");
    for (key, value) in errors {
        let _ = writeln!(out, "{key:?} = {}", toml_number(*value));
    }
    out
}
