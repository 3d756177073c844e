//! Klipper's own fit, on pkcal's engine: DELTA_CALIBRATE's and DELTA_ANALYZE's objective
//! and parameters (`klippy/extras/delta_calibrate.py`, `calculate_params`), so that a fit
//! of the same parameters on the same stored data can be checked against the firmware.
//!
//! Klipper minimises, by coordinate descent,
//! `z_weight · Σ (z − heightₙ)² + Σ (|p₁ − p₂| − distanceₙ)²` over the probe heights
//! (`manual_heightN` first, then `heightN`) and the DELTA_ANALYZE distances, z being the
//! effector's height at the stored stable position. `z_weight` is 1 without distances and
//! `len(distances) / (0.5 · len(heights))` with them, where only the probed `heightN`
//! records are counted (not the manual ones). As σ-weighted residuals (r/σ)² this is a
//! probe σ of `1/√z_weight` mm and a distance σ of 1 mm: pkcal's χ² at those σ *is*
//! Klipper's objective. The free parameters are Klipper's: one delta radius (pkcal's
//! `radius_a..c` tied), `angle_a`, `angle_b`, `endstop_a..c`, and with distances
//! `arm_a..c`; the rest (tilts, scales, `angle_c`) stay at zero as in Klipper's model.

use pkcal_calib::ident::{IdentOptions, Observation};
use pkcal_core::delta::{Geometry, GeometrySpec};
use pkcal_core::{Command, Kind, LinearDelta, Mechanism, Pose};

use crate::ExportError;
use crate::klipper::KlipperDelta;

/// DELTA_ANALYZE's `MEASURE_WEIGHT`: how much a distance counts against a probe height.
pub const MEASURE_WEIGHT: f64 = 0.5;

/// Klipper's weights for a data set, and the σ that give them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KlipperWeights {
    /// The factor on the squared height errors (dimensionless).
    pub z_weight: f64,
    /// The probe σ giving that weight, mm: `1/√z_weight`.
    pub probe_sigma_mm: f64,
    /// The distance σ, mm: 1 (Klipper weighs the squared distance errors by 1).
    pub distance_sigma_mm: f64,
}

impl KlipperWeights {
    /// The weights of `probes` probed heights (`heightN`, manual heights not counted) and
    /// `distances` distances; with no probe heights the weight is Klipper's 1.
    #[must_use]
    pub fn of(probes: usize, distances: usize) -> Self {
        let z_weight = if distances > 0 && probes > 0 {
            distances as f64 / (MEASURE_WEIGHT * probes as f64)
        } else {
            1.0
        };
        Self {
            z_weight,
            probe_sigma_mm: 1.0 / z_weight.sqrt(),
            distance_sigma_mm: 1.0,
        }
    }
}

/// The stored records of `printer` as observations with Klipper's weights: every manual
/// and probed height a partial pose (z only), every distance a distance.
#[must_use]
pub fn klipper_observations(printer: &KlipperDelta) -> Vec<Observation<3, 3>> {
    let w = KlipperWeights::of(printer.probes.len(), printer.distances.len());
    let heights = printer.manual_heights.iter().chain(&printer.probes);
    let mut out: Vec<Observation<3, 3>> = heights
        .map(|r| {
            Observation::partial_pose(
                Command::<3>::from(r.command),
                Pose::<3>::new(0.0, 0.0, r.height),
                &[2],
                w.probe_sigma_mm,
            )
        })
        .collect();
    out.extend(printer.distances.iter().map(|d| Observation::Distance {
        from: Command::<3>::from(d.command[0]),
        to: Command::<3>::from(d.command[1]),
        distance: d.distance,
        sigma: w.distance_sigma_mm,
    }));
    out
}

/// The parameters Klipper fits: radius (tied), `angle_a`, `angle_b`, `endstop_a..c`, and
/// with `extended` (DELTA_ANALYZE's distances) `arm_a..c`; nothing else moves.
#[must_use]
pub fn klipper_fit_options(extended: bool) -> IdentOptions {
    let mut free = vec![
        "radius_a",
        "radius_b",
        "radius_c",
        "angle_a",
        "angle_b",
        "endstop_a",
        "endstop_b",
        "endstop_c",
    ];
    if extended {
        free.extend(["arm_a", "arm_b", "arm_c"]);
    }
    IdentOptions {
        free: Some(free.iter().map(|s| (*s).to_owned()).collect()),
        tie: vec![vec!["radius_a".into(), "radius_b".into(), "radius_c".into()]],
        ..IdentOptions::default()
    }
}

/// The Klipper geometry (SAVE_CONFIG's values) of a machine whose errors Klipper's model
/// represents: one radius error, angle, arm and endstop errors, no tilt or scale. The
/// switch height is kept: Klipper's `position_endstop` eᵢ = Aᵢ + endstop_i − sqrt(Lᵢ² − R²)
/// with the new arm Lᵢ and radius R.
///
/// # Errors
/// [`ExportError::Fit`] when the machine has tilt or scale errors or unequal radius errors
/// (beyond Klipper's model: use [`crate::fit_firmware`]), or the values are not a valid
/// geometry.
pub fn klipper_geometry(machine: &LinearDelta) -> Result<Geometry, ExportError> {
    let names = LinearDelta::INFO.params;
    let p = machine.params();
    let value = |name: &str| names.iter().position(|q| q.name == name).map_or(0.0, |i| p[i]);
    let beyond: Vec<&str> = names
        .iter()
        .zip(&p)
        .filter(|(q, v)| (q.name.starts_with("tilt") || q.name.starts_with("scale")) && **v != 0.0)
        .map(|(q, _)| q.name)
        .collect();
    let radius = value("radius_a");
    if !beyond.is_empty() || value("radius_b") != radius || value("radius_c") != radius {
        return Err(ExportError::Fit {
            reason: format!(
                "Klipper's model has one delta radius and no rail tilt or carriage scale; this machine has {} (use the firmware fit)",
                if beyond.is_empty() {
                    "unequal radius errors".to_owned()
                } else {
                    beyond.join(", ")
                }
            ),
        });
    }
    let nominal = machine.geometry();
    let base = nominal.spec();
    let r = base.delta_radius + radius;
    let tower = |i: usize, what: &str| value(&format!("{what}_{}", ['a', 'b', 'c'][i]));
    let arm: [f64; 3] = core::array::from_fn(|i| base.arm_length[i] + tower(i, "arm"));
    let spec = GeometrySpec {
        delta_radius: r,
        tower_angle_deg: core::array::from_fn(|i| base.tower_angle_deg[i] + tower(i, "angle")),
        arm_length: arm,
        position_endstop: core::array::from_fn(|i| {
            nominal.abs_endstop()[i] + tower(i, "endstop") - (arm[i] * arm[i] - r * r).sqrt()
        }),
        ..*base
    };
    Geometry::new(&spec).map_err(|e| ExportError::Fit {
        reason: format!("the Klipper geometry is invalid: {e}"),
    })
}
