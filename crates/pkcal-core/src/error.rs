//! Typed errors of the kinematics core. Variants carry the facts a caller needs to say
//! what went wrong and by how much; higher layers add the file, line or target.

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use core::fmt;

/// Which limit of a mechanism's workspace a configuration or a pose breaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Limit {
    /// The lower end of an actuator's stroke (a lower bound).
    StrokeMin,
    /// The upper end of an actuator's stroke (an upper bound).
    StrokeMax,
    /// The smallest distance between two actuators that do not collide (a lower bound).
    MinGap,
    /// The smallest link angle that keeps the mechanism away from a singularity (a bound on
    /// the configuration that shows up as a lower bound on the pose).
    MinLinkAngle,
    /// The reach of the fully extended linkage (an upper bound).
    Reach,
    /// A coordinate that is not a finite number.
    Finite,
    /// The lowest admissible z of the effector (a lower bound; a delta's
    /// `minimum_z_position`).
    MinZ,
    /// The highest admissible z of the effector (an upper bound; a delta's lowest
    /// `position_endstop`).
    MaxZ,
    /// The radius of admissible effector xy positions (an upper bound; a delta's
    /// `print_radius`, tapered near the top of the build volume).
    PrintRadius,
    /// The largest bending angle of a spherical or universal joint, degrees (an upper bound).
    JointAngle,
    /// The largest condition number of the Jacobian: the margin to a singularity
    /// (dimensionless, an upper bound).
    Singularity,
    /// The range ±180° of a roll-pitch-yaw angle, degrees.
    AngleRange,
}

impl Limit {
    /// A short name of the limit, as used in messages and JSON.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Limit::StrokeMin => "stroke_min",
            Limit::StrokeMax => "stroke_max",
            Limit::MinGap => "min_gap",
            Limit::MinLinkAngle => "min_link_angle",
            Limit::Reach => "reach",
            Limit::Finite => "finite",
            Limit::MinZ => "min_z",
            Limit::MaxZ => "max_z",
            Limit::PrintRadius => "print_radius",
            Limit::JointAngle => "joint_angle",
            Limit::Singularity => "singularity_margin",
            Limit::AngleRange => "angle_range",
        }
    }

    fn describe(self) -> &'static str {
        match self {
            Limit::StrokeMin => "the lower end of the stroke",
            Limit::StrokeMax => "the upper end of the stroke",
            Limit::MinGap => "the smallest gap between the sliders",
            Limit::MinLinkAngle => "the smallest link angle",
            Limit::Reach => "the reach of the extended links",
            Limit::Finite => "a finite number",
            Limit::MinZ => "the lowest z",
            Limit::MaxZ => "the highest z",
            Limit::PrintRadius => "the print radius",
            Limit::JointAngle => "the largest joint bending angle",
            Limit::Singularity => "the largest condition number of the Jacobian",
            Limit::AngleRange => "the range of a roll-pitch-yaw angle",
        }
    }

    /// The unit of the quantity and bound, as printed after a number (with its space).
    #[must_use]
    pub fn unit(self) -> &'static str {
        match self {
            Limit::JointAngle | Limit::AngleRange => "°",
            Limit::Singularity => "",
            _ => " mm",
        }
    }
}

/// A configuration or pose that breaks a limit: `quantity = value` against `bound`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitViolation {
    /// The limit that is broken.
    pub limit: Limit,
    /// The quantity that breaks it, named as in the spec (`d1`, `d2 - d1`, `x`, `y`).
    pub quantity: &'static str,
    /// The value of the quantity, in the limit's unit ([`Limit::unit`]; mm for lengths).
    pub value: f64,
    /// The bound it must respect, in the limit's unit.
    pub bound: f64,
    /// `true` when `bound` is a lower bound (`value` must be at least `bound`).
    pub lower: bool,
}

impl LimitViolation {
    /// By how much the limit is broken, in the limit's unit (non-negative).
    #[must_use]
    pub fn excess(&self) -> f64 {
        (self.value - self.bound).abs()
    }
}

impl fmt::Display for LimitViolation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.limit == Limit::Finite {
            return write!(
                f,
                "{} = {} is not {}",
                self.quantity,
                self.value,
                self.limit.describe()
            );
        }
        let relation = if self.lower { "is below" } else { "exceeds" };
        // A bound on y depends on x: say so, or the number looks arbitrary.
        let at = if self.quantity == "y" { " at this x" } else { "" };
        let unit = self.limit.unit();
        write!(
            f,
            "{} = {}{unit} {} {}{unit} ({}{at}, limit `{}`) by {:.6}{unit}",
            self.quantity,
            self.value,
            relation,
            self.bound,
            self.limit.describe(),
            self.limit.name(),
            self.excess()
        )
    }
}

/// What can go wrong in a kinematics computation. Never a NaN: each numerical fault is one
/// of these.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum KinematicsError {
    /// A pose or a configuration outside the admissible workspace.
    #[error("outside the workspace: {0}")]
    OutsideWorkspace(LimitViolation),
    /// A circle intersection of the link chain has no solution: the links are too short
    /// (or too long) to close at this configuration.
    #[error(
        "the links cannot be assembled at pivot {joint}: the two circles miss each other by {gap:.6e} mm"
    )]
    CannotAssemble {
        /// The pivot that cannot be constructed (`C`, `E`, ...).
        joint: &'static str,
        /// How far apart the two circles are, mm (positive).
        gap: f64,
    },
    /// A square root or inverse trigonometric function would leave its domain.
    #[error("{what} is outside the domain of the formula (value {value})")]
    Domain {
        /// The quantity that leaves the domain.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// An iterative solver stopped without reaching its tolerance.
    #[error(
        "{solver} did not converge in {iterations} iterations: residual {residual:.3e} mm, tolerance {tolerance:.1e} mm"
    )]
    NoConvergence {
        /// The solver's name.
        solver: &'static str,
        /// Iterations done.
        iterations: usize,
        /// The residual left, mm.
        residual: f64,
        /// The tolerance asked for, mm.
        tolerance: f64,
    },
    /// A Jacobian that cannot be inverted (a singular configuration).
    #[error("singular Jacobian at this configuration (|det| = {determinant:.3e})")]
    Singular {
        /// The determinant found.
        determinant: f64,
    },
}

/// A geometry or error-parameter value that does not describe a physical machine. The key
/// is the one used in machine files.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{key}` = {value}: {reason}")]
pub struct InvalidModel {
    /// The machine-file key of the offending value.
    pub key: &'static str,
    /// The value given.
    pub value: f64,
    /// What it must satisfy.
    pub reason: String,
}
