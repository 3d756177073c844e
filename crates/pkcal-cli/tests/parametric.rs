//! Parametric calibration from the command line: identify, analyse, optimal plans, the
//! hybrid, frames, and the comparison.

mod common;

use std::path::{Path, PathBuf};

use common::{json, ok, pkcal};

fn setup(name: &str) -> PathBuf {
    let dir = common::setup("par", name);
    ok(
        &dir,
        &[
            "plan",
            "--grid",
            "21x21",
            "--region",
            "150,550,200,400",
            "-o",
            "poses.csv",
        ],
    );
    dir
}

fn fk(dir: &Path, machine: &str, d1: f64, d2: f64) -> (f64, f64) {
    let v = json(
        dir,
        &[
            "fk",
            &d1.to_string(),
            &d2.to_string(),
            "--machine",
            machine,
            "--json",
        ],
    );
    (v["x"].as_f64().expect("x"), v["y"].as_f64().expect("y"))
}

#[test]
fn identify_predicts_held_out_poses_and_names_what_it_cannot_separate() {
    let dir = setup("identify");
    ok(
        &dir,
        &[
            "measure",
            "--machine",
            "real.toml",
            "--poses",
            "poses.csv",
            "-o",
            "meas.csv",
        ],
    );
    let v = json(
        &dir,
        &[
            "identify",
            "--machine",
            "nominal.toml",
            "--measurements",
            "meas.csv",
            "-o",
            "id.toml",
            "--json",
        ],
    );
    for key in [
        "parameters",
        "singular_values",
        "condition_number",
        "rank",
        "unidentifiable",
        "rms_before_um",
        "rms_after_um",
    ] {
        assert!(v.get(key).is_some(), "{key} in {v}");
    }
    assert_eq!(v["parameters"].as_object().expect("map").len(), 13);
    // A standard error where the data determine the parameter, null (with the parameter
    // named in a combination) where they do not: never a made-up number.
    assert!(v["parameters"]["s1"]["std_error"].is_f64(), "{v}");
    for (name, p) in v["parameters"].as_object().expect("map") {
        let named = v["not_determined"]
            .as_array()
            .expect("list")
            .iter()
            .any(|c| c.get(name).is_some());
        assert!(
            p["std_error"].is_f64() || (p["std_error"].is_null() && named),
            "{name}: {v}"
        );
    }
    assert!(v["rms_after_um"].as_f64().expect("rms") < 1e-3);
    // At the nominal start two link combinations are exactly invisible.
    assert_eq!(
        v["analysis_at_start"]["unidentifiable"]
            .as_array()
            .expect("list")
            .len(),
        2,
        "{v}"
    );
    // Held-out commands: the identified machine file predicts the real machine.
    for (d1, d2) in [(101.3, 452.9), (220.0, 400.5), (30.25, 380.0)] {
        let (xr, yr) = fk(&dir, "real.toml", d1, d2);
        let (xi, yi) = fk(&dir, "id.toml", d1, d2);
        assert!((xr - xi).hypot(yr - yi) <= 1e-6, "({d1}, {d2})");
    }
    let a = json(
        &dir,
        &[
            "identify",
            "--analyze",
            "poses.csv",
            "--machine",
            "nominal.toml",
            "--json",
        ],
    );
    assert_eq!(a["rank"], 11);
    let dirs = a["unidentifiable"].as_array().expect("list");
    assert_eq!(dirs.len(), 2);
    assert!(
        dirs.iter()
            .all(|d| d.get("dl_pe").is_some() || d.get("dl_qe").is_some()),
        "{a}"
    );
    let fixed = json(
        &dir,
        &[
            "identify",
            "--machine",
            "nominal.toml",
            "--measurements",
            "meas.csv",
            "--params",
            "e1,e2,h1,h2",
            "--fix",
            "h2",
            "-o",
            "id2.toml",
            "--json",
        ],
    );
    let names: Vec<&String> = fixed["parameters"].as_object().expect("map").keys().collect();
    assert_eq!(names, ["e1", "e2", "h1"]);
    let o = pkcal(
        &dir,
        &[
            "identify",
            "--machine",
            "nominal.toml",
            "--measurements",
            "meas.csv",
            "--params",
            "h9",
            "-o",
            "x.toml",
        ],
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown parameter `h9`"));
}

#[test]
fn an_optimal_plan_observes_more_than_a_grid() {
    let dir = setup("optimal");
    ok(&dir, &["plan", "--grid", "30x30", "-o", "candidates.csv"]);
    let o = pkcal(
        &dir,
        &[
            "plan",
            "--optimal",
            "30",
            "--from",
            "candidates.csv",
            "-o",
            "best.csv",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = String::from_utf8_lossy(&o.stderr).into_owned();
    let o1 = |label: &str| -> f64 {
        let line = report
            .lines()
            .find(|l| l.trim_start().starts_with(label))
            .unwrap_or_else(|| panic!("{label} in {report}"));
        line[label.len() + 2..]
            .split_whitespace()
            .next()
            .expect("O1")
            .parse()
            .expect("number")
    };
    let (optimal, grid) = (o1("optimal plan"), o1("plain grid of 30"));
    assert!(optimal > grid, "{report}");
    let best = std::fs::read_to_string(dir.join("best.csv")).expect("written");
    assert_eq!(best.lines().count(), 31);
}

#[test]
fn hybrid_and_frame_calibration_through_files() {
    let dir = setup("hybrid");
    let scenario = ok(&dir, &["scenario"]).replace("noise_um = 0.0", "noise_um = 5.0")
        + "\n[unmodelled]\nsag_mm = 0.03\nstraightness_amplitude_mm = 0.01\nstraightness_wavelength_mm = 300.0\n";
    // [unmodelled] must come before the [[path]] tables in TOML: rebuild the file.
    let (head, paths) = scenario.split_once("[[path]]").expect("paths");
    let (paths, unmodelled) = paths.split_once("\n[unmodelled]").expect("unmodelled");
    std::fs::write(
        dir.join("s.toml"),
        format!("{head}[unmodelled]{unmodelled}\n[[path]]{paths}"),
    )
    .expect("write");
    ok(
        &dir,
        &[
            "measure",
            "--scenario",
            "s.toml",
            "--poses",
            "poses.csv",
            "--seed",
            "2",
            "-o",
            "meas.csv",
        ],
    );
    ok(
        &dir,
        &[
            "identify",
            "--machine",
            "nominal.toml",
            "--measurements",
            "meas.csv",
            "-o",
            "id.toml",
        ],
    );
    ok(
        &dir,
        &[
            "calibrate",
            "--machine",
            "nominal.toml",
            "--measurements",
            "meas.csv",
            "-o",
            "map.json",
        ],
    );
    ok(
        &dir,
        &[
            "calibrate",
            "--machine",
            "nominal.toml",
            "--base",
            "id.toml",
            "--measurements",
            "meas.csv",
            "-o",
            "hybrid.json",
        ],
    );
    ok(
        &dir,
        &[
            "plan",
            "--random",
            "200",
            "--seed",
            "7",
            "--region",
            "160,540,210,390",
            "-o",
            "targets.csv",
        ],
    );
    ok(
        &dir,
        &[
            "compensate",
            "--machine",
            "nominal.toml",
            "--map",
            "map.json",
            "--targets",
            "targets.csv",
            "-o",
            "c_map.csv",
        ],
    );
    ok(
        &dir,
        &[
            "compensate",
            "--machine",
            "id.toml",
            "--map",
            "hybrid.json",
            "--targets",
            "targets.csv",
            "-o",
            "c_hybrid.csv",
        ],
    );
    let verify = |f: &str| {
        json(
            &dir,
            &[
                "measure",
                "--scenario",
                "s.toml",
                "--noise-um",
                "0",
                "--commands",
                f,
                "--json",
            ],
        )["mean_um"]
            .as_f64()
            .expect("mean")
    };
    let (map, hybrid) = (verify("c_map.csv"), verify("c_hybrid.csv"));
    assert!(hybrid < map, "hybrid {hybrid} vs map {map}");
    // The hybrid map belongs to the identified machine, not the nominal one.
    let o = pkcal(
        &dir,
        &[
            "compensate",
            "--machine",
            "nominal.toml",
            "--map",
            "hybrid.json",
            "--targets",
            "targets.csv",
            "-o",
            "x.csv",
        ],
    );
    assert_eq!(o.status.code(), Some(1));

    // A tracker standing elsewhere: identify its frame, then calibrate with it.
    let text = std::fs::read_to_string(dir.join("meas.csv")).expect("meas");
    let (tx, ty, rot) = (800.0f64, -150.0f64, 0.2f64);
    let moved: String = text
        .lines()
        .enumerate()
        .map(|(k, l)| {
            if k == 0 {
                return format!("{l}\n");
            }
            let f: Vec<f64> = l.split(',').map(|v| v.parse().expect("num")).collect();
            let (x, y) = (
                rot.cos() * f[2] - rot.sin() * f[3] + tx,
                rot.sin() * f[2] + rot.cos() * f[3] + ty,
            );
            format!("{},{},{x},{y},{},{}\n", f[0], f[1], f[4], f[5])
        })
        .collect();
    std::fs::write(dir.join("tracker.csv"), moved).expect("write");
    let v = json(
        &dir,
        &[
            "identify",
            "--machine",
            "nominal.toml",
            "--measurements",
            "tracker.csv",
            "--frame",
            "-o",
            "idf.toml",
            "--json",
        ],
    );
    // Located to 0.2 mrad despite σ = 5 µm and the unmodelled errors it partly absorbs.
    assert!(
        v["parameters"]["frame_rotation"]["value"]
            .as_f64()
            .expect("rotation")
            .sub_abs(rot)
            < 2e-4,
        "{v}"
    );
    let not_identified = v["not_identified"].as_array().expect("list");
    assert!(
        !not_identified
            .iter()
            .any(|n| n.as_str().is_some_and(|s| s.starts_with("frame"))),
        "{v}"
    );
    // The frame trades against the machine's own zero: a common slider offset looks like a
    // shift of the tracker, a rail tilt like its rotation. Those are named, not solved.
    let named: Vec<&str> = not_identified.iter().filter_map(|n| n.as_str()).collect();
    assert!(
        named.contains(&"gamma") && (named.contains(&"e1") || named.contains(&"e2")),
        "{named:?}"
    );
    // With the frame known (from a fiducial, or the tracker's own set-up), a map built
    // from tracker readings is as good as one from readings in the machine's frame.
    std::fs::write(
        dir.join("true.frame.toml"),
        format!("[frame]\ntx = {tx:?}\nty = {ty:?}\nrotation = {rot:?}\n"),
    )
    .expect("write");
    ok(
        &dir,
        &[
            "calibrate",
            "--machine",
            "nominal.toml",
            "--measurements",
            "tracker.csv",
            "--frame",
            "true.frame.toml",
            "-o",
            "mapf.json",
        ],
    );
    ok(
        &dir,
        &[
            "compensate",
            "--machine",
            "nominal.toml",
            "--map",
            "mapf.json",
            "--targets",
            "targets.csv",
            "-o",
            "c_frame.csv",
        ],
    );
    let framed = verify("c_frame.csv");
    assert!(
        (framed - map).abs() < 1e-6 * map,
        "through the frame: {framed} µm, in the machine's frame {map} µm"
    );
}

trait SubAbs {
    fn sub_abs(self, other: f64) -> f64;
}
impl SubAbs for f64 {
    fn sub_abs(self, other: f64) -> f64 {
        (self - other).abs()
    }
}

#[test]
fn compare_shows_the_ordering() {
    let dir = setup("compare");
    let v = json(&dir, &["compare", "--json"]);
    let mean = |k: &str| v[k]["mean"].as_f64().unwrap_or_else(|| panic!("{k} in {v}"));
    assert!(mean("hybrid_um") < mean("nonparametric_um"));
    assert!(mean("nonparametric_um") < mean("parametric_um"));
    assert!(mean("parametric_um") < mean("uncalibrated_um"));
    let text = ok(&dir, &["compare"]);
    assert!(text.contains("hybrid (map on the identified model)"), "{text}");
}

/// The paper's real machine measured on an 11×11 grid at σ = 5 µm, in a fresh folder.
fn noisy_11x11(name: &str) -> PathBuf {
    let dir = common::setup("par", name);
    common::grid_measured(&dir, "11x11", "5");
    dir
}

#[test]
fn a_parameter_the_data_do_not_determine_is_said_so_not_given_an_error_of_zero() {
    let dir = noisy_11x11("undetermined");
    let args = [
        "identify",
        "--machine",
        "nominal.toml",
        "--measurements",
        "meas.csv",
        "-o",
        "id.toml",
    ];
    let v = json(&dir, &[&args[..], &["--json"]].concat());
    let params = v["parameters"].as_object().expect("parameters");
    let mut undetermined = Vec::new();
    for (name, p) in params {
        match p["std_error"].as_f64() {
            Some(se) => assert!(se > 0.0, "{name}: a standard error of {se}"),
            None => {
                assert!(p["std_error"].is_null(), "{name}: {p}");
                undetermined.push(name.clone());
            }
        }
    }
    assert!(
        !undetermined.is_empty(),
        "the 11×11 grid does not determine the links: {v}"
    );
    // Each one is named in a combination.
    let combos = v["not_determined"].as_array().expect("combinations");
    for name in &undetermined {
        assert!(
            combos.iter().any(|c| c.get(name).is_some()),
            "{name} in no combination: {combos:?}"
        );
    }
    let text = ok(&dir, &[&args[..], &["--force"]].concat());
    assert!(text.contains("not determined"), "{text}");
    for name in &undetermined {
        let row = text
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{name} ")))
            .expect("a row");
        assert!(row.contains("not determined"), "{row}");
    }
}

#[test]
fn identify_frame_checks_every_output_before_writing_any() {
    let dir = noisy_11x11("outputs");
    std::fs::write(dir.join("id.frame.toml"), "old").expect("write");
    common::refused(
        &dir,
        &[
            "identify",
            "--machine",
            "nominal.toml",
            "--measurements",
            "meas.csv",
            "--frame",
            "-o",
            "id.toml",
        ],
        &["id.frame.toml", "exists", "--force", "nothing was written"],
    );
    assert!(!dir.join("id.toml").exists());
}

/// Adds `delta` to the x of the reading on 1-based file `line`.
fn spoil_line(path: &Path, line: usize, delta: f64) {
    let text = std::fs::read_to_string(path).expect("read");
    let out: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(k, l)| {
            if k + 1 != line {
                return l.to_owned();
            }
            let mut f: Vec<String> = l.split(',').map(str::to_owned).collect();
            f[2] = (f[2].parse::<f64>().expect("x") + delta).to_string();
            f.join(",")
        })
        .collect();
    std::fs::write(path, out.join("\n") + "\n").expect("write");
}

#[test]
fn huber_survives_a_reading_off_by_a_hundred_metres_and_names_its_line() {
    let dir = noisy_11x11("huber");
    spoil_line(&dir.join("meas.csv"), 42, 1e5);
    let args = [
        "identify",
        "--machine",
        "nominal.toml",
        "--measurements",
        "meas.csv",
        "-o",
        "id.toml",
    ];
    let o = common::pkcal(&dir, &[&args[..], &["--loss", "huber", "--json"]].concat());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("meas.csv:42 "), "the warning names line 42: {err}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["outlier_lines"], serde_json::json!([42]), "{v}");
    assert!(
        v["rms_after_um"].as_f64().expect("rms") > 1e6,
        "the blunder is in the rms: {v}"
    );
    // Without Huber, a refusal that names the line, once.
    let o = common::pkcal(&dir, &[&args[..], &["--force"]].concat());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.matches("meas.csv:42").count(), 1, "{err}");
}

#[test]
fn the_other_kinds_options_are_refused_for_the_scissor_not_ignored() {
    let dir = setup("other-kinds-options");
    ok(
        &dir,
        &[
            "measure",
            "--machine",
            "real.toml",
            "--poses",
            "poses.csv",
            "-o",
            "measured.csv",
        ],
    );
    common::write(&dir, "d.csv", "d11,d21,d12,d22,distance\n1,2,3,4,5\n");
    for (extra, needle) in [
        (&["--distances", "d.csv"][..], "--distances"),
        (&["--sigma-um", "3"][..], "--sigma-um"),
        (&["--distance-sigma-um", "3"][..], "--distance-sigma-um"),
    ] {
        let mut args = vec!["identify", "--measurements", "measured.csv", "-o", "id.toml"];
        args.extend(extra);
        common::refused(&dir, &args, &[needle, "scissor-2015"]);
    }
}
