//! The seed mechanism: two sliders on one rail driving a scissor linkage (spec sections
//! 1–3, after Li, Zhang, Wu and Bao, 2015).

mod geometry;
mod inverse;
pub mod kind;
mod lanes;

#[cfg(not(feature = "std"))]
use crate::prelude::*;
pub use geometry::COMMAND_TOLERANCE;

pub use geometry::Geometry;
pub use inverse::InverseSolutions;
pub use lanes::LANES;

use nalgebra::{DMatrix, Matrix2, SMatrix, Vector2};

use crate::batch::BatchError;
use crate::circle::{intersect, intersect_tangent};
use crate::mechanism::{Command, Mechanism, NewtonOptions, Pose};
use crate::{InvalidModel, KinematicsError};

/// Names of the 13 error parameters, in the order of [`ErrorParams::to_array`].
pub const PARAM_NAMES: [&str; 13] = [
    "h1", "h2", "e1", "e2", "s1", "s2", "gamma", "dl_ac", "dl_cp", "dl_bc", "dl_cq", "dl_pe", "dl_qe",
];

/// The error parameters of a real scissor machine (spec section 3). All zero: the nominal
/// machine.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorParams {
    /// Lateral offset of pivot A from the rail line, mm.
    pub h1: f64,
    /// Lateral offset of pivot B from the rail line, mm.
    pub h2: f64,
    /// Zero offset of slider A: it is at (1 + s1)·d1 + e1 when commanded d1, mm.
    pub e1: f64,
    /// Zero offset of slider B, mm.
    pub e2: f64,
    /// Scale error of slider A (lead-screw pitch), dimensionless.
    pub s1: f64,
    /// Scale error of slider B, dimensionless.
    pub s2: f64,
    /// Tilt of the rail from the y axis, positive towards +x, rad.
    pub gamma: f64,
    /// Deviation of |AC| from l, mm.
    pub dl_ac: f64,
    /// Deviation of |CP| from l, mm.
    pub dl_cp: f64,
    /// Deviation of |BC| from l, mm.
    pub dl_bc: f64,
    /// Deviation of |CQ| from l, mm.
    pub dl_cq: f64,
    /// Deviation of |PE| from l, mm.
    pub dl_pe: f64,
    /// Deviation of |QE| from l, mm.
    pub dl_qe: f64,
}

impl ErrorParams {
    /// The real machine of the paper-2015 scenario (spec section 5).
    #[must_use]
    pub fn paper_2015() -> Self {
        Self {
            h1: -0.05,
            h2: -0.06,
            e1: 3.73,
            e2: 3.81,
            dl_ac: 0.08,
            dl_cp: 0.10,
            dl_bc: 0.08,
            dl_cq: 0.10,
            dl_pe: 0.10,
            dl_qe: 0.09,
            ..Self::default()
        }
    }

    /// The parameters in the order of [`PARAM_NAMES`].
    #[must_use]
    pub fn to_array(&self) -> [f64; 13] {
        [
            self.h1, self.h2, self.e1, self.e2, self.s1, self.s2, self.gamma, self.dl_ac, self.dl_cp,
            self.dl_bc, self.dl_cq, self.dl_pe, self.dl_qe,
        ]
    }

    /// Parameters from values in the order of [`PARAM_NAMES`].
    #[must_use]
    pub fn from_array(v: [f64; 13]) -> Self {
        let [
            h1,
            h2,
            e1,
            e2,
            s1,
            s2,
            gamma,
            dl_ac,
            dl_cp,
            dl_bc,
            dl_cq,
            dl_pe,
            dl_qe,
        ] = v;
        Self {
            h1,
            h2,
            e1,
            e2,
            s1,
            s2,
            gamma,
            dl_ac,
            dl_cp,
            dl_bc,
            dl_cq,
            dl_pe,
            dl_qe,
        }
    }
}

/// A scissor machine: the nominal geometry, which its controller computes with, and the
/// error parameters of the real machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scissor {
    geometry: Geometry,
    errors: ErrorParams,
    // Cached from the errors: sin γ, cos γ, the six real half-link lengths (mm) and the
    // scissor ratios k1 = |AP|/|AC|, k2 = |BQ|/|BC|.
    sin_gamma: f64,
    cos_gamma: f64,
    links: [f64; 6],
    k1: f64,
    k2: f64,
}

// Indices of the primitive variables of the forward kinematics in a tangent seed.
const D1: usize = 0;
const D2: usize = 1;
const P0: usize = 2; // first error parameter, in the order of PARAM_NAMES
const VARS: usize = 2 + 13;

impl Scissor {
    /// A machine from its nominal geometry and its errors.
    ///
    /// # Errors
    /// [`InvalidModel`] when an error is not finite or makes a link length non-positive.
    pub fn new(geometry: Geometry, errors: ErrorParams) -> Result<Self, InvalidModel> {
        for (key, value) in PARAM_NAMES.iter().zip(errors.to_array()) {
            if !value.is_finite() {
                return Err(InvalidModel {
                    key,
                    value,
                    reason: "must be a finite number".into(),
                });
            }
        }
        let l = geometry.link_length();
        let dls = [
            errors.dl_ac,
            errors.dl_cp,
            errors.dl_bc,
            errors.dl_cq,
            errors.dl_pe,
            errors.dl_qe,
        ];
        for (key, dl) in PARAM_NAMES[7..].iter().zip(dls) {
            if l + dl <= 0.0 {
                return Err(InvalidModel {
                    key,
                    value: dl,
                    reason: format!("makes the link length l + {key} non-positive (l = {l} mm)"),
                });
            }
        }
        for (key, s) in [("s1", errors.s1), ("s2", errors.s2)] {
            if s <= -1.0 {
                return Err(InvalidModel {
                    key,
                    value: s,
                    reason: "must exceed -1 (a slider that does not move)".into(),
                });
            }
        }
        Ok(Self::build(geometry, errors))
    }

    fn build(geometry: Geometry, errors: ErrorParams) -> Self {
        let l = geometry.link_length();
        let links = [
            l + errors.dl_ac,
            l + errors.dl_cp,
            l + errors.dl_bc,
            l + errors.dl_cq,
            l + errors.dl_pe,
            l + errors.dl_qe,
        ];
        let (sin_gamma, cos_gamma) = errors.gamma.sin_cos();
        Self {
            geometry,
            errors,
            sin_gamma,
            cos_gamma,
            links,
            k1: (links[0] + links[1]) / links[0],
            k2: (links[2] + links[3]) / links[2],
        }
    }

    /// The nominal machine (no errors).
    #[must_use]
    pub fn nominal(geometry: Geometry) -> Self {
        Self::build(geometry, ErrorParams::default())
    }

    /// The real machine of the paper-2015 scenario (spec section 5).
    #[must_use]
    pub fn paper_2015() -> Self {
        Self::build(Geometry::paper_2015(), ErrorParams::paper_2015())
    }

    /// The nominal geometry.
    #[must_use]
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// The error parameters of the real machine.
    #[must_use]
    pub fn errors(&self) -> &ErrorParams {
        &self.errors
    }

    /// The same machine without errors: the model its controller uses.
    #[must_use]
    pub fn to_nominal(&self) -> Self {
        Self::nominal(self.geometry)
    }

    /// The pivot positions of the real machine at (d1, d2): A, B, C, P, Q, E (mm).
    ///
    /// # Errors
    /// [`KinematicsError::CannotAssemble`] when the links cannot close.
    #[inline(always)]
    pub fn pivots(&self, d1: f64, d2: f64) -> Result<[Vector2<f64>; 6], KinematicsError> {
        let e = &self.errors;
        let [l_ac, _, l_bc, _, l_pe, l_qe] = self.links;
        let a1 = (1.0 + e.s1) * d1 + e.e1;
        let a2 = (1.0 + e.s2) * d2 + e.e2;
        let pa = Vector2::new(e.h1 + a1 * self.sin_gamma, a1 * self.cos_gamma);
        let pb = Vector2::new(e.h2 + a2 * self.sin_gamma, a2 * self.cos_gamma);
        let pc = intersect(pa, pb, l_ac, l_bc, "C")?;
        let pp = pa + self.k1 * (pc - pa);
        let pq = pb + self.k2 * (pc - pb);
        let pe = intersect(pq, pp, l_qe, l_pe, "E")?;
        Ok([pa, pb, pc, pp, pq, pe])
    }

    /// Forward kinematics with its tangent: `seed` holds, for each of the 15 primitive
    /// variables (d1, d2, then the 13 error parameters), its derivative with respect to K
    /// chosen variables; the result is the pose and ∂pose/∂(those K variables).
    fn forward_tangent<const K: usize>(
        &self,
        d1: f64,
        d2: f64,
        seed: &SMatrix<f64, VARS, K>,
    ) -> Result<(Vector2<f64>, SMatrix<f64, 2, K>), KinematicsError> {
        let e = &self.errors;
        let [l_ac, l_cp, l_bc, l_cq, l_pe, l_qe] = self.links;
        let row = |i: usize| seed.fixed_view::<1, K>(i, 0).into_owned();
        let (sg, cg) = (self.sin_gamma, self.cos_gamma);
        let param = |name: usize| row(P0 + name);
        // Error parameter indices in PARAM_NAMES.
        let (h1, h2, e1, e2, s1, s2, gamma) = (0, 1, 2, 3, 4, 5, 6);
        let (ac, cp, bc, cq, pe_, qe) = (7, 8, 9, 10, 11, 12);

        // Slider travel a_i = (1 + s_i) d_i + e_i and pivots A, B on the tilted rail.
        let a1 = (1.0 + e.s1) * d1 + e.e1;
        let a2 = (1.0 + e.s2) * d2 + e.e2;
        let da1 = row(D1) * (1.0 + e.s1) + param(s1) * d1 + param(e1);
        let da2 = row(D2) * (1.0 + e.s2) + param(s2) * d2 + param(e2);
        let pa = Vector2::new(e.h1 + a1 * sg, a1 * cg);
        let pb = Vector2::new(e.h2 + a2 * sg, a2 * cg);
        let mut dpa = SMatrix::<f64, 2, K>::zeros();
        dpa.set_row(0, &(param(h1) + da1 * sg + param(gamma) * (a1 * cg)));
        dpa.set_row(1, &(da1 * cg - param(gamma) * (a1 * sg)));
        let mut dpb = SMatrix::<f64, 2, K>::zeros();
        dpb.set_row(0, &(param(h2) + da2 * sg + param(gamma) * (a2 * cg)));
        dpb.set_row(1, &(da2 * cg - param(gamma) * (a2 * sg)));

        // C from A and B.
        let pc = intersect(pa, pb, l_ac, l_bc, "C")?;
        let dpc = intersect_tangent(pc, pa, pb, l_ac, l_bc, &dpa, &dpb, &param(ac), &param(bc))?;

        // P and Q on the straight scissor links through C.
        let pp = pa + self.k1 * (pc - pa);
        let pq = pb + self.k2 * (pc - pb);
        let dk1 = param(cp) / l_ac - param(ac) * (l_cp / (l_ac * l_ac));
        let dk2 = param(cq) / l_bc - param(bc) * (l_cq / (l_bc * l_bc));
        let dpp = dpa * (1.0 - self.k1) + dpc * self.k1 + (pc - pa) * dk1;
        let dpq = dpb * (1.0 - self.k2) + dpc * self.k2 + (pc - pb) * dk2;

        // E from Q and P.
        let pe = intersect(pq, pp, l_qe, l_pe, "E")?;
        let dpe = intersect_tangent(pe, pq, pp, l_qe, l_pe, &dpq, &dpp, &param(qe), &param(pe_))?;
        Ok((pe, dpe))
    }
}

impl Mechanism<2, 2> for Scissor {
    fn param_names(&self) -> &'static [&'static str] {
        &PARAM_NAMES
    }

    fn params(&self) -> Vec<f64> {
        self.errors.to_array().to_vec()
    }

    fn is_nominal(&self) -> bool {
        self.errors == ErrorParams::default()
    }

    fn with_params(&self, params: &[f64]) -> Self {
        let array: [f64; 13] = params.try_into().unwrap_or_else(|_| {
            panic!(
                "the scissor mechanism has 13 error parameters, got {}",
                params.len()
            )
        });
        Self::build(self.geometry, ErrorParams::from_array(array))
    }

    /// Paper eqs. 1–2: d1 = y − sqrt(l² − (x/3)²), d2 = y + sqrt(l² − (x/3)²).
    #[inline]
    fn ideal_inverse(&self, pose: &Pose<2>) -> Result<Command<2>, KinematicsError> {
        let half = self.geometry.half_gap(pose.x)?;
        Ok(Command::<2>::new(pose.y - half, pose.y + half))
    }

    /// x = 3 sqrt(l² − ((d2 − d1)/2)²), y = (d1 + d2)/2 (spec section 1).
    #[inline]
    fn ideal_forward(&self, command: &Command<2>) -> Result<Pose<2>, KinematicsError> {
        let x = self.geometry.lateral(command.y - command.x)?;
        Ok(Pose::<2>::new(x, 0.5 * (command.x + command.y)))
    }

    /// With c = (d2 − d1)/2 and s = sqrt(l² − c²): ∂x/∂d1 = 3c/(2s), ∂x/∂d2 = −3c/(2s),
    /// ∂y/∂d1 = ∂y/∂d2 = 1/2.
    fn ideal_jacobian(&self, command: &Command<2>) -> Result<SMatrix<f64, 2, 2>, KinematicsError> {
        let gap = command.y - command.x;
        let s = self.geometry.lateral(gap)? / 3.0;
        if !(s > 0.0) {
            return Err(KinematicsError::Singular { determinant: 0.0 });
        }
        let dx = 0.75 * gap / s;
        Ok(Matrix2::new(dx, -dx, 0.5, 0.5))
    }

    #[inline(always)]
    fn forward(&self, command: &Command<2>) -> Result<Pose<2>, KinematicsError> {
        Ok(self.pivots(command.x, command.y)?[5])
    }

    /// [`Scissor::forward_lanes`] on groups of [`LANES`] poses (bit-identical to the scalar
    /// loop; a group with a failing lane runs the scalar loop for its error).
    fn forward_batch(
        &self,
        commands: [&[f64]; 2],
        poses: [&mut [f64]; 2],
    ) -> Result<(), BatchError<KinematicsError>> {
        self.forward_batch_lanes(commands, poses)
    }

    /// As [`Mechanism::forward_batch`], on rows.
    fn forward_rows(&self, commands: &[f64], poses: &mut [f64]) -> Result<(), BatchError<KinematicsError>> {
        self.forward_rows_lanes(commands, poses)
    }

    fn jacobian(&self, command: &Command<2>) -> Result<SMatrix<f64, 2, 2>, KinematicsError> {
        let mut seed = SMatrix::<f64, VARS, 2>::zeros();
        seed[(D1, 0)] = 1.0;
        seed[(D2, 1)] = 1.0;
        Ok(self.forward_tangent(command.x, command.y, &seed)?.1)
    }

    fn param_jacobian(&self, command: &Command<2>) -> Result<DMatrix<f64>, KinematicsError> {
        let mut seed = SMatrix::<f64, VARS, 13>::zeros();
        for k in 0..13 {
            seed[(P0 + k, k)] = 1.0;
        }
        let (_, j) = self.forward_tangent(command.x, command.y, &seed)?;
        Ok(DMatrix::from_column_slice(2, 13, j.as_slice()))
    }

    /// Newton's method as [`crate::newton_inverse`], with the 2×2 Newton step solved in
    /// closed form (the generic normal-equation solve costs as much as the kinematics).
    fn inverse_with(&self, pose: &Pose<2>, options: NewtonOptions) -> Result<Command<2>, KinematicsError> {
        let mut q = self.ideal_inverse(pose)?;
        let mut residual = f64::INFINITY;
        for _ in 0..=options.max_iterations {
            let r = self.forward(&q)? - pose;
            residual = r.norm();
            if residual <= options.tolerance {
                return Ok(q);
            }
            let j = self.jacobian(&q)?;
            let det = j.determinant();
            if !(det.abs() > 1e-12) {
                return Err(KinematicsError::Singular { determinant: det });
            }
            q -= Matrix2::new(j.m22, -j.m12, -j.m21, j.m11) * r / det;
        }
        Err(KinematicsError::NoConvergence {
            solver: "Newton (real inverse kinematics)",
            iterations: options.max_iterations,
            residual,
            tolerance: options.tolerance,
        })
    }

    fn check_command(&self, command: &Command<2>) -> Result<(), KinematicsError> {
        self.geometry.check_command(command.x, command.y)
    }

    /// [`Geometry::admits_command_rows`]: the same verdict, without a branch per row.
    fn admits_command_rows(&self, commands: &[f64]) -> bool {
        self.geometry.admits_command_rows(commands)
    }

    fn check_pose(&self, pose: &Pose<2>) -> Result<(), KinematicsError> {
        self.geometry.check_pose(pose.x, pose.y)
    }
}

#[cfg(test)]
mod tests;
