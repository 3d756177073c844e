//! Applying a compensation map: the part of calibration that runs in a controller.
//!
//! A map is a forward error field e(ν): where the real machine ends up, minus where the
//! controller's model puts it, e = p − FK_model(q), as a function of the nominal pose
//! ν = FK_ideal(q) of the command (the planned grid, whatever the model). To reach a
//! target p the controller solves G(ν) = ν + d(ν) + e(ν) − p = 0 for ν, with
//! d(ν) = FK_model(IK_ideal(ν)) − ν the model's own deviation from the ideal one (zero for
//! the nominal model), and commands q = IK_ideal(ν). The solve is a damped Newton method
//! on G with the map's analytic derivative ∂e/∂ν and the model's Jacobians: quadratic
//! convergence wherever the field is steep, not only where it is nearly flat. This removes
//! the second-order residual that the paper's one-step formula leaves, without any
//! further measurement.
//!
//! Everything here is generic over the mechanism's N actuators and M pose coordinates;
//! the two fields ([`BicubicField`], [`ThinPlateField`]) are planar (M = 2).

mod bicubic;
mod newton;
mod thin_plate;

#[cfg(not(feature = "std"))]
use crate::prelude::*;
pub use bicubic::BicubicField;
pub use thin_plate::{ThinPlateField, thin_plate_kernel};

use newton::iterate;
#[cfg(test)]
use newton::{State, damped_newton};

use nalgebra::{SMatrix, SVector};

use crate::{Command, KinematicsError, Mechanism, Pose};

/// The M×M derivative of a field or map at a pose: row k is component k, column l the
/// derivative along coordinate l (dimensionless, mm/mm).
pub type PoseJacobian<const M: usize> = SMatrix<f64, M, M>;

/// An error field over a region of the model's poses (M coordinates), mm.
pub trait ErrorField<const M: usize>: Send + Sync {
    /// The error at model pose `u`, mm. Outside the region the field extends smoothly
    /// (the edge polynomial or the spline's own extension).
    fn error(&self, u: &Pose<M>) -> Pose<M>;
    /// The error at `u` (mm) and its derivative ∂e/∂u there (an M×M matrix, mm/mm), the
    /// derivative of the same smooth extension as [`ErrorField::error`].
    fn error_and_jacobian(&self, u: &Pose<M>) -> (Pose<M>, PoseJacobian<M>);
    /// Whether `u` lies in the region where the field interpolates measurements.
    fn contains(&self, u: &Pose<M>) -> bool;
    /// The point of the region nearest to `u` (itself when inside).
    fn clamp(&self, u: &Pose<M>) -> Pose<M>;
    /// [`ErrorField::clamp`] and its derivative ∂clamp/∂u (M×M): the identity inside, the
    /// projection onto the face or edge that `u` is clamped to, zero at a corner.
    fn clamp_and_jacobian(&self, u: &Pose<M>) -> (Pose<M>, PoseJacobian<M>);
}

/// What to do with a target whose solution falls outside the map's region.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Outside {
    /// Refuse it (the default).
    #[default]
    Refuse,
    /// Use the error at the nearest point of the region.
    Clamp,
    /// Use the field's smooth extension.
    Extrapolate,
}

/// Iterations at most: a safety net, not the normal exit. A solve stops on its tolerance
/// (1e-12 relative), which takes 2–5 steps for a machine's map; the cap only ends a solve
/// that cannot converge (a field with a slope of −1 along some direction, where no unique
/// solution exists).
pub const MAX_NEWTON_ITERATIONS: usize = 40;

/// Halvings of a Newton step at most when it does not reduce the residual.
const MAX_HALVINGS: usize = 30;

/// Why a target could not be compensated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CompensationError {
    /// The target needs the map outside the region it was measured on.
    #[error("outside the map's region (the model pose ({}) it needs was not measured around)", fmt_pose(&.pose[..*.axes]))]
    OutsideRegion {
        /// The model pose the solution needs, in the pose's units: the first `axes` entries
        /// (a fixed array, so that a controller's refusal allocates nothing).
        pose: [f64; MAX_POSE_AXES],
        /// How many entries of `pose` are coordinates.
        axes: usize,
    },
    /// The solve did not settle.
    #[error(
        "the compensation did not converge in {iterations} iterations (last step {step:.3e} mm, residual {residual:.3e} mm)"
    )]
    NoConvergence {
        /// Iterations done.
        iterations: usize,
        /// The last step's length, mm.
        step: f64,
        /// |G(ν)| at the last iterate, mm.
        residual: f64,
    },
    /// A kinematics failure.
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
}

impl CompensationError {
    /// An [`CompensationError::OutsideRegion`] at model pose `u`.
    #[must_use]
    pub fn outside<const M: usize>(u: &Pose<M>) -> Self {
        let mut pose = [0.0; MAX_POSE_AXES];
        let axes = M.min(MAX_POSE_AXES);
        pose[..axes].copy_from_slice(&u.as_slice()[..axes]);
        CompensationError::OutsideRegion { pose, axes }
    }
}

/// The most pose coordinates an error reports (a hexapod's six).
pub const MAX_POSE_AXES: usize = 6;

fn fmt_pose(pose: &[f64]) -> String {
    let shown: Vec<String> = pose.iter().map(|v| format!("{v:.6}")).collect();
    shown.join(", ")
}

/// G(ν) = ν + d(ν) + e(ν) − p and its Jacobian, for one target.
struct Residual<'a, Mech, F: ?Sized, const N: usize, const M: usize> {
    model: &'a Mech,
    commands: core::marker::PhantomData<Command<N>>,
    field: &'a F,
    target: Pose<M>,
    outside: Outside,
    nominal: bool,
}

impl<Mech, F, const N: usize, const M: usize> Residual<'_, Mech, F, N, M>
where
    Mech: Mechanism<N, M>,
    F: ErrorField<M> + ?Sized,
{
    /// The field's value at `u` as the outside policy applies it.
    #[inline(always)]
    fn value_at(&self, u: &Pose<M>) -> Pose<M> {
        if self.outside == Outside::Clamp && !self.field.contains(u) {
            self.field.error(&self.field.clamp(u))
        } else {
            self.field.error(u)
        }
    }

    /// The field's value and derivative at `u` as the outside policy applies it.
    #[inline]
    fn field_at(&self, u: &Pose<M>) -> (Pose<M>, PoseJacobian<M>) {
        if self.outside == Outside::Clamp && !self.field.contains(u) {
            let (c, jc) = self.field.clamp_and_jacobian(u);
            let (e, je) = self.field.error_and_jacobian(&c);
            (e, je * jc)
        } else {
            self.field.error_and_jacobian(u)
        }
    }

    /// G(u) alone: the fixed-point steps need no derivative. Always inlined: it is the
    /// inner loop's only call, and a call costs as much as the rest of a nominal step.
    #[inline(always)]
    fn residual(&self, u: &Pose<M>) -> Result<Pose<M>, KinematicsError> {
        let e = self.value_at(u);
        if self.nominal {
            return Ok(u + e - self.target);
        }
        let q = self.model.ideal_inverse(u)?;
        Ok(self.model.forward(&q)? + e - self.target)
    }

    /// G(u) and ∂G/∂u.
    #[inline]
    fn residual_and_jacobian(&self, u: &Pose<M>) -> Result<(Pose<M>, PoseJacobian<M>), KinematicsError> {
        let (e, je) = self.field_at(u);
        if self.nominal {
            return Ok((u + e - self.target, PoseJacobian::<M>::identity() + je));
        }
        let q = self.model.ideal_inverse(u)?;
        let fk = self.model.forward(&q)?;
        // ∂FK_model(IK_ideal(u))/∂u = J_model · ∂IK_ideal/∂u, the latter the inverse of the
        // ideal Jacobian (its minimum-norm right inverse for a redundant mechanism).
        let j_model = self.model.jacobian(&q)?;
        let dq_du = right_inverse(&self.model.ideal_jacobian(&q)?)?;
        Ok((fk + e - self.target, j_model * dq_du + je))
    }
}

/// The minimum-norm right inverse Jᵀ(JJᵀ)⁻¹ of an M×N Jacobian (its inverse when N = M).
fn right_inverse<const N: usize, const M: usize>(
    j: &SMatrix<f64, M, N>,
) -> Result<SMatrix<f64, N, M>, KinematicsError> {
    let jjt = j * j.transpose();
    let mut inv = SMatrix::<f64, M, M>::zeros();
    for c in 0..M {
        let col = solve_small(jjt, SVector::<f64, M>::from_fn(|r, _| f64::from(r == c)))
            .ok_or(KinematicsError::Singular { determinant: 0.0 })?;
        inv.set_column(c, &col);
    }
    Ok(j.transpose() * inv)
}

/// Solves the M×M system a·x = b by Gaussian elimination with partial pivoting; `None`
/// when a pivot vanishes relative to the matrix (singular to working precision) or the
/// solution is not finite.
#[inline]
#[must_use]
pub fn solve_small<const M: usize>(
    mut a: SMatrix<f64, M, M>,
    mut b: SVector<f64, M>,
) -> Option<SVector<f64, M>> {
    let scale = a.amax();
    for k in 0..M {
        let p = (k..M).max_by(|x, y| a[(*x, k)].abs().total_cmp(&a[(*y, k)].abs()))?;
        if !(a[(p, k)].abs() > 1e-14 * scale) {
            return None;
        }
        a.swap_rows(k, p);
        b.swap_rows(k, p);
        for r in k + 1..M {
            let f = a[(r, k)] / a[(k, k)];
            for c in k..M {
                a[(r, c)] -= f * a[(k, c)];
            }
            b[r] -= f * b[k];
        }
    }
    for k in (0..M).rev() {
        let s: f64 = (k + 1..M).map(|c| a[(k, c)] * b[c]).sum();
        b[k] = (b[k] - s) / a[(k, k)];
    }
    b.iter().all(|v| v.is_finite()).then_some(b)
}

/// The nominal pose ν whose command q = IK_ideal(ν) puts the machine on `target`
/// according to `model` and the map: FK_model(q) + e(ν) = target, solved to 1e-12 mm
/// relative.
///
/// The iteration starts as the fixed point ν ← ν − G(ν), which contracts by the map's
/// slope (~1e-3 for most machines, three digits a step). Where it contracts by less than
/// 100× a step (a steep map) or a step must be shortened, it switches to Newton's method
/// with the analytic derivative ∂G/∂ν, reused while it contracts well (the chord method)
/// and re-evaluated when a step contracts by less than 100× again; every step is damped
/// (halved until |G| decreases). It stops when the error left after a step, bounded by
/// ρ/(1 − ρ)·|step| with ρ the observed contraction (trusted when ρ ≤ 1/2), or the step
/// itself is within the tolerance; [`MAX_NEWTON_ITERATIONS`] is only a safety net.
///
/// # Errors
/// [`CompensationError::OutsideRegion`] under [`Outside::Refuse`] when ν lies outside the
/// field's region; [`CompensationError::NoConvergence`] if the iteration does not settle
/// within [`MAX_NEWTON_ITERATIONS`] (a field with no unique solution there); a
/// kinematics failure of the model.
#[inline]
pub fn solve_model_pose<Mech, F, const N: usize, const M: usize>(
    model: &Mech,
    field: &F,
    target: &Pose<M>,
    outside: Outside,
) -> Result<Pose<M>, CompensationError>
where
    Mech: Mechanism<N, M>,
    F: ErrorField<M> + ?Sized,
{
    let solved = if model.is_nominal() {
        // `nominal` a constant here, so that the model's kinematics drop out of the
        // nominal solve (its loads were hoisted into every solve otherwise).
        iterate(&Residual {
            model,
            commands: core::marker::PhantomData,
            field,
            target: *target,
            outside,
            nominal: true,
        })?
    } else {
        iterate_with_model(model, field, target, outside)?
    };
    if outside == Outside::Refuse && !field.contains(&solved) {
        return Err(CompensationError::outside(&solved));
    }
    Ok(solved)
}

/// [`solve_model_pose`]'s iteration for a model with errors of its own (a hybrid
/// calibration), out of line: its kinematics stay out of the nominal solve.
#[inline(never)]
fn iterate_with_model<Mech, F, const N: usize, const M: usize>(
    model: &Mech,
    field: &F,
    target: &Pose<M>,
    outside: Outside,
) -> Result<Pose<M>, CompensationError>
where
    Mech: Mechanism<N, M>,
    F: ErrorField<M> + ?Sized,
{
    iterate(&Residual {
        model,
        commands: core::marker::PhantomData,
        field,
        target: *target,
        outside,
        nominal: false,
    })
}

/// The command that puts the real machine on `target` according to the map (see the
/// module documentation). `model` is the controller's model: the nominal machine, or an
/// identified one in a hybrid calibration.
///
/// # Errors
/// As [`solve_model_pose`].
#[inline]
pub fn compensate<Mech, F, const N: usize, const M: usize>(
    model: &Mech,
    field: &F,
    target: &Pose<M>,
    outside: Outside,
) -> Result<Command<N>, CompensationError>
where
    Mech: Mechanism<N, M>,
    F: ErrorField<M> + ?Sized,
{
    let u = solve_model_pose(model, field, target, outside)?;
    Ok(model.ideal_inverse(&u)?)
}

/// Where the real machine is at `command` according to the model and the map:
/// FK_model(q) + e(FK_ideal(q)).
///
/// # Errors
/// A kinematics failure of the model.
pub fn predict<Mech, F, const N: usize, const M: usize>(
    model: &Mech,
    field: &F,
    command: &Command<N>,
) -> Result<Pose<M>, KinematicsError>
where
    Mech: Mechanism<N, M>,
    F: ErrorField<M> + ?Sized,
{
    Ok(model.forward(command)? + field.error(&model.ideal_forward(command)?))
}

#[cfg(test)]
mod tests;
