//! Physical limits of a machine file's values, and pairs of numbers that are exactly two.
//!
//! A finite value can still describe no machine that exists (a link of 10³⁰⁰ mm, a rail
//! tilted by 3 rad): such a file is refused with the key, line, value and limit, so that
//! nothing downstream prints `inf` or writes `null`. The limits are generous for any
//! real scissor machine and keep every computation far from overflow.

use serde::Deserialize;

/// Shortest and longest link, mm.
pub const LINK_LENGTH_MM: [f64; 2] = [1.0, 10_000.0];
/// Largest distance of a stroke end from the rail's origin, mm.
pub const STROKE_END_MM: f64 = 100_000.0;
/// Smallest and largest least link angle, degrees.
pub const MIN_LINK_ANGLE_DEG: [f64; 2] = [0.1, 89.9];
/// Largest length error (offsets h, zero offsets e, link deviations dl) as a share of the
/// link length: a machine built 10 % off is not this machine.
pub const LENGTH_ERROR_SHARE: f64 = 0.1;
/// Largest scale error of a slider (s1, s2), dimensionless: 1 %.
pub const SCALE_ERROR: f64 = 0.01;
/// Largest rail tilt (gamma), rad (about 2.9°).
pub const TILT_RAD: f64 = 0.05;

/// Largest rotation of an instrument frame (a frame file's `rotation`), rad: every planar
/// rotation is one of [−π, π]; a larger angle is a mistake (degrees for radians, a corrupt
/// file) that would only lose precision in sin and cos (1e308 rad has none left).
pub const FRAME_ROTATION_RAD: f64 = std::f64::consts::PI;
/// Largest offset of an instrument frame (`tx`, `ty`), mm: 1 km, far beyond any tracker's
/// range, and far from overflow.
pub const FRAME_OFFSET_MM: f64 = 1e6;

/// Largest σ of an instrument reading or a distance, mm (the CLI's `--noise-um` limit,
/// 10 000 µm): a σ of 1e308 mm made every simulated reading infinite.
pub const MAX_SIGMA_MM: f64 = 10.0;
/// Largest σ of an angle reading, degrees.
pub const MAX_SIGMA_DEG: f64 = 10.0;

/// The largest σ of a reading in `unit`.
#[must_use]
pub fn max_sigma(unit: pkcal_core::kind::Unit) -> f64 {
    use pkcal_core::kind::Unit;
    match unit {
        Unit::Degree => MAX_SIGMA_DEG,
        Unit::Radian => MAX_SIGMA_DEG.to_radians(),
        _ => MAX_SIGMA_MM,
    }
}

/// What is wrong with `sigma`, one σ per pose axis of `axes` (each finite, from 0 to
/// [`max_sigma`] of its unit), or `None`.
pub(crate) fn sigma_problem(axes: &[pkcal_core::kind::Axis], sigma: &[f64]) -> Option<String> {
    let fits = sigma.len() == axes.len()
        && sigma
            .iter()
            .zip(axes)
            .all(|(s, a)| (0.0..=max_sigma(a.unit)).contains(s));
    let limits: Vec<String> = axes
        .iter()
        .map(|a| format!("{} ≤ {} {}", a.name, max_sigma(a.unit), a.unit.symbol()))
        .collect();
    (!fits).then(|| {
        format!(
            "must be {} finite numbers ≥ 0, one per pose axis ({})",
            axes.len(),
            limits.join(", ")
        )
    })
}

/// Checks the geometry's values against the limits above: `Err((key, limit))`.
pub(crate) fn check_geometry(
    link_length: f64,
    stroke: [f64; 2],
    min_link_angle_deg: f64,
) -> Result<(), (&'static str, String)> {
    let [l_min, l_max] = LINK_LENGTH_MM;
    if !(l_min..=l_max).contains(&link_length) {
        return Err(("link_length", format!("must be from {l_min} to {l_max} mm")));
    }
    if stroke.iter().any(|s| !(s.abs() <= STROKE_END_MM)) {
        return Err(("stroke", format!("each end must be within ±{STROKE_END_MM} mm")));
    }
    let [a_min, a_max] = MIN_LINK_ANGLE_DEG;
    if !(a_min..=a_max).contains(&min_link_angle_deg) {
        return Err(("min_link_angle_deg", format!("must be from {a_min}° to {a_max}°")));
    }
    Ok(())
}

/// The limit of error parameter `key` on a machine of link length `l` (mm): its largest
/// magnitude and the words for it.
pub(crate) fn error_limit(key: &str, l: f64) -> (f64, String) {
    match key {
        "s1" | "s2" => (
            SCALE_ERROR,
            format!("a scale error must be within ±{SCALE_ERROR}"),
        ),
        "gamma" => (TILT_RAD, format!("the rail tilt must be within ±{TILT_RAD} rad")),
        _ => {
            let limit = LENGTH_ERROR_SHARE * l;
            (
                limit,
                format!(
                    "must be within ±{limit} mm ({} % of the link length {l} mm)",
                    LENGTH_ERROR_SHARE * 100.0
                ),
            )
        }
    }
}

/// Two numbers, exactly: `[a, b]`. A longer or shorter array is refused (TOML would
/// otherwise read the first two of `[0, 600, 7]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(try_from = "Vec<f64>")]
pub(crate) struct Pair(pub [f64; 2]);

impl TryFrom<Vec<f64>> for Pair {
    type Error = String;

    fn try_from(v: Vec<f64>) -> Result<Self, String> {
        match v.as_slice() {
            &[a, b] => Ok(Pair([a, b])),
            _ => Err(format!("expected exactly 2 numbers `[a, b]`, found {}", v.len())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_are_exactly_two() {
        assert_eq!(Pair::try_from(vec![1.0, 2.0]), Ok(Pair([1.0, 2.0])));
        assert!(
            Pair::try_from(vec![1.0, 2.0, 3.0])
                .expect_err("three")
                .contains("found 3")
        );
        assert!(Pair::try_from(vec![1.0]).is_err());
    }

    #[test]
    fn limits_scale_with_the_link() {
        assert_eq!(error_limit("e1", 200.0).0, 20.0);
        assert_eq!(error_limit("dl_qe", 1000.0).0, 100.0);
        assert_eq!(error_limit("s2", 200.0).0, SCALE_ERROR);
        assert!(check_geometry(200.0, [0.0, 600.0], 5.0).is_ok());
        assert_eq!(
            check_geometry(1e300, [0.0, 600.0], 5.0).map_err(|e| e.0),
            Err("link_length")
        );
        assert_eq!(
            check_geometry(200.0, [-1e200, 600.0], 5.0).map_err(|e| e.0),
            Err("stroke")
        );
        assert_eq!(
            check_geometry(200.0, [0.0, 600.0], 1e-300).map_err(|e| e.0),
            Err("min_link_angle_deg")
        );
    }
}
