//! Stewart maps from the command line: `calibrate --method rbf` (a 6-D polyharmonic map)
//! → `compensate` → the real machine's forward kinematics at the commands written, the
//! hybrid (`--base IDENTIFIED.toml`), and the refusals (a grid, too few poses for the tail,
//! a map of another machine). An unmodelled error cannot be injected through a machine
//! file; the hybrid's advantage on one is tested in the library
//! (`pkcal_calib::fit::tests_stewart`).

mod common;

use std::path::Path;

use common::{json, ok, refused, write};

/// Geometric errors of the real machine (of its 48 parameters).
const ERRORS: &[(&str, f64)] = &[
    ("base_1_x", 0.3),
    ("base_4_z", -0.2),
    ("platform_2_y", 0.25),
    ("platform_6_x", -0.15),
    ("leg_3", 0.4),
    ("scale_5", 1e-3),
];

/// Folder with `stewart.toml` (nominal) and `real.toml` (with [`ERRORS`]).
fn folder(name: &str) -> std::path::PathBuf {
    let dir = common::setup("gen-stewart-map", name);
    let nominal = ok(&dir, &["machine", "--kind", "stewart"]);
    write(&dir, "stewart.toml", &nominal);
    let mut real = nominal.clone();
    for (key, value) in ERRORS {
        let from = format!("\n{key} = 0.0 ");
        assert!(real.contains(&from), "{key} in the default machine");
        real = real.replace(&from, &format!("\n{key} = {value} "));
    }
    write(&dir, "real.toml", &real);
    dir
}

/// `n` poses about home (0, 0, 350 mm, 0°, 0°, 0°) within ±`mm` and ±`deg`, as a pose
/// file, from a fixed LCG.
fn poses(n: usize, mm: f64, deg: f64, seed: u64) -> Vec<[f64; 6]> {
    let mut state = seed;
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    (0..n)
        .map(|_| {
            core::array::from_fn(|d| if d == 2 { 350.0 } else { 0.0 } + next() * if d < 3 { mm } else { deg })
        })
        .collect()
}

fn pose_file(dir: &Path, name: &str, poses: &[[f64; 6]]) {
    let mut text = String::from("x,y,z,a,b,c\n");
    for p in poses {
        let cells: Vec<String> = p.iter().map(|v| format!("{v:?}")).collect();
        text.push_str(&cells.join(","));
        text.push('\n');
    }
    write(dir, name, &text);
}

/// The columns `names` of each row of a CSV file.
fn columns(dir: &Path, file: &str, names: &[&str]) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(dir.join(file)).expect("read");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let at: Vec<usize> = names
        .iter()
        .map(|n| header.iter().position(|h| h == n).expect("a column"))
        .collect();
    lines
        .map(|l| {
            let cells: Vec<f64> = l.split(',').map(|v| v.parse().expect("a number")).collect();
            at.iter().map(|k| cells[*k]).collect()
        })
        .collect()
}

/// The largest position (µm) and angle (mdeg) miss of `real.toml` at the commands of
/// `commands` against their targets (pkcal fk of the real machine; angles differ by far
/// less than a degree here, so their difference is the rotation error to first order).
fn misses(dir: &Path, commands: &str) -> (f64, f64) {
    let legs = columns(dir, commands, &["l1", "l2", "l3", "l4", "l5", "l6"]);
    let targets = columns(dir, commands, &["x", "y", "z", "a", "b", "c"]);
    legs.iter()
        .zip(&targets)
        .fold((0.0_f64, 0.0_f64), |(p, o), (q, t)| {
            let mut args: Vec<String> = vec![
                "fk".into(),
                "--machine".into(),
                "real.toml".into(),
                "--json".into(),
            ];
            args.extend(q.iter().map(|v| format!("{v:?}")));
            let argv: Vec<&str> = args.iter().map(String::as_str).collect();
            let r = json(dir, &argv);
            let reached: Vec<f64> = ["x", "y", "z", "a", "b", "c"]
                .iter()
                .map(|k| r[*k].as_f64().expect("a coordinate"))
                .collect();
            let d: Vec<f64> = reached.iter().zip(t).map(|(a, b)| a - b).collect();
            let norm = |s: &[f64]| s.iter().map(|v| v * v).sum::<f64>().sqrt();
            (p.max(norm(&d[..3]) * 1e3), o.max(norm(&d[3..]) * 1e3))
        })
}

fn calibrate(dir: &Path, extra: &[&str], out: &str) -> serde_json::Value {
    let mut args = vec![
        "calibrate",
        "--machine",
        "stewart.toml",
        "--measurements",
        "measured.csv",
        "--method",
        "rbf",
        "-o",
        out,
        "--json",
    ];
    args.extend_from_slice(extra);
    json(dir, &args)
}

#[test]
fn a_stewart_map_is_calibrated_and_compensates_the_real_machine() {
    let dir = folder("round-trip");
    // ±5 mm and ±1°: a positioner's working region; 120 poses measured noise-free.
    pose_file(&dir, "plan.csv", &poses(120, 5.0, 1.0, 1));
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
    let report = calibrate(&dir, &[], "map.json");
    assert_eq!(report["method"], "polyharmonic", "{report}");
    assert_eq!(report["samples"], 120, "{report}");
    let before = report["before_rms_um"].as_f64().expect("before");
    let before_mdeg = report["orientation"]["before_rms_mdeg"].as_f64().expect("mdeg");
    assert!(before > 100.0 && before_mdeg > 10.0, "{report}");
    assert!(
        report["residual_rms_um"].as_f64().expect("residual") < 1e-6,
        "{report}"
    );
    let held = report["leave_out_rms_um"].as_f64().expect("leave-out");
    assert!(held < 1e-2 * before, "{report}");
    let map = std::fs::read_to_string(dir.join("map.json")).expect("map");
    assert!(
        map.contains("\"kind\": \"stewart\"") && map.contains("\"axis_scale\""),
        "{map}"
    );
    // Held-out targets inside the region.
    pose_file(&dir, "targets.csv", &poses(12, 4.0, 0.8, 2));
    let compensate = |map: &str, machine: &str, out: &str| {
        ok(
            &dir,
            &[
                "compensate",
                "--machine",
                machine,
                "--map",
                map,
                "--targets",
                "targets.csv",
                "-o",
                out,
            ],
        );
    };
    compensate("map.json", "stewart.toml", "commands.csv");
    let (after_um, after_mdeg) = misses(&dir, "commands.csv");
    // Uncompensated: the nominal machine's inverse kinematics of the same targets.
    let uncompensated: Vec<Vec<f64>> = columns(&dir, "targets.csv", &["x", "y", "z", "a", "b", "c"]);
    let mut text = String::from("x,y,z,a,b,c,l1,l2,l3,l4,l5,l6\n");
    for t in &uncompensated {
        let mut args: Vec<String> = vec![
            "ik".into(),
            "--machine".into(),
            "stewart.toml".into(),
            "--json".into(),
        ];
        args.extend(t.iter().map(|v| format!("{v:?}")));
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        let r = json(&dir, &argv);
        let legs: Vec<String> = (1..=6)
            .map(|k| format!("{:?}", r[format!("l{k}")].as_f64().expect("l")))
            .collect();
        let pose: Vec<String> = t.iter().map(|v| format!("{v:?}")).collect();
        text.push_str(&format!("{},{}\n", pose.join(","), legs.join(",")));
    }
    write(&dir, "nominal-commands.csv", &text);
    let (raw_um, raw_mdeg) = misses(&dir, "nominal-commands.csv");
    eprintln!(
        "held out: {raw_um:.1} µm / {raw_mdeg:.2} mdeg uncompensated, {after_um:.4} µm / {after_mdeg:.5} mdeg with the map"
    );
    assert!(raw_um > 100.0 && raw_mdeg > 10.0, "{raw_um} {raw_mdeg}");
    // Measured: 378.2 µm / 155.6 mdeg uncompensated, 0.0068 µm / 0.0031 mdeg with the map.
    assert!(after_um < 1e-3 * raw_um, "{after_um} vs {raw_um}");
    assert!(after_mdeg < 1e-3 * raw_mdeg, "{after_mdeg} vs {raw_mdeg}");

    // The hybrid: a map of the identified machine's residuals, which belongs to it.
    ok(
        &dir,
        &[
            "identify",
            "--machine",
            "stewart.toml",
            "--measurements",
            "measured.csv",
            "-o",
            "identified.toml",
        ],
    );
    let hybrid = calibrate(&dir, &["--base", "identified.toml"], "hybrid.json");
    assert_eq!(hybrid["hybrid"], true, "{hybrid}");
    // The identified model is exact here (the errors are geometric): nothing is left.
    assert!(
        hybrid["before_rms_um"].as_f64().expect("before") < 1e-3,
        "{hybrid}"
    );
    compensate("hybrid.json", "identified.toml", "hybrid-commands.csv");
    let (h_um, h_mdeg) = misses(&dir, "hybrid-commands.csv");
    assert!(h_um < 1e-2 && h_mdeg < 1e-3, "{h_um} {h_mdeg}");
    // A map belongs to its machine: the hybrid's is not the nominal one's, and back.
    for (map, machine) in [("hybrid.json", "stewart.toml"), ("map.json", "identified.toml")] {
        refused(
            &dir,
            &[
                "compensate",
                "--machine",
                machine,
                "--map",
                map,
                "--targets",
                "targets.csv",
                "-o",
                "x.csv",
            ],
            &[map, "belongs to another machine"],
        );
    }
}

#[test]
fn stewart_maps_refuse_a_grid_too_few_poses_and_another_kinds_map() {
    let dir = folder("refusals");
    pose_file(&dir, "plan.csv", &poses(7, 5.0, 1.0, 3));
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
    let base = [
        "calibrate",
        "--machine",
        "stewart.toml",
        "--measurements",
        "measured.csv",
        "-o",
        "m.json",
    ];
    // The default method is the grid: refused, saying why and what to use.
    refused(
        &dir,
        &base,
        &["6 coordinates", "a grid in 6-D is out of reach", "--method rbf"],
    );
    let mut bicubic = base.to_vec();
    bicubic.extend(["--method", "bicubic"]);
    refused(&dir, &bicubic, &["117649 poses", "--method rbf"]);
    // Seven poses cannot carry a linear tail in 6-D (7 coefficients) and a kernel.
    let mut rbf = base.to_vec();
    rbf.extend(["--method", "rbf"]);
    refused(
        &dir,
        &rbf,
        &["measured.csv", "needs at least 8 samples, got 7", "linear tail"],
    );
    assert!(!dir.join("m.json").exists(), "nothing was written");
    // A base of another kind.
    let delta = ok(&dir, &["machine", "--kind", "linear-delta"]);
    write(&dir, "delta.toml", &delta);
    let mut other = rbf.clone();
    other.extend(["--base", "delta.toml"]);
    refused(
        &dir,
        &other,
        &[
            "--base delta.toml",
            "linear-delta machine",
            "--machine is stewart",
        ],
    );
    // A delta's map handed to a hexapod.
    ok(
        &dir,
        &[
            "plan",
            "--machine",
            "delta.toml",
            "--grid",
            "4x4x4",
            "--region",
            "-10,10,-10,10,100,120",
            "-o",
            "dplan.csv",
        ],
    );
    ok(
        &dir,
        &[
            "measure",
            "--machine",
            "delta.toml",
            "--poses",
            "dplan.csv",
            "-o",
            "dmeas.csv",
        ],
    );
    ok(
        &dir,
        &[
            "calibrate",
            "--machine",
            "delta.toml",
            "--measurements",
            "dmeas.csv",
            "-o",
            "delta-map.json",
        ],
    );
    pose_file(&dir, "targets.csv", &poses(2, 1.0, 0.1, 4));
    refused(
        &dir,
        &[
            "compensate",
            "--machine",
            "stewart.toml",
            "--map",
            "delta-map.json",
            "--targets",
            "targets.csv",
            "-o",
            "c.csv",
        ],
        &["delta-map.json", "linear-delta", "stewart"],
    );
}
