//! Helpers of the generic-kind workflow tests: default machine files of every kind,
//! real machines with known errors, CSV rows, `pkcal fk`, and `identify` reports.

use std::path::{Path, PathBuf};

use super::{ok, write};

/// A fresh folder holding `K.toml`, the default (nominal) machine of each kind.
pub fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pkcal-generic-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    for kind in ["scissor-2015", "linear-delta", "stewart"] {
        write(
            &dir,
            &format!("{kind}.toml"),
            &ok(&dir, &["machine", "--kind", kind]),
        );
    }
    dir
}

/// Writes `file`: the kind's nominal machine file with some error parameters set.
pub fn with_errors(dir: &Path, kind: &str, file: &str, errors: &[(&str, f64)]) {
    let mut text = std::fs::read_to_string(dir.join(format!("{kind}.toml"))).expect("read");
    for (name, value) in errors {
        let from = format!("\n{name} = 0.0 ");
        assert!(text.contains(&from), "{kind} has no error {name}");
        text = text.replace(&from, &format!("\n{name} = {value:?} "));
    }
    write(dir, file, &text);
}

/// The errors of the real delta: every kind of parameter, a few per cent of a mm or a
/// mrad, as a printer straight from assembly has.
pub const DELTA_ERRORS: &[(&str, f64)] = &[
    ("radius_a", 0.3),
    ("angle_b", 0.2),
    ("arm_c", -0.25),
    ("endstop_a", 0.8),
    ("tilt_radial_b", 1e-3),
    ("tilt_tangential_c", -8e-4),
    ("scale_a", 2e-3),
];

pub const STEWART_ERRORS: &[(&str, f64)] = &[
    ("base_1_x", 0.3),
    ("base_5_y", -0.15),
    ("platform_3_z", -0.2),
    ("leg_2", 0.5),
    ("scale_4", 1e-3),
];

/// The rows of a CSV file as numbers (header dropped).
pub fn rows(dir: &Path, file: &str) -> Vec<Vec<f64>> {
    std::fs::read_to_string(dir.join(file))
        .expect("read")
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().expect("a number")).collect())
        .collect()
}

/// `pkcal fk` of `machine` at `command` (the kind's forward kinematics, its own command).
pub fn fk(dir: &Path, machine: &str, command: &[f64], guess: Option<&[f64]>) -> Vec<f64> {
    let mut args: Vec<String> = vec!["fk".into(), "--machine".into(), machine.into()];
    args.extend(command.iter().map(|v| format!("{v:?}")));
    if let Some(g) = guess {
        let g: Vec<String> = g.iter().map(|v| format!("{v:?}")).collect();
        args.push(format!("--guess={}", g.join(",")));
    }
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    ok(dir, &refs)
        .split_whitespace()
        .map(|t| t.parse().expect("a number"))
        .collect()
}

pub fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
}

/// Plan a 7×7×5 grid inside the print radius, measure it on the real delta, fit a map.
pub fn delta_measured(dir: &Path) {
    with_errors(dir, "linear-delta", "real.toml", DELTA_ERRORS);
    let plan = ok(
        dir,
        &[
            "plan",
            "--machine",
            "linear-delta.toml",
            "--grid",
            "7x7x5",
            "--region",
            "-80,80,-80,80,10,250",
        ],
    );
    assert!(plan.starts_with("x,y,z\n"), "{plan}");
    write(dir, "plan.csv", &plan);
    assert_eq!(
        rows(dir, "plan.csv").len(),
        245,
        "the whole grid lies in the workspace"
    );
    ok(
        dir,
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
    let header = std::fs::read_to_string(dir.join("measured.csv")).expect("read");
    assert!(
        header.starts_with("a,b,c,x,y,z,x_target,y_target,z_target\n"),
        "{header}"
    );
}

/// The identified machine file's parameters from `identify --json`: (value, std error).
pub fn parameters(report: &serde_json::Value) -> Vec<(String, f64, Option<f64>)> {
    report["parameters"]
        .as_object()
        .expect("parameters")
        .iter()
        .map(|(n, v)| {
            (
                n.clone(),
                v["value"].as_f64().expect("value"),
                v["std_error"].as_f64(),
            )
        })
        .collect()
}

pub fn truth(errors: &[(&str, f64)], name: &str) -> f64 {
    errors.iter().find(|(n, _)| *n == name).map_or(0.0, |(_, v)| *v)
}
