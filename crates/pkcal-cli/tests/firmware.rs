//! `pkcal import klipper` and `pkcal export klipper|marlin|rrf`: a Klipper config written
//! here (expected values computed independently: Klipper's formulas, steps × step
//! distance), the export round trip and the bed mesh, bad input and output safety.

mod common;

use common::delta_printer::*;
use common::{ok, pkcal, refused, write};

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

/// A folder with Klipper's config imported (`delta.toml`) and the real printer beside it
/// (`real.toml`, the nominal file with the errors of [`real_machine`]).
fn imported_with_real(name: &str) -> (std::path::PathBuf, pkcal_core::LinearDelta) {
    let dir = folder(name);
    ok(&dir, &["import", "klipper", "printer.cfg", "-o", "delta.toml"]);
    let nominal = std::fs::read_to_string(dir.join("delta.toml")).expect("written");
    write(&dir, "real.toml", &real_toml(&nominal));
    let real = real_machine();
    (dir, real)
}

/// `pkcal export klipper --bed-mesh --mesh-smoothing none`: the profile's points are the
/// bed's heights at the probes (re-parsed from the printed block), after the SAVE_CONFIG values; probes off a
/// grid are refused with the file and line; other firmwares are refused.
#[test]
fn export_klipper_writes_the_bed_mesh_of_the_probe_residuals() {
    let (dir, real) = imported_with_real("bed-mesh");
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
            "--mesh-smoothing",
            "none",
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

/// The probes of `csv` (`a,b,c,z`) as mesh probes after `real`, as the export reads them.
fn mesh_probes(real: &pkcal_core::LinearDelta, csv: &str) -> Vec<pkcal_firmware::MeshProbe> {
    use pkcal_core::Mechanism;
    csv.lines()
        .enumerate()
        .skip(1)
        .map(|(k, l)| {
            let v: Vec<f64> = l.split(',').map(|t| t.parse().expect("number")).collect();
            let at = real
                .forward(&pkcal_core::Command::<3>::from([v[0], v[1], v[2]]))
                .expect("reachable");
            pkcal_firmware::MeshProbe {
                x: at[0],
                y: at[1],
                z: at[2] - v[3],
                line: k + 1,
            }
        })
        .collect()
}

/// `--mesh-smoothing`: `none` is the interpolating mesh (`grid_mesh`, the old output) bit
/// for bit; the default is `auto`, the GCV-smoothed surface (`smooth_mesh`), which on this
/// noise-free bowl stays within 1 µm of the bed at every probe.
#[test]
fn export_mesh_smoothing_none_is_the_interpolating_mesh_and_auto_the_default() {
    let (dir, real) = imported_with_real("mesh-smoothing");
    let csv = probe_rows(&real, None);
    write(&dir, "probes.csv", &csv);
    let export = |extra: &[&str]| {
        let mut args = vec![
            "export",
            "klipper",
            "--machine",
            "real.toml",
            "--bed-mesh",
            "probes.csv",
        ];
        args.extend(extra);
        let out = ok(&dir, &args);
        out[out.find("#*# [bed_mesh default]").expect("the profile")..].to_owned()
    };
    let probes = mesh_probes(&real, &csv);
    let interpolated = pkcal_firmware::grid_mesh(&probes, 1.0).expect("a grid");
    assert_eq!(
        export(&["--mesh-smoothing", "none"]),
        pkcal_firmware::klipper_profile(&interpolated, "default")
    );
    let smooth = pkcal_firmware::smooth_mesh(&probes, 1.0).expect("a grid");
    let disc = pkcal_firmware::Cover::disc(110.0);
    let continued = pkcal_firmware::extend_mesh(&smooth.mesh, disc, pkcal_firmware::Continuation::Quadratic)
        .expect("within reach");
    let auto = pkcal_firmware::klipper_profile(&continued.mesh, "default");
    assert_eq!(export(&["--mesh-smoothing", "auto"]), auto);
    assert_eq!(
        export(&[]),
        auto,
        "auto, continued over the print disc, is the default"
    );
    assert_eq!(
        export(&["--mesh-extent", "probes"]),
        pkcal_firmware::klipper_profile(&smooth.mesh, "default")
    );
    let interpolated_continued =
        pkcal_firmware::extend_mesh(&interpolated, disc, pkcal_firmware::Continuation::Linear)
            .expect("within reach");
    assert_eq!(
        export(&["--mesh-smoothing", "none", "--mesh-extent", "print-radius"]),
        pkcal_firmware::klipper_profile(&interpolated_continued.mesh, "default")
    );
    for (row, want) in smooth
        .mesh
        .points
        .iter()
        .flatten()
        .zip(interpolated.points.iter().flatten())
    {
        assert!((row - want).abs() < 1e-3, "{row} against the probe's {want}");
    }
    let o = pkcal(
        &dir,
        &[
            "export",
            "klipper",
            "--machine",
            "real.toml",
            "--bed-mesh",
            "probes.csv",
            "--mesh-smoothing",
            "gcv",
        ],
    );
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("gcv"));
}

/// `pkcal export klipper --bed-mesh probes.csv --machine`, the machine file to follow.
const EXPORT_MESH: [&str; 5] = ["export", "klipper", "--bed-mesh", "probes.csv", "--machine"];

/// Runs [`EXPORT_MESH`] on `machine` in `dir`, which must succeed: (stdout, stderr).
fn export_mesh(dir: &std::path::Path, machine: &str) -> (String, String) {
    let mut args = EXPORT_MESH.to_vec();
    args.push(machine);
    let o = pkcal(dir, &args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{err}");
    (String::from_utf8_lossy(&o.stdout).into_owned(), err)
}

/// The default mesh spans the print disc's square: probes over ±60 mm (20 mm apart) and
/// print_radius 110 mm give 13 × 13 nodes over ±120 mm, the note on stderr states the
/// extrapolation (50 mm beyond the probes); a print radius more than half the probed span
/// beyond the probes leaves the mesh at the probes by default (with a note) and is refused
/// with the file and the limit when `--mesh-extent print-radius` is given.
#[test]
fn export_continues_the_mesh_over_the_print_disc() {
    let (dir, real) = imported_with_real("mesh-extent");
    write(&dir, "probes.csv", &probe_rows(&real, None));
    let (out, err) = export_mesh(&dir, "real.toml");
    assert!(
        err.contains("continued quadratically")
            && err.contains("13 × 13 nodes")
            && err.contains("50.0 mm (x)")
            && err.contains("--mesh-extent probes"),
        "{err}"
    );
    let value = |key: &str| -> f64 {
        let line = out
            .lines()
            .find(|l| l.starts_with(&format!("#*# {key} = ")))
            .expect(key);
        line.rsplit(' ').next().and_then(|v| v.parse().ok()).expect(key)
    };
    assert_eq!([value("x_count"), value("y_count")], [13.0, 13.0]);
    assert_eq!(
        [value("min_x"), value("max_x"), value("min_y"), value("max_y")],
        [-120.0, 120.0, -120.0, 120.0]
    );
    let far = std::fs::read_to_string(dir.join("real.toml"))
        .expect("written")
        .replace("print_radius = 110.0", "print_radius = 125.0");
    assert!(
        far.contains("print_radius = 125.0"),
        "the machine file names print_radius"
    );
    write(&dir, "far.toml", &far);
    // By default the mesh then stops at the probes, and stderr says why.
    let (out, err) = export_mesh(&dir, "far.toml");
    assert!(
        err.contains("not continued") && err.contains("limit of 60.0 mm"),
        "{err}"
    );
    assert!(
        out.contains("#*# min_x = -60") && out.contains("#*# max_x = 60"),
        "{out}"
    );
    // Asked for by name, the continuation is refused.
    let mut named = EXPORT_MESH.to_vec();
    named.extend(["far.toml", "--mesh-extent", "print-radius"]);
    refused(
        &dir,
        &named,
        &[
            "probes.csv",
            "65.0 mm beyond",
            "limit of 60.0 mm",
            "--mesh-extent probes",
        ],
    );
}
