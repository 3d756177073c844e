//! `identify --tolerances` (a prior σ per parameter: a regularised fit) and `--bounds`
//! (enforced), issue 13, on a linear delta probed at one height with distances: data that
//! cannot support rail tilt and carriage scale, so they are held unless given a prior.
//! Checked against what each must do, independently of how the fit does it: a prior frees
//! what the locks hold, and the data move it; a tolerance of 0 holds it; a bound that the
//! free fit respects changes nothing, one it violates is met exactly.

mod common;

use std::path::{Path, PathBuf};

use common::{json, ok, refused, write};

/// The real delta: a tower 0.3 mm out, an arm 0.25 mm short, switches off, one rail leaning
/// 1 mrad and one carriage's steps 0.2 % long.
const TRUTH: [(&str, f64); 7] = [
    ("radius_a", 0.3),
    ("arm_c", -0.25),
    ("endstop_a", 2.0),
    ("endstop_b", 0.8),
    ("endstop_c", -2.0),
    ("tilt_radial_a", 1e-3),
    ("scale_b", 2e-3),
];

/// delta.toml, real.toml, probes.csv (7×7 at z = 0, 10 µm noise) and distances.csv (14
/// pairs of those noisy positions).
fn setup(name: &str) -> PathBuf {
    let dir = common::setup("priors", name);
    let nominal = ok(&dir, &["machine", "--kind", "linear-delta"]);
    write(&dir, "delta.toml", &nominal);
    let mut real = nominal;
    for (n, v) in TRUTH {
        real = real.replace(&format!("\n{n} = 0.0 "), &format!("\n{n} = {v} "));
    }
    write(&dir, "real.toml", &real);
    let plan = [
        "plan",
        "--machine",
        "delta.toml",
        "--grid",
        "7x7",
        "--region",
        "-80,80,-80,80,-1,1",
    ];
    ok(&dir, &[&plan[..], &["-o", "plan.csv"]].concat());
    let measure = [
        "measure",
        "--machine",
        "real.toml",
        "--poses",
        "plan.csv",
        "--noise-um",
        "10",
    ];
    ok(&dir, &[&measure[..], &["-o", "meas.csv"]].concat());
    let rows = rows(&std::fs::read_to_string(dir.join("meas.csv")).expect("meas"));
    let mut probes = String::from("a,b,c,z\n");
    for r in &rows {
        probes += &format!("{},{},{},{}\n", r["a"], r["b"], r["c"], r["z"]);
    }
    write(&dir, "probes.csv", &probes);
    let mut distances = String::from("a1,b1,c1,a2,b2,c2,distance\n");
    for k in 0..14 {
        let (p, q) = (&rows[(3 * k) % 49], &rows[(3 * k + 24) % 49]);
        let d = ["x", "y", "z"]
            .iter()
            .map(|n| (p[*n] - q[*n]).powi(2))
            .sum::<f64>()
            .sqrt();
        let ends = [p["a"], p["b"], p["c"], q["a"], q["b"], q["c"]].map(|v| v.to_string());
        distances += &format!("{},{d}\n", ends.join(","));
    }
    write(&dir, "distances.csv", &distances);
    dir
}

fn rows(text: &str) -> Vec<std::collections::HashMap<String, f64>> {
    let mut lines = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty());
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_owned)
        .collect();
    lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(|v| v.parse().expect("number")))
                .collect()
        })
        .collect()
}

fn identify(dir: &Path, extra: &[&str]) -> serde_json::Value {
    let base = [
        "identify",
        "--machine",
        "delta.toml",
        "--measurements",
        "probes.csv",
        "--distances",
        "distances.csv",
        "--distance-sigma-um",
        "15",
        "-o",
        "id.toml",
        "--force",
        "--json",
    ];
    json(dir, &[&base[..], extra].concat())
}

fn value(r: &serde_json::Value, name: &str) -> f64 {
    r["parameters"][name]["value"].as_f64().expect("value")
}

fn determined(r: &serde_json::Value, name: &str) -> bool {
    r["parameters"][name]["std_error"].as_f64().is_some()
}

const TILTS_AND_SCALES: [&str; 9] = [
    "tilt_radial_a",
    "tilt_radial_b",
    "tilt_radial_c",
    "tilt_tangential_a",
    "tilt_tangential_b",
    "tilt_tangential_c",
    "scale_a",
    "scale_b",
    "scale_c",
];

fn tolerance_file(dir: &Path, name: &str, tilt: &str, scale: &str) {
    let mut text = String::from("[tolerances]\n");
    for p in TILTS_AND_SCALES {
        let sigma = if p.starts_with("tilt") { tilt } else { scale };
        text += &format!("{p} = {{ normal = {sigma} }}\n");
    }
    write(dir, name, &text);
}

#[test]
fn a_prior_frees_what_one_height_holds_and_a_zero_tolerance_holds() {
    let dir = setup("free");
    let held = identify(&dir, &[]);
    for p in TILTS_AND_SCALES {
        assert!(
            !determined(&held, p) && value(&held, p) == 0.0,
            "{p} held without a prior"
        );
    }
    tolerance_file(&dir, "wide.toml", "1e-3", "2e-3");
    let regularised = identify(&dir, &["--tolerances", "wide.toml"]);
    for p in TILTS_AND_SCALES {
        assert!(determined(&regularised, p), "{p} is free under its prior");
    }
    assert!(
        value(&regularised, "tilt_radial_a").abs() > 1e-5,
        "the data move the leaning rail"
    );
    // A tolerance of 0 holds its parameter exactly.
    write(&dir, "zero.toml", "[tolerances]\narm_c = { normal = 0.0 }\n");
    let zero = identify(&dir, &["--tolerances", "zero.toml"]);
    assert!(value(&zero, "arm_c") == 0.0 && !determined(&zero, "arm_c"));
}

#[test]
fn a_bound_the_fit_respects_changes_nothing_and_one_it_violates_is_met() {
    let dir = setup("bounds");
    let free = identify(&dir, &[]);
    let arm = value(&free, "arm_c");
    assert!(arm < -0.15, "the short arm is found: {arm}");
    let around = format!("arm_c={}:0.05", arm - 0.05);
    let loose = identify(&dir, &["--bounds", &around]);
    for p in ["arm_c", "radius_c", "endstop_b"] {
        assert!((value(&loose, p) - value(&free, p)).abs() < 1e-9, "{p}");
    }
    let tight = identify(&dir, &["--bounds", "arm_c=-0.1:0.1", "--loss", "huber"]);
    let bounded = value(&tight, "arm_c");
    assert!((bounded + 0.1).abs() < 1e-9, "arm_c {bounded} stops at its bound");
}

#[test]
fn bad_bounds_and_tolerance_files_are_refused_by_name() {
    let dir = setup("bad");
    let base = [
        "identify",
        "--machine",
        "delta.toml",
        "--measurements",
        "probes.csv",
        "-o",
        "id.toml",
    ];
    let with = |extra: &[&'static str]| -> Vec<&str> { [&base[..], extra].concat() };
    refused(
        &dir,
        &with(&["--bounds", "rod_a=0:1"]),
        &["`rod_a` is not an error parameter of a linear-delta"],
    );
    refused(
        &dir,
        &with(&["--bounds", "arm_a=1:0"]),
        &["lower bound 1 above its upper bound 0"],
    );
    refused(
        &dir,
        &with(&["--bounds", "arm_a=0:nan"]),
        &["upper bound of `arm_a`, `nan`"],
    );
    write(
        &dir,
        "tol.toml",
        "[tolerances]\narm_a = { normal = 0.3 }\nrod_b = { normal = 1 }\n",
    );
    refused(
        &dir,
        &with(&["--tolerances", "tol.toml"]),
        &["tol.toml:3:", "rod_b"],
    );
    write(&dir, "neg.toml", "[tolerances]\narm_a = { normal = -0.3 }\n");
    refused(
        &dir,
        &with(&["--tolerances", "neg.toml"]),
        &["neg.toml:2:", "arm_a"],
    );
    refused(&dir, &with(&["--tolerances", "missing.toml"]), &["missing.toml"]);
    // The tolerance file is an input: never the output, with or without --frame.
    write(&dir, "tol.toml", "[tolerances]\narm_a = { normal = 0.3 }\n");
    for frame in [&[][..], &["--frame"][..]] {
        let args = [
            &base[..5],
            frame,
            &["--tolerances", "tol.toml", "-o", "tol.toml", "--force"],
        ]
        .concat();
        refused(&dir, &args, &["tol.toml is also an input"]);
    }
    refused(
        &dir,
        &with(&["--tolerances", "tol.toml", "--weights", "klipper"]),
        &["--tolerances would change that fit"],
    );
}
