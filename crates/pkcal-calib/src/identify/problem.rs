//! The least-squares problem of an identification: the free parameters and the frame as
//! one vector, the weighted forward residuals and their analytic Jacobian, in the form the
//! Levenberg–Marquardt solver takes.

use levenberg_marquardt::LeastSquaresProblem;
use pkcal_core::nalgebra::{DMatrix, DVector, Dyn, Owned};
use pkcal_core::{Command, Mechanism, Pose};

use super::{FRAME_NAMES, Frame, IdentifyError};
use crate::maps::Sample;

/// Parameters of the least-squares problem: the free mechanism parameters, then the frame.
pub(super) struct Problem<'a, Mech> {
    pub(super) start: Mech,
    pub(super) base: Vec<f64>,
    pub(super) free: Vec<usize>,
    pub(super) frame: bool,
    pub(super) samples: &'a [Sample],
    pub(super) weights: Vec<f64>,
    // The frame's parameters are solved as corrections to this estimate, so that LM's
    // step bound (relative to |x|) is not inflated by a translation of a metre.
    pub(super) frame0: Frame,
    pub(super) x: DVector<f64>,
}

impl<Mech: Mechanism<2, 2>> Problem<'_, Mech> {
    pub(super) fn split(&self, x: &DVector<f64>) -> (Mech, Frame) {
        let mut theta = self.base.clone();
        for (k, &i) in self.free.iter().enumerate() {
            theta[i] = x[k];
        }
        let f = self.free.len();
        let frame = if self.frame {
            Frame {
                tx: self.frame0.tx + x[f],
                ty: self.frame0.ty + x[f + 1],
                rotation: self.frame0.rotation + x[f + 2],
            }
        } else {
            Frame::default()
        };
        (self.start.with_params(&theta), frame)
    }

    pub(super) fn residuals_at(&self, x: &DVector<f64>) -> Result<DVector<f64>, IdentifyError> {
        let (m, frame) = self.split(x);
        let mut r = DVector::zeros(2 * self.samples.len());
        for (i, s) in self.samples.iter().enumerate() {
            let p = m
                .forward(&s.command)
                .map_err(|source| IdentifyError::Kinematics { index: i, source })?;
            let d = (frame.to_instrument(&p) - s.measured) * self.weights[i];
            r[2 * i] = d.x;
            r[2 * i + 1] = d.y;
        }
        Ok(r)
    }

    pub(super) fn jacobian_at(&self, x: &DVector<f64>) -> Result<DMatrix<f64>, IdentifyError> {
        let (m, frame) = self.split(x);
        let cols = self.free.len() + if self.frame { 3 } else { 0 };
        let mut j = DMatrix::zeros(2 * self.samples.len(), cols);
        let (s, c) = frame.rotation.sin_cos();
        for (i, sample) in self.samples.iter().enumerate() {
            let err = |source| IdentifyError::Kinematics { index: i, source };
            let jp = m.param_jacobian(&sample.command).map_err(err)?;
            let w = self.weights[i];
            for (k, &pi) in self.free.iter().enumerate() {
                let (dx, dy) = (jp[(0, pi)], jp[(1, pi)]);
                j[(2 * i, k)] = (c * dx - s * dy) * w;
                j[(2 * i + 1, k)] = (s * dx + c * dy) * w;
            }
            if self.frame {
                let p = m.forward(&sample.command).map_err(err)?;
                let f = self.free.len();
                j[(2 * i, f)] = w;
                j[(2 * i + 1, f + 1)] = w;
                j[(2 * i, f + 2)] = (-s * p.x - c * p.y) * w;
                j[(2 * i + 1, f + 2)] = (c * p.x - s * p.y) * w;
            }
        }
        Ok(j)
    }
}

impl<Mech: Mechanism<2, 2>> LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_, Mech> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x.copy_from(x);
    }
    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }
    fn residuals(&self) -> Option<DVector<f64>> {
        self.residuals_at(&self.x).ok()
    }
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        self.jacobian_at(&self.x).ok()
    }
}

pub(super) fn rms_um(r: &DVector<f64>) -> f64 {
    let n = r.len() / 2;
    if n == 0 {
        0.0
    } else {
        (r.norm_squared() / n as f64).sqrt() * 1e3
    }
}

/// The Jacobian of the forward residuals with respect to the mechanism's parameters
/// `free` (and the frame) at `machine`, for the commands of `samples`, with its column
/// names: the input of [`analyze`](super::analyze) before anything is measured.
///
/// # Errors
/// A kinematics failure at a command.
pub fn residual_jacobian<Mech: Mechanism<2, 2>>(
    machine: &Mech,
    commands: &[Command<2>],
    free: &[usize],
    frame: bool,
) -> Result<(DMatrix<f64>, Vec<String>), IdentifyError> {
    let samples: Vec<Sample> = commands
        .iter()
        .map(|q| Sample {
            command: *q,
            measured: Pose::<2>::zeros(),
        })
        .collect();
    let problem = Problem {
        start: machine.clone(),
        base: machine.params(),
        free: free.to_vec(),
        frame,
        samples: &samples,
        weights: vec![1.0; samples.len()],
        frame0: Frame::default(),
        x: DVector::zeros(free.len() + if frame { 3 } else { 0 }),
    };
    let x = initial(machine, free, frame);
    let names = names_of(machine, free, frame);
    Ok((problem.jacobian_at(&x)?, names))
}

fn initial<Mech: Mechanism<2, 2>>(machine: &Mech, free: &[usize], frame: bool) -> DVector<f64> {
    let theta = machine.params();
    let mut x: Vec<f64> = free.iter().map(|i| theta[*i]).collect();
    if frame {
        x.extend([0.0; 3]);
    }
    DVector::from_vec(x)
}

pub(super) fn names_of<Mech: Mechanism<2, 2>>(machine: &Mech, free: &[usize], frame: bool) -> Vec<String> {
    let all = machine.param_names();
    let mut names: Vec<String> = free.iter().map(|i| all[*i].to_owned()).collect();
    if frame {
        names.extend(FRAME_NAMES.iter().map(|s| (*s).to_owned()));
    }
    names
}

pub(super) fn problem_for<'a, Mech: Mechanism<2, 2>>(
    start: &Mech,
    free: &[usize],
    frame: bool,
    samples: &'a [Sample],
    frame_start: Frame,
) -> Problem<'a, Mech> {
    Problem {
        start: start.clone(),
        base: start.params(),
        free: free.to_vec(),
        frame,
        samples,
        weights: vec![1.0; samples.len()],
        frame0: frame_start,
        x: initial(start, free, frame),
    }
}
