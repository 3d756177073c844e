//! What to put in each firmware for a nominal delta geometry.
//!
//! The three firmwares share the model (towers at 210°, 330°, 90° plus trims, the carriage
//! sqrt(L² − dx² − dy²) above the effector) but count the endstops differently:
//! - Klipper: `position_endstop` eᵢ, the effector's z at the centre when carriage i is at
//!   its switch (`delta.py`: Aᵢ = eᵢ + sqrt(Lᵢ² − R²)).
//! - Marlin: `M665 H` the homed height and `M666 X Y Z` adjustments ≤ 0 (M666 refuses
//!   positive ones); after homing, carriage i backs off |adjᵢ| below its switch and is
//!   then declared at H (`homeaxis`, `delta.cpp`): eᵢ = H − adjᵢ, so H = min eᵢ.
//!   `M665 A B C` are per-tower diagonal rod trims (Marlin 2.x).
//! - RepRapFirmware: `M665 H` the homed height and `M666 X Y Z` adjustments, positive up
//!   (`homedCarriageHeights = H + sqrt(L² − R²) + adj`, `LinearDeltaKinematics.cpp`), kept
//!   at zero mean (`NormaliseEndstopAdjustments`): H = mean eᵢ.

use core::fmt::Write;

use pkcal_core::delta::{DEFAULT_TOWER_ANGLES_DEG, Geometry, TOWER_NAMES};

use crate::ExportError;
use crate::klipper::stepper_section;

/// Klipper's SAVE_CONFIG block header (`configfile.py`).
pub const KLIPPER_AUTOSAVE_HEADER: &str = "#*# <---------------------- SAVE_CONFIG ---------------------->\n\
#*# DO NOT EDIT THIS BLOCK OR BELOW. The contents are auto-generated.\n#*#\n";

/// The `[printer]` and `[stepper_a..c]` values as Klipper's SAVE_CONFIG writes them after
/// DELTA_CALIBRATE (`DeltaCalibration.save_state`: `%.6f`, options in the order
/// delta_radius; angle, arm_length, position_endstop), header included.
#[must_use]
pub fn klipper_save_config(geometry: &Geometry) -> String {
    let spec = geometry.spec();
    let mut out = String::from(KLIPPER_AUTOSAVE_HEADER);
    let _ = writeln!(out, "#*# [printer]\n#*# delta_radius = {:.6}", spec.delta_radius);
    for i in 0..3 {
        let _ = writeln!(
            out,
            "#*#\n#*# [{}]\n#*# angle = {:.6}\n#*# arm_length = {:.6}\n#*# position_endstop = {:.6}",
            stepper_section(i),
            spec.tower_angle_deg[i],
            spec.arm_length[i],
            spec.position_endstop[i]
        );
    }
    out
}

/// Tower trims from the defaults 210°, 330°, 90°, degrees in (−180°, 180°].
fn tower_trims(geometry: &Geometry, firmware: &'static str) -> Result<[f64; 3], ExportError> {
    let mut trims = [0.0; 3];
    for i in 0..3 {
        let angle = geometry.spec().tower_angle_deg[i];
        let mut trim = (angle - DEFAULT_TOWER_ANGLES_DEG[i]).rem_euclid(360.0);
        if trim > 180.0 {
            trim -= 360.0;
        }
        if trim.abs() > 90.0 {
            return Err(ExportError::TowerOrder {
                firmware,
                tower: TOWER_NAMES[i],
                angle_deg: angle,
                trim_deg: trim,
            });
        }
        trims[i] = trim;
    }
    Ok(trims)
}

/// Marlin's `M665 L R H [S] X Y Z [A B C]` and `M666 X Y Z` (values to 6 decimals).
/// L is the mean arm and A B C the trims from it (omitted when all arms are equal);
/// S, the segments per second, only when given. Marlin's printable radius is a compile-time
/// setting (`DELTA_PRINTABLE_RADIUS`) and is not exported.
///
/// # Errors
/// [`ExportError::TowerOrder`] when a tower is more than 90° from its default angle.
pub fn marlin(geometry: &Geometry, segments_per_second: Option<f64>) -> Result<String, ExportError> {
    let spec = geometry.spec();
    let [tx, ty, tz] = tower_trims(geometry, "Marlin")?;
    let mean_arm = spec.arm_length.iter().sum::<f64>() / 3.0;
    let height = geometry.max_z();
    let mut out = format!("M665 L{mean_arm:.6} R{:.6} H{height:.6}", spec.delta_radius);
    if let Some(s) = segments_per_second {
        let _ = write!(out, " S{s}");
    }
    let _ = write!(out, " X{tx:.6} Y{ty:.6} Z{tz:.6}");
    if spec.arm_length.iter().any(|l| *l != mean_arm) {
        let [a, b, c] = spec.arm_length.map(|l| l - mean_arm);
        let _ = write!(out, " A{a:.6} B{b:.6} C{c:.6}");
    }
    let [ea, eb, ec] = spec.position_endstop.map(|e| height - e);
    let _ = write!(out, "\nM666 X{ea:.6} Y{eb:.6} Z{ec:.6}\n");
    Ok(out)
}

/// RepRapFirmware's `M665 L R H B X Y Z` (L as `a:b:c`, B the print radius) and
/// `M666 X Y Z A B` (A, B the bed tilt, zero here), values to 6 decimals.
///
/// # Errors
/// [`ExportError::TowerOrder`] when a tower is more than 90° from its default angle.
pub fn reprap_firmware(geometry: &Geometry) -> Result<String, ExportError> {
    let spec = geometry.spec();
    let [tx, ty, tz] = tower_trims(geometry, "RepRapFirmware")?;
    let height = spec.position_endstop.iter().sum::<f64>() / 3.0;
    let [la, lb, lc] = spec.arm_length;
    let [ea, eb, ec] = spec.position_endstop.map(|e| e - height);
    Ok(format!(
        "M665 L{la:.6}:{lb:.6}:{lc:.6} R{:.6} H{height:.6} B{:.6} X{tx:.6} Y{ty:.6} Z{tz:.6}\n\
         M666 X{ea:.6} Y{eb:.6} Z{ec:.6} A0.00 B0.00\n",
        spec.delta_radius, spec.print_radius
    ))
}

/// A firmware that drives linear deltas.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Firmware {
    /// Klipper: the SAVE_CONFIG block.
    Klipper,
    /// Marlin: `M665`/`M666`.
    Marlin,
    /// RepRapFirmware: `M665`/`M666`.
    RepRapFirmware,
}

impl Firmware {
    /// The firmware's comment prefix.
    #[must_use]
    pub fn comment(self) -> &'static str {
        match self {
            Self::Klipper => "#",
            Self::Marlin | Self::RepRapFirmware => ";",
        }
    }

    /// The firmware's name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Klipper => "Klipper",
            Self::Marlin => "Marlin",
            Self::RepRapFirmware => "RepRapFirmware",
        }
    }

    /// The firmware's settings for a nominal geometry.
    ///
    /// # Errors
    /// [`ExportError::TowerOrder`] (Marlin, RepRapFirmware) as [`marlin`] and
    /// [`reprap_firmware`].
    pub fn settings(self, geometry: &Geometry) -> Result<String, ExportError> {
        match self {
            Self::Klipper => Ok(klipper_save_config(geometry)),
            Self::Marlin => marlin(geometry, None),
            Self::RepRapFirmware => reprap_firmware(geometry),
        }
    }
}

/// What to put in the firmware for a real machine. A machine with no errors is written as
/// its geometry; otherwise the firmware model's least-squares fit over the print volume
/// ([`crate::fit_firmware`]) is written, preceded by comments that give the error it
/// leaves (max and RMS over the sample poses, µm) and the nominal geometry's for
/// comparison.
///
/// # Errors
/// [`ExportError`] when the fit fails or the firmware cannot take the fitted towers.
pub fn export_machine(
    real: &pkcal_core::LinearDelta,
    firmware: Firmware,
    options: &crate::FitOptions,
) -> Result<String, ExportError> {
    use pkcal_core::Mechanism;
    let c = firmware.comment();
    if real.is_nominal() {
        let mut out = format!("{c} pkcal: the machine has no errors beyond the firmware's model (exact)\n");
        out.push_str(&firmware.settings(real.geometry())?);
        return Ok(out);
    }
    let fit = crate::fit_firmware(real, options)?;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{c} pkcal: {}'s model fitted by least squares to the real machine (21 error parameters)\n\
         {c} pkcal: minimising position differences over {} poses of the print volume (r <= {:.3} mm, z {:.3}..{:.3} mm)\n\
         {c} pkcal: residual position error: max {:.3} um, rms {:.3} um (the unfitted nominal geometry: max {:.3} um)",
        firmware.name(),
        fit.samples,
        real.geometry().max_xy(),
        real.geometry().min_z(),
        options
            .z_max
            .unwrap_or_else(|| real.geometry().limit_z())
            .min(real.geometry().max_z()),
        fit.max_error_um,
        fit.rms_error_um,
        fit.nominal_max_error_um,
    );
    out.push_str(&firmware.settings(&fit.geometry)?);
    Ok(out)
}
