//! The polyharmonic radial basis function field with a linear tail.

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::SMatrix;

use super::region::{Region, RegionData};
use super::{FieldError, check_dimension, check_finite, check_length};
use crate::Pose;

/// The radial kernel φ(r) of a polyharmonic field. Both are conditionally positive
/// definite of order 2 in every dimension, so a linear tail makes the fit unique.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Kernel {
    /// φ(r) = r² ln r, the thin-plate spline (the smoothest interpolant in 2-D).
    #[cfg_attr(feature = "serde", serde(rename = "r2-log-r"))]
    ThinPlate,
    /// φ(r) = r³ (the smoothest interpolant in 3-D for the r-biharmonic energy).
    #[cfg_attr(feature = "serde", serde(rename = "r3"))]
    Cubic,
}

impl Kernel {
    /// The default kernel in M dimensions: thin-plate in 2-D, cubic otherwise.
    #[must_use]
    pub fn default_for(dimension: usize) -> Self {
        if dimension == 2 {
            Kernel::ThinPlate
        } else {
            Kernel::Cubic
        }
    }

    /// φ as a function of r² (no square root for the thin-plate kernel).
    #[inline]
    #[must_use]
    pub fn value(self, r_sq: f64) -> f64 {
        match self {
            Kernel::ThinPlate if r_sq > 0.0 => 0.5 * r_sq * r_sq.ln(),
            Kernel::ThinPlate => 0.0,
            Kernel::Cubic => r_sq * r_sq.sqrt(),
        }
    }

    /// φ′(r)/r as a function of r², so that ∇φ(|x|) = (φ′(r)/r) x; 0 at r = 0, where both
    /// kernels have a zero gradient.
    #[inline]
    #[must_use]
    pub fn slope_over_r(self, r_sq: f64) -> f64 {
        match self {
            Kernel::ThinPlate if r_sq > 0.0 => r_sq.ln() + 1.0,
            Kernel::ThinPlate => 0.0,
            Kernel::Cubic => 3.0 * r_sq.sqrt(),
        }
    }
}

/// A polyharmonic RBF field in M = 1 to 6 dimensions, in scaled coordinates
/// ξ_d = (u_d − centre_d)/s_d with s_d = scale · axis_scale_d (axis_scale all 1 unless
/// given): e(u) = a + B ξ + Σᵢ wᵢ φ(|ξ − ξᵢ|), per error component. Per-axis scales put
/// axes of different units (the Stewart platform's mm and degrees) on one scale.
///
/// The region is stored with the field (a fit takes the convex hull in 2-D, the data's
/// bounding box otherwise); [`Polyharmonic::clamp`] clamps to it, and outside it
/// [`Polyharmonic::error`] evaluates the same formula (the kernel sum grows like the tail).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(try_from = "PolyharmonicData", into = "PolyharmonicData")
)]
pub struct Polyharmonic<const M: usize> {
    kernel: Kernel,
    centre: Pose<M>,
    scale: f64,
    axis_scale: Option<Pose<M>>,
    /// s_d = scale · axis_scale_d: the length of one scaled unit along axis d, in its unit.
    divisor: Pose<M>,
    /// The centres ξᵢ, scaled.
    points: Vec<Pose<M>>,
    /// wᵢ, one per centre (a vector over the error components), mm.
    weights: Vec<Pose<M>>,
    /// a, mm.
    constant: Pose<M>,
    /// B (row: error component, column: scaled coordinate), mm.
    linear: SMatrix<f64, M, M>,
    region: Region<M>,
}

/// The plain (serialised) form of a [`Polyharmonic`] field.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct PolyharmonicData {
    /// The kernel.
    pub kernel: Kernel,
    /// The centre of the scaled coordinates, mm (M values).
    pub centre: Vec<f64>,
    /// The length of the scaled coordinates, mm (> 0).
    pub scale: f64,
    /// Per pose axis the factor (> 0, dimensionless) by which that axis's scaled unit is
    /// `scale` times longer, in the axis's unit; absent: 1 along every axis. A Stewart
    /// map has 1 along x, y, z and (angular extent, deg)/(positional extent, mm) along
    /// a, b, c.
    #[cfg_attr(feature = "serde", serde(default, skip_serializing_if = "Option::is_none"))]
    pub axis_scale: Option<Vec<f64>>,
    /// The scaled centres ξᵢ = (uᵢ − centre)/scale, M values each.
    pub points: Vec<Vec<f64>>,
    /// Per centre its kernel weight per error component, mm (M values each).
    pub weights: Vec<Vec<f64>>,
    /// Per error component the tail [a, b₁ … b_M] (constant, then the slope along each
    /// scaled coordinate), mm.
    pub tail: Vec<Vec<f64>>,
    /// The region.
    pub region: RegionData,
}

/// A pose from a slice of M values, checked.
fn pose<const M: usize>(what: &'static str, v: &[f64]) -> Result<Pose<M>, FieldError> {
    check_length(what, M, v.len())?;
    check_finite(what, v.iter().copied())?;
    Ok(Pose::<M>::from_column_slice(v))
}

/// The per-axis factors of a field, checked: M of them, finite and > 0.
fn axis_factors<const M: usize>(v: &[f64]) -> Result<Pose<M>, FieldError> {
    let k = pose::<M>("axis_scale", v)?;
    match k.iter().position(|f| !(*f > 0.0)) {
        Some(d) => Err(FieldError::Invalid(format!(
            "axis_scale entry {d} (from 0) is {}, not a positive factor",
            k[d]
        ))),
        None => Ok(k),
    }
}

impl<const M: usize> Polyharmonic<M> {
    /// A field from its plain form.
    ///
    /// # Errors
    /// [`FieldError`] when M is not 1 to 6, a length differs, a value is not finite,
    /// the scale or an axis factor is not positive, there is no centre, or the region is
    /// invalid.
    pub fn new(data: PolyharmonicData) -> Result<Self, FieldError> {
        check_dimension::<M>()?;
        if !(data.scale > 0.0 && data.scale.is_finite()) {
            return Err(FieldError::Invalid(format!(
                "the scale is {}, not a positive finite length",
                data.scale
            )));
        }
        if data.points.is_empty() {
            return Err(FieldError::Invalid(
                "a polyharmonic field needs at least one centre".into(),
            ));
        }
        check_length("weights", data.points.len(), data.weights.len())?;
        check_length("tail", M, data.tail.len())?;
        let points = data
            .points
            .iter()
            .map(|p| pose("points", p))
            .collect::<Result<_, _>>()?;
        let weights = data
            .weights
            .iter()
            .map(|w| pose("weights", w))
            .collect::<Result<_, _>>()?;
        let mut constant = Pose::<M>::zeros();
        let mut linear = SMatrix::<f64, M, M>::zeros();
        for (c, row) in data.tail.iter().enumerate() {
            check_length("tail of a component", M + 1, row.len())?;
            check_finite("tail", row.iter().copied())?;
            constant[c] = row[0];
            for d in 0..M {
                linear[(c, d)] = row[d + 1];
            }
        }
        let axis_scale = match &data.axis_scale {
            None => None,
            Some(v) => Some(axis_factors::<M>(v)?),
        };
        let divisor = axis_scale.map_or(Pose::<M>::repeat(data.scale), |k| k * data.scale);
        Ok(Self {
            kernel: data.kernel,
            centre: pose("centre", &data.centre)?,
            scale: data.scale,
            axis_scale,
            divisor,
            points,
            weights,
            constant,
            linear,
            region: Region::new(data.region)?,
        })
    }

    /// The plain form.
    #[must_use]
    pub fn to_data(&self) -> PolyharmonicData {
        let vec = |p: &Pose<M>| p.iter().copied().collect::<Vec<f64>>();
        PolyharmonicData {
            kernel: self.kernel,
            centre: vec(&self.centre),
            scale: self.scale,
            axis_scale: self.axis_scale.as_ref().map(vec),
            points: self.points.iter().map(vec).collect(),
            weights: self.weights.iter().map(vec).collect(),
            tail: (0..M)
                .map(|c| {
                    core::iter::once(self.constant[c])
                        .chain(self.linear.row(c).iter().copied())
                        .collect()
                })
                .collect(),
            region: self.region.to_data(),
        }
    }

    /// The kernel.
    #[must_use]
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Number of centres.
    #[must_use]
    pub fn centres(&self) -> usize {
        self.points.len()
    }

    /// s_d: the length of one scaled unit along each pose axis, in the axis's unit.
    #[must_use]
    pub fn axis_lengths(&self) -> Pose<M> {
        self.divisor
    }

    /// The region.
    #[must_use]
    pub fn region(&self) -> &Region<M> {
        &self.region
    }

    /// The error at model pose `u`, mm.
    #[inline]
    #[must_use]
    pub fn error(&self, u: &Pose<M>) -> Pose<M> {
        let xi = (u - self.centre).component_div(&self.divisor);
        let mut e = self.constant + self.linear * xi;
        for (p, w) in self.points.iter().zip(&self.weights) {
            e += w * self.kernel.value((xi - p).norm_squared());
        }
        e
    }

    /// ∂e/∂u at `u` (row: error component, column: pose coordinate), dimensionless.
    #[inline]
    #[must_use]
    pub fn jacobian(&self, u: &Pose<M>) -> SMatrix<f64, M, M> {
        self.error_and_jacobian(u).1
    }

    /// The error and ∂e/∂u at `u` in one pass.
    #[inline]
    #[must_use]
    pub fn error_and_jacobian(&self, u: &Pose<M>) -> (Pose<M>, SMatrix<f64, M, M>) {
        let xi = (u - self.centre).component_div(&self.divisor);
        let mut e = self.constant + self.linear * xi;
        let mut jac = self.linear;
        for (p, w) in self.points.iter().zip(&self.weights) {
            let diff = xi - p;
            let r_sq = diff.norm_squared();
            e += w * self.kernel.value(r_sq);
            let slope = self.kernel.slope_over_r(r_sq);
            for c in 0..M {
                let ws = w[c] * slope;
                for d in 0..M {
                    jac[(c, d)] += ws * diff[d];
                }
            }
        }
        for d in 0..M {
            for c in 0..M {
                jac[(c, d)] /= self.divisor[d];
            }
        }
        (e, jac)
    }

    /// Whether `u` lies in the region.
    #[must_use]
    pub fn contains(&self, u: &Pose<M>) -> bool {
        self.region.contains(u)
    }

    /// The point of the region nearest to `u` (itself when inside), mm.
    #[must_use]
    pub fn clamp(&self, u: &Pose<M>) -> Pose<M> {
        self.region.clamp(u)
    }

    /// [`Polyharmonic::clamp`] and its derivative (see [`Region::clamp_and_jacobian`]).
    #[must_use]
    pub fn clamp_and_jacobian(&self, u: &Pose<M>) -> (Pose<M>, SMatrix<f64, M, M>) {
        self.region.clamp_and_jacobian(u)
    }
}

impl<const M: usize> TryFrom<PolyharmonicData> for Polyharmonic<M> {
    type Error = FieldError;
    fn try_from(data: PolyharmonicData) -> Result<Self, FieldError> {
        Self::new(data)
    }
}

impl<const M: usize> From<Polyharmonic<M>> for PolyharmonicData {
    fn from(field: Polyharmonic<M>) -> Self {
        field.to_data()
    }
}
