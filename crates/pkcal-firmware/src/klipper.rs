//! A Klipper `printer.cfg` with `kinematics: delta` and its SAVE_CONFIG
//! `[delta_calibrate]` records, typed (`klippy/kinematics/delta.py`,
//! `klippy/extras/delta_calibrate.py`, `klippy/stepper.py`).

use pkcal_core::delta::{
    COMMAND_TOLERANCE, DEFAULT_TOWER_ANGLES_DEG, Geometry, GeometrySpec, klipper_min_arm_angle_deg,
};
use pkcal_core::{Command, LinearDelta, Mechanism};

use crate::ConfigError;
use crate::config::{ConfigValue, KlipperConfig};

const STEPPERS: [&str; 3] = ["stepper_a", "stepper_b", "stepper_c"];

/// A probe height that DELTA_CALIBRATE stored: `heightN` (or `manual_heightN`) and the
/// stable position `heightN_pos` where the probe triggered.
#[derive(Debug, Clone, PartialEq)]
pub struct ProbeRecord {
    /// N, as in the file.
    pub index: usize,
    /// 1-based line of the `_pos` option.
    pub line: usize,
    /// The z the probe reported there (`heightN`: the probe's z offset), mm.
    pub height: f64,
    /// The stable position: steps below each endstop (towers a, b, c).
    pub steps: [f64; 3],
    /// The carriage commands: steps × step distance, mm below each endstop.
    pub command: [f64; 3],
}

/// A distance that DELTA_ANALYZE stored: `distanceN` between the stable positions
/// `distanceN_pos1` and `distanceN_pos2`.
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceRecord {
    /// N, as in the file.
    pub index: usize,
    /// 1-based line of the `distanceN` option.
    pub line: usize,
    /// The measured distance, mm.
    pub distance: f64,
    /// The two stable positions, steps.
    pub steps: [[f64; 3]; 2],
    /// The two carriage commands, mm below each endstop.
    pub command: [[f64; 3]; 2],
}

/// What a delta's `printer.cfg` says: the nominal geometry Klipper computes with, the step
/// distances, and the stored calibration data.
#[derive(Debug, Clone, PartialEq)]
pub struct KlipperDelta {
    /// The geometry, validated by [`Geometry::new`]; `min_arm_angle_deg` is Klipper's
    /// implicit [`klipper_min_arm_angle_deg`].
    pub geometry: GeometrySpec,
    /// mm per step of towers a, b, c: `step_distance`, or `rotation_distance /
    /// (full_steps_per_rotation × microsteps × gear_ratio)`.
    pub step_distance: [f64; 3],
    /// `[delta_calibrate] radius`, the probed radius, mm (absent without the section).
    pub probe_radius: Option<f64>,
    /// `heightN` records, in order.
    pub probes: Vec<ProbeRecord>,
    /// `manual_heightN` records, in order.
    pub manual_heights: Vec<ProbeRecord>,
    /// `distanceN` records, in order.
    pub distances: Vec<DistanceRecord>,
}

/// Reads a delta's geometry, step distances and stored calibration data from the text
/// of a `printer.cfg` (SAVE_CONFIG block included). As Klipper does, records are read
/// from index 0 up to the first missing index.
///
/// # Errors
/// [`ConfigError`] naming the line and the value: not a delta, a malformed or out-of-range
/// value, a missing required option, an invalid geometry, two identical positions for a
/// distance.
pub fn parse_klipper_delta(text: &str) -> Result<KlipperDelta, ConfigError> {
    let config = KlipperConfig::parse(text)?;
    check_kinematics(&config)?;
    let geometry = read_geometry(&config)?;
    let step_distance = read_step_distances(&config)?;
    let records = Records {
        config: &config,
        step_distance,
        model: Geometry::new(&geometry)
            .map(LinearDelta::nominal)
            .map_err(|source| invalid_geometry(&config, source))?,
    };
    let (probes, manual_heights) = (records.probes("height")?, records.probes("manual_height")?);
    Ok(KlipperDelta {
        geometry,
        step_distance,
        probe_radius: optional_float(&config, "delta_calibrate", "radius", Range::Positive)?,
        probes,
        manual_heights,
        distances: records.distances()?,
    })
}

fn check_kinematics(config: &KlipperConfig) -> Result<(), ConfigError> {
    let value = required(config, "printer", "kinematics")?;
    if value.value.trim().eq_ignore_ascii_case("delta") {
        Ok(())
    } else {
        Err(ConfigError::NotADelta {
            line: value.line,
            value: value.value.clone(),
        })
    }
}

#[derive(Clone, Copy)]
enum Range {
    Any,
    Positive,
}

fn parse_float(v: &ConfigValue, section: &str, key: &str, range: Range) -> Result<f64, ConfigError> {
    let malformed = |expected: &str| ConfigError::Malformed {
        line: v.line,
        section: section.into(),
        key: key.into(),
        value: v.value.clone(),
        expected: expected.into(),
    };
    let x: f64 = v.value.trim().parse().map_err(|_| malformed("is not a number"))?;
    if !x.is_finite() {
        return Err(malformed("is not a finite number"));
    }
    match range {
        Range::Positive if !(x > 0.0) => Err(malformed("must be positive")),
        _ => Ok(x),
    }
}

fn required<'c>(config: &'c KlipperConfig, section: &str, key: &str) -> Result<&'c ConfigValue, ConfigError> {
    config.get(section, key).ok_or_else(|| ConfigError::Missing {
        section: section.into(),
        key: key.into(),
        section_line: config.section(section).map(|s| s.line),
    })
}

fn optional_float(
    config: &KlipperConfig,
    section: &str,
    key: &str,
    range: Range,
) -> Result<Option<f64>, ConfigError> {
    config
        .get(section, key)
        .map(|v| parse_float(v, section, key, range))
        .transpose()
}

fn required_float(
    config: &KlipperConfig,
    section: &str,
    key: &str,
    range: Range,
) -> Result<f64, ConfigError> {
    parse_float(required(config, section, key)?, section, key, range)
}

/// A per-tower option: stepper_b and stepper_c default to stepper_a's value.
fn tower_floats(config: &KlipperConfig, key: &str, first: f64) -> Result<[f64; 3], ConfigError> {
    let mut out = [first; 3];
    for (i, stepper) in STEPPERS.iter().enumerate().skip(1) {
        out[i] = optional_float(config, stepper, key, Range::Any)?.unwrap_or(first);
    }
    Ok(out)
}

fn read_geometry(config: &KlipperConfig) -> Result<GeometrySpec, ConfigError> {
    let delta_radius = required_float(config, "printer", "delta_radius", Range::Positive)?;
    // Klipper before 2019 read one `delta_arm_length` in [printer].
    let arm_a = match optional_float(config, "printer", "delta_arm_length", Range::Positive)? {
        Some(legacy) if config.get("stepper_a", "arm_length").is_none() => legacy,
        _ => required_float(config, "stepper_a", "arm_length", Range::Positive)?,
    };
    let endstop_a = required_float(config, "stepper_a", "position_endstop", Range::Any)?;
    let mut angles = DEFAULT_TOWER_ANGLES_DEG;
    for (i, stepper) in STEPPERS.iter().enumerate() {
        angles[i] = optional_float(config, stepper, "angle", Range::Any)?.unwrap_or(angles[i]);
    }
    let spec = GeometrySpec {
        delta_radius,
        arm_length: tower_floats(config, "arm_length", arm_a)?,
        tower_angle_deg: angles,
        position_endstop: tower_floats(config, "position_endstop", endstop_a)?,
        print_radius: optional_float(config, "printer", "print_radius", Range::Positive)?
            .unwrap_or(delta_radius),
        min_arm_angle_deg: klipper_min_arm_angle_deg(),
        minimum_z_position: optional_float(config, "printer", "minimum_z_position", Range::Any)?
            .unwrap_or(0.0),
    };
    Geometry::new(&spec).map_err(|source| invalid_geometry(config, source))?;
    Ok(spec)
}

/// Where a geometry key is set in the file: the first tower option, or [printer].
fn invalid_geometry(config: &KlipperConfig, source: pkcal_core::InvalidModel) -> ConfigError {
    let (sections, key): (&[&str], &str) = match source.key {
        "arm_length" => (&STEPPERS, "arm_length"),
        "position_endstop" => (&STEPPERS, "position_endstop"),
        "tower_angle_deg" => (&STEPPERS, "angle"),
        other => (&["printer"], other),
    };
    let found = sections
        .iter()
        .find_map(|s| config.get(s, key).map(|v| (*s, v.line)));
    let printer_line = config.section("printer").map_or(0, |s| s.line);
    let (section, line) = found.unwrap_or(("printer", printer_line));
    ConfigError::Invalid {
        line,
        section: section.into(),
        key: key.into(),
        source,
    }
}

fn read_step_distances(config: &KlipperConfig) -> Result<[f64; 3], ConfigError> {
    let mut out = [0.0; 3];
    for (i, stepper) in STEPPERS.iter().enumerate() {
        let (d, key) = match optional_float(config, stepper, "step_distance", Range::Positive)? {
            Some(d) => {
                agrees_with_rotation(config, stepper, d)?;
                (d, "step_distance")
            }
            None => (rotation_step_distance(config, stepper)?, "rotation_distance"),
        };
        // A subnormal rotation_distance (1e-320) divides to 0: every command would be 0.
        if !d.is_normal() {
            let v = required(config, stepper, key)?;
            return Err(malformed(
                v,
                stepper,
                key,
                &format!(
                    "gives a step distance of {d:e} mm, below the smallest normal number {:e}",
                    f64::MIN_POSITIVE
                ),
            ));
        }
        out[i] = d;
    }
    Ok(out)
}

/// A `step_distance` given beside a `rotation_distance` must be the step distance that
/// one gives (to 1e-9 relative): two different values leave the commands ambiguous.
fn agrees_with_rotation(config: &KlipperConfig, stepper: &str, step: f64) -> Result<(), ConfigError> {
    if config.get(stepper, "rotation_distance").is_none() {
        return Ok(());
    }
    let rotation = rotation_step_distance(config, stepper)?;
    if (step - rotation).abs() <= 1e-9 * rotation {
        return Ok(());
    }
    let v = required(config, stepper, "step_distance")?;
    Err(malformed(
        v,
        stepper,
        "step_distance",
        &format!("contradicts rotation_distance, which gives {rotation} mm per step: give one of them"),
    ))
}

/// Klipper's `stepper.parse_step_distance`: rotation_distance / (full_steps × microsteps ×
/// gear ratio), with `full_steps_per_rotation` 200 by default and a multiple of 4.
fn rotation_step_distance(config: &KlipperConfig, stepper: &str) -> Result<f64, ConfigError> {
    let rotation = required_float(config, stepper, "rotation_distance", Range::Positive)?;
    let microsteps = required_integer(config, stepper, "microsteps")?;
    let full_steps = match config.get(stepper, "full_steps_per_rotation") {
        Some(v) => integer(v, stepper, "full_steps_per_rotation")?,
        None => 200,
    };
    if full_steps % 4 != 0 {
        let v = required(config, stepper, "full_steps_per_rotation")?;
        return Err(malformed(
            v,
            stepper,
            "full_steps_per_rotation",
            "must be a multiple of 4",
        ));
    }
    let gearing = match config.get(stepper, "gear_ratio") {
        Some(v) => gear_ratio(v, stepper)?,
        None => 1.0,
    };
    Ok(rotation / (f64::from(full_steps) * f64::from(microsteps) * gearing))
}

fn malformed(v: &ConfigValue, section: &str, key: &str, expected: &str) -> ConfigError {
    ConfigError::Malformed {
        line: v.line,
        section: section.into(),
        key: key.into(),
        value: v.value.clone(),
        expected: expected.into(),
    }
}

fn integer(v: &ConfigValue, section: &str, key: &str) -> Result<u32, ConfigError> {
    match v.value.trim().parse::<u32>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(malformed(v, section, key, "must be a positive integer")),
    }
}

fn required_integer(config: &KlipperConfig, section: &str, key: &str) -> Result<u32, ConfigError> {
    integer(required(config, section, key)?, section, key)
}

/// `gear_ratio: 80:16, 60:16` → (80/16)·(60/16).
fn gear_ratio(v: &ConfigValue, section: &str) -> Result<f64, ConfigError> {
    let bad = || {
        malformed(
            v,
            section,
            "gear_ratio",
            "must be `a:b` pairs of positive numbers, comma-separated",
        )
    };
    let mut ratio = 1.0;
    for pair in v.value.split(',') {
        let (a, b) = pair.split_once(':').ok_or_else(bad)?;
        let (a, b): (f64, f64) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        if !(a > 0.0 && b > 0.0 && a.is_finite() && b.is_finite()) {
            return Err(bad());
        }
        ratio *= a / b;
    }
    Ok(ratio)
}

/// A stable position `a,b,c` (steps), as `delta_calibrate.load_config_stable` reads it.
fn stable_position(v: &ConfigValue, key: &str) -> Result<[f64; 3], ConfigError> {
    let bad = || {
        malformed(
            v,
            "delta_calibrate",
            key,
            "must be three comma-separated step counts",
        )
    };
    let parts: Vec<&str> = v.value.split(',').collect();
    let [a, b, c] = parts.as_slice() else {
        return Err(bad());
    };
    let mut out = [0.0; 3];
    for (slot, text) in out.iter_mut().zip([a, b, c]) {
        *slot = text
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(bad)?;
    }
    Ok(out)
}

fn to_command(steps: [f64; 3], step_distance: &[f64; 3]) -> [f64; 3] {
    core::array::from_fn(|i| steps[i] * step_distance[i])
}

/// What the SAVE_CONFIG records are read with: the config, the step distances and the
/// config's own (nominal) machine, which every stored position must assemble on.
struct Records<'c> {
    config: &'c KlipperConfig,
    step_distance: [f64; 3],
    model: LinearDelta,
}

impl Records<'_> {
    /// The carriage commands of a stable position, refused (naming the option) when the
    /// config's own machine cannot be there: a carriage beyond its travel (above its
    /// switch, or below the lowest point the arms allow: a position of 10^308 steps, say),
    /// arms that do not meet, or a meeting point that is not finite.
    fn command(&self, steps: [f64; 3], v: &ConfigValue, key: &str) -> Result<[f64; 3], ConfigError> {
        let command = to_command(steps, &self.step_distance);
        let q = Command::<3>::from(command);
        if let Err(e) = self.model.geometry().check_travel(&q, COMMAND_TOLERANCE) {
            return Err(unplaceable(v, key, &command, &e.to_string()));
        }
        match self.model.ideal_forward(&q) {
            Ok(p) if p.iter().all(|x| x.is_finite()) => Ok(command),
            Ok(_) => Err(unplaceable(
                v,
                key,
                &command,
                "the effector is not a finite point",
            )),
            Err(e) => Err(unplaceable(v, key, &command, &e.to_string())),
        }
    }

    fn probes(&self, prefix: &str) -> Result<Vec<ProbeRecord>, ConfigError> {
        let mut out = Vec::new();
        for index in 0.. {
            let key = format!("{prefix}{index}");
            let Some(height) = optional_float(self.config, "delta_calibrate", &key, Range::Any)? else {
                break;
            };
            let pos_key = format!("{key}_pos");
            let pos = required(self.config, "delta_calibrate", &pos_key)?;
            let steps = stable_position(pos, &pos_key)?;
            out.push(ProbeRecord {
                index,
                line: pos.line,
                height,
                steps,
                command: self.command(steps, pos, &pos_key)?,
            });
        }
        Ok(out)
    }

    fn distances(&self) -> Result<Vec<DistanceRecord>, ConfigError> {
        let mut out = Vec::new();
        for index in 0.. {
            let key = format!("distance{index}");
            let Some(value) = self.config.get("delta_calibrate", &key) else {
                break;
            };
            let distance = parse_float(value, "delta_calibrate", &key, Range::Positive)?;
            let (mut steps, mut command) = ([[0.0; 3]; 2], [[0.0; 3]; 2]);
            for k in 0..2 {
                let pos_key = format!("{key}_pos{}", k + 1);
                let pos = required(self.config, "delta_calibrate", &pos_key)?;
                steps[k] = stable_position(pos, &pos_key)?;
                command[k] = self.command(steps[k], pos, &pos_key)?;
            }
            if steps[0] == steps[1] {
                return Err(malformed(
                    value,
                    "delta_calibrate",
                    &key,
                    "is measured between two identical positions",
                ));
            }
            out.push(DistanceRecord {
                index,
                line: value.line,
                distance,
                steps,
                command,
            });
        }
        Ok(out)
    }
}

fn unplaceable(v: &ConfigValue, key: &str, command: &[f64; 3], why: &str) -> ConfigError {
    let [a, b, c] = command;
    malformed(
        v,
        "delta_calibrate",
        key,
        &format!(
            "puts the carriages {a:e}, {b:e}, {c:e} mm below their switches, where the config's delta cannot be: {why}"
        ),
    )
}

/// The name of tower i's Klipper section (`stepper_a`, ...).
#[must_use]
pub fn stepper_section(i: usize) -> &'static str {
    STEPPERS[i % 3]
}
