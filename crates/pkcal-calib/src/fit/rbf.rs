//! The polyharmonic RBF with a linear tail on any layout, in 1 to 6 dimensions.
//!
//! Scaled coordinates: ξ_d = (u_d − centre_d)/s_d, centre the mean pose. The axes fall in
//! unit groups (one group unless told: the poses' axes share a unit); each group's s is the
//! largest distance of a pose from the centre in that group's axes, so every group spans
//! the unit ball whatever its unit. For the Stewart platform (x, y, z in mm; a, b, c in
//! degrees) this equates the region's positional extent with its angular extent: a
//! region of ±10 mm and ±2° treats 5 mm as 1°. That is the one equivalence the data
//! themselves state (the poses were chosen to cover that region), needs no machine
//! geometry, and keeps the kernel matrix as well conditioned as in one unit. An axis along
//! which every pose has the same value (a hexapod measured at one orientation) has no
//! slope in the tail and counts in no span; its group's s is then 1 (any value gives the
//! same field on the data, whose differences along it are zero).
//!
//! The smoothing fit of component c solves
//! [K + nλ_c I, P; Pᵀ, 0] [w; a] = [z_c; 0], K_ij = φ(|ξᵢ − ξⱼ|), P = [1, ξ]. With Q₂ an
//! orthonormal basis of the complement of P's columns and Q₂ᵀKQ₂ = V diag(Λ) Vᵀ (Λ > 0,
//! both kernels being conditionally positive definite of order 2), w = Q₂ V (Λ + nλ)⁻¹ ĉ
//! with ĉ = VᵀQ₂ᵀz, and with f = nλ/(Λ + nλ) the GCV score is
//! (Σ f² ĉ²/n) / (Σ f/n)². One decomposition serves every λ and every component.

use pkcal_core::Pose;
use pkcal_core::field::{Kernel, Polyharmonic, PolyharmonicData, RegionData};
use pkcal_core::nalgebra::{DMatrix, DVector, Dyn, SVD};

use super::{ErrorSample, FitError, Smoothing, check_inputs, find_duplicate, residual_rms};

/// The candidates of the GCV search, as nλ/Λ_max: 10^(−15 … 1) in tenths of a decade.
fn relative_candidates() -> impl Iterator<Item = f64> {
    (0..=160).map(|k| 10f64.powf(-15.0 + 0.1 * f64::from(k)))
}

/// Relative size below which a singular value or eigenvalue counts as zero.
const RANK_TOLERANCE: f64 = 1e-10;

/// What a fit on one layout needs that does not depend on the data, computed once.
#[derive(Debug, Clone)]
pub struct RbfFitter<const M: usize> {
    kernel: Kernel,
    centre: Pose<M>,
    scale: f64,
    axis_scale: Option<Vec<f64>>,
    points: Vec<Pose<M>>,
    kernel_matrix: DMatrix<f64>,
    tail: DMatrix<f64>,
    /// The axes with a slope in the tail (those along which the poses vary).
    tail_axes: Vec<usize>,
    /// Q₂ V: the eigenvectors of the penalty in sample space.
    basis: DMatrix<f64>,
    /// Λ, ascending.
    eigenvalues: DVector<f64>,
    region: RegionData,
}

/// A fitted polyharmonic field and how it was fitted.
#[derive(Debug, Clone, PartialEq)]
pub struct RbfFit<const M: usize> {
    /// The field.
    pub field: Polyharmonic<M>,
    /// λ per error component (0: interpolation).
    pub lambda: [f64; M],
    /// RMS of |field − sample| at the samples, mm.
    pub residual_rms: f64,
}

/// The dimension of the affine hull of `points` along the axes `axes` (rank of [1, ξ]
/// minus one), each axis scaled to unit spread so that units do not weigh.
fn affine_span<const M: usize>(points: &[Pose<M>], axes: &[usize]) -> usize {
    if axes.is_empty() {
        return 0;
    }
    let mean = points.iter().fold(Pose::<M>::zeros(), |a, p| a + p) / points.len() as f64;
    let spread: Vec<f64> = axes
        .iter()
        .map(|d| {
            points
                .iter()
                .map(|p| (p[*d] - mean[*d]).abs())
                .fold(0.0, f64::max)
        })
        .collect();
    let centred = DMatrix::from_fn(points.len(), axes.len(), |i, k| {
        (points[i][axes[k]] - mean[axes[k]]) / spread[k]
    });
    let sv = centred.singular_values();
    let top = sv.max();
    sv.iter().filter(|s| **s > RANK_TOLERANCE * top).count()
}

/// Convex hull, counter-clockwise, without collinear vertices: the maps' own
/// [`crate::maps::convex_hull`], on plain coordinate pairs.
#[must_use]
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let poses: Vec<pkcal_core::Pose<2>> = points
        .iter()
        .map(|p| pkcal_core::Pose::<2>::new(p[0], p[1]))
        .collect();
    crate::maps::convex_hull(&poses)
        .iter()
        .map(|p| [p.x, p.y])
        .collect()
}

/// The region of a layout: the convex hull in 2-D, the bounding box otherwise.
fn region_of<const M: usize>(poses: &[Pose<M>]) -> RegionData {
    if M == 2 {
        return RegionData::Hull {
            vertices: convex_hull(&poses.iter().map(|p| [p[0], p[1]]).collect::<Vec<_>>()),
        };
    }
    let lower = (0..M)
        .map(|d| poses.iter().map(|p| p[d]).fold(f64::INFINITY, f64::min))
        .collect();
    let upper = (0..M)
        .map(|d| poses.iter().map(|p| p[d]).fold(f64::NEG_INFINITY, f64::max))
        .collect();
    RegionData::Box { lower, upper }
}

/// An orthonormal basis of the complement of the columns of `tail` (n × (M + 1)).
fn complement(tail: &DMatrix<f64>) -> DMatrix<f64> {
    let (n, k) = tail.shape();
    let mut aug = DMatrix::zeros(n, n + k);
    aug.view_mut((0, 0), (n, k)).copy_from(tail);
    aug.view_mut((0, k), (n, n)).copy_from(&DMatrix::identity(n, n));
    aug.qr().q().columns(k, n - k).into_owned()
}

/// The axes along which the poses take more than one value.
fn varying_axes<const M: usize>(poses: &[Pose<M>]) -> Vec<usize> {
    (0..M)
        .filter(|d| poses.iter().any(|p| p[*d] != poses[0][*d]))
        .collect()
}

/// An error unless the layout can carry a polyharmonic field with a linear tail; the
/// axes along which it varies.
fn check_layout<const M: usize>(poses: &[Pose<M>]) -> Result<Vec<usize>, FitError> {
    if !(1..=pkcal_core::field::MAX_DIMENSION).contains(&M) {
        return Err(pkcal_core::field::FieldError::Dimension(M).into());
    }
    if poses.len() < M + 2 {
        return Err(FitError::TooFew {
            method: "a polyharmonic field",
            dimension: M,
            needed: M + 2,
            got: poses.len(),
            why: "the linear tail takes M + 1 and the kernel at least one more",
        });
    }
    let axes = varying_axes(poses);
    let span = affine_span(poses, &axes);
    if span < axes.len() || axes.is_empty() {
        let shape = [
            "all at one pose",
            "on a line",
            "in a plane",
            "in a 3-D subspace",
            "in a 4-D subspace",
            "in a 5-D subspace",
        ][span.min(5)];
        return Err(FitError::Degenerate {
            span,
            dimension: axes.len().max(1),
            shape,
        });
    }
    let samples: Vec<ErrorSample<M>> = poses
        .iter()
        .map(|p| ErrorSample {
            nominal: *p,
            error: *p,
        })
        .collect();
    match find_duplicate(&samples, 1e-6) {
        Some((first, second)) => Err(FitError::Duplicate { first, second }),
        None => Ok(axes),
    }
}

/// Per axis the length of one scaled unit: per group of `groups` the largest distance of
/// a pose from `centre` in that group's axes (1 when the group does not vary).
fn group_lengths<const M: usize>(poses: &[Pose<M>], centre: &Pose<M>, groups: [usize; M]) -> Pose<M> {
    Pose::<M>::from_fn(|d, _| {
        let radius = poses
            .iter()
            .map(|p| {
                (0..M)
                    .filter(|e| groups[*e] == groups[d])
                    .map(|e| (p[e] - centre[e]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0, f64::max);
        if radius > 0.0 { radius } else { 1.0 }
    })
}

impl<const M: usize> RbfFitter<M> {
    /// The fitter of the sample poses `poses` with `kernel`, every axis in one unit.
    ///
    /// # Errors
    /// As [`RbfFitter::with_groups`].
    pub fn new(poses: &[Pose<M>], kernel: Kernel) -> Result<Self, FitError> {
        Self::with_groups(poses, kernel, [0; M])
    }

    /// The fitter of the sample poses `poses` with `kernel`, the axes with equal entries in
    /// `groups` sharing a unit and a scale (the Stewart platform: `[0, 0, 0, 1, 1, 1]`).
    ///
    /// # Errors
    /// [`FitError::TooFew`] with fewer than M + 2 poses, [`FitError::Degenerate`] when they
    /// span fewer dimensions than the axes along which they vary, [`FitError::Duplicate`]
    /// for two poses within 1 nm, [`FitError::Singular`] when the kernel matrix is
    /// numerically singular, and [`FitError::Field`] when M is not 1 to 6.
    pub fn with_groups(poses: &[Pose<M>], kernel: Kernel, groups: [usize; M]) -> Result<Self, FitError> {
        let axes = check_layout(poses)?;
        let n = poses.len();
        let centre = poses.iter().fold(Pose::<M>::zeros(), |a, p| a + p) / n as f64;
        let lengths = group_lengths(poses, &centre, groups);
        let scale = lengths[0];
        let axis_scale = groups
            .iter()
            .any(|g| *g != groups[0])
            .then(|| lengths.iter().map(|l| l / scale).collect::<Vec<f64>>());
        // The divisor exactly as `Polyharmonic` forms it from `scale` and `axis_scale`.
        let divisor = match &axis_scale {
            None => Pose::<M>::repeat(scale),
            Some(k) => Pose::<M>::from_column_slice(k) * scale,
        };
        let points: Vec<Pose<M>> = poses
            .iter()
            .map(|p| (p - centre).component_div(&divisor))
            .collect();
        let kernel_matrix =
            DMatrix::from_fn(n, n, |i, j| kernel.value((points[i] - points[j]).norm_squared()));
        let tail = DMatrix::from_fn(n, axes.len() + 1, |i, c| {
            if c == 0 { 1.0 } else { points[i][axes[c - 1]] }
        });
        let q2 = complement(&tail);
        let eig = (q2.transpose() * &kernel_matrix * &q2).symmetric_eigen();
        let top = eig.eigenvalues.max();
        if !(eig.eigenvalues.min() > RANK_TOLERANCE * 1e-4 * top) {
            return Err(FitError::Singular(format!(
                "the kernel matrix on the tail's complement has eigenvalues from {:.3e} to {top:.3e}: poses nearly coincide",
                eig.eigenvalues.min()
            )));
        }
        Ok(Self {
            kernel,
            centre,
            scale,
            axis_scale,
            tail_axes: axes,
            region: region_of(poses),
            points,
            kernel_matrix,
            tail,
            basis: q2 * eig.eigenvectors,
            eigenvalues: eig.eigenvalues,
        })
    }

    /// The GCV score of λ for the data `z` (one error component at the poses).
    #[must_use]
    pub fn gcv(&self, z: &DVector<f64>, lambda: f64) -> f64 {
        Self::score(
            &(self.basis.transpose() * z),
            &self.eigenvalues,
            self.points.len(),
            lambda,
        )
    }

    fn score(projected: &DVector<f64>, eigenvalues: &DVector<f64>, n: usize, lambda: f64) -> f64 {
        let nl = n as f64 * lambda;
        let (mut rss, mut tr) = (0.0, 0.0);
        for (c, l) in projected.iter().zip(eigenvalues.iter()) {
            let f = nl / (l + nl);
            tr += f;
            rss += f * f * c * c;
        }
        (rss / n as f64) / (tr / n as f64).powi(2)
    }

    /// λ per error component minimising its GCV score over nλ/Λ_max = 10^(−15 … 1).
    #[must_use]
    pub fn choose(&self, errors: &[Pose<M>]) -> [f64; M] {
        let n = self.points.len();
        let top = self.eigenvalues.max();
        std::array::from_fn(|c| {
            let z = DVector::from_fn(n, |i, _| errors[i][c]);
            let projected = self.basis.transpose() * z;
            relative_candidates()
                .map(|r| r * top / n as f64)
                .map(|lambda| (Self::score(&projected, &self.eigenvalues, n, lambda), lambda))
                .fold(
                    (f64::INFINITY, 0.0),
                    |best, s| if s.0 < best.0 { s } else { best },
                )
                .1
        })
    }

    /// Kernel weights w and tail a of one component's data `z` with λ.
    fn solve_component(
        &self,
        tail_svd: &SVD<f64, Dyn, Dyn>,
        z: &DVector<f64>,
        lambda: f64,
    ) -> Result<(DVector<f64>, DVector<f64>), FitError> {
        let nl = self.points.len() as f64 * lambda;
        let projected = self.basis.transpose() * z;
        let scaled = DVector::from_fn(projected.len(), |k, _| projected[k] / (self.eigenvalues[k] + nl));
        let w = &self.basis * scaled;
        // P a = z − (K + nλ I) w, which lies in P's range: least squares is exact.
        let rest = z - &self.kernel_matrix * &w - &w * nl;
        let a = tail_svd
            .solve(&rest, 0.0)
            .map_err(|e| FitError::Singular(format!("the linear tail: {e}")))?;
        Ok((w, a))
    }

    /// The field fitted to `errors` (one per pose) with λ per component.
    ///
    /// # Errors
    /// [`FitError::Field`] if the parts do not make a field.
    pub fn solve(&self, errors: &[Pose<M>], lambda: [f64; M]) -> Result<Polyharmonic<M>, FitError> {
        let n = self.points.len();
        let tail_svd = self.tail.clone().svd(true, true);
        let mut weights = vec![vec![0.0; M]; n];
        let mut tail = Vec::with_capacity(M);
        for c in 0..M {
            let z = DVector::from_fn(n, |i, _| errors[i][c]);
            let (w, a) = self.solve_component(&tail_svd, &z, lambda[c])?;
            for (i, wi) in w.iter().enumerate() {
                weights[i][c] = *wi;
            }
            let mut row = vec![0.0; M + 1];
            row[0] = a[0];
            for (k, d) in self.tail_axes.iter().enumerate() {
                row[d + 1] = a[k + 1];
            }
            tail.push(row);
        }
        let data = PolyharmonicData {
            kernel: self.kernel,
            centre: self.centre.iter().copied().collect(),
            scale: self.scale,
            axis_scale: self.axis_scale.clone(),
            points: self.points.iter().map(|p| p.iter().copied().collect()).collect(),
            weights,
            tail,
            region: self.region.clone(),
        };
        Ok(Polyharmonic::new(data)?)
    }
}

/// Fits a polyharmonic field with `kernel` to samples on any layout
/// ([`Kernel::default_for`] gives r² ln r in 2-D and r³ otherwise).
///
/// # Errors
/// [`FitError`] naming what is wrong: too few or degenerate poses, a duplicate, a value
/// or λ out of range.
pub fn fit_polyharmonic<const M: usize>(
    samples: &[ErrorSample<M>],
    kernel: Kernel,
    smoothing: Smoothing<M>,
) -> Result<RbfFit<M>, FitError> {
    fit_polyharmonic_grouped(samples, kernel, smoothing, [0; M])
}

/// [`fit_polyharmonic`] with the axes in unit groups (see [`RbfFitter::with_groups`]):
/// each group scaled by its own extent.
///
/// # Errors
/// As [`fit_polyharmonic`].
pub fn fit_polyharmonic_grouped<const M: usize>(
    samples: &[ErrorSample<M>],
    kernel: Kernel,
    smoothing: Smoothing<M>,
    groups: [usize; M],
) -> Result<RbfFit<M>, FitError> {
    check_inputs(samples, smoothing)?;
    let poses: Vec<Pose<M>> = samples.iter().map(|s| s.nominal).collect();
    let errors: Vec<Pose<M>> = samples.iter().map(|s| s.error).collect();
    let fitter = RbfFitter::with_groups(&poses, kernel, groups)?;
    let lambda = match smoothing {
        Smoothing::Off => [0.0; M],
        Smoothing::Given(l) => l,
        Smoothing::Auto => fitter.choose(&errors),
    };
    let field = fitter.solve(&errors, lambda)?;
    let residual_rms = residual_rms(samples, |u| field.error(u));
    Ok(RbfFit {
        field,
        lambda,
        residual_rms,
    })
}
