//! Machines: their files (TOML), their construction from keyword arguments, their axes and
//! error parameters.

use std::fmt::Write as _;

use pkcal_core::kind::{Kind, KindInfo, Shape};
use pkcal_core::{AnyMachine, ErrorParams, Geometry, Mechanism, Scissor};
use pkcal_io::FormatError;
use pkcal_io::machine_file::{any_machine_to_toml, parse_any_machine};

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
    /// The kind's description in pkcal's registry.
    #[must_use]
    pub fn info(&self) -> &'static KindInfo {
        with_mechanism!(self, m => info_of(m))
    }

    /// The canonical kind name.
    #[must_use]
    pub fn kind(&self) -> &'static str {
        self.info().name
    }

    /// Names of the actuator inputs (the columns of a command array).
    #[must_use]
    pub fn command_axes(&self) -> Vec<&'static str> {
        self.info().command_names().collect()
    }

    /// Names of the pose coordinates (the columns of a pose array).
    #[must_use]
    pub fn pose_axes(&self) -> Vec<&'static str> {
        self.info().pose_names().collect()
    }

    /// Names of the error parameters, in order.
    #[must_use]
    pub fn param_names(&self) -> Vec<&'static str> {
        self.info().params.iter().map(|p| p.name).collect()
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
            other => schema_geometry(other.info(), &other.to_any().geometry_values()),
        }
    }

    /// The same machine without errors: what its controller computes with.
    ///
    /// # Errors
    /// [`Failure::InvalidModel`] if the nominal model is refused (never for a valid machine).
    pub fn to_nominal(&self) -> Result<Machine, Failure> {
        self.with_params(&vec![0.0; self.param_names().len()])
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
        if let Machine::Scissor(m) = self {
            let mut array = [0.0; 13];
            array.copy_from_slice(values);
            return Scissor::new(*m.geometry(), ErrorParams::from_array(array))
                .map(Machine::Scissor)
                .map_err(|e| Failure::InvalidModel(chain(&e)));
        }
        self.to_any()
            .try_with_params(values)
            .map(Machine::from_any)
            .map_err(|e| Failure::InvalidModel(chain(&e)))
    }

    /// The machine file (TOML) that [`from_toml`] reads back exactly: the CLI's file of the
    /// kind (`pkcal machine` for the scissor, `pkcal kinds --example` for the others).
    #[must_use]
    pub fn to_toml(&self) -> String {
        match self {
            Machine::Scissor(m) => pkcal_io::machine_to_toml(m),
            other => any_machine_to_toml(&other.to_any()),
        }
    }
}

fn info_of<K: Kind<N, M>, const N: usize, const M: usize>(_: &K) -> &'static KindInfo {
    K::INFO
}

/// Geometry values by the kind's schema: a number for a scalar field, a list otherwise.
fn schema_geometry(info: &KindInfo, values: &[Vec<f64>]) -> Vec<(&'static str, Value)> {
    info.geometry
        .iter()
        .zip(values)
        .map(|(field, v)| match (field.shape, v.as_slice()) {
            (Shape::Scalar, [x]) => (field.name, Value::Number(*x)),
            _ => (field.name, Value::List(v.clone())),
        })
        .collect()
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

/// The nominal machine of a kind with its documented default geometry (paper-2015 for
/// the scissor).
///
/// # Errors
/// [`Failure::Argument`] for an unknown kind.
pub fn default_machine(kind: &str) -> Result<Machine, Failure> {
    let info = pkcal_core::find_kind(kind).map_err(|e| Failure::Argument(e.to_string()))?;
    AnyMachine::default_of(info)
        .map(Machine::from_any)
        .ok_or_else(|| Failure::Argument(format!("no default machine for kind {:?}", info.name)))
}

/// A machine from its file's text, read as `pkcal --machine` reads it (pkcal-io's reader
/// of every registered kind; a file without `kind` is a scissor's); `file` names it in
/// messages.
///
/// # Errors
/// [`Failure::Format`] naming the line, column, key and value (pkcal-io's message).
pub fn from_toml(file: &str, text: &str) -> Result<Machine, Failure> {
    parse_any_machine(file, text)
        .map(Machine::from_any)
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
    let parsed = match base {
        Machine::Scissor(_) => pkcal_io::parse_machine(&label, &text).map(Machine::Scissor),
        _ => parse_any_machine(&label, &format!("kind = {:?}\n{text}", base.kind())).map(Machine::from_any),
    };
    parsed.map_err(|e| Failure::InvalidModel(format!("{label}: {}", without_place(&e))))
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
