//! `pkcal import klipper`, `pkcal export klipper|marlin|rrf` and `pkcal gcode`: a Klipper
//! config written here (expected values computed independently: Klipper's formulas, steps
//! × step distance), the export round trip, a G-code rewrite checked against the library
//! and against the real machine driven by Klipper's own inverse kinematics, bad input and
//! output safety.

mod common;

use std::path::Path;

use common::{ok, pkcal, refused, setup, write};
use pkcal_core::delta::{ErrorParams, Geometry, GeometrySpec, klipper_min_arm_angle_deg};
use pkcal_core::{Command, LinearDelta, Mechanism, Pose};

const R: f64 = 133.25;
const ANGLES: [f64; 3] = [209.75, 330.4, 90.0];
const ARMS: [f64; 3] = [270.1, 269.85, 270.0];
const ENDSTOPS: [f64; 3] = [301.2, 300.8, 300.55];
/// rotation_distance 32 / (200 full steps × 16 microsteps); stepper_c: step_distance.
const STEP: f64 = 0.01;

const CFG: &str = "\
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

fn folder(name: &str) -> std::path::PathBuf {
    let dir = setup("firmware", name);
    write(&dir, "printer.cfg", CFG);
    dir
}

/// The value of `key = ...` in a machine file: one number or a list.
fn toml_values(text: &str, key: &str) -> Vec<f64> {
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

fn per_tower(values: &[f64]) -> [f64; 3] {
    match values {
        [v] => [*v; 3],
        [a, b, c] => [*a, *b, *c],
        _ => panic!("{values:?}"),
    }
}

/// Klipper's `kin_delta.c` and `delta.py`: the command (mm below the switch) of tower i.
fn klipper_command(i: usize, p: [f64; 3]) -> f64 {
    let (s, c) = ANGLES[i].to_radians().sin_cos();
    let abs_endstop = ENDSTOPS[i] + (ARMS[i].powi(2) - R * R).sqrt();
    let rise = (ARMS[i].powi(2) - (p[0] - R * c).powi(2) - (p[1] - R * s).powi(2)).sqrt();
    abs_endstop - (p[2] + rise)
}

fn csv_rows(path: &Path) -> (String, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).expect("written");
    let mut lines = text.lines();
    let header = lines.next().expect("header").to_string();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    (header, rows)
}

fn assert_close(got: &[f64], want: &[f64], tol: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}");
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() <= tol, "{what}: {got:?} vs {want:?}");
    }
}

#[test]
fn import_writes_the_geometry_and_the_stored_records() {
    let dir = folder("import");
    ok(&dir, &["import", "klipper", "printer.cfg", "-o", "delta.toml"]);
    let toml = std::fs::read_to_string(dir.join("delta.toml")).expect("written");
    assert!(toml.contains("kind = \"linear-delta\""), "{toml}");
    assert_close(&toml_values(&toml, "delta_radius"), &[R], 0.0, "R");
    assert_close(&per_tower(&toml_values(&toml, "arm_length")), &ARMS, 0.0, "arms");
    assert_close(&toml_values(&toml, "tower_angle_deg"), &ANGLES, 0.0, "angles");
    assert_close(
        &per_tower(&toml_values(&toml, "position_endstop")),
        &ENDSTOPS,
        0.0,
        "endstops",
    );
    assert_close(&toml_values(&toml, "print_radius"), &[110.0], 0.0, "print radius");
    // The machine computes as Klipper does.
    let p = [20.0, -35.0, 10.0];
    let ik: serde_json::Value = serde_json::from_str(&ok(
        &dir,
        &["ik", "20", "-35", "10", "--machine", "delta.toml", "--json"],
    ))
    .expect("json");
    for (i, axis) in ["a", "b", "c"].into_iter().enumerate() {
        let got = ik[axis].as_f64().expect("number");
        assert!((got - klipper_command(i, p)).abs() < 1e-9, "{axis}: {got}");
    }
    let (header, probes) = csv_rows(&dir.join("delta.probes.csv"));
    assert_eq!(header, "a,b,c,z");
    let want = [
        [30120.5, 30080.25, 30055.0, 0.0],
        [35100.0, 34000.75, 26200.0, 0.125],
    ];
    assert_eq!(probes.len(), 2);
    for (row, w) in probes.iter().zip(want) {
        assert_close(row, &[w[0] * STEP, w[1] * STEP, w[2] * STEP, w[3]], 1e-9, "probe");
    }
    let (_, manual) = csv_rows(&dir.join("delta.manual-probes.csv"));
    assert_close(&manual[0], &[290.0, 295.0, 305.0, 0.25], 1e-9, "manual");
    let (header, distances) = csv_rows(&dir.join("delta.distances.csv"));
    assert_eq!(header, "a1,b1,c1,a2,b2,c2,distance");
    assert_close(
        &distances[0],
        &[300.0, 301.0, 302.0, 280.0, 320.0, 310.0, 50.5],
        1e-9,
        "distance",
    );
    // Without -o: the machine file on standard output, the same text.
    assert_eq!(ok(&dir, &["import", "klipper", "printer.cfg"]), toml);
}

/// The numbers of `#*# key = value` lines, in order.
fn block_values(text: &str, key: &str) -> Vec<f64> {
    text.lines()
        .filter_map(|l| l.strip_prefix(&format!("#*# {key} = ")))
        .map(|v| v.parse().expect("number"))
        .collect()
}

/// The number after ` LETTER` on the line starting with `code`.
fn word(text: &str, code: &str, letter: char) -> String {
    let line = text.lines().find(|l| l.starts_with(code)).expect("line");
    line.split_whitespace()
        .find_map(|w| w.strip_prefix(letter))
        .unwrap_or_else(|| panic!("no {letter} in {line}"))
        .to_string()
}

#[test]
fn export_gives_back_the_imported_numbers() {
    let dir = folder("export");
    ok(&dir, &["import", "klipper", "printer.cfg", "-o", "delta.toml"]);
    let klipper = ok(&dir, &["export", "klipper", "--machine", "delta.toml"]);
    assert!(klipper.contains("(exact)"), "{klipper}");
    assert_close(&block_values(&klipper, "delta_radius"), &[R], 1e-9, "R");
    assert_close(&block_values(&klipper, "angle"), &ANGLES, 1e-9, "angles");
    assert_close(&block_values(&klipper, "arm_length"), &ARMS, 1e-9, "arms");
    assert_close(
        &block_values(&klipper, "position_endstop"),
        &ENDSTOPS,
        1e-9,
        "endstops",
    );
    // Marlin: H is the lowest endstop, M666 the (non-positive) differences; arm trims from
    // the mean.
    let marlin = ok(&dir, &["export", "marlin", "--machine", "delta.toml"]);
    let mean = ARMS.iter().sum::<f64>() / 3.0;
    assert_eq!(word(&marlin, "M665", 'L'), format!("{mean:.6}"));
    assert_eq!(word(&marlin, "M665", 'H'), "300.550000");
    assert_eq!(word(&marlin, "M665", 'X'), "-0.250000");
    assert_eq!(word(&marlin, "M666", 'X'), "-0.650000");
    assert_eq!(word(&marlin, "M665", 'A'), format!("{:.6}", ARMS[0] - mean));
    // RepRapFirmware: H the mean endstop, per-tower arms.
    let rrf = ok(&dir, &["export", "rrf", "--machine", "delta.toml"]);
    let h = ENDSTOPS.iter().sum::<f64>() / 3.0;
    assert_eq!(word(&rrf, "M665", 'L'), "270.100000:269.850000:270.000000");
    assert_eq!(word(&rrf, "M665", 'H'), format!("{h:.6}"));
    assert_eq!(word(&rrf, "M666", 'Y'), format!("{:.6}", ENDSTOPS[1] - h));
    // Re-imported from its own SAVE_CONFIG block: the same machine file.
    let body = CFG.split("#*# <").next().expect("body");
    write(
        &dir,
        "again.cfg",
        &format!(
            "{body}{}",
            klipper
                .lines()
                .filter(|l| l.starts_with("#*#"))
                .collect::<Vec<_>>()
                .join("\n")
        ),
    );
    ok(&dir, &["import", "klipper", "again.cfg", "-o", "again.toml"]);
    let (a, b) = (
        std::fs::read_to_string(dir.join("again.toml")).expect("written"),
        std::fs::read_to_string(dir.join("delta.toml")).expect("written"),
    );
    let strip = |t: &str| t.lines().skip(1).collect::<Vec<_>>().join("\n");
    assert_eq!(strip(&a), strip(&b));
}

fn real_errors() -> ErrorParams {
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
fn real_toml(nominal: &str) -> String {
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

fn real_machine() -> LinearDelta {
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

const PROGRAM: &str = "\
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

/// Distance from p to the segment a–b, mm.
fn to_segment(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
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

#[test]
fn gcode_is_rewritten_so_that_the_real_machine_follows_the_program() {
    let dir = folder("gcode");
    ok(&dir, &["import", "klipper", "printer.cfg", "-o", "delta.toml"]);
    let nominal = std::fs::read_to_string(dir.join("delta.toml")).expect("written");
    write(&dir, "real.toml", &real_toml(&nominal));
    write(&dir, "in.gcode", PROGRAM);
    ok(
        &dir,
        &[
            "gcode",
            "in.gcode",
            "--machine",
            "real.toml",
            "--tolerance-um",
            "0.5",
            "-o",
            "out.gcode",
        ],
    );
    let out = std::fs::read_to_string(dir.join("out.gcode")).expect("written");
    assert_eq!(
        std::fs::read_to_string(dir.join("in.gcode")).expect("kept"),
        PROGRAM
    );
    // The library, called directly, writes the same text.
    let real = real_machine();
    let fw = real.to_nominal();
    let zero = Command::<3>::zeros();
    let home_real: [f64; 3] = real.forward(&zero).expect("homes").into();
    let options = pkcal_firmware::Options {
        tolerance: 0.5e-3,
        home: Some(pkcal_firmware::Home {
            intended: home_real,
            told: fw.ideal_forward(&zero).expect("homes").into(),
        }),
        ..pkcal_firmware::Options::default()
    };
    let lib = pkcal_firmware::precompensate(PROGRAM, &options, |p: [f64; 3]| {
        let q = real.inverse(&Pose::<3>::from(p))?;
        fw.ideal_forward(&q).map(<[f64; 3]>::from)
    })
    .expect("rewrites");
    assert_eq!(lib.text, out);
    // Independently: each told point through Klipper's inverse kinematics, then the real
    // machine's forward kinematics, lies on the intended path; each move ends on its target.
    // G1 Z0.3 from home moves z alone: x and y stay where the real machine homed.
    let targets = [
        [home_real[0], home_real[1], 0.3],
        [40.0, 0.0, 0.3],
        [-20.0, 34.6, 0.5],
        [-20.0, -34.6, 0.5],
        [0.0, 0.0, 10.0],
    ];
    let (mut start, mut move_index, mut pieces) = (home_real, 0, 0);
    for line in out
        .lines()
        .filter(|l| l.starts_with("G1 X") || l.starts_with("G0 X"))
    {
        let told: Vec<f64> = ['X', 'Y', 'Z']
            .map(|c| word(line, "G", c).parse().expect("number"))
            .to_vec();
        let told = [told[0], told[1], told[2]];
        let q = Command::<3>::from_fn(|i, _| klipper_command(i, told));
        let reached: [f64; 3] = real.forward(&q).expect("reaches").into();
        let target = targets[move_index];
        assert!(
            to_segment(reached, start, target) < 2e-6,
            "{line}: {reached:?} off {start:?}–{target:?}"
        );
        pieces += 1;
        let at_end = (0..3)
            .map(|i| (reached[i] - target[i]).powi(2))
            .sum::<f64>()
            .sqrt()
            < 2e-6;
        if at_end {
            (start, move_index) = (target, move_index + 1);
        }
    }
    assert_eq!(move_index, targets.len(), "every move ends on its target\n{out}");
    assert!(pieces > targets.len(), "long moves are split: {pieces}");
    assert!(
        out.contains("M104 S205\n") && out.contains("; first line\n"),
        "{out}"
    );
    // The told points differ from the intended ones: there is something to compensate.
    assert!(!out.contains("G1 X40 Y0 "), "{out}");
}

#[test]
fn bad_configs_are_refused_with_file_line_and_key() {
    let dir = folder("bad");
    write(
        &dir,
        "cartesian.cfg",
        "[stepper_x]\nstep_pin: PF0\n[printer]\nkinematics: cartesian\n",
    );
    refused(
        &dir,
        &["import", "klipper", "cartesian.cfg", "-o", "m.toml"],
        &[
            "cartesian.cfg",
            "line 4",
            "kinematics: cartesian",
            "not a linear delta",
        ],
    );
    let no_arm = CFG.replace("#*# arm_length = 270.100000\n", "");
    write(&dir, "no_arm.cfg", &no_arm);
    let section_line = no_arm.lines().position(|l| l == "[stepper_a]").expect("section") + 1;
    refused(
        &dir,
        &["import", "klipper", "no_arm.cfg", "-o", "m.toml"],
        &[
            "no_arm.cfg",
            "[stepper_a] arm_length is missing",
            &format!("line {section_line}"),
        ],
    );
    let bad = CFG.replace(
        "height1_pos = 35100,34000.75,26200",
        "height1_pos = 35100,34000.75",
    );
    write(&dir, "bad_pos.cfg", &bad);
    let line = bad.lines().position(|l| l.contains("height1_pos")).expect("line") + 1;
    refused(
        &dir,
        &["import", "klipper", "bad_pos.cfg", "-o", "m.toml"],
        &[
            "bad_pos.cfg",
            &format!("line {line}"),
            "height1_pos",
            "35100,34000.75",
        ],
    );
    // A move outside the print radius: file, line and the point.
    ok(&dir, &["import", "klipper", "printer.cfg", "-o", "delta.toml"]);
    write(&dir, "far.gcode", "G28\nG90\nG1 X0 Y0 Z5\nG1 X150 Y0 Z5\n");
    refused(
        &dir,
        &[
            "gcode",
            "far.gcode",
            "--machine",
            "delta.toml",
            "-o",
            "far.out.gcode",
        ],
        &["far.gcode: line 4", "(150.0000, 0.0000, 5.0000)", "print_radius"],
    );
    // export needs a delta.
    refused(
        &dir,
        &["export", "klipper", "--machine", "real.toml"],
        &["real.toml", "scissor-2015", "linear-delta"],
    );
}

#[test]
fn outputs_never_replace_an_input_or_a_non_regular_file() {
    let dir = folder("safety");
    ok(&dir, &["import", "klipper", "printer.cfg", "-o", "delta.toml"]);
    write(&dir, "in.gcode", PROGRAM);
    refused(
        &dir,
        &[
            "gcode",
            "in.gcode",
            "--machine",
            "delta.toml",
            "-o",
            "in.gcode",
            "--force",
        ],
        &["in.gcode", "also an input"],
    );
    refused(
        &dir,
        &[
            "gcode",
            "in.gcode",
            "--machine",
            "delta.toml",
            "-o",
            "delta.toml",
            "--force",
        ],
        &["also an input"],
    );
    refused(
        &dir,
        &["import", "klipper", "printer.cfg", "-o", "printer.cfg", "--force"],
        &["also an input"],
    );
    std::fs::create_dir(dir.join("sub")).expect("dir");
    let o = pkcal(
        &dir,
        &[
            "gcode",
            "in.gcode",
            "--machine",
            "delta.toml",
            "-o",
            "sub",
            "--force",
        ],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("not a regular file"), "{err}");
    // An existing output needs --force, and nothing at all is written without it.
    refused(
        &dir,
        &["import", "klipper", "printer.cfg", "-o", "delta.toml"],
        &["delta.toml", "--force"],
    );
    ok(
        &dir,
        &["gcode", "in.gcode", "--machine", "delta.toml", "-o", "out.gcode"],
    );
    refused(
        &dir,
        &["gcode", "in.gcode", "--machine", "delta.toml", "-o", "out.gcode"],
        &["out.gcode"],
    );
}

#[test]
fn gcode_takes_the_firmware_geometry_from_a_file_without_errors() {
    let dir = folder("gcode-firmware");
    ok(&dir, &["import", "klipper", "printer.cfg", "-o", "delta.toml"]);
    let nominal = std::fs::read_to_string(dir.join("delta.toml")).expect("written");
    write(&dir, "real.toml", &real_toml(&nominal));
    write(&dir, "in.gcode", PROGRAM);
    ok(
        &dir,
        &[
            "gcode",
            "in.gcode",
            "--machine",
            "real.toml",
            "-o",
            "default.gcode",
        ],
    );
    ok(
        &dir,
        &[
            "gcode",
            "in.gcode",
            "--machine",
            "real.toml",
            "--firmware",
            "delta.toml",
            "-o",
            "given.gcode",
        ],
    );
    let read = |name: &str| std::fs::read_to_string(dir.join(name)).expect("written");
    assert_eq!(read("default.gcode"), read("given.gcode"));
    // Another firmware geometry (a larger radius) tells other points.
    write(
        &dir,
        "wide.toml",
        &nominal.replace("delta_radius = 133.25", "delta_radius = 133.5"),
    );
    ok(
        &dir,
        &[
            "gcode",
            "in.gcode",
            "--machine",
            "real.toml",
            "--firmware",
            "wide.toml",
            "-o",
            "wide.gcode",
        ],
    );
    assert_ne!(read("wide.gcode"), read("default.gcode"));
    refused(
        &dir,
        &[
            "gcode",
            "in.gcode",
            "--machine",
            "real.toml",
            "--firmware",
            "real.toml",
            "-o",
            "x.gcode",
        ],
        &["real.toml", "[errors]"],
    );
}

/// A linear-delta machine file parsed as the CLI parses it.
fn delta_file(dir: &Path, file: &str) -> LinearDelta {
    let text = std::fs::read_to_string(dir.join(file)).expect("read");
    match pkcal_io::machine_file::parse_any_machine(file, &text).expect("parses") {
        pkcal_core::AnyMachine::LinearDelta(d) => d,
        other => panic!("{file} is a {}", other.info().name),
    }
}

/// The told XYZ of every written move (absolute, no G92 on the axes here).
fn told_points(text: &str) -> Vec<[f64; 3]> {
    text.lines()
        .filter(|l| l.starts_with("G1 X") || l.starts_with("G0 X"))
        .map(|l| ['X', 'Y', 'Z'].map(|c| word(l, "G", c).parse().expect("number")))
        .collect()
}

const MAP_PROGRAM: &str = "\
G28
G90
M83
G0 X0 Y0 Z150 F9000
G1 X60 Y-40 Z120 E1 F1800
G1 X-60 Y60 Z40 E2
G1 X-50 Y-50 Z20 E1
G3 X50 Y-50 Z20 I50 J50 E3
G1 X0 Y0 Z230 E1
";

/// `pkcal gcode --map`: a real delta measured noise-free on a 7×7×5 grid, calibrated as
/// a bicubic map on its nominal model; the nominal firmware, told the rewritten file,
/// drives the real machine onto the intended path. The map's own accuracy here (noise-free
/// bicubic, see the generic workflow test) is below 0.1 µm, so the moves must end within
/// 1 µm of their targets and every piece stay within the tolerance (5 µm) + 1 µm of its
/// straight (or arc) path. Without the map the same printer misses by hundreds of µm.
#[test]
fn gcode_with_a_delta_map_reaches_the_intended_points() {
    let dir = folder("gcode-map");
    write(
        &dir,
        "delta.toml",
        &ok(&dir, &["machine", "--kind", "linear-delta"]),
    );
    let nominal = std::fs::read_to_string(dir.join("delta.toml")).expect("written");
    write(&dir, "real.toml", &real_toml(&nominal));
    let region = ["--region", "-80,80,-80,80,10,250"];
    let mut plan = vec![
        "plan",
        "--machine",
        "delta.toml",
        "--grid",
        "7x7x5",
        "-o",
        "plan.csv",
    ];
    plan.extend(region);
    ok(&dir, &plan);
    ok(
        &dir,
        &[
            "measure",
            "--machine",
            "real.toml",
            "--poses",
            "plan.csv",
            "-o",
            "measured.csv",
        ],
    );
    ok(
        &dir,
        &[
            "calibrate",
            "--machine",
            "delta.toml",
            "--measurements",
            "measured.csv",
            "-o",
            "map.json",
            "--method",
            "bicubic",
        ],
    );
    write(&dir, "in.gcode", MAP_PROGRAM);
    let rewrite = |out: &str, extra: &[&str]| {
        let mut args = vec![
            "gcode",
            "in.gcode",
            "--machine",
            "delta.toml",
            "--tolerance-um",
            "5",
            "-o",
            out,
        ];
        args.extend(extra);
        ok(&dir, &args);
        told_points(&std::fs::read_to_string(dir.join(out)).expect("written"))
    };
    let told = rewrite("out.gcode", &["--map", "map.json"]);
    let real = delta_file(&dir, "real.toml");
    let firmware = delta_file(&dir, "delta.toml");
    let reached: Vec<[f64; 3]> = told
        .iter()
        .map(|t| {
            let q = firmware.ideal_inverse(&Pose::<3>::from(*t)).expect("firmware IK");
            real.forward(&q).expect("real FK").into()
        })
        .collect();
    // Targets after the travel from home (which passes above the map's region).
    let targets = [
        [60.0, -40.0, 120.0],
        [-60.0, 60.0, 40.0],
        [-50.0, -50.0, 20.0],
        [50.0, -50.0, 20.0],
        [0.0, 0.0, 230.0],
    ];
    let first = reached
        .iter()
        .position(|p| p[0].hypot(p[1]).hypot(p[2] - 150.0) < 1e-3)
        .expect("the travel ends at (0, 0, 150)");
    let (mut start, mut next, mut worst_path) = ([0.0, 0.0, 150.0], 0, 0.0f64);
    let mut worst_end = 0.0f64;
    for (k, p) in reached.iter().enumerate().skip(first + 1) {
        let target = targets[next];
        let path = if next == 3 {
            // The counter-clockwise arc about (0, 0) at z = 20 from (−50, −50) to (50, −50).
            (p[0].hypot(p[1]) - 50.0 * 2f64.sqrt()).hypot(p[2] - 20.0)
        } else {
            to_segment(*p, start, target)
        };
        worst_path = worst_path.max(path);
        // Halfway along the told chord: the machine between the told points.
        let mid: [f64; 3] = core::array::from_fn(|i| (told[k][i] + told[k - 1][i]) / 2.0);
        let q = firmware
            .ideal_inverse(&Pose::<3>::from(mid))
            .expect("firmware IK");
        let m: [f64; 3] = real.forward(&q).expect("real FK").into();
        let mid_off = if next == 3 {
            (m[0].hypot(m[1]) - 50.0 * 2f64.sqrt()).hypot(m[2] - 20.0)
        } else {
            to_segment(m, start, target)
        };
        worst_path = worst_path.max(mid_off);
        let end = (0..3).map(|i| (p[i] - target[i]).powi(2)).sum::<f64>().sqrt();
        if end < 1e-3 {
            worst_end = worst_end.max(end);
            (start, next) = (target, next + 1);
            if next == targets.len() {
                break;
            }
        }
    }
    eprintln!(
        "map: ends within {} µm, path within {} µm",
        worst_end * 1e3,
        worst_path * 1e3
    );
    assert_eq!(next, targets.len(), "every move ends on its target");
    assert!(worst_end < 1e-3, "ends within 1 µm: {} µm", worst_end * 1e3);
    assert!(worst_path < 6e-3, "path within 5 + 1 µm: {} µm", worst_path * 1e3);
    // Without compensation (the program as written, told as is) the real machine misses.
    let q = firmware.ideal_inverse(&Pose::<3>::from(targets[0])).expect("IK");
    let plain: [f64; 3] = real.forward(&q).expect("FK").into();
    let miss = (0..3)
        .map(|i| (plain[i] - targets[0][i]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(miss > 0.1, "the printer is visibly off: {miss} mm");
    // The map belongs to delta.toml: with another machine file it is refused by digest.
    refused(
        &dir,
        &[
            "gcode",
            "in.gcode",
            "--machine",
            "real.toml",
            "--map",
            "map.json",
            "-o",
            "x.gcode",
        ],
        &["map.json:", "belongs to another machine"],
    );
}

/// A warped bed (mm) under the real delta: a bowl and a tilt of tens of µm.
fn bed(x: f64, y: f64) -> f64 {
    0.03 * ((x / 60.0).powi(2) + (y / 60.0).powi(2)) + 1e-4 * x - 0.012 * (x * y / 3600.0)
}

/// Probe rows `a,b,c,z` on the real delta: the nozzle touching the warped bed at each
/// point of a 7×7 grid over ±60 mm, the probe reporting z = 0 (the flat bed it assumes).
fn probe_rows(real: &LinearDelta, shift: Option<(usize, f64)>) -> String {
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

/// `pkcal export klipper --bed-mesh`: the profile's points are the bed's heights at the
/// probes (re-parsed from the printed block), after the SAVE_CONFIG values; probes off a
/// grid are refused with the file and line; other firmwares are refused.
#[test]
fn export_klipper_writes_the_bed_mesh_of_the_probe_residuals() {
    let dir = folder("bed-mesh");
    ok(&dir, &["import", "klipper", "printer.cfg", "-o", "delta.toml"]);
    let nominal = std::fs::read_to_string(dir.join("delta.toml")).expect("written");
    write(&dir, "real.toml", &real_toml(&nominal));
    let real = real_machine();
    write(&dir, "probes.csv", &probe_rows(&real, None));
    let out = ok(
        &dir,
        &[
            "export",
            "klipper",
            "--machine",
            "real.toml",
            "--bed-mesh",
            "probes.csv",
            "--mesh-name",
            "pkcal",
        ],
    );
    let block = &out[out.find("#*# [bed_mesh pkcal]").expect("the profile")..];
    assert!(out.find("#*# [printer]").expect("SAVE_CONFIG values") < out.len() - block.len());
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut options = std::collections::HashMap::new();
    for line in block.lines().skip(1) {
        let body = line.strip_prefix("#*# ").expect("prefixed");
        if let Some(values) = body.strip_prefix('\t') {
            rows.push(
                values
                    .split(',')
                    .map(|v| v.trim().parse().expect("number"))
                    .collect(),
            );
        } else if let Some((k, v)) = body.split_once(" = ") {
            options.insert(k.to_string(), v.to_string());
        }
    }
    assert_eq!(options["version"], "1");
    assert_eq!(
        (options["x_count"].as_str(), options["y_count"].as_str()),
        ("7", "7")
    );
    assert_eq!(options["algo"], "bicubic");
    for (key, want) in [
        ("min_x", -60.0),
        ("max_x", 60.0),
        ("min_y", -60.0),
        ("max_y", 60.0),
    ] {
        let got: f64 = options[key].parse().expect(key);
        assert!((got - want).abs() < 1e-6, "{key} = {got}");
    }
    assert_eq!(rows.len(), 7);
    for (j, row) in rows.iter().enumerate() {
        for (i, z) in row.iter().enumerate() {
            let want = bed(-60.0 + 20.0 * i as f64, -60.0 + 20.0 * j as f64);
            assert!((z - want).abs() <= 6e-7, "row {j} column {i}: {z} vs {want}");
        }
    }
    // One probe 5 mm off its column (line 2 + 10 = 12 of the file).
    write(&dir, "bad.csv", &probe_rows(&real, Some((10, 5.0))));
    refused(
        &dir,
        &[
            "export",
            "klipper",
            "--machine",
            "real.toml",
            "--bed-mesh",
            "bad.csv",
        ],
        &["bad.csv", "line 12:", "not a grid"],
    );
    refused(
        &dir,
        &[
            "export",
            "marlin",
            "--machine",
            "real.toml",
            "--bed-mesh",
            "probes.csv",
        ],
        &["Klipper", "--bed-mesh"],
    );
}

/// A slicer-style program (PrusaSlicer-like start code, relative extrusion, per-layer
/// G92 E0, ;TYPE comments, retractions and z-hops, arc-fitted perimeters as G2/G3,
/// Klipper macros), about `layers` × 110 lines.
fn slicer_program(layers: u32) -> String {
    let mut g = String::from(
        "; generated by PrusaSlicer-style test code\n; external perimeters extrusion width = 0.45mm\n\
         M73 P0 R12\nM201 X9000 Y9000 Z500 E10000\nM104 S215\nM140 S60\nG28 ; home\nM190 S60\nM109 S215\n\
         G21 ; mm\nG90\nM83 ; relative extrusion\nPRINT_START BED=60 HOTEND=215\nG1 Z0.3 F720\n",
    );
    for layer in 0..layers {
        let z = 0.2 + 0.2 * f64::from(layer);
        let r = 50.0 - 0.5 * f64::from(layer);
        g.push_str(&format!(
            ";LAYER_CHANGE\n;Z:{z:.1}\n;HEIGHT:0.2\nG92 E0\nG1 Z{z:.3} F720\n"
        ));
        g.push_str(&format!(
            "G0 X{r:.3} Y0 F9000\n;TYPE:External perimeter\nG1 F1800\n"
        ));
        // Arc-fitted perimeter: two half circles.
        g.push_str(&format!(
            "G3 X{:.3} Y0 I{:.3} J0 E{:.5}\n",
            -r,
            -r,
            0.05 * r * core::f64::consts::PI
        ));
        g.push_str(&format!(
            "G3 X{r:.3} Y0 R{r:.3} E{:.5}\n",
            0.05 * r * core::f64::consts::PI
        ));
        g.push_str("G1 E-0.8 F2100 ; retract\nG91\nG1 Z0.4 F720 ; lift\nG90\n");
        g.push_str(";TYPE:Solid infill\nG1 E0.8 F2100\n");
        for k in 0..48 {
            let y = -0.9 * r + 0.0375 * r * f64::from(k);
            let half = (r * r - y * y).sqrt() * 0.85;
            let (x0, x1) = if k % 2 == 0 { (-half, half) } else { (half, -half) };
            g.push_str(&format!(
                "G0 X{x0:.3} Y{y:.3}\nG1 X{x1:.3} Y{y:.3} E{:.5}\n",
                0.02 * (x1 - x0).abs()
            ));
        }
        g.push_str(&format!(
            "M73 P{} R{}\nG1 Z{z:.3} F720\n",
            layer * 100 / layers,
            layers - layer
        ));
    }
    g.push_str("PRINT_END\nM104 S0\nG1 Z200 F720\nM84\n");
    g
}

/// A slicer-style file of thousands of lines through `pkcal gcode`: the CLI writes what
/// the library writes, every other line passes through in order, every extrusion is kept
/// in total, and the real machine follows the intended path within the tolerance.
#[test]
fn a_slicer_file_goes_through_the_cli() {
    let dir = folder("gcode-slicer");
    ok(&dir, &["import", "klipper", "printer.cfg", "-o", "delta.toml"]);
    let nominal = std::fs::read_to_string(dir.join("delta.toml")).expect("written");
    write(&dir, "real.toml", &real_toml(&nominal));
    let program = slicer_program(40);
    assert!(
        program.lines().count() > 4000,
        "{} lines",
        program.lines().count()
    );
    write(&dir, "print.gcode", &program);
    ok(
        &dir,
        &[
            "gcode",
            "print.gcode",
            "--machine",
            "real.toml",
            "--tolerance-um",
            "2",
            "-o",
            "out.gcode",
        ],
    );
    let out = std::fs::read_to_string(dir.join("out.gcode")).expect("written");
    let is_move = |l: &&str| {
        ["G0 ", "G1 ", "G2 ", "G3 "].iter().any(|c| l.starts_with(c)) && l.contains(['X', 'Y', 'Z'])
    };
    let kept = |t: &str| {
        t.lines()
            .filter(|l| !is_move(l))
            .map(str::to_string)
            .collect::<Vec<_>>()
    };
    assert_eq!(
        kept(&program),
        kept(&out),
        "every other line passes through in order"
    );
    let extruded = |t: &str| -> f64 {
        t.lines()
            .filter(|l| is_move(l))
            .filter_map(|l| {
                l.split_whitespace()
                    .find_map(|w| w.strip_prefix('E'))
                    .map(|e| e.parse::<f64>().expect("E"))
            })
            .sum()
    };
    assert!(
        (extruded(&program) - extruded(&out)).abs() < 1e-3,
        "relative E is kept in total"
    );
    // The real machine, driven by Klipper's IK of each told point, from the first layer to
    // PRINT_END: every point reached on a layer's plane (or a 0.4 mm lift) within the
    // tolerance, inside the print's disc.
    let real = real_machine();
    let told = told_points(&out[..out.find("PRINT_END").expect("end code")]);
    let reached: Vec<[f64; 3]> = told
        .iter()
        .map(|t| {
            real.forward(&Command::<3>::from_fn(|i, _| klipper_command(i, *t)))
                .expect("fk")
                .into()
        })
        .collect();
    let first = reached.iter().position(|p| p[2] < 0.25).expect("the first layer");
    // Horizontal pieces (the vertical lifts are split at any height): both ends on a
    // layer's plane, and halfway between their told points the machine stays on it within
    // the tolerance (2 µm).
    let (mut worst_z, mut worst_mid, mut flat) = (0.0f64, 0.0f64, 0usize);
    for k in first + 1..reached.len() {
        let p = reached[k];
        assert!(p[0].hypot(p[1]) < 50.5, "{p:?}");
        if (p[2] - reached[k - 1][2]).abs() >= 1e-5 {
            continue;
        }
        flat += 1;
        let layer_z = ((p[2] - 0.2) / 0.2).round() * 0.2 + 0.2;
        worst_z = worst_z.max((p[2] - layer_z).abs());
        let mid: [f64; 3] = core::array::from_fn(|i| (told[k][i] + told[k - 1][i]) / 2.0);
        let m = real
            .forward(&Command::<3>::from_fn(|i, _| klipper_command(i, mid)))
            .expect("fk");
        worst_mid = worst_mid.max((m[2] - p[2]).abs());
    }
    eprintln!("slicer file: {flat} points, ends {worst_z} mm and midpoints {worst_mid} mm off their layer");
    assert!(
        worst_mid <= 2e-3 + 1e-6,
        "{worst_mid} mm off the layer between pieces"
    );
    assert!(
        flat > 4000 && worst_z < 1e-5,
        "{flat} points, {worst_z} mm off their layer"
    );
}
