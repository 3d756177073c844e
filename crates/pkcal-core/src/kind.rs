//! What a mechanism kind says about itself: its name, its command and pose axes, its error
//! parameters and the schema of its machine file. The generic layers (files, reports,
//! identification, the CLI) read these instead of knowing any mechanism.

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use crate::{InvalidModel, Mechanism, Pose};

/// The unit of an axis, a parameter or a geometry value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Unit {
    /// Millimetres.
    Millimetre,
    /// Degrees (where a convention, such as LinuxCNC's pose angles, says so).
    Degree,
    /// Radians.
    Radian,
    /// A pure number (a scale error, a ratio).
    Dimensionless,
}

impl Unit {
    /// The unit's symbol as written in files and messages (`mm`, `deg`, `rad`, empty).
    #[must_use]
    pub fn symbol(self) -> &'static str {
        match self {
            Unit::Millimetre => "mm",
            Unit::Degree => "deg",
            Unit::Radian => "rad",
            Unit::Dimensionless => "",
        }
    }
}

/// A named coordinate: a command axis (an actuator) or a pose axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Axis {
    /// The name used in CSV headers and JSON keys (`d1`, `x`, `a`).
    pub name: &'static str,
    /// Its unit.
    pub unit: Unit,
}

/// An error parameter of the real machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Param {
    /// The name used in machine files, tolerance files and reports.
    pub name: &'static str,
    /// Its unit.
    pub unit: Unit,
    /// What it is, in a line.
    pub description: &'static str,
    /// A typical manufacturing error of this parameter, in its unit: the scale of random
    /// machines in tests and tolerance studies, and of finite-difference steps.
    pub typical: f64,
}

impl Param {
    /// A parameter description (for the kinds' tables).
    #[must_use]
    pub const fn new(name: &'static str, unit: Unit, typical: f64, description: &'static str) -> Self {
        Self {
            name,
            unit,
            description,
            typical,
        }
    }
}

impl Axis {
    /// An axis description.
    #[must_use]
    pub const fn new(name: &'static str, unit: Unit) -> Self {
        Self { name, unit }
    }
}

impl Field {
    /// A required geometry key.
    #[must_use]
    pub const fn required(name: &'static str, shape: Shape, unit: Unit, description: &'static str) -> Self {
        Self {
            name,
            shape,
            unit,
            description,
            default: None,
        }
    }

    /// A geometry key with a default value (expanded to the shape's length).
    #[must_use]
    pub const fn optional(
        name: &'static str,
        shape: Shape,
        unit: Unit,
        description: &'static str,
        default: &'static [f64],
    ) -> Self {
        Self {
            name,
            shape,
            unit,
            description,
            default: Some(default),
        }
    }
}

/// The shape of a geometry value in a machine file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// One number.
    Scalar,
    /// Exactly `n` numbers, `[a, b, …]`.
    Array(usize),
    /// One number for all `n` items (towers, legs), or `n` numbers, one each.
    PerItem(usize),
    /// `n` points, `[[x, y, z], …]`.
    Points(usize),
}

impl Shape {
    /// How many numbers a value of this shape holds once expanded.
    #[must_use]
    pub fn len(self) -> usize {
        match self {
            Shape::Scalar => 1,
            Shape::Array(n) | Shape::PerItem(n) => n,
            Shape::Points(n) => 3 * n,
        }
    }

    /// Whether the shape holds no number (never, for a valid schema).
    #[must_use]
    pub fn is_empty(self) -> bool {
        self.len() == 0
    }
}

/// One key of a machine file's `[geometry]` table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Field {
    /// The key.
    pub name: &'static str,
    /// Its shape.
    pub shape: Shape,
    /// Its unit.
    pub unit: Unit,
    /// What it is, in a line (printed as the comment of the default machine file).
    pub description: &'static str,
    /// The value taken when the key is missing, expanded to [`Shape::len`] numbers; `None`
    /// when the key is required.
    pub default: Option<&'static [f64]>,
}

/// The description of a mechanism kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KindInfo {
    /// The kind's name, as written in `kind = "…"` (`scissor-2015`).
    pub name: &'static str,
    /// Other names accepted for it (`scissor`).
    pub aliases: &'static [&'static str],
    /// A one-line description.
    pub title: &'static str,
    /// The actuators, in command order.
    pub command_axes: &'static [Axis],
    /// The pose coordinates, in pose order.
    pub pose_axes: &'static [Axis],
    /// The error parameters, in the order of [`Mechanism::params`].
    pub params: &'static [Param],
    /// The keys of the `[geometry]` table, in the order of [`Kind::geometry_values`].
    pub geometry: &'static [Field],
    /// Comment lines printed at the top of a machine file of this kind (conventions, units).
    pub notes: &'static [&'static str],
}

impl KindInfo {
    /// Whether `name` names this kind (its name or an alias).
    #[must_use]
    pub fn is_named(&self, name: &str) -> bool {
        self.name == name || self.aliases.contains(&name)
    }

    /// The names of the command axes.
    pub fn command_names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.command_axes.iter().map(|a| a.name)
    }

    /// The names of the pose axes.
    pub fn pose_names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.pose_axes.iter().map(|a| a.name)
    }

    /// The index of the error parameter `name`, if the kind has it.
    #[must_use]
    pub fn param_index(&self, name: &str) -> Option<usize> {
        self.params.iter().position(|p| p.name == name)
    }
}

/// The geometry of a machine as the values of its schema's fields, in schema order, each
/// expanded to [`Shape::len`] numbers (a per-item value given once is repeated).
pub type GeometryValues = Vec<Vec<f64>>;

/// A mechanism that describes itself: the calibration side of a mechanism, on top of its
/// kinematics. Every registered kind implements it; the generic file, report and CLI layers
/// need nothing else.
pub trait Kind<const N: usize, const M: usize>: Mechanism<N, M> + Sized {
    /// The kind's description.
    const INFO: &'static KindInfo;

    /// The documented default machine of this kind (nominal: no errors).
    fn default_machine() -> Self;

    /// The nominal geometry as the values of [`KindInfo::geometry`], in order.
    fn geometry_values(&self) -> GeometryValues;

    /// A machine from geometry values (in schema order, expanded) and error parameters (in
    /// the order of [`KindInfo::params`]).
    ///
    /// # Errors
    /// [`InvalidModel`] naming the key (a geometry field or a parameter) and its value.
    fn from_values(geometry: &[Vec<f64>], params: &[f64]) -> Result<Self, InvalidModel>;

    /// The kind's pose box, `[min, max]` per pose axis (in the pose axes' units): where the
    /// generic layers draw plans, random poses and held-out targets by default. For the
    /// scissor and the linear delta it is the nominal workspace's bounding box (every
    /// admissible pose lies inside); for the Stewart platform, whose workspace has no simple
    /// bound, a box around home (± half the leg stroke, ± 15°) that admissible poses can
    /// leave. `pkcal workspace` estimates the reachable region itself.
    fn pose_bounds(&self) -> [[f64; 2]; M];

    /// The error of pose `a` relative to pose `b` in the kind's pose-error chart: `a − b`
    /// for positions; kinds with orientation override it with a proper rotation error.
    #[must_use]
    fn pose_error(&self, a: &Pose<M>, b: &Pose<M>) -> Pose<M> {
        a - b
    }

    /// The same nominal mechanism with other error parameters, checked.
    ///
    /// # Errors
    /// [`InvalidModel`] when the count is wrong or a value is not physical.
    fn try_with_params(&self, params: &[f64]) -> Result<Self, InvalidModel> {
        Self::from_values(&self.geometry_values(), params)
    }

    /// The same machine without errors: the model its controller uses.
    ///
    /// # Errors
    /// Never for a machine that was valid; kept fallible for kinds that validate.
    fn nominal_model(&self) -> Result<Self, InvalidModel> {
        self.try_with_params(&vec![0.0; Self::INFO.params.len()])
    }
}

/// Checks that a slice of error parameters has the kind's count.
///
/// # Errors
/// [`InvalidModel`] with key `errors` and the count given.
pub fn check_param_count(info: &KindInfo, params: &[f64]) -> Result<(), InvalidModel> {
    if params.len() == info.params.len() {
        return Ok(());
    }
    Err(InvalidModel {
        key: "errors",
        value: params.len() as f64,
        reason: format!(
            "a {} machine has {} error parameters",
            info.name,
            info.params.len()
        ),
    })
}

/// Checks that geometry values match the kind's schema (count and shape of each field).
///
/// # Errors
/// [`InvalidModel`] naming the first field whose length is wrong.
pub fn check_geometry_shape(info: &KindInfo, geometry: &[Vec<f64>]) -> Result<(), InvalidModel> {
    if geometry.len() != info.geometry.len() {
        return Err(InvalidModel {
            key: "geometry",
            value: geometry.len() as f64,
            reason: format!(
                "a {} machine has {} geometry keys",
                info.name,
                info.geometry.len()
            ),
        });
    }
    for (field, value) in info.geometry.iter().zip(geometry) {
        if value.len() != field.shape.len() {
            return Err(InvalidModel {
                key: field.name,
                value: value.len() as f64,
                reason: format!("must hold {} numbers", field.shape.len()),
            });
        }
    }
    Ok(())
}
