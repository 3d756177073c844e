//! The iteration of [`super::solve_model_pose`]: plain fixed-point steps while they
//! contract well, then damped fixed-point or Newton steps.

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::SVector;

use super::{
    CompensationError, ErrorField, MAX_HALVINGS, MAX_NEWTON_ITERATIONS, PoseJacobian, Residual, solve_small,
};
use crate::{KinematicsError, Mechanism, Pose};

/// Where [`solve_model_pose`]'s iteration stands: ν, G(ν), the last two steps squared and
/// the iterations taken.
pub(super) struct State<const M: usize> {
    pub u: Pose<M>,
    pub r: Pose<M>,
    pub step_sq: f64,
    pub previous_sq: f64,
    pub iterations: usize,
}

/// Armijo's factor (1 − 10⁻⁴·t)² on |G|² for a full step (t = 1).
pub(super) const FULL_STEP_SHRINK_SQ: f64 = (1.0 - 1e-4) * (1.0 - 1e-4);

/// [`super::solve_model_pose`]'s iteration from ν = p: the fixed-point prefix, then the
/// general loop where the prefix hands over.
#[inline(always)]
pub(super) fn iterate<Mech, F, const N: usize, const M: usize>(
    g: &Residual<'_, Mech, F, N, M>,
) -> Result<Pose<M>, CompensationError>
where
    Mech: Mechanism<N, M>,
    F: ErrorField<M> + ?Sized,
{
    // 1e-12 mm relative: the rounding floor of coordinates of a few hundred mm. Compared
    // squared, so that no square root is taken per step.
    let tolerance = 1e-12 * (1.0 + g.target.norm());
    let start = State {
        u: g.target,
        r: g.residual(&g.target)?,
        step_sq: f64::INFINITY,
        previous_sq: f64::INFINITY,
        iterations: 0,
    };
    match fixed_point(g, start, tolerance * tolerance) {
        Ok(u) => Ok(u),
        Err(state) => damped_newton(g, state, tolerance * tolerance),
    }
}

/// The undamped fixed-point steps ν ← ν − G(ν), while each contracts by at least 100× and
/// decreases |G| (Armijo's condition), as for any machine's map: exactly the steps
/// [`damped_newton`] would take there, without its bookkeeping (which cost a quarter of a
/// compensation). `Ok(ν)` once converged; `Err(state)` where the general loop takes over.
/// Always inlined into the solve, whose loop it is.
#[inline(always)]
pub(super) fn fixed_point<Mech, F, const N: usize, const M: usize>(
    g: &Residual<'_, Mech, F, N, M>,
    mut s: State<M>,
    tolerance_sq: f64,
) -> Result<Pose<M>, State<M>>
where
    Mech: Mechanism<N, M>,
    F: ErrorField<M> + ?Sized,
{
    while s.iterations < MAX_NEWTON_ITERATIONS {
        let step = -s.r;
        let step_sq = step.norm_squared();
        let rho_sq = if s.previous_sq.is_finite() {
            step_sq / s.previous_sq
        } else {
            f64::NAN
        };
        if step_sq <= tolerance_sq || error_bound_sq(step_sq, rho_sq) <= tolerance_sq {
            return Ok(s.u + step);
        }
        if rho_sq > 1e-4 {
            return Err(s);
        }
        let trial = s.u + step;
        match g.residual(&trial) {
            Ok(r) if r.norm_squared() <= FULL_STEP_SHRINK_SQ * step_sq => {
                s = State {
                    u: trial,
                    r,
                    step_sq,
                    previous_sq: step_sq,
                    iterations: s.iterations + 1,
                };
            }
            _ => return Err(s),
        }
    }
    Err(s)
}

/// [`solve_model_pose`]'s general loop from `state`: fixed-point or Newton steps, each
/// damped, with the derivative refreshed where a step contracts by less than 100×.
pub(super) fn damped_newton<Mech, F, const N: usize, const M: usize>(
    g: &Residual<'_, Mech, F, N, M>,
    state: State<M>,
    tolerance_sq: f64,
) -> Result<Pose<M>, CompensationError>
where
    Mech: Mechanism<N, M>,
    F: ErrorField<M> + ?Sized,
{
    let State {
        mut u,
        mut r,
        mut step_sq,
        mut previous_sq,
        iterations,
    } = state;
    // None: the fixed point (the identity in place of the inverse derivative).
    let mut inverse: Option<PoseJacobian<M>> = None;
    for _ in iterations..MAX_NEWTON_ITERATIONS {
        let step = inverse.map_or(-r, |inv| -(inv * r));
        step_sq = step.norm_squared();
        // Unknown (NaN) before two steps of one method.
        let rho_sq = if previous_sq.is_finite() {
            step_sq / previous_sq
        } else {
            f64::NAN
        };
        if step_sq <= tolerance_sq || error_bound_sq(step_sq, rho_sq) <= tolerance_sq {
            return Ok(u + step);
        }
        // Contracting by less than 100× a step: take a (fresh) derivative.
        let refresh = rho_sq > 1e-4;
        let next = damped_step(g, u, r.norm_squared(), step, refresh)?;
        (u, r, previous_sq) = (next.u, next.r, step_sq);
        if let Some(jac) = next.jacobian {
            inverse = Some(newton_inverse(jac));
            // The next step is of another method: its contraction is not yet known.
            previous_sq = f64::INFINITY;
        }
    }
    Err(CompensationError::NoConvergence {
        iterations: MAX_NEWTON_ITERATIONS,
        step: step_sq.sqrt(),
        residual: r.norm(),
    })
}

/// The squared bound ρ/(1 − ρ)·|step| on the error left after a step of a contraction of
/// rate ρ (from ρ², the ratio of the last two steps squared); infinite when ρ > 1/2 or not
/// known, where the step itself must be within the tolerance.
#[inline]
pub(super) fn error_bound_sq(step_sq: f64, rho_sq: f64) -> f64 {
    if rho_sq <= 0.25 {
        step_sq * rho_sq / (1.0 - rho_sq.sqrt()).powi(2)
    } else {
        f64::INFINITY
    }
}

/// The inverse of ∂G/∂ν for the Newton step; the identity (the fixed-point direction −G,
/// which the damping then shortens as needed) where it is singular, as where no unique
/// solution exists nearby.
#[inline]
pub(super) fn newton_inverse<const M: usize>(jac: PoseJacobian<M>) -> PoseJacobian<M> {
    if M == 2 {
        // The planar case in closed form (the adjugate over the determinant).
        let (a, b, c, d) = (jac[(0, 0)], jac[(0, 1)], jac[(1, 0)], jac[(1, 1)]);
        let det = a * d - b * c;
        let scale = jac.amax();
        if !(det.abs() > 1e-14 * scale * scale) {
            return PoseJacobian::<M>::identity();
        }
        let mut inv = PoseJacobian::<M>::zeros();
        (inv[(0, 0)], inv[(0, 1)], inv[(1, 0)], inv[(1, 1)]) = (d / det, -b / det, -c / det, a / det);
        return inv;
    }
    let mut inv = PoseJacobian::<M>::zeros();
    for c in 0..M {
        match solve_small(jac, SVector::<f64, M>::from_fn(|r, _| f64::from(r == c))) {
            Some(col) => inv.set_column(c, &col),
            None => return PoseJacobian::<M>::identity(),
        }
    }
    inv
}

/// An accepted iterate: ν, G(ν), and ∂G/∂ν when it was evaluated.
pub(super) struct Iterate<const M: usize> {
    u: Pose<M>,
    r: Pose<M>,
    jacobian: Option<PoseJacobian<M>>,
}

/// The longest of step, step/2, step/4, … that reduces |G| (Armijo's condition); the
/// shortest tried when none does, so that the next iteration starts from there. The
/// derivative is evaluated there when `refresh` is asked for or the step was shortened.
#[inline]
pub(super) fn damped_step<Mech, F, const N: usize, const M: usize>(
    g: &Residual<'_, Mech, F, N, M>,
    u: Pose<M>,
    r_sq: f64,
    step: Pose<M>,
    refresh: bool,
) -> Result<Iterate<M>, KinematicsError>
where
    Mech: Mechanism<N, M>,
    F: ErrorField<M> + ?Sized,
{
    let mut t = 1.0;
    let mut last = Err(KinematicsError::Singular { determinant: 0.0 });
    for halving in 0..=MAX_HALVINGS {
        let trial = u + step * t;
        let evaluated = if refresh || halving > 0 {
            g.residual_and_jacobian(&trial).map(|(r, j)| (r, Some(j)))
        } else {
            g.residual(&trial).map(|r| (r, None))
        };
        match evaluated {
            Ok((r, jacobian)) => {
                let shrink = 1.0 - 1e-4 * t;
                let accepted = r.norm_squared() <= shrink * shrink * r_sq;
                last = Ok(Iterate {
                    u: trial,
                    r,
                    jacobian,
                });
                if accepted {
                    return last;
                }
            }
            // Beyond the model's domain: shorten the step.
            Err(e) => last = Err(e),
        }
        t *= 0.5;
    }
    last
}
