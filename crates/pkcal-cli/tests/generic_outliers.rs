//! Gross errors in `identify` for the linear delta (bed probes `a,b,c,z` and distances)
//! and the Stewart platform (full poses), end to end on noisy data from `pkcal measure`:
//! clean data pass; one probe 1 mm off, one distance 0.5 mm off, one pose 0.5° off is
//! refused with file, line, residual and threshold (nothing written), left out by
//! `--drop-outliers` and down-weighted by `--loss huber` (both together: left out, then the
//! rest fitted with Huber's loss, the same machine as Huber's fit of the file without it),
//! its line reported in text and `--json` (`outlier_lines`, the scissor's key).

mod common;

use std::path::{Path, PathBuf};

use common::{json, offset, ok, refused_naming, write};

/// The real delta: a tower out, an arm short, switches off.
const DELTA_TRUTH: [(&str, f64); 4] = [
    ("radius_a", 0.3),
    ("arm_c", -0.25),
    ("endstop_a", 1.0),
    ("endstop_c", -0.6),
];

/// Header and rows (as text cells) of a CSV file, comments left out.
fn cells(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut lines = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty());
    let header = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines.map(|l| l.split(',').map(str::to_owned).collect()).collect();
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).expect("column")
}

/// Writes `rows` of `columns` (of `header`) as a CSV file with a header line: data row k
/// is on line k + 2.
fn write_csv(dir: &Path, file: &str, header: &[String], rows: &[Vec<String>], columns: &[&str]) {
    let mut text = columns.join(",") + "\n";
    for r in rows {
        let v: Vec<&str> = columns.iter().map(|c| r[col(header, c)].as_str()).collect();
        text += &(v.join(",") + "\n");
    }
    write(dir, file, &text);
}

/// delta.toml and real.toml; probes.csv (7×7 at two heights, 2 µm noise) and
/// distances.csv (20 pairs) from `pkcal measure`.
fn delta(name: &str) -> PathBuf {
    let dir = common::setup("gen-outliers", name);
    let nominal = ok(&dir, &["machine", "--kind", "linear-delta"]);
    write(&dir, "delta.toml", &nominal);
    let mut real = nominal;
    for (n, v) in DELTA_TRUTH {
        real = real.replace(&format!("\n{n} = 0.0 "), &format!("\n{n} = {v} "));
    }
    write(&dir, "real.toml", &real);
    let plan = ["plan", "--machine", "delta.toml", "--grid", "7x7x2"];
    ok(
        &dir,
        &[&plan[..], &["--region", "-80,80,-80,80,0,60", "-o", "plan.csv"]].concat(),
    );
    let measure = [
        "measure",
        "--machine",
        "real.toml",
        "--poses",
        "plan.csv",
        "--noise-um",
        "2",
    ];
    ok(&dir, &[&measure[..], &["-o", "meas.csv"]].concat());
    let (header, rows) = cells(&std::fs::read_to_string(dir.join("meas.csv")).expect("meas"));
    assert_eq!(rows.len(), 98);
    write_csv(&dir, "probes.csv", &header, &rows, &["a", "b", "c", "z"]);
    let at = |r: &Vec<String>, n: &str| r[col(&header, n)].parse::<f64>().expect("number");
    let mut distances = String::from("a1,b1,c1,a2,b2,c2,distance\n");
    for k in 0..20 {
        let (p, q) = (&rows[(5 * k) % 98], &rows[(5 * k + 47) % 98]);
        let d = ["x", "y", "z"]
            .iter()
            .map(|n| (at(p, n) - at(q, n)).powi(2))
            .sum::<f64>()
            .sqrt();
        let ends: Vec<String> = [p, q]
            .iter()
            .flat_map(|r| ["a", "b", "c"].map(|n| r[col(&header, n)].clone()))
            .collect();
        distances += &format!("{},{d}\n", ends.join(","));
    }
    write(&dir, "distances.csv", &distances);
    dir
}

const DELTA_ID: [&str; 12] = [
    "identify",
    "--machine",
    "delta.toml",
    "--measurements",
    "probes.csv",
    "--distances",
    "distances.csv",
    "--sigma-um",
    "2",
    "--distance-sigma-um",
    "2",
    "--json",
];

/// The refusal of `args -o output`: its stderr holds every needle, `output` is not written.
fn refused_with(dir: &Path, args: &[&str], output: &str, needles: &[&str]) {
    refused_naming(dir, &[args, &["-o", output]].concat(), output, needles);
}

#[test]
fn clean_delta_data_pass_the_test() {
    let dir = delta("clean");
    let r = json(&dir, &[&DELTA_ID[..], &["-o", "id.toml"]].concat());
    assert_eq!(r["outlier_lines"], serde_json::json!([]), "{r}");
    assert_eq!(r["loss"], "l2");
}

#[test]
fn a_probe_one_millimetre_off_is_refused_dropped_or_down_weighted() {
    let dir = delta("probe");
    // Data row 29 of probes.csv (from 0): line 31.
    offset(&dir, "probes.csv", 29, "z", 1.0);
    refused_with(
        &dir,
        &DELTA_ID[..11],
        "refused.toml",
        &[
            "probes.csv:31",
            "residual z -0.99",
            "robust σ",
            "threshold",
            "--drop-outliers",
            "nothing was written",
        ],
    );
    let dropped = json(
        &dir,
        &[&DELTA_ID[..], &["--drop-outliers", "-o", "dropped.toml"]].concat(),
    );
    assert_eq!(dropped["dropped_lines"], serde_json::json!([31]), "{dropped}");
    assert_eq!(dropped["outlier_lines"], serde_json::json!([31]));
    assert_eq!(dropped["poses"], 97);
    let residual = dropped["gross_errors"][0]["residual"][0]
        .as_f64()
        .expect("residual");
    assert!((residual + 1.0).abs() < 0.02, "{residual}");
    let huber = json(
        &dir,
        &[&DELTA_ID[..], &["--loss", "huber", "-o", "huber.toml"]].concat(),
    );
    assert_eq!(huber["outlier_lines"], serde_json::json!([31]), "{huber}");
    assert_eq!(huber["loss"], "huber");
    // The text report names the line too.
    let text = ok(
        &dir,
        &[&DELTA_ID[..11], &["--drop-outliers", "-o", "t.toml"]].concat(),
    );
    assert!(text.contains("left out (--drop-outliers), lines: [31]"), "{text}");
}

#[test]
fn a_distance_half_a_millimetre_off_is_named_by_its_line() {
    let dir = delta("distance");
    offset(&dir, "distances.csv", 6, "distance", 0.5);
    refused_with(
        &dir,
        &DELTA_ID[..11],
        "refused.toml",
        &["distances.csv:8", "residual distance -0.49", "threshold"],
    );
    let r = json(
        &dir,
        &[&DELTA_ID[..], &["--drop-outliers", "-o", "d.toml"]].concat(),
    );
    assert_eq!(r["dropped_lines"], serde_json::json!([8]), "{r}");
    assert_eq!(r["distances"], 19);
}

#[test]
fn huber_and_drop_together_drop_then_fit_the_rest_with_huber() {
    let dir = delta("both");
    offset(&dir, "probes.csv", 29, "z", 1.0);
    let both = json(
        &dir,
        &[
            &DELTA_ID[..],
            &["--loss", "huber", "--drop-outliers", "-o", "both.toml"],
        ]
        .concat(),
    );
    assert_eq!(both["dropped_lines"], serde_json::json!([31]), "{both}");
    assert_eq!(both["outlier_lines"], serde_json::json!([31]));
    assert_eq!(both["loss"], "huber");
    assert_eq!(both["poses"], 97);
    // The same machine, bit for bit, as Huber's fit of the file without that line.
    let text = std::fs::read_to_string(dir.join("probes.csv")).expect("probes");
    let kept: Vec<&str> = text
        .lines()
        .enumerate()
        .filter(|(i, _)| *i != 30)
        .map(|(_, l)| l)
        .collect();
    write(&dir, "rest.csv", &(kept.join("\n") + "\n"));
    let rest: Vec<&str> = DELTA_ID
        .iter()
        .map(|a| if *a == "probes.csv" { "rest.csv" } else { a })
        .collect();
    json(
        &dir,
        &[&rest[..], &["--loss", "huber", "-o", "rest.toml"]].concat(),
    );
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).expect("machine");
    assert_eq!(read("both.toml"), read("rest.toml"));
    // The text report says both.
    let text = ok(
        &dir,
        &[
            &DELTA_ID[..11],
            &["--loss", "huber", "--drop-outliers", "-o", "t.toml"],
        ]
        .concat(),
    );
    assert!(text.contains("left out (--drop-outliers), lines: [31]"), "{text}");
}

#[test]
fn a_stewart_pose_half_a_degree_off_is_found() {
    let dir = common::kinds::folder("outliers-stewart");
    common::kinds::with_errors(&dir, "stewart", "real.toml", common::kinds::STEWART_ERRORS);
    let plan = ok(
        &dir,
        &[
            "plan",
            "--machine",
            "stewart.toml",
            "--random",
            "60",
            "--seed",
            "3",
        ],
    );
    write(&dir, "plan.csv", &plan);
    // Measured with noise (2 µm, 2 mdeg): clean; then one reading's `b` is 0.5° off.
    let measure = [
        "measure",
        "--machine",
        "real.toml",
        "--poses",
        "plan.csv",
        "--noise-um",
        "2",
    ];
    ok(&dir, &[&measure[..], &["-o", "meas.csv"]].concat());
    let (header, rows) = cells(&std::fs::read_to_string(dir.join("meas.csv")).expect("meas"));
    let columns = ["l1", "l2", "l3", "l4", "l5", "l6", "x", "y", "z", "a", "b", "c"];
    write_csv(&dir, "poses.csv", &header, &rows, &columns);
    let id = [
        "identify",
        "--machine",
        "stewart.toml",
        "--measurements",
        "poses.csv",
        "--sigma-um",
        "2",
        "--sigma-deg",
        "0.002",
    ];
    let clean = json(&dir, &[&id[..], &["--json", "-o", "clean.toml"]].concat());
    assert_eq!(clean["outlier_lines"], serde_json::json!([]), "{clean}");
    offset(&dir, "poses.csv", 11, "b", 0.5);
    refused_with(
        &dir,
        &id,
        "refused.toml",
        &["poses.csv:13", "b -0.49", "°", "threshold"],
    );
    let r = json(
        &dir,
        &[&id[..], &["--drop-outliers", "--json", "-o", "d.toml"]].concat(),
    );
    assert_eq!(r["dropped_lines"], serde_json::json!([13]), "{r}");
    let h = json(
        &dir,
        &[&id[..], &["--loss", "huber", "--json", "-o", "h.toml"]].concat(),
    );
    assert_eq!(h["outlier_lines"], serde_json::json!([13]), "{h}");
}
