//! Kinematics of the Stewart platform: closed-form inverse kinematics, forward kinematics
//! by Newton's method on the leg-length equations with a rotation-vector update, and the
//! analytic Jacobians.

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3, Vector6};

use super::Stewart;
use super::rotation::{exp_rotation, pose_from, rotation_of, rpy_rate_matrix};
use crate::KinematicsError;
use crate::mechanism::{Command, NewtonOptions, Pose};

/// Options of the forward kinematics' Newton solve: stop when every leg residual
/// |Lᵢ(pose) − Lᵢ| is at most 1e-11 mm (or 16 ulps of the longest leg, where that is
/// coarser: legs longer than about 2.8 m), give up after 30 iterations.
pub const FORWARD_OPTIONS: NewtonOptions = NewtonOptions {
    tolerance: 1e-11,
    max_iterations: 30,
};

/// The largest rotation of one Newton step, rad (a longer step is shortened, direction
/// kept), so that the iteration does not jump from a far guess into another assembly mode.
const MAX_ROTATION_STEP: f64 = 0.3;
/// The largest translation of one Newton step, as a fraction of the longest leg.
const MAX_TRANSLATION_STEP: f64 = 0.3;

/// The translation (mm) and rotation of a pose, refusing non-finite coordinates.
#[inline]
pub(super) fn frame_of(pose: &Pose<6>) -> Result<(Vector3<f64>, Matrix3<f64>), KinematicsError> {
    if let Some(v) = pose.iter().find(|v| !v.is_finite()) {
        return Err(KinematicsError::Domain {
            what: "a pose coordinate",
            value: *v,
        });
    }
    Ok((Vector3::new(pose[0], pose[1], pose[2]), rotation_of(pose)))
}

/// The leg-length residuals Lᵢ(t, R) − lengthᵢ and the rows [uᵢ, (R·Pᵢ) × uᵢ] of
/// ∂L/∂(δt, ω) (ω the rotation vector of a left perturbation exp(ω)·R, rad).
#[inline]
fn residuals_and_rows(
    base: &[Vector3<f64>; 6],
    platform: &[Vector3<f64>; 6],
    lengths: &[f64; 6],
    t: &Vector3<f64>,
    r: &Matrix3<f64>,
) -> Result<(Vector6<f64>, Matrix6<f64>), KinematicsError> {
    let mut f = Vector6::zeros();
    let mut a = Matrix6::zeros();
    for i in 0..6 {
        let arm = r * platform[i];
        let leg = t + arm - base[i];
        let length = leg.norm();
        if !(length > 0.0) {
            return Err(KinematicsError::Domain {
                what: "a leg of zero length (its direction)",
                value: length,
            });
        }
        let u = leg / length;
        let moment = arm.cross(&u);
        f[i] = length - lengths[i];
        a.fixed_view_mut::<1, 3>(i, 0).copy_from(&u.transpose());
        a.fixed_view_mut::<1, 3>(i, 3).copy_from(&moment.transpose());
    }
    Ok((f, a))
}

/// A starting pose: finite, its angles within ±180° (as a target's), so that an angle
/// of 1e300° (whose sine means nothing) cannot start the solve in an arbitrary basin.
fn check_guess(guess: &Pose<6>) -> Result<(), KinematicsError> {
    match guess
        .iter()
        .enumerate()
        .find(|(i, v)| !v.is_finite() || (*i >= 3 && v.abs() > 180.0))
    {
        Some((i, v)) => Err(KinematicsError::Domain {
            what: GUESS_WHAT[i],
            value: *v,
        }),
        None => Ok(()),
    }
}

/// What each coordinate of a guess must be, as [`check_guess`] names it.
const GUESS_WHAT: [&str; 6] = [
    "the guess's x (finite, mm)",
    "the guess's y (finite, mm)",
    "the guess's z (finite, mm)",
    "the guess's a (within ±180°)",
    "the guess's b (within ±180°)",
    "the guess's c (within ±180°)",
];

/// Newton's method on Lᵢ(t, R) = lengthsᵢ from `guess`, updating R ← exp(ω)·R. The
/// tolerance is checked once more on the returned pose (its roll-pitch-yaw angles turned
/// back into a rotation), so that the conversion cannot push a leg over it; within about
/// 0.1° of gimbal lock the angles may not resolve the rotation that finely, which is then
/// reported as no convergence with its residual.
fn solve_forward(
    base: &[Vector3<f64>; 6],
    platform: &[Vector3<f64>; 6],
    lengths: &[f64; 6],
    guess: &Pose<6>,
    options: NewtonOptions,
) -> Result<Pose<6>, KinematicsError> {
    if let Some(l) = lengths.iter().find(|l| !(l.is_finite() && **l > 0.0)) {
        return Err(KinematicsError::Domain {
            what: "a physical leg length (must be positive)",
            value: *l,
        });
    }
    check_guess(guess)?;
    let (mut t, mut r) = frame_of(guess)?;
    let longest = lengths.iter().fold(0.0, |m: f64, l| m.max(*l));
    let tolerance = resolvable(options.tolerance, longest);
    let mut iterations = 0;
    let mut system = [[0.0; 7]; 6];
    // The pose as it will be returned (angles in degrees) once (t, r) was rebuilt from it:
    // the tolerance holds for what the caller gets, not only for the internal rotation.
    let mut returned: Option<Pose<6>> = None;
    let residual = loop {
        let residual = newton_system(base, platform, lengths, &t, &r, &mut system)?;
        if residual <= tolerance {
            if let Some(pose) = returned {
                return Ok(pose);
            }
            let pose = pose_from(&t, &r);
            (t, r) = frame_of(&pose)?;
            returned = Some(pose);
            continue;
        }
        // Beyond ten leg lengths the platform has flown off: no solution near the guess.
        if iterations == options.max_iterations || !(residual < 10.0 * longest) {
            break residual;
        }
        let step = match solve_by_blocks(&system) {
            Some(step) => step,
            None => solve_augmented(&mut system)?,
        };
        let (dt, dw) = clamp_step(step, longest);
        t += dt;
        r = exp_rotation(&dw) * r;
        returned = None;
        iterations += 1;
    };
    Err(KinematicsError::NoConvergence {
        solver: "Newton (Stewart forward kinematics)",
        iterations,
        residual,
        tolerance,
    })
}

/// Leg lengths resolvable in f64, as multiples of the longest leg: a few ulps.
const LENGTH_RESOLUTION: f64 = 16.0 * f64::EPSILON;

/// The tolerance Newton can reach on legs up to `longest` mm: `tolerance`, or a few ulps
/// of the longest leg where that is coarser (legs of 40 km resolve only to 7e-9 mm: an
/// absolute 1e-11 mm there could never be met). Unchanged below legs of about 2.8 m.
fn resolvable(tolerance: f64, longest: f64) -> f64 {
    tolerance.max(LENGTH_RESOLUTION * longest)
}

/// The Newton step as (translation mm, rotation vector rad), shortened as a whole when it
/// turns by more than [`MAX_ROTATION_STEP`] or moves by more than
/// [`MAX_TRANSLATION_STEP`] × the longest leg.
#[inline]
fn clamp_step(step: Vector6<f64>, longest: f64) -> (Vector3<f64>, Vector3<f64>) {
    let dt = step.fixed_rows::<3>(0).into_owned();
    let dw = step.fixed_rows::<3>(3).into_owned();
    let (turn_sq, move_sq) = (dw.norm_squared(), dt.norm_squared());
    let max_move = MAX_TRANSLATION_STEP * longest;
    if turn_sq <= MAX_ROTATION_STEP * MAX_ROTATION_STEP && move_sq <= max_move * max_move {
        return (dt, dw);
    }
    let shrink = (MAX_ROTATION_STEP / turn_sq.sqrt())
        .min(max_move / move_sq.sqrt())
        .min(1.0);
    (dt * shrink, dw * shrink)
}

/// The Newton system of the forward kinematics, one row per leg, row-major:
/// [uᵢ, (R·Pᵢ) × uᵢ, −(Lᵢ(t, R) − lengthᵢ)].
type Augmented = [[f64; 7]; 6];

/// Fills the Newton system at (t, R); returns its largest leg residual, mm.
#[inline]
fn newton_system(
    base: &[Vector3<f64>; 6],
    platform: &[Vector3<f64>; 6],
    lengths: &[f64; 6],
    t: &Vector3<f64>,
    r: &Matrix3<f64>,
    system: &mut Augmented,
) -> Result<f64, KinematicsError> {
    let mut largest: f64 = 0.0;
    for (i, row) in system.iter_mut().enumerate() {
        let arm = r * platform[i];
        let leg = t + arm - base[i];
        let length = leg.norm();
        if !(length > 0.0) {
            return Err(KinematicsError::Domain {
                what: "a leg of zero length (its direction)",
                value: length,
            });
        }
        let u = leg * (1.0 / length);
        let moment = arm.cross(&u);
        let residual = length - lengths[i];
        largest = largest.max(residual.abs());
        *row = [u.x, u.y, u.z, moment.x, moment.y, moment.z, -residual];
    }
    Ok(largest)
}

/// Solves the augmented 6×6 system by its 3×3 blocks [[A, B], [C, D]] (A: the
/// translation columns of legs 1–3): x₂ = S⁻¹(b₂ − C·A⁻¹·b₁) with the Schur complement
/// S = D − C·A⁻¹·B, x₁ = A⁻¹(b₁ − B·x₂), the 3×3 inverses by cofactors. Short dependency
/// chains, so about twice as fast as pivoted elimination; `None` when A or S is nearly
/// singular (|det| below 1e-3 of the product of its rows' norms: a 1e-6 threshold let
/// ill-conditioned blocks lose eight digits), for the caller to pivot.
/// Only a Newton step: the caller verifies the residual it leads to.
#[inline]
pub(super) fn solve_by_blocks(m: &Augmented) -> Option<Vector6<f64>> {
    let block = |row: usize, col: usize| Matrix3::from_fn(|i, j| m[row + i][col + j]);
    let (a, b, c, d) = (block(0, 0), block(0, 3), block(3, 0), block(3, 3));
    let b1 = Vector3::new(m[0][6], m[1][6], m[2][6]);
    let b2 = Vector3::new(m[3][6], m[4][6], m[5][6]);
    let a_inv = well_conditioned_inverse(&a)?;
    let c_a_inv = c * a_inv;
    let s_inv = well_conditioned_inverse(&(d - c_a_inv * b))?;
    let x2 = s_inv * (b2 - c_a_inv * b1);
    let x1 = a_inv * (b1 - b * x2);
    Some(Vector6::new(x1.x, x1.y, x1.z, x2.x, x2.y, x2.z))
}

/// The inverse of a 3×3 matrix by cofactors, `None` unless |det| ≥ 1e-3 × the product of
/// its rows' norms (the volume of its rows against that of a cube of the same edges).
#[inline]
fn well_conditioned_inverse(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let (r0, r1, r2) = (m.row(0).transpose(), m.row(1).transpose(), m.row(2).transpose());
    let (c01, c12, c20) = (r0.cross(&r1), r1.cross(&r2), r2.cross(&r0));
    let det = r0.dot(&c12);
    let scale = (r0.norm_squared() * r1.norm_squared() * r2.norm_squared()).sqrt();
    if !(det.abs() >= 1e-3 * scale) {
        return None;
    }
    // The columns of the inverse are the cross products of pairs of rows over det.
    Some(Matrix3::from_columns(&[c12, c20, c01]) / det)
}

/// Solves the augmented 6×6 system by Gauss–Jordan elimination with partial pivoting
/// (fixed-length row operations, which the compiler vectorises).
///
/// # Errors
/// [`KinematicsError::Singular`] (determinant 0) when a pivot is exactly zero.
#[inline]
pub(super) fn solve_augmented(m: &mut Augmented) -> Result<Vector6<f64>, KinematicsError> {
    for k in 0..6 {
        let mut pivot = k;
        for i in k + 1..6 {
            if m[i][k].abs() > m[pivot][k].abs() {
                pivot = i;
            }
        }
        if !(m[pivot][k] != 0.0) {
            return Err(KinematicsError::Singular { determinant: 0.0 });
        }
        m.swap(k, pivot);
        let row = m[k];
        let inverse = 1.0 / row[k];
        for (i, other) in m.iter_mut().enumerate() {
            if i != k {
                let factor = other[k] * inverse;
                for (x, y) in other.iter_mut().zip(&row) {
                    *x -= factor * y;
                }
            }
        }
    }
    Ok(Vector6::from_fn(|i, _| m[i][6] / m[i][i]))
}

fn invert(m: &Matrix6<f64>) -> Result<Matrix6<f64>, KinematicsError> {
    let lu = m.lu();
    lu.try_inverse().ok_or(KinematicsError::Singular {
        determinant: lu.determinant(),
    })
}

impl Stewart {
    /// The real machine's inverse kinematics in closed form: the commands
    /// lᵢ = (|t + R·P′ᵢ − B′ᵢ| − leg_i)/(1 + scale_i) with the real joints B′, P′, mm.
    ///
    /// # Errors
    /// [`KinematicsError::Domain`] when a pose coordinate is not finite.
    #[inline]
    pub fn legs(&self, pose: &Pose<6>) -> Result<Command<6>, KinematicsError> {
        let (t, r) = frame_of(pose)?;
        Ok(Command::<6>::from_fn(|i, _| {
            let physical = (t + r * self.platform[i] - self.base[i]).norm();
            (physical - self.errors.leg[i]) / self.gain[i]
        }))
    }

    /// The nominal machine's inverse kinematics in closed form: lᵢ = |t + R·Pᵢ − Bᵢ|, mm.
    ///
    /// # Errors
    /// [`KinematicsError::Domain`] when a pose coordinate is not finite.
    #[inline]
    pub fn ideal_legs(&self, pose: &Pose<6>) -> Result<Command<6>, KinematicsError> {
        let (t, r) = frame_of(pose)?;
        let g = &self.geometry;
        Ok(Command::<6>::from_fn(|i, _| {
            (t + r * g.platform[i] - g.base[i]).norm()
        }))
    }

    /// The physical leg lengths (1 + scale_i)·lᵢ + leg_i of commands, mm.
    #[inline]
    fn physical(&self, command: &Command<6>) -> [f64; 6] {
        core::array::from_fn(|i| self.gain[i] * command[i] + self.errors.leg[i])
    }

    /// The real machine's forward kinematics from a guess of the pose (for instance the
    /// last pose of a trajectory): Newton's method on the six leg-length equations, each
    /// step solved exactly (by 3×3 blocks, or by pivoted elimination when a block is nearly
    /// singular) and applied as a translation plus a rotation
    /// R ← exp(ω)·R (never added to the angles), shortened to at most 0.3 rad and 0.3 × the
    /// longest leg. It converges quadratically to the assembly mode in whose basin the
    /// guess lies: the nearest one for a guess near a solution. Angles come back on the
    /// principal branch (|a|, |c| ≤ 180°, |b| ≤ 90°). See [`FORWARD_OPTIONS`].
    ///
    /// # Errors
    /// [`KinematicsError::NoConvergence`] with the iterations done and the largest leg
    /// residual left, mm; [`KinematicsError::Singular`] on an exactly singular step;
    /// [`KinematicsError::Domain`] for non-finite input or a non-positive physical length.
    pub fn forward_from(&self, command: &Command<6>, guess: &Pose<6>) -> Result<Pose<6>, KinematicsError> {
        self.forward_from_with(command, guess, FORWARD_OPTIONS)
    }

    /// [`Stewart::forward_from`] with explicit options; `tolerance` bounds the largest leg
    /// residual, mm.
    ///
    /// # Errors
    /// As [`Stewart::forward_from`].
    pub fn forward_from_with(
        &self,
        command: &Command<6>,
        guess: &Pose<6>,
        options: NewtonOptions,
    ) -> Result<Pose<6>, KinematicsError> {
        solve_forward(
            &self.base,
            &self.platform,
            &self.physical(command),
            guess,
            options,
        )
    }

    /// The nominal machine's forward kinematics from a guess, as [`Stewart::forward_from`].
    ///
    /// # Errors
    /// As [`Stewart::forward_from`].
    pub fn ideal_forward_from(
        &self,
        command: &Command<6>,
        guess: &Pose<6>,
    ) -> Result<Pose<6>, KinematicsError> {
        let lengths: [f64; 6] = (*command).into();
        let g = &self.geometry;
        solve_forward(&g.base, &g.platform, &lengths, guess, FORWARD_OPTIONS)
    }

    /// ∂command/∂pose of the real machine at a pose, in the pose's own coordinates (mm and
    /// degrees): row i is [uᵢ, ((R·P′ᵢ) × uᵢ)ᵀ·E·π/180]/(1 + scale_i), with E the RPY rate
    /// matrix ([`super::rotation::rpy_rate_matrix`]).
    ///
    /// # Errors
    /// [`KinematicsError::Domain`] for a non-finite pose or a leg of zero length.
    pub fn leg_jacobian(&self, pose: &Pose<6>) -> Result<Matrix6<f64>, KinematicsError> {
        let mut j = self.leg_jacobian_chart(pose)?;
        let e = rpy_rate_matrix(pose[4].to_radians(), pose[5].to_radians());
        let angular = j.fixed_view::<6, 3>(0, 3) * e;
        j.fixed_view_mut::<6, 3>(0, 3).copy_from(&angular);
        Ok(j)
    }

    /// ∂command/∂pose of the real machine in the pose-error chart of
    /// [`super::rotation::pose_error`]: columns δt (mm) and the rotation vector ω of a
    /// base-frame perturbation exp(ω)·R (degrees); row i is
    /// [uᵢ, ((R·P′ᵢ) × uᵢ)·π/180]/(1 + scale_i).
    ///
    /// # Errors
    /// As [`Stewart::leg_jacobian`].
    pub fn leg_jacobian_chart(&self, pose: &Pose<6>) -> Result<Matrix6<f64>, KinematicsError> {
        let (t, r) = frame_of(pose)?;
        let (_, mut a) = residuals_and_rows(&self.base, &self.platform, &[0.0; 6], &t, &r)?;
        for i in 0..6 {
            let mut row = a.row_mut(i);
            row /= self.gain[i];
            row.columns_mut(3, 3).scale_mut(core::f64::consts::PI / 180.0);
        }
        Ok(a)
    }

    /// ∂command/∂pose of the nominal machine, as [`Stewart::leg_jacobian`].
    ///
    /// # Errors
    /// As [`Stewart::leg_jacobian`].
    pub fn ideal_leg_jacobian(&self, pose: &Pose<6>) -> Result<Matrix6<f64>, KinematicsError> {
        self.to_nominal().leg_jacobian(pose)
    }

    /// ∂pose/∂command of the real machine at a known pose (mm and degrees): the inverse of
    /// [`Stewart::leg_jacobian`], without a forward solve.
    ///
    /// # Errors
    /// As [`Stewart::leg_jacobian`], and [`KinematicsError::Singular`] at a singularity
    /// (including the RPY gimbal lock |b| = 90°).
    pub fn jacobian_at(&self, pose: &Pose<6>) -> Result<Matrix6<f64>, KinematicsError> {
        invert(&self.leg_jacobian(pose)?)
    }

    /// ∂command/∂parameters at a fixed pose, a 6×48 matrix in the order of
    /// [`super::PARAM_NAMES`]: what an identification by inverse-kinematic residuals
    /// (measured pose → predicted commands) needs. Row i: −uᵢ/(1 + sᵢ) on base_i,
    /// R′ᵀuᵢ/(1 + sᵢ) on platform_i, −1/(1 + sᵢ) on leg_i, −lᵢ/(1 + sᵢ) on scale_i.
    ///
    /// # Errors
    /// As [`Stewart::leg_jacobian`].
    pub fn command_param_jacobian(&self, pose: &Pose<6>) -> Result<SMatrix<f64, 6, 48>, KinematicsError> {
        let (t, r) = frame_of(pose)?;
        let mut j = SMatrix::<f64, 6, 48>::zeros();
        for i in 0..6 {
            let leg = t + r * self.platform[i] - self.base[i];
            let length = leg.norm();
            if !(length > 0.0) {
                return Err(KinematicsError::Domain {
                    what: "a leg of zero length (its direction)",
                    value: length,
                });
            }
            let u = leg / length;
            let g = self.gain[i];
            let command = (length - self.errors.leg[i]) / g;
            j.fixed_view_mut::<1, 3>(i, 3 * i)
                .copy_from(&(-u.transpose() / g));
            j.fixed_view_mut::<1, 3>(i, 18 + 3 * i)
                .copy_from(&((r.transpose() * u).transpose() / g));
            j[(i, 36 + i)] = -1.0 / g;
            j[(i, 42 + i)] = -command / g;
        }
        Ok(j)
    }

    /// ∂pose/∂parameters at fixed commands, evaluated at the pose those commands reach,
    /// a 6×48 matrix in the pose's coordinates (mm, degrees): −(∂l/∂pose)⁻¹·∂l/∂θ.
    ///
    /// # Errors
    /// As [`Stewart::jacobian_at`].
    pub fn param_jacobian_at(&self, pose: &Pose<6>) -> Result<SMatrix<f64, 6, 48>, KinematicsError> {
        Ok(-self.jacobian_at(pose)? * self.command_param_jacobian(pose)?)
    }

    /// As [`Stewart::param_jacobian_at`] in the pose-error chart (mm, rotation vector in
    /// degrees; see [`Stewart::leg_jacobian_chart`]).
    ///
    /// # Errors
    /// As [`Stewart::jacobian_at`].
    pub fn param_jacobian_chart(&self, pose: &Pose<6>) -> Result<SMatrix<f64, 6, 48>, KinematicsError> {
        Ok(-invert(&self.leg_jacobian_chart(pose)?)? * self.command_param_jacobian(pose)?)
    }
}
