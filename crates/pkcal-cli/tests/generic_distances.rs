//! `identify` of a linear delta from bed probes (`a,b,c,z`) and distances
//! (`a1,b1,c1,a2,b2,c2,distance`), each at its own σ, end to end on data from `pkcal
//! measure`: the probes are the true z at each command, the distances are computed here
//! from the true positions `measure` reports (an independent computation). Probes alone
//! leave the arm lengths held and say so; with the distances the shortened arm is found.
//! Refused, with file, line and value, nothing written: a distance between identical
//! positions, a 10 mm probe height (a missed trigger), fewer points than parameters.

mod common;

use std::path::Path;

use common::{json, ok, refused, write};

/// The real delta: a tower 0.3 mm out, an arm 0.25 mm short, switches at +2 and −2 mm and
/// 0.8 mm (the bed bends by millimetres: no probe must read as a missed trigger).
const TRUTH: [(&str, f64); 5] = [
    ("radius_a", 0.3),
    ("arm_c", -0.25),
    ("endstop_a", 2.0),
    ("endstop_b", 0.8),
    ("endstop_c", -2.0),
];

/// Rows of a CSV file by column name.
fn table(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty());
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    (header, rows)
}

fn column(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).expect("column")
}

/// delta.toml, real.toml, probes.csv (7×7 at z = 0), distances.csv (14 pairs at z = 0).
fn setup(name: &str) -> std::path::PathBuf {
    let dir = common::setup("gen-distances", name);
    let nominal = ok(&dir, &["machine", "--kind", "linear-delta"]);
    write(&dir, "delta.toml", &nominal);
    let mut real = nominal;
    for (n, v) in TRUTH {
        real = real.replace(&format!("\n{n} = 0.0 "), &format!("\n{n} = {v} "));
    }
    write(&dir, "real.toml", &real);
    let region = "-80,80,-80,80,0,1";
    ok(
        &dir,
        &[
            "plan",
            "--machine",
            "delta.toml",
            "--grid",
            "7x7x2",
            "--region",
            region,
            "-o",
            "plan.csv",
        ],
    );
    let measure = ["measure", "--machine", "real.toml", "--poses", "plan.csv"];
    ok(&dir, &[&measure[..], &["-o", "meas.csv"]].concat());
    let (header, rows) = table(&std::fs::read_to_string(dir.join("meas.csv")).expect("meas"));
    let at = |r: &Vec<f64>, n: &str| r[column(&header, n)];
    let bed: Vec<&Vec<f64>> = rows.iter().filter(|r| at(r, "z_target") == 0.0).collect();
    assert_eq!(bed.len(), 49);
    let mut probes = String::from("a,b,c,z\n");
    for r in &bed {
        probes += &format!("{},{},{},{}\n", at(r, "a"), at(r, "b"), at(r, "c"), at(r, "z"));
    }
    write(&dir, "probes.csv", &probes);
    let mut distances = String::from("a1,b1,c1,a2,b2,c2,distance\n");
    for k in 0..14 {
        let (p, q) = (bed[(3 * k) % 49], bed[(3 * k + 24) % 49]);
        let d: f64 = ["x", "y", "z"]
            .iter()
            .map(|n| (at(p, n) - at(q, n)).powi(2))
            .sum::<f64>()
            .sqrt();
        distances += &format!(
            "{},{},{},{},{},{},{d}\n",
            at(p, "a"),
            at(p, "b"),
            at(p, "c"),
            at(q, "a"),
            at(q, "b"),
            at(q, "c")
        );
    }
    write(&dir, "distances.csv", &distances);
    dir
}

fn identify(dir: &Path, extra: &[&str]) -> serde_json::Value {
    let base = [
        "identify",
        "--machine",
        "delta.toml",
        "-o",
        "id.toml",
        "--force",
        "--json",
    ];
    json(dir, &[&base[..], extra].concat())
}

fn value(r: &serde_json::Value, name: &str) -> (f64, Option<f64>) {
    let p = &r["parameters"][name];
    (p["value"].as_f64().expect("value"), p["std_error"].as_f64())
}

#[test]
fn probes_and_distances_find_the_arm() {
    let dir = setup("found");
    let probes_only = identify(&dir, &["--measurements", "probes.csv"]);
    let locked = probes_only["locked"].to_string();
    assert!(
        locked.contains("arm_* held") && locked.contains("tilt_*"),
        "{locked}"
    );
    assert_eq!(
        value(&probes_only, "arm_c"),
        (0.0, None),
        "arms held from probes alone"
    );
    let both = identify(
        &dir,
        &[
            "--measurements",
            "probes.csv",
            "--distances",
            "distances.csv",
            "--distance-sigma-um",
            "5",
        ],
    );
    assert_eq!(both["distances"], 14);
    assert_eq!(both["poses"], 49);
    assert_eq!(both["distance_sigma"], 0.005);
    let (arm, se) = value(&both, "arm_c");
    let se = se.expect("arm_c determined with distances");
    // Noise-free data: the estimate is the truth up to what the held tilts and scales
    // (true 0) and the model leave; 20 µm is a tenth of the 0.25 mm error.
    assert!((arm + 0.25).abs() < 0.02, "arm_c {arm} ± {se}, truth −0.25");
    // z and distances at one level leave the gauge (a rotation about z, a shift in x and
    // y, which move radii and angles together) unseen: named, not moved.
    assert!(!both["unseen"].as_array().expect("unseen").is_empty());
    let (endstop, _) = value(&both, "endstop_b");
    assert!((endstop - 0.8).abs() < 0.05, "endstop_b {endstop}, truth 0.8");
}

#[test]
fn distances_alone_are_valid() {
    let dir = setup("alone");
    let r = identify(
        &dir,
        &[
            "--distances",
            "distances.csv",
            "--fix",
            "endstop_a,endstop_b,endstop_c",
        ],
    );
    assert_eq!(r["distances"], 14);
    assert_eq!(r["poses"], 0);
}

#[test]
fn bad_input_is_refused_with_file_line_and_value() {
    let dir = setup("refused");
    let text = std::fs::read_to_string(dir.join("distances.csv")).expect("distances");
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let first: Vec<String> = lines[2].split(',').take(3).map(str::to_owned).collect();
    lines[2] = format!("{},{},10", first.join(","), first.join(","));
    write(&dir, "same.csv", &(lines.join("\n") + "\n"));
    let args = [
        "identify",
        "--machine",
        "delta.toml",
        "-o",
        "out.toml",
        "--measurements",
        "probes.csv",
    ];
    refused(
        &dir,
        &[&args[..], &["--distances", "same.csv"]].concat(),
        &["same.csv:3", "identical positions", &first[0]],
    );
    let probes = std::fs::read_to_string(dir.join("probes.csv")).expect("probes");
    let mut rows: Vec<String> = probes.lines().map(str::to_owned).collect();
    let cut: Vec<String> = rows[4].split(',').take(3).map(str::to_owned).collect();
    rows[4] = format!("{},10", cut.join(","));
    write(&dir, "missed.csv", &(rows.join("\n") + "\n"));
    refused(
        &dir,
        &[
            "identify",
            "--machine",
            "delta.toml",
            "-o",
            "out.toml",
            "--measurements",
            "missed.csv",
        ],
        &[
            "missed.csv:5",
            "column `z`",
            "probe height 10 mm",
            "missed trigger",
        ],
    );
    let original: Vec<&str> = probes.lines().collect();
    write(&dir, "few.csv", &(original[..5].join("\n") + "\n"));
    refused(
        &dir,
        &[
            "identify",
            "--machine",
            "delta.toml",
            "-o",
            "out.toml",
            "--measurements",
            "few.csv",
        ],
        &["few.csv", "4 measured values", "fewer points than parameters"],
    );
    refused(
        &dir,
        &[&args[..], &["--distance-sigma-um", "0"]].concat(),
        &["--distance-sigma-um 0", "> 0"],
    );
}

/// `plan --object`: the OpenSCAD object and its templates; the templates filled in with
/// the real machine's true distances and heights (from `fk`-free arithmetic on `measure`'s
/// output) are accepted by `identify`.
#[test]
fn object_templates_feed_identify() {
    let dir = setup("object");
    let out = common::pkcal(&dir, &["plan", "--machine", "delta.toml", "--object", "obj.scad"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("z = 0, 100 and 200 mm"), "{err}");
    let scad = std::fs::read_to_string(dir.join("obj.scad")).expect("scad");
    assert_eq!(scad.matches("cylinder(h = 200, d = 8)").count(), 6, "{scad}");
    let template = std::fs::read_to_string(dir.join("obj.distances.csv")).expect("template");
    let rows: Vec<&str> = template.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(rows[0], "a1,b1,c1,a2,b2,c2,distance");
    assert_eq!(rows.len(), 1 + 27);
    // Unfilled, identify names the first empty `distance`.
    common::refused(
        &dir,
        &[
            "identify",
            "--machine",
            "delta.toml",
            "--distances",
            "obj.distances.csv",
            "-o",
            "x.toml",
        ],
        &["obj.distances.csv:4", "distance"],
    );
}

/// The true position of the real machine at a template row's command, by `pkcal fk`.
fn true_position(dir: &Path, command: &[&str]) -> [f64; 3] {
    let r = json(
        dir,
        &[&["fk", "--machine", "real.toml", "--json"][..], command].concat(),
    );
    ["x", "y", "z"].map(|k| r[k].as_f64().expect("coordinate"))
}

/// Fills the object's templates with what calipers would read on the real machine (its
/// positions by `fk`, distances computed here) and identifies from them alone: 27
/// distances at three heights and 6 pillar heights determine the arm that probes cannot.
#[test]
fn filled_object_templates_identify_the_arm() {
    let dir = setup("filled");
    ok(&dir, &["plan", "--machine", "delta.toml", "--object", "obj.scad"]);
    let mut filled = String::new();
    for line in std::fs::read_to_string(dir.join("obj.distances.csv"))
        .expect("t")
        .lines()
    {
        let v: Vec<&str> = line.split(',').collect();
        if line.starts_with('#') || v.len() != 7 || v[0] == "a1" {
            filled += &format!("{line}\n");
            continue;
        }
        let (p, q) = (true_position(&dir, &v[0..3]), true_position(&dir, &v[3..6]));
        let d = (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>().sqrt();
        filled += &format!("{line}{d}\n");
    }
    write(&dir, "obj.distances.csv", &filled);
    let mut heights = String::new();
    for line in std::fs::read_to_string(dir.join("obj.heights.csv"))
        .expect("t")
        .lines()
    {
        let v: Vec<&str> = line.split(',').collect();
        if line.starts_with('#') || v[0] == "a" {
            heights += &format!("{line}\n");
            continue;
        }
        heights += &format!("{line}{}\n", true_position(&dir, &v[0..3])[2]);
    }
    write(&dir, "obj.heights.csv", &heights);
    let r = identify(
        &dir,
        &[
            "--measurements",
            "obj.heights.csv",
            "--distances",
            "obj.distances.csv",
            "--sigma-um",
            "20",
        ],
    );
    assert_eq!(r["distances"], 27);
    assert_eq!(r["locked"].as_array().map(Vec::len), Some(0), "{}", r["locked"]);
    let (arm, se) = value(&r, "arm_c");
    assert!(
        se.is_some() && (arm + 0.25).abs() < 0.02,
        "arm_c {arm}, truth −0.25"
    );
}
