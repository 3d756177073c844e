//! `pkcal gcode`: a G-code rewrite checked against the library and against the real
//! machine driven by the firmware's own inverse kinematics, with the identified model, a
//! firmware file, a delta map, and a slicer-style file.

mod common;

use common::delta_printer::*;
use common::{ok, refused, write};
use pkcal_core::{Command, Mechanism, Pose};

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

/// The library's rewrite of `program` for `real_machine()` at `tolerance_um`, as the CLI
/// must write it.
fn library_rewrite(program: &str, tolerance_um: f64) -> String {
    let real = real_machine();
    let fw = real.to_nominal();
    let zero = Command::<3>::zeros();
    let options = pkcal_firmware::Options {
        tolerance: tolerance_um * 1e-3,
        home: Some(pkcal_firmware::Home {
            intended: real.forward(&zero).expect("homes").into(),
            told: fw.ideal_forward(&zero).expect("homes").into(),
        }),
        ..pkcal_firmware::Options::default()
    };
    pkcal_firmware::precompensate(program, &options, |p: [f64; 3]| {
        real.geometry().check_position(&Pose::<3>::from(p), 1e-9)?;
        let q = real.inverse(&Pose::<3>::from(p))?;
        fw.ideal_forward(&q).map(<[f64; 3]>::from)
    })
    .expect("rewrites")
    .text
}

/// A program of 1.5 MB (the slicer file fourteen times over, each copy homing again)
/// is read and written in blocks: the output is the library's, byte for byte, whatever
/// the blocks; a move outside the print radius on its last line is refused with that
/// line, and nothing is written, neither a new file nor over an old one with --force.
#[test]
fn a_program_of_several_blocks_streams_through_and_a_late_refusal_writes_nothing() {
    let dir = folder("gcode-blocks");
    ok(&dir, &["import", "klipper", "printer.cfg", "-o", "delta.toml"]);
    let nominal = std::fs::read_to_string(dir.join("delta.toml")).expect("written");
    write(&dir, "real.toml", &real_toml(&nominal));
    let program = slicer_program(40).repeat(14);
    assert!(program.len() > 1_400_000, "{} bytes", program.len());
    write(&dir, "big.gcode", &program);
    let args = |input: &'static str, out: &'static str| {
        [
            "gcode",
            input,
            "--machine",
            "real.toml",
            "--tolerance-um",
            "5",
            "-o",
            out,
        ]
    };
    ok(&dir, &args("big.gcode", "out.gcode"));
    let out = std::fs::read_to_string(dir.join("out.gcode")).expect("written");
    assert!(out.len() > 2 << 20, "{} bytes: more than two blocks", out.len());
    assert!(
        out == library_rewrite(&program, 5.0),
        "the CLI writes the library's text"
    );
    // The same program with a BOM and CRLF line ends: the BOM dropped, the lines alike.
    write(
        &dir,
        "crlf.gcode",
        &format!("\u{feff}{}", program.replace('\n', "\r\n")),
    );
    ok(&dir, &args("crlf.gcode", "crlf.out.gcode"));
    assert!(std::fs::read_to_string(dir.join("crlf.out.gcode")).expect("written") == out);

    let lines = program.lines().count();
    write(&dir, "late.gcode", &format!("{program}G1 X120 Y0 Z5\n"));
    let line = format!("line {}", lines + 1);
    refused(
        &dir,
        &args("late.gcode", "late.out.gcode"),
        &["late.gcode", &line, "r_xy", "120"],
    );
    let mut force = args("late.gcode", "out.gcode").to_vec();
    force.push("--force");
    refused(&dir, &force, &["late.gcode", &line]);
}

/// Invalid UTF-8 far into the file is refused with its line and byte; UTF-16 with a
/// byte-order mark is decoded; standard output (`-o -`) receives the same text.
#[test]
fn encodings_and_standard_output() {
    let dir = folder("gcode-encodings");
    ok(&dir, &["import", "klipper", "printer.cfg", "-o", "delta.toml"]);
    let nominal = std::fs::read_to_string(dir.join("delta.toml")).expect("written");
    write(&dir, "real.toml", &real_toml(&nominal));
    let program = slicer_program(40).repeat(12);
    let mut bytes = program.clone().into_bytes();
    let at = bytes.len() - 10;
    bytes[at] = 0xFF;
    std::fs::write(dir.join("bad.gcode"), &bytes).expect("write");
    let line = format!("line {}", program[..at].matches('\n').count() + 1);
    let byte = format!("byte {}", at + 1);
    refused(
        &dir,
        &[
            "gcode",
            "bad.gcode",
            "--machine",
            "real.toml",
            "-o",
            "bad.out.gcode",
        ],
        &["bad.gcode", "not UTF-8", &line, &byte],
    );
    let small = slicer_program(3);
    let mut utf16 = vec![0xFF, 0xFE];
    utf16.extend(small.encode_utf16().flat_map(u16::to_le_bytes));
    std::fs::write(dir.join("utf16.gcode"), &utf16).expect("write");
    ok(
        &dir,
        &[
            "gcode",
            "utf16.gcode",
            "--machine",
            "real.toml",
            "-o",
            "utf16.out.gcode",
        ],
    );
    let expected = library_rewrite(&small, 1.0);
    assert!(std::fs::read_to_string(dir.join("utf16.out.gcode")).expect("written") == expected);
    write(&dir, "small.gcode", &small);
    let printed = ok(
        &dir,
        &["gcode", "small.gcode", "--machine", "real.toml", "-o", "-"],
    );
    assert!(printed == expected, "standard output receives the rewrite");
}
