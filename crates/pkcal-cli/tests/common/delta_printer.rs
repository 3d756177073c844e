//! The delta printer of the firmware tests: a Klipper config with known values, Klipper's
//! formulas, the real machine with errors, and readers of the files the commands write.

use std::path::Path;

use super::{setup, write};
use pkcal_core::delta::{ErrorParams, Geometry, GeometrySpec, klipper_min_arm_angle_deg};
use pkcal_core::{LinearDelta, Mechanism, Pose};

pub const R: f64 = 133.25;
pub const ANGLES: [f64; 3] = [209.75, 330.4, 90.0];
pub const ARMS: [f64; 3] = [270.1, 269.85, 270.0];
pub const ENDSTOPS: [f64; 3] = [301.2, 300.8, 300.55];
/// rotation_distance 32 / (200 full steps × 16 microsteps); stepper_c: step_distance.
pub const STEP: f64 = 0.01;

pub const CFG: &str = "\
# a delta written for pkcal's tests, in Klipper's printer.cfg format
[stepper_a]
step_pin: PF0
microsteps: 16
rotation_distance: 32
#arm_length: 269.0
#position_endstop: 300

[stepper_b]
step_pin: PF6
microsteps: 16
rotation_distance: 32

[stepper_c]
step_pin: PL3
step_distance: 0.01

[printer]
kinematics: delta
max_velocity: 300
print_radius: 110   ; the bed
#delta_radius: 132

[delta_calibrate]
radius: 100

#*# <---------------------- SAVE_CONFIG ---------------------->
#*# DO NOT EDIT THIS BLOCK OR BELOW. The contents are auto-generated.
#*#
#*# [printer]
#*# delta_radius = 133.250000
#*#
#*# [stepper_a]
#*# angle = 209.750000
#*# arm_length = 270.100000
#*# position_endstop = 301.200000
#*#
#*# [stepper_b]
#*# angle = 330.400000
#*# arm_length = 269.850000
#*# position_endstop = 300.800000
#*#
#*# [stepper_c]
#*# angle = 90.000000
#*# arm_length = 270.000000
#*# position_endstop = 300.550000
#*#
#*# [delta_calibrate]
#*# height0 = 0.0
#*# height0_pos = 30120.5,30080.25,30055
#*# height1 = 0.125
#*# height1_pos = 35100,34000.75,26200
#*# manual_height0 = 0.25
#*# manual_height0_pos = 29000,29500,30500
#*# distance0 = 50.5
#*# distance0_pos1 = 30000,30100,30200
#*# distance0_pos2 = 28000,32000,31000
";

pub fn folder(name: &str) -> std::path::PathBuf {
    let dir = setup("firmware", name);
    write(&dir, "printer.cfg", CFG);
    dir
}

/// The value of `key = ...` in a machine file: one number or a list.
pub fn toml_values(text: &str, key: &str) -> Vec<f64> {
    let line = text
        .lines()
        .find(|l| l.starts_with(&format!("{key} = ")))
        .unwrap_or_else(|| panic!("no {key} in {text}"));
    let value = line
        .split('=')
        .nth(1)
        .expect("value")
        .split('#')
        .next()
        .expect("value");
    value
        .trim()
        .trim_matches(['[', ']'])
        .split(',')
        .map(|v| v.trim().parse().expect("number"))
        .collect()
}

pub fn per_tower(values: &[f64]) -> [f64; 3] {
    match values {
        [v] => [*v; 3],
        [a, b, c] => [*a, *b, *c],
        _ => panic!("{values:?}"),
    }
}

/// Klipper's `kin_delta.c` and `delta.py`: the command (mm below the switch) of tower i.
pub fn klipper_command(i: usize, p: [f64; 3]) -> f64 {
    let (s, c) = ANGLES[i].to_radians().sin_cos();
    let abs_endstop = ENDSTOPS[i] + (ARMS[i].powi(2) - R * R).sqrt();
    let rise = (ARMS[i].powi(2) - (p[0] - R * c).powi(2) - (p[1] - R * s).powi(2)).sqrt();
    abs_endstop - (p[2] + rise)
}

pub fn csv_rows(path: &Path) -> (String, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).expect("written");
    let mut lines = text.lines();
    let header = lines.next().expect("header").to_string();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    (header, rows)
}

pub fn assert_close(got: &[f64], want: &[f64], tol: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}");
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() <= tol, "{what}: {got:?} vs {want:?}");
    }
}

/// The numbers of `#*# key = value` lines, in order.
pub fn block_values(text: &str, key: &str) -> Vec<f64> {
    text.lines()
        .filter_map(|l| l.strip_prefix(&format!("#*# {key} = ")))
        .map(|v| v.parse().expect("number"))
        .collect()
}

/// The number after ` LETTER` on the line starting with `code`.
pub fn word(text: &str, code: &str, letter: char) -> String {
    let line = text.lines().find(|l| l.starts_with(code)).expect("line");
    line.split_whitespace()
        .find_map(|w| w.strip_prefix(letter))
        .unwrap_or_else(|| panic!("no {letter} in {line}"))
        .to_string()
}

pub fn real_errors() -> ErrorParams {
    ErrorParams {
        radius: [0.2, -0.1, 0.15],
        angle_deg: [0.1, -0.2, 0.05],
        arm: [0.1, -0.15, 0.2],
        endstop: [0.8, -0.4, 0.3],
        tilt_radial: [1e-3, -5e-4, 8e-4],
        tilt_tangential: [-7e-4, 1e-3, 2e-4],
        scale: [2e-3, -1e-3, 5e-4],
    }
}

/// The imported machine file with the errors of [`real_errors`].
pub fn real_toml(nominal: &str) -> String {
    let e = real_errors();
    let values = e.to_array();
    nominal
        .lines()
        .map(|l| {
            pkcal_core::delta::PARAM_NAMES
                .iter()
                .position(|n| l.starts_with(&format!("{n} = ")))
                .map_or_else(
                    || l.to_string(),
                    |k| format!("{} = {:?}", pkcal_core::delta::PARAM_NAMES[k], values[k]),
                )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

pub fn real_machine() -> LinearDelta {
    let spec = GeometrySpec {
        delta_radius: R,
        arm_length: ARMS,
        tower_angle_deg: ANGLES,
        position_endstop: ENDSTOPS,
        print_radius: 110.0,
        min_arm_angle_deg: klipper_min_arm_angle_deg(),
        minimum_z_position: 0.0,
    };
    LinearDelta::new(Geometry::new(&spec).expect("valid"), real_errors()).expect("valid")
}

/// Distance from p to the segment a–b, mm.
pub fn to_segment(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let d: [f64; 3] = core::array::from_fn(|i| b[i] - a[i]);
    let len2: f64 = d.iter().map(|x| x * x).sum();
    let t = if len2 == 0.0 {
        0.0
    } else {
        ((0..3).map(|i| (p[i] - a[i]) * d[i]).sum::<f64>() / len2).clamp(0.0, 1.0)
    };
    (0..3)
        .map(|i| (p[i] - a[i] - t * d[i]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// A linear-delta machine file parsed as the CLI parses it.
pub fn delta_file(dir: &Path, file: &str) -> LinearDelta {
    let text = std::fs::read_to_string(dir.join(file)).expect("read");
    match pkcal_io::machine_file::parse_any_machine(file, &text).expect("parses") {
        pkcal_core::AnyMachine::LinearDelta(d) => d,
        other => panic!("{file} is a {}", other.info().name),
    }
}

/// The told XYZ of every written move (absolute, no G92 on the axes here).
pub fn told_points(text: &str) -> Vec<[f64; 3]> {
    text.lines()
        .filter(|l| l.starts_with("G1 X") || l.starts_with("G0 X"))
        .map(|l| ['X', 'Y', 'Z'].map(|c| word(l, "G", c).parse().expect("number")))
        .collect()
}

/// A warped bed (mm) under the real delta: a bowl and a tilt of tens of µm.
pub fn bed(x: f64, y: f64) -> f64 {
    0.03 * ((x / 60.0).powi(2) + (y / 60.0).powi(2)) + 1e-4 * x - 0.012 * (x * y / 3600.0)
}

/// Probe rows `a,b,c,z` on the real delta: the nozzle touching the warped bed at each
/// point of a 7×7 grid over ±60 mm, the probe reporting z = 0 (the flat bed it assumes).
pub fn probe_rows(real: &LinearDelta, shift: Option<(usize, f64)>) -> String {
    let mut csv = String::from("a,b,c,z\n");
    for k in 0..49 {
        let (i, j) = (k % 7, k / 7);
        let mut x = -60.0 + 20.0 * i as f64;
        if shift.is_some_and(|(at, _)| at == k) {
            x += shift.map_or(0.0, |(_, by)| by);
        }
        let y = -60.0 + 20.0 * j as f64;
        let q = real
            .inverse(&Pose::<3>::from([x, y, bed(x, y)]))
            .expect("reachable");
        csv.push_str(&format!("{:?},{:?},{:?},0\n", q[0], q[1], q[2]));
    }
    csv
}

pub const PROGRAM: &str = "\
; a small print
G28
G90
M82
G92 E0
G1 Z0.3 F3000
G1 X40 Y0 E1.5 F1800 ; first line
G1 X-20 Y34.6 Z0.5 E3
M104 S205
G1 X-20 Y-34.6 E4.5
G0 X0 Y0 Z10
";
