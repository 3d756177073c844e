//! Observations and their weighted residuals and Jacobian rows.

use nalgebra::{DMatrix, DVector, SMatrix};
use pkcal_core::{Command, Kind, KinematicsError, Pose};

use super::IdentError;

/// One measurement, with its own standard deviations.
#[derive(Debug, Clone, PartialEq)]
pub enum Observation<const N: usize, const M: usize> {
    /// A pose measured at a command: only the coordinates with `mask[k]` true count (a bed
    /// probe measures `z` alone; one tracker reflector `x,y,z` of a 6-D pose). The residual
    /// is the kind's `pose_error(predicted, measured)`, divided by `sigma[k]` (in the pose
    /// axes' units; ignored where the mask is false).
    Pose {
        /// The command, in the kind's command units.
        command: Command<N>,
        /// The measured pose (any value in unmeasured coordinates).
        measured: Pose<M>,
        /// Which coordinates are measured.
        mask: [bool; M],
        /// σ of each measured coordinate (> 0).
        sigma: Pose<M>,
    },
    /// A full pose measured at a command, compared in command space (IK residuals, Zhuang,
    /// Yan & Masory 1998): the residual of each actuator is the command the model needs to
    /// reach the measured pose minus the command given, divided by `sigma` (command units).
    /// Needs the real inverse kinematics only (closed form for the Stewart platform), and is
    /// linear in actuator offsets. For kinds with as many commands as pose coordinates.
    Inverse {
        /// The command given, in the kind's command units.
        command: Command<N>,
        /// The pose measured there (every coordinate).
        measured: Pose<M>,
        /// σ of each actuator's residual, command units (> 0): the instrument's pose σ
        /// carried through the inverse Jacobian, or the actuators' own repeatability.
        sigma: Command<N>,
    },
    /// The distance between the effector positions (first three pose coordinates, or all
    /// of them for a kind with fewer, mm)
    /// reached at two commands: a gauge block, a caliper on a printed object.
    Distance {
        /// The first command.
        from: Command<N>,
        /// The second command.
        to: Command<N>,
        /// The measured distance, mm.
        distance: f64,
        /// Its σ, mm (> 0).
        sigma: f64,
    },
}

impl<const N: usize, const M: usize> Observation<N, M> {
    /// A full pose measured with the same σ on every coordinate.
    #[must_use]
    pub fn full_pose(command: Command<N>, measured: Pose<M>, sigma: f64) -> Self {
        Self::Pose {
            command,
            measured,
            mask: [true; M],
            sigma: Pose::<M>::repeat(sigma),
        }
    }

    /// The coordinates `axes` (indices) of a pose measured with σ `sigma` each.
    #[must_use]
    pub fn partial_pose(command: Command<N>, measured: Pose<M>, axes: &[usize], sigma: f64) -> Self {
        let mask = core::array::from_fn(|k| axes.contains(&k));
        Self::Pose {
            command,
            measured,
            mask,
            sigma: Pose::<M>::repeat(sigma),
        }
    }

    /// A pose measured at a command, compared in command space with σ `sigma` per actuator
    /// (see [`Observation::Inverse`]).
    #[must_use]
    pub fn inverse_residual(command: Command<N>, measured: Pose<M>, sigma: f64) -> Self {
        Self::Inverse {
            command,
            measured,
            sigma: Command::<N>::repeat(sigma),
        }
    }

    /// How many residuals this observation contributes.
    #[must_use]
    pub fn rows(&self) -> usize {
        match self {
            Self::Pose { mask, .. } => mask.iter().filter(|m| **m).count(),
            Self::Inverse { .. } => N,
            Self::Distance { .. } => 1,
        }
    }

    /// The commands at which the model is evaluated.
    #[must_use]
    pub fn commands(&self) -> Vec<Command<N>> {
        match self {
            Self::Pose { command, .. } | Self::Inverse { command, .. } => vec![*command],
            Self::Distance { from, to, .. } => vec![*from, *to],
        }
    }

    /// Checks σ, the mask and the distance.
    ///
    /// # Errors
    /// [`IdentError::Observation`] naming the index and the value.
    pub fn validate(&self, index: usize) -> Result<(), IdentError> {
        let bad = |reason: String| Err(IdentError::Observation { index, reason });
        match self {
            Self::Pose { mask, sigma, .. } => {
                if !mask.contains(&true) {
                    return bad("no measured coordinate (the mask is all false)".into());
                }
                for k in (0..M).filter(|k| mask[*k]) {
                    if !(sigma[k] > 0.0 && sigma[k].is_finite()) {
                        return bad(format!("sigma of coordinate {k} is {}; must be > 0", sigma[k]));
                    }
                }
                Ok(())
            }
            Self::Inverse { sigma, .. } => {
                if N != M {
                    return bad(format!(
                        "IK residuals need as many commands as pose coordinates ({N} ≠ {M})"
                    ));
                }
                match sigma
                    .iter()
                    .enumerate()
                    .find(|(_, s)| !(**s > 0.0 && s.is_finite()))
                {
                    Some((k, s)) => bad(format!("sigma of command {k} is {s}; must be > 0")),
                    None => Ok(()),
                }
            }
            Self::Distance {
                from,
                to,
                distance,
                sigma,
            } => {
                if from == to {
                    return bad("a distance between a command and itself".into());
                }
                if !(*sigma > 0.0 && sigma.is_finite()) {
                    return bad(format!("distance sigma is {sigma}; must be > 0"));
                }
                if !(*distance >= 0.0 && distance.is_finite()) {
                    return bad(format!("distance is {distance} mm; must be ≥ 0"));
                }
                Ok(())
            }
        }
    }
}

/// ∂ pose_error(a, b)/∂a at `a`, by central differences of the kind's chart (exact for
/// kinds whose error is `a − b`; 1e-10-level for rotation charts).
fn chart_derivative<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    a: &Pose<M>,
    b: &Pose<M>,
) -> SMatrix<f64, M, M> {
    let h = 1e-6;
    let mut d = SMatrix::<f64, M, M>::zeros();
    for k in 0..M {
        let mut hi = *a;
        let mut lo = *a;
        hi[k] += h;
        lo[k] -= h;
        let col = (machine.pose_error(&hi, b) - machine.pose_error(&lo, b)) / (2.0 * h);
        d.set_column(k, &col);
    }
    d
}

/// The weighted residuals of `obs` and their rows of ∂r/∂θ (all parameters of the kind),
/// appended at row `row` of `r` and `j` (`j` may be `None` to skip the Jacobian).
pub(super) fn fill<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    obs: &Observation<N, M>,
    index: usize,
    row: usize,
    r: &mut DVector<f64>,
    j: Option<&mut DMatrix<f64>>,
) -> Result<(), IdentError> {
    let err = |source| IdentError::Kinematics { index, source };
    match obs {
        Observation::Pose {
            command,
            measured,
            mask,
            sigma,
        } => {
            let predicted = machine.forward(command).map_err(err)?;
            let e = machine.pose_error(&predicted, measured);
            let jd = match j {
                Some(j) => {
                    let c = chart_derivative(machine, &predicted, measured);
                    let jp = machine.param_jacobian(command).map_err(err)?;
                    Some((j, DMatrix::from_fn(M, M, |a, b| c[(a, b)]) * jp))
                }
                None => None,
            };
            fill_pose(&e, mask, sigma, row, r, jd);
        }
        Observation::Inverse {
            command,
            measured,
            sigma,
        } => fill_inverse(machine, command, measured, sigma, row, r, j).map_err(err)?,
        Observation::Distance {
            from,
            to,
            distance,
            sigma,
        } => {
            let ends = [*from, *to];
            fill_distance(machine, &ends, *distance, *sigma, row, r, j).map_err(err)?;
        }
    }
    Ok(())
}

/// The weighted IK residuals (inverse(measured) − command)/σ and their rows of ∂r/∂θ:
/// at a fixed pose, pose = FK(q, θ) gives ∂q/∂θ = −J⁻¹·∂pose/∂θ, both at the model's
/// command q for the measured pose (J = ∂pose/∂q, square).
fn fill_inverse<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    command: &Command<N>,
    measured: &Pose<M>,
    sigma: &Command<N>,
    row: usize,
    r: &mut DVector<f64>,
    j: Option<&mut DMatrix<f64>>,
) -> Result<(), KinematicsError> {
    let needed = machine.inverse(measured)?;
    for k in 0..N {
        r[row + k] = (needed[k] - command[k]) / sigma[k];
    }
    let Some(j) = j else { return Ok(()) };
    let jq = machine.jacobian(&needed)?;
    let jp = machine.param_jacobian(&needed)?;
    let square = DMatrix::from_fn(M, N, |a, b| jq[(a, b)]);
    let determinant = square.determinant();
    let dq = square
        .lu()
        .solve(&jp)
        .ok_or(KinematicsError::Singular { determinant })?;
    for k in 0..N {
        for c in 0..j.ncols() {
            j[(row + k, c)] = -dq[(k, c)] / sigma[k];
        }
    }
    Ok(())
}

/// The weighted residual of a distance between the positions (the first min(M, 3) pose
/// coordinates) reached at `ends`, and its row of ∂r/∂θ.
fn fill_distance<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    ends: &[Command<N>; 2],
    distance: f64,
    sigma: f64,
    row: usize,
    r: &mut DVector<f64>,
    j: Option<&mut DMatrix<f64>>,
) -> Result<(), KinematicsError> {
    let dims = M.min(3);
    let p1 = machine.forward(&ends[0])?;
    let p2 = machine.forward(&ends[1])?;
    let d = DVector::from_fn(dims, |k, _| p1[k] - p2[k]);
    let norm = d.norm();
    r[row] = (norm - distance) / sigma;
    if let Some(j) = j {
        let j1 = machine.param_jacobian(&ends[0])?;
        let j2 = machine.param_jacobian(&ends[1])?;
        let u = if norm > 0.0 {
            d / norm
        } else {
            DVector::zeros(dims)
        };
        let dj = (j1 - j2).rows(0, dims).into_owned();
        let grad = dj.transpose() * u / sigma;
        j.row_mut(row).copy_from(&grad.transpose());
    }
    Ok(())
}

fn fill_pose<const M: usize>(
    e: &Pose<M>,
    mask: &[bool; M],
    sigma: &Pose<M>,
    row: usize,
    r: &mut DVector<f64>,
    jd: Option<(&mut DMatrix<f64>, DMatrix<f64>)>,
) {
    let measured: Vec<usize> = (0..M).filter(|k| mask[*k]).collect();
    for (i, &k) in measured.iter().enumerate() {
        r[row + i] = e[k] / sigma[k];
    }
    if let Some((j, de)) = jd {
        for (i, &k) in measured.iter().enumerate() {
            for c in 0..j.ncols() {
                j[(row + i, c)] = de[(k, c)] / sigma[k];
            }
        }
    }
}
