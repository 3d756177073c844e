//! `compensate --path` and `montecarlo --spec-um` / `--sweep-grid` for the linear delta and
//! the Stewart platform, through the `pkcal` binary.

mod common;

use std::path::Path;

use common::kinds::*;
use common::{json, ok, pkcal, refused, write};

/// The split command file of `compensate --path` at `tol_um`, as rows `x,y,z,a,b,c`, and
/// the message.
fn split(dir: &Path, machine: &str, path: &str, tol_um: &str, out: &str) -> (Vec<Vec<f64>>, String) {
    let args = [
        "compensate",
        "--machine",
        machine,
        "--map",
        "map.json",
        "--path",
        path,
        "--tolerance-um",
        tol_um,
        "-o",
        out,
        "--force",
    ];
    let o = pkcal(dir, &args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (rows(dir, out), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// Distance from p to the segment a–b (closed form).
fn to_segment(p: &[f64], a: &[f64], b: &[f64]) -> f64 {
    let ab: Vec<f64> = a.iter().zip(b).map(|(a, b)| b - a).collect();
    let ap: Vec<f64> = a.iter().zip(p).map(|(a, p)| p - a).collect();
    let len_sq: f64 = ab.iter().map(|v| v * v).sum();
    let t = if len_sq > 0.0 {
        (ap.iter().zip(&ab).map(|(x, y)| x * y).sum::<f64>() / len_sq).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ap.iter()
        .zip(&ab)
        .map(|(x, y)| (x - t * y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The given path's targets appear in the split path, in order; the segment of each row.
fn segments(path: &[Vec<f64>], split: &[Vec<f64>], m: usize) -> Vec<usize> {
    assert_eq!(
        &split[0][..m],
        &path[0][..],
        "the path starts at its first target"
    );
    let mut k = 0;
    let mut of = Vec::new();
    for row in &split[1..] {
        of.push(k);
        if row[..m] == path[k + 1][..] {
            k += 1;
        }
    }
    assert_eq!(k, path.len() - 1, "every target of the path is in the split path");
    of
}

#[test]
fn a_delta_path_is_split_and_the_real_motion_stays_near_its_lines() {
    let dir = folder("delta-path");
    delta_measured(&dir);
    ok(
        &dir,
        &[
            "calibrate",
            "--machine",
            "linear-delta.toml",
            "--measurements",
            "measured.csv",
            "-o",
            "map.json",
        ],
    );
    write(&dir, "path.csv", "x,y,z\n-60,-50,30\n60,-40,200\n0,60,120\n");
    let path = rows(&dir, "path.csv");
    let (fine, message) = split(&dir, "linear-delta.toml", "path.csv", "2", "fine.csv");
    assert!(message.contains("3 path points split into"), "{message}");
    let (coarse, _) = split(&dir, "linear-delta.toml", "path.csv", "50", "coarse.csv");
    assert!(
        fine.len() > coarse.len() && coarse.len() > path.len(),
        "{} / {}",
        fine.len(),
        coarse.len()
    );
    // The real machine (`pkcal fk` of real.toml) at a quarter, half and three quarters of
    // each piece's commands: within the tolerance of the path's line plus the map's own
    // error (under 1 µm on this grid, tests/generic_workflow.rs).
    let of = segments(&path, &coarse, 3);
    let mut worst = 0.0f64;
    for (i, w) in coarse.windows(2).enumerate() {
        for s in [0.25, 0.5, 0.75] {
            let q: Vec<f64> = (3..6).map(|k| w[0][k] + (w[1][k] - w[0][k]) * s).collect();
            let p = fk(&dir, "real.toml", &q, None);
            worst = worst.max(to_segment(&p, &path[of[i]], &path[of[i] + 1]) * 1e3);
        }
    }
    assert!(worst <= 51.0, "{worst} µm");
    segments(&path, &fine, 3);
}

#[test]
fn a_stewart_path_is_split_counting_rotations_and_refusals_name_the_line() {
    let dir = common::setup("gen-paths", "stewart");
    let nominal = ok(&dir, &["machine", "--kind", "stewart"]);
    write(&dir, "stewart.toml", &nominal);
    write(
        &dir,
        "real.toml",
        &nominal.replace("\nleg_3 = 0.0 ", "\nleg_3 = 0.4 "),
    );
    // 120 poses about home within ±5 mm and ±1° (a fixed LCG), as tests/generic_stewart_map.rs.
    let mut state = 1u64;
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let mut plan = String::from("x,y,z,a,b,c\n");
    for _ in 0..120 {
        let cells: Vec<String> = (0..6)
            .map(|d| if d == 2 { 350.0 } else { 0.0 } + next() * if d < 3 { 5.0 } else { 1.0 })
            .map(|v: f64| format!("{v:?}"))
            .collect();
        plan.push_str(&(cells.join(",") + "\n"));
    }
    write(&dir, "plan.csv", &plan);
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
            "stewart.toml",
            "--measurements",
            "measured.csv",
            "--method",
            "rbf",
            "-o",
            "map.json",
        ],
    );
    write(
        &dir,
        "path.csv",
        "x,y,z,a,b,c\n-4,-4,346,-0.8,0.5,-0.9\n4,3,354,0.8,-0.6,0.9\n",
    );
    let (fine, message) = split(&dir, "stewart.toml", "path.csv", "0.5", "fine.csv");
    assert!(message.contains("a rotation θ counts as"), "{message}");
    let (coarse, _) = split(&dir, "stewart.toml", "path.csv", "20", "coarse.csv");
    assert!(fine.len() > coarse.len(), "{} / {}", fine.len(), coarse.len());
    segments(&rows(&dir, "path.csv"), &fine, 6);
    // The path's own targets get the commands `--targets` gives them.
    ok(
        &dir,
        &[
            "compensate",
            "--machine",
            "stewart.toml",
            "--map",
            "map.json",
            "--targets",
            "path.csv",
            "-o",
            "targets.csv",
        ],
    );
    let targets = rows(&dir, "targets.csv");
    assert_eq!(fine.first(), targets.first());
    assert_eq!(fine.last(), targets.last());
    // A path point outside the map's region is refused with its file and line.
    write(&dir, "far.csv", "x,y,z,a,b,c\n0,0,350,0,0,0\n40,0,350,0,0,0\n");
    refused(
        &dir,
        &[
            "compensate",
            "--machine",
            "stewart.toml",
            "--map",
            "map.json",
            "--path",
            "far.csv",
            "-o",
            "x.csv",
        ],
        &["far.csv:3"],
    );
    write(&dir, "one.csv", "x,y,z,a,b,c\n0,0,350,0,0,0\n");
    refused(
        &dir,
        &[
            "compensate",
            "--machine",
            "stewart.toml",
            "--map",
            "map.json",
            "--path",
            "one.csv",
            "-o",
            "x.csv",
        ],
        &["one.csv", "at least two"],
    );
}

fn montecarlo(dir: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "montecarlo",
        "--kind",
        "linear-delta",
        "--tolerances",
        "tol.toml",
        "--machines",
        "6",
        "--targets",
        "20",
        "--seed",
        "4",
        "--json",
    ];
    args.extend_from_slice(extra);
    json(dir, &args)
}

#[test]
fn delta_montecarlo_gives_the_share_within_spec_and_sweeps_grids() {
    let dir = common::setup("gen-paths", "mc");
    let tol =
        "kind = \"linear-delta\"\n[tolerances]\nradius_a = { normal = 0.3 }\nendstop_b = { uniform = 2.0 }\n";
    write(&dir, "tol.toml", tol);
    let one = montecarlo(&dir, &["--grid", "5x5x4", "--spec-um", "1000000"]);
    let all = one["succeeded"].as_f64().expect("count") / 6.0;
    assert_eq!(one["share_within_spec"].as_f64(), Some(all), "{one}");
    // A spec at the median machine's largest error: about half within, never all.
    let p50 = one["after_max_um"]["p50"].as_f64().expect("p50");
    let half = montecarlo(&dir, &["--grid", "5x5x4", "--spec-um", &format!("{p50}")]);
    let share = half["share_within_spec"].as_f64().expect("share");
    assert!((0.5..1.0).contains(&share), "{share}");
    let sweep = montecarlo(&dir, &["--sweep-grid", "4,5x5x4,3x3x2"]);
    let rows = sweep["sweep"].as_array().expect("rows");
    assert_eq!(rows.len(), 3);
    assert_eq!(
        rows[1]["after_max_um"], one["after_max_um"],
        "a sweep row is the run on its grid"
    );
    assert_eq!(
        rows[0]["grid"],
        serde_json::json!([4, 4, 4]),
        "a bare 4 is 4 on every axis"
    );
    assert_eq!(
        (rows[0]["poses"].as_u64(), rows[2]["poses"].as_u64()),
        (Some(64), Some(18))
    );
    assert_eq!(rows[2]["method"], "map (rbf)", "fewer than 4 per axis: no spline");
    let table = ok(
        &dir,
        &[
            "montecarlo",
            "--kind",
            "linear-delta",
            "--tolerances",
            "tol.toml",
            "--machines",
            "6",
            "--targets",
            "20",
            "--seed",
            "4",
            "--sweep-grid",
            "4x4x4,5x5x4",
            "--spec-um",
            "50",
        ],
    );
    assert!(
        table.contains("5×5×4") && table.contains("within spec"),
        "{table}"
    );
    let bad = pkcal(
        &dir,
        &[
            "montecarlo",
            "--kind",
            "linear-delta",
            "--tolerances",
            "tol.toml",
            "--sweep-grid",
            "3x3x3x3",
        ],
    );
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        bad.status.code() == Some(2) && err.contains("\"3x3x3x3\""),
        "{err}"
    );
}

#[test]
fn stewart_montecarlo_takes_a_spec() {
    let dir = common::setup("gen-paths", "mc-stewart");
    write(
        &dir,
        "tol.toml",
        "kind = \"stewart\"\n[tolerances]\nleg_3 = { uniform = 0.3 }\n",
    );
    let r = json(
        &dir,
        &[
            "montecarlo",
            "--kind",
            "stewart",
            "--tolerances",
            "tol.toml",
            "--machines",
            "3",
            "--targets",
            "10",
            "--grid",
            "3x3x3",
            "--spec-um",
            "1000000",
            "--json",
        ],
    );
    let all = r["succeeded"].as_f64().expect("count") / 3.0;
    assert_eq!(r["share_within_spec"].as_f64(), Some(all), "{r}");
    let sweep = json(
        &dir,
        &[
            "montecarlo",
            "--kind",
            "stewart",
            "--tolerances",
            "tol.toml",
            "--machines",
            "3",
            "--targets",
            "10",
            "--sweep-grid",
            "3x3x3,4x4x2",
            "--json",
        ],
    );
    let rows = sweep["sweep"].as_array().expect("rows");
    assert_eq!(rows.len(), 2);
    assert_eq!(
        rows[0]["after_max_um"], r["after_max_um"],
        "a sweep row is the run on its grid"
    );
    assert_eq!(rows[1]["poses"].as_u64(), Some(32));
}
