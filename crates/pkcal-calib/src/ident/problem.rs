//! The least-squares problem Levenberg–Marquardt solves: weighted residuals of every
//! observation and prior, in dimensionless variables with bounds mapped away.

use levenberg_marquardt::LeastSquaresProblem;
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use pkcal_core::Kind;

use super::IdentError;
use super::observation::{Observation, fill};
use super::options::Unknowns;

/// Residuals r (rows: observations, then priors) and, optionally, ∂r/∂θ over all P
/// parameters, for `machine`.
pub(super) fn residuals_and_jacobian<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    observations: &[Observation<N, M>],
    priors: &[(usize, f64)],
    theta0: &[f64],
    with_jacobian: bool,
) -> Result<(DVector<f64>, Option<DMatrix<f64>>), IdentError> {
    let rows: usize = observations.iter().map(Observation::rows).sum::<usize>() + priors.len();
    let p = theta0.len();
    let mut r = DVector::zeros(rows);
    let mut j = with_jacobian.then(|| DMatrix::zeros(rows, p));
    let mut row = 0;
    for (index, obs) in observations.iter().enumerate() {
        fill(machine, obs, index, row, &mut r, j.as_mut())?;
        row += obs.rows();
    }
    let theta = machine.params();
    for &(i, sigma) in priors {
        r[row] = (theta[i] - theta0[i]) / sigma;
        if let Some(j) = j.as_mut() {
            j[(row, i)] = 1.0 / sigma;
        }
        row += 1;
    }
    Ok((r, j))
}

/// The problem over the `active` unknowns (the others stay at 0, θ at θ₀).
pub(super) struct Problem<'a, K, const N: usize, const M: usize> {
    pub start: &'a K,
    pub observations: &'a [Observation<N, M>],
    pub unknowns: &'a Unknowns,
    pub active: Vec<usize>,
    pub theta0: Vec<f64>,
    /// The solver's variables, one per active unknown.
    pub x: DVector<f64>,
    /// Added to the variables of unbounded unknowns: each restart of the solver moves the
    /// origin to the current point, so that its steps are measured from there.
    pub offset: DVector<f64>,
}

impl<K: Kind<N, M>, const N: usize, const M: usize> Problem<'_, K, N, M> {
    /// Unknown j's value u (dimensionless) and du/dx at solver variable `x`.
    fn unknown(&self, k: usize, x: f64) -> (f64, f64) {
        let j = self.active[k];
        match self.unknowns.bounds[j] {
            None => (self.offset[k] + x, 1.0),
            Some((lo, hi)) => {
                let i = self.bounded_param(j);
                let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
                let t = self.unknowns.typical[j];
                ((mid + half * x.sin() - self.theta0[i]) / t, half * x.cos() / t)
            }
        }
    }

    fn bounded_param(&self, j: usize) -> usize {
        let col = self.unknowns.map.column(j);
        col.iter().position(|v| *v != 0.0).unwrap_or(0)
    }

    /// The solver variable that gives the k-th active unknown the value `u` (clamped into
    /// its bounds).
    pub fn variable(&self, k: usize, u: f64) -> f64 {
        let j = self.active[k];
        match self.unknowns.bounds[j] {
            None => u - self.offset[k],
            Some((lo, hi)) => {
                let i = self.bounded_param(j);
                let value = self.theta0[i] + u * self.unknowns.typical[j];
                let s = (2.0 * (value - lo) / (hi - lo) - 1.0).clamp(-1.0, 1.0);
                s.asin()
            }
        }
    }

    /// All unknowns' values u at `x` (0 for the inactive ones).
    pub fn values(&self, x: &DVector<f64>) -> DVector<f64> {
        let mut u = DVector::zeros(self.unknowns.names.len());
        for (k, &j) in self.active.iter().enumerate() {
            u[j] = self.unknown(k, x[k]).0;
        }
        u
    }

    /// Moves the origin of the unbounded unknowns to the current point (x becomes 0 there).
    pub fn recentre(&mut self) {
        for k in 0..self.active.len() {
            if self.unknowns.bounds[self.active[k]].is_none() {
                self.offset[k] += self.x[k];
                self.x[k] = 0.0;
            }
        }
    }

    /// The machine at solver variables `x`.
    pub fn machine(&self, x: &DVector<f64>) -> Result<K, IdentError> {
        let theta = DVector::from_column_slice(&self.theta0) + &self.unknowns.map * self.values(x);
        Ok(self.start.try_with_params(theta.as_slice())?)
    }

    fn evaluate(&self, with_jacobian: bool) -> Result<(DVector<f64>, Option<DMatrix<f64>>), IdentError> {
        let m = self.machine(&self.x)?;
        let (r, jt) = residuals_and_jacobian(
            &m,
            self.observations,
            &self.unknowns.priors,
            &self.theta0,
            with_jacobian,
        )?;
        let jx = jt.map(|jt| {
            let mut jx = DMatrix::zeros(r.len(), self.active.len());
            for (k, &j) in self.active.iter().enumerate() {
                let scale = self.unknown(k, self.x[k]).1;
                jx.set_column(k, &(&jt * self.unknowns.map.column(j) * scale));
            }
            jx
        });
        Ok((r, jx))
    }
}

impl<K: Kind<N, M>, const N: usize, const M: usize> LeastSquaresProblem<f64, Dyn, Dyn>
    for Problem<'_, K, N, M>
{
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
        self.evaluate(false).ok().map(|(r, _)| r)
    }
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        self.evaluate(true).ok().and_then(|(_, j)| j)
    }
}
