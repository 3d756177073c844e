//! One tower of the real machine: its tilted rail, its carriage and its arm (issue 13).

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::{Matrix3, Vector3};

/// Tower i's rail, carriage and arm, with the derivatives of the carriage point with
/// respect to the tower's error parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rail {
    /// Where the rail crosses z = 0: (R + radius_i)(cos φᵢ, sin φᵢ, 0), φᵢ = θᵢ + angle_i, mm.
    pub base: Vector3<f64>,
    /// The rail's unit direction, upwards.
    pub dir: Vector3<f64>,
    /// Distance of the switch from `base` along the rail: Aᵢ + endstop_i, mm.
    pub switch: f64,
    /// The arm's length Lᵢ + arm_i, mm.
    pub arm: f64,
    /// Rail distance per commanded mm: 1 + scale_i.
    pub gain: f64,
    /// ∂base/∂radius_i.
    pub d_base_radius: Vector3<f64>,
    /// ∂base/∂angle_i, mm per degree.
    pub d_base_angle: Vector3<f64>,
    /// ∂dir/∂tilt_radial_i, per rad.
    pub d_dir_radial: Vector3<f64>,
    /// ∂dir/∂tilt_tangential_i, per rad.
    pub d_dir_tangential: Vector3<f64>,
}

/// The errors of one tower, units as in [`super::ErrorParams`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TowerErrors {
    pub radius: f64,
    pub angle_deg: f64,
    pub arm: f64,
    pub endstop: f64,
    pub tilt_radial: f64,
    pub tilt_tangential: f64,
    pub scale: f64,
}

/// Why a carriage cannot be placed for an effector position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct OutOfReach {
    /// How much farther than the arm the effector is from the rail, mm (positive).
    pub gap: f64,
}

impl Rail {
    /// The rail of a tower at nominal angle θ (deg), delta radius R, arm L and switch
    /// height A (mm), with errors `e`.
    pub fn new(theta_deg: f64, radius: f64, arm: f64, abs_endstop: f64, e: &TowerErrors) -> Self {
        let (st, ct) = theta_deg.to_radians().sin_cos();
        let (sp, cp) = (theta_deg + e.angle_deg).to_radians().sin_cos();
        let radial = Vector3::new(ct, st, 0.0);
        let tangential = Vector3::new(-st, ct, 0.0);
        let (tr, tt) = (e.tilt_radial.tan(), e.tilt_tangential.tan());
        let v = radial * tr + tangential * tt + Vector3::z();
        let norm = v.norm();
        let dir = v / norm;
        // ∂(v/|v|) = (I − dir dirᵀ) ∂v / |v|; ∂ tan t / ∂t = 1 + tan² t.
        let project = (Matrix3::identity() - dir * dir.transpose()) / norm;
        let rho = radius + e.radius;
        Self {
            base: Vector3::new(rho * cp, rho * sp, 0.0),
            dir,
            switch: abs_endstop + e.endstop,
            arm: arm + e.arm,
            gain: 1.0 + e.scale,
            d_base_radius: Vector3::new(cp, sp, 0.0),
            d_base_angle: Vector3::new(-rho * sp, rho * cp, 0.0) * 1f64.to_radians(),
            d_dir_radial: project * radial * (1.0 + tr * tr),
            d_dir_tangential: project * tangential * (1.0 + tt * tt),
        }
    }

    /// Distance of the carriage from `base` along the rail at command d (mm below the
    /// switch): Aᵢ + endstop_i − (1 + scale_i) d, mm.
    #[inline]
    pub fn travel(&self, d: f64) -> f64 {
        self.switch - self.gain * d
    }

    /// The carriage joint at command d, mm.
    #[inline]
    pub fn carriage(&self, d: f64) -> Vector3<f64> {
        self.base + self.dir * self.travel(d)
    }

    /// The command that puts the carriage at arm's length above `effector`, and the
    /// carriage's joint there (mm): with w = effector − base, the rail distance s solves
    /// |w − s dir|² = L², whose upper root is s = w·dir + sqrt(L² − |w⊥|²), w⊥ = w −
    /// (w·dir) dir (the carriage above the effector); then d = (switch − s)/(1 + scale) and
    /// the joint is base + s dir.
    #[inline]
    pub fn carriage_above(&self, effector: &Vector3<f64>) -> Result<(f64, Vector3<f64>), OutOfReach> {
        let w = effector - self.base;
        let along = w.dot(&self.dir);
        let across = (w - self.dir * along).norm();
        let sq = (self.arm - across) * (self.arm + across);
        if !(sq >= 0.0) {
            return Err(OutOfReach {
                gap: across - self.arm,
            });
        }
        let s = along + sq.sqrt();
        Ok(((self.switch - s) / self.gain, self.base + self.dir * s))
    }

    /// ∂carriage/∂(radius, angle, endstop, tilt_radial, tilt_tangential, scale) at command
    /// d, in that order (mm per unit of each parameter).
    pub fn d_carriage(&self, d: f64) -> [Vector3<f64>; 6] {
        let s = self.travel(d);
        [
            self.d_base_radius,
            self.d_base_angle,
            self.dir,
            self.d_dir_radial * s,
            self.d_dir_tangential * s,
            self.dir * -d,
        ]
    }
}
