//! Gross errors in `calibrate` for the linear delta and the Stewart platform through the
//! binary (the scissor's map-data test in N dimensions): clean measurements pass, a pose
//! 0.5 mm or 0.5° off is refused with file, line, how far off, the statistic and its
//! threshold (nothing written); `--drop-outliers` leaves it out of a scattered map (the
//! same map, bit for bit, as that of the file without its line) and stands the
//! neighbours' prediction in for it on a grid.

mod common;

use std::path::Path;

use common::kinds::*;
use common::{json, offset, ok, pkcal, refused_naming, write};

/// `from` without data row `row` (line row + 2), written to `to`.
fn without(dir: &Path, from: &str, row: usize, to: &str) {
    let text = std::fs::read_to_string(dir.join(from)).expect("file");
    let kept: Vec<&str> = text
        .lines()
        .enumerate()
        .filter(|(i, _)| *i != row + 1)
        .map(|(_, l)| l)
        .collect();
    write(dir, to, &(kept.join("\n") + "\n"));
}

fn calibrate<'a>(machine: &'a str, measurements: &'a str, out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "calibrate",
        "--machine",
        machine,
        "--measurements",
        measurements,
        "-o",
        out,
    ];
    args.extend_from_slice(extra);
    args
}

/// The `field` of a map file (its coefficients: what compensation evaluates).
fn field(dir: &Path, map: &str) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join(map)).expect("map");
    serde_json::from_str::<serde_json::Value>(&text).expect("json")["field"].clone()
}

#[test]
fn a_delta_pose_half_a_millimetre_off_is_refused_then_dropped_bit_for_bit() {
    let dir = folder("map-outliers-delta");
    delta_measured(&dir);
    let m = "linear-delta.toml";
    // Clean (noise-free) measurements pass on the grid and the RBF.
    json(&dir, &calibrate(m, "measured.csv", "clean.json", &["--json"]));
    let clean = json(
        &dir,
        &calibrate(
            m,
            "measured.csv",
            "clean-rbf.json",
            &["--method", "rbf", "--json"],
        ),
    );
    assert_eq!(clean["dropped_lines"], serde_json::json!([]), "{clean}");
    // Data row 40 (line 42) 0.5 mm off in x.
    offset(&dir, "measured.csv", 40, "x", 0.5);
    refused_naming(
        &dir,
        &calibrate(m, "measured.csv", "map.json", &[]),
        "map.json",
        &[
            "1 gross error(s)",
            "measured.csv:42 (",
            "µm off",
            "local σ",
            "threshold",
            "--drop-outliers",
            "nothing was written",
        ],
    );
    let args = calibrate(
        m,
        "measured.csv",
        "dropped.json",
        &["--method", "rbf", "--drop-outliers", "--json"],
    );
    let o = pkcal(&dir, &args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("warning: left out: 1 gross error(s)"));
    let dropped: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(dropped["dropped_lines"], serde_json::json!([42]), "{dropped}");
    assert_eq!(dropped["samples"], 244);
    without(&dir, "measured.csv", 40, "without.csv");
    json(
        &dir,
        &calibrate(m, "without.csv", "without.json", &["--method", "rbf", "--json"]),
    );
    assert_eq!(
        field(&dir, "dropped.json"),
        field(&dir, "without.json"),
        "bit for bit"
    );
    // A grid needs every node: the neighbours' prediction stands in, and the map file
    // keeps the reading left out for audit.
    let grid = json(
        &dir,
        &calibrate(m, "measured.csv", "grid.json", &["--drop-outliers", "--json"]),
    );
    assert_eq!(
        (grid["samples"].clone(), grid["dropped_lines"].clone()),
        (245.into(), serde_json::json!([42]))
    );
    let text = std::fs::read_to_string(dir.join("grid.json")).expect("map");
    let audit = &serde_json::from_str::<serde_json::Value>(&text).expect("json")["audit"];
    assert_eq!(audit["dropped_outliers"][0]["line"], 42, "{audit}");
    // The stand-in is about the clean error there: the error without a map is the clean data's.
    let before = |v: &serde_json::Value| v["before_rms_um"].as_f64().expect("before");
    assert!(
        (before(&grid) - before(&clean)).abs() < 0.01 * before(&clean),
        "{grid} {clean}"
    );
}

/// stewart.toml, real.toml with [`STEWART_ERRORS`], and `measured.csv`: 150 random poses
/// measured with 2 µm and 0.002° of noise.
fn stewart_measured(dir: &Path) {
    with_errors(dir, "stewart", "real.toml", STEWART_ERRORS);
    let plan = ok(
        dir,
        &[
            "plan",
            "--machine",
            "stewart.toml",
            "--random",
            "150",
            "--seed",
            "9",
        ],
    );
    write(dir, "plan.csv", &plan);
    ok(
        dir,
        &[
            "measure",
            "--machine",
            "real.toml",
            "--poses",
            "plan.csv",
            "--noise-um",
            "2",
            "-o",
            "measured.csv",
        ],
    );
}

#[test]
fn a_stewart_pose_half_a_degree_or_millimetre_off_is_found_and_dropped_bit_for_bit() {
    let dir = folder("map-outliers-stewart");
    stewart_measured(&dir);
    let m = "stewart.toml";
    let rbf = ["--method", "rbf", "--json"];
    let clean = json(&dir, &calibrate(m, "measured.csv", "clean.json", &rbf));
    assert_eq!(clean["dropped_lines"], serde_json::json!([]), "{clean}");
    let rows = rows(&dir, "measured.csv").len();
    // Data row 11 (line 13) 0.5° off in b; data row 70 (line 72) 0.5 mm off in y.
    offset(&dir, "measured.csv", 11, "b", 0.5);
    refused_naming(
        &dir,
        &calibrate(m, "measured.csv", "map.json", &["--method", "rbf"]),
        "map.json",
        &[
            "measured.csv:13 (",
            "mdeg off",
            "threshold",
            "nothing was written",
        ],
    );
    offset(&dir, "measured.csv", 70, "y", 0.5);
    let text = String::from_utf8_lossy(
        &pkcal(
            &dir,
            &calibrate(m, "measured.csv", "map.json", &["--method", "rbf"]),
        )
        .stderr,
    )
    .into_owned();
    assert!(
        text.contains("2 gross error(s)") && text.contains("measured.csv:72 ("),
        "{text}"
    );
    let with = [&rbf[..], &["--drop-outliers"]].concat();
    let dropped = json(&dir, &calibrate(m, "measured.csv", "dropped.json", &with));
    assert_eq!(dropped["dropped_lines"], serde_json::json!([13, 72]), "{dropped}");
    assert_eq!(dropped["samples"], rows - 2);
    without(&dir, "measured.csv", 70, "w1.csv");
    without(&dir, "w1.csv", 11, "without.csv");
    json(&dir, &calibrate(m, "without.csv", "without.json", &rbf));
    assert_eq!(
        field(&dir, "dropped.json"),
        field(&dir, "without.json"),
        "bit for bit"
    );
}
