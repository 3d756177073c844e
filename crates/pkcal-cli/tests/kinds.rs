//! `ik`, `fk` and `workspace` for every registered kind through machine files written by
//! `pkcal machine --kind K`: round trips, JSON keys, counts, negative numbers, the Stewart
//! example, and scissor-only commands refusing other kinds.

mod common;

use std::path::{Path, PathBuf};

use common::{ok, pkcal, refused};

/// A fresh folder holding `K.toml`, the default machine of each kind.
fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pkcal-kinds-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    for kind in ["scissor-2015", "linear-delta", "stewart"] {
        let text = ok(&dir, &["machine", "--kind", kind]);
        std::fs::write(dir.join(format!("{kind}.toml")), text).expect("write");
    }
    dir
}

/// A kind's machine file with some error parameters set (`name = value`).
fn with_errors(dir: &Path, kind: &str, errors: &[(&str, f64)]) -> String {
    let mut text = std::fs::read_to_string(dir.join(format!("{kind}.toml"))).expect("read");
    for (name, value) in errors {
        let from = format!("\n{name} = 0.0 ");
        assert!(text.contains(&from), "{kind} has no error {name}");
        text = text.replace(&from, &format!("\n{name} = {value:?} "));
    }
    let file = format!("{kind}-real.toml");
    std::fs::write(dir.join(&file), text).expect("write");
    file
}

/// The numbers of one output line.
fn numbers(line: &str) -> Vec<f64> {
    line.split_whitespace()
        .map(|t| t.parse().expect("a number"))
        .collect()
}

/// The keys of a one-line JSON object, in the order printed, and its numbers by key.
fn keys_and_values(text: &str) -> (Vec<String>, Vec<f64>) {
    let value: serde_json::Value = serde_json::from_str(text).expect("JSON");
    let object = value.as_object().expect("an object");
    let mut keys: Vec<String> = object.keys().cloned().collect();
    keys.sort_by_key(|k| text.find(&format!("\"{k}\"")).expect("key in text"));
    let values = keys.iter().map(|k| object[k].as_f64().expect("number")).collect();
    (keys, values)
}

/// Pseudo-random poses well inside a kind's bounding box (within 15 % of its centre).
fn poses(dir: &Path, machine: &str, count: usize, seed: u64) -> Vec<Vec<f64>> {
    let text = ok(dir, &["workspace", "--machine", machine, "--json"]);
    let value: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let bounds: Vec<[f64; 2]> = match value.get("bounding_box") {
        Some(b) => b
            .as_array()
            .expect("one range per axis")
            .iter()
            .map(|r| [r["min"].as_f64().expect("min"), r["max"].as_f64().expect("max")])
            .collect(),
        None => vec![
            [
                value["x_min"].as_f64().expect("x"),
                value["x_max"].as_f64().expect("x"),
            ],
            [
                value["y_min"].as_f64().expect("y"),
                value["y_max"].as_f64().expect("y"),
            ],
        ],
    };
    let mut state = seed;
    let mut uniform = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    (0..count)
        .map(|_| {
            bounds
                .iter()
                .map(|[lo, hi]| 0.5 * (lo + hi) + 0.15 * (hi - lo) * uniform())
                .collect()
        })
        .collect()
}

fn args<'a>(head: &[&'a str], numbers: &'a [String], tail: &[&'a str]) -> Vec<&'a str> {
    let mut v: Vec<&str> = head.to_vec();
    v.extend(numbers.iter().map(String::as_str));
    v.extend(tail);
    v
}

fn text_of(values: &[f64]) -> Vec<String> {
    values.iter().map(|v| format!("{v:?}")).collect()
}

/// fk(ik(p)) = p to 1e-9 for `count` poses; with `real`, the real machine's IK is used.
fn round_trips(dir: &Path, machine: &str, real: bool, count: usize) {
    for (i, pose) in poses(dir, machine, count, 7 + count as u64).iter().enumerate() {
        let p = text_of(pose);
        let mut head = vec!["ik"];
        let mut tail = vec!["--machine", machine];
        if real {
            tail.push("--real");
        }
        let q = numbers(&ok(dir, &args(&head, &p, &tail)));
        head[0] = "fk";
        tail.truncate(2);
        let back = numbers(&ok(dir, &args(&head, &text_of(&q), &tail)));
        assert_eq!(back.len(), pose.len());
        for (a, b) in back.iter().zip(pose) {
            assert!(
                (a - b).abs() < 1e-9,
                "{machine} pose {i}: fk(ik({pose:?})) = {back:?}"
            );
        }
    }
}

#[test]
fn fk_undoes_ik_for_every_kind_nominal_and_real() {
    let dir = folder("round");
    for kind in ["scissor-2015", "linear-delta", "stewart"] {
        round_trips(&dir, &format!("{kind}.toml"), false, 12);
    }
    let delta = with_errors(
        &dir,
        "linear-delta",
        &[
            ("arm_a", 0.3),
            ("tilt_radial_b", 0.002),
            ("scale_c", 0.001),
            ("angle_a", -0.2),
        ],
    );
    let stewart = with_errors(
        &dir,
        "stewart",
        &[("leg_1", 0.2), ("base_2_x", -0.1), ("scale_3", 5e-4)],
    );
    for machine in [&delta, &stewart] {
        round_trips(&dir, machine, true, 8);
        // The real machine's command differs from the ideal one by the errors' effect.
        let pose = text_of(&poses(&dir, machine, 1, 3)[0]);
        let ideal = numbers(&ok(&dir, &args(&["ik"], &pose, &["--machine", machine])));
        let real = numbers(&ok(
            &dir,
            &args(&["ik"], &pose, &["--machine", machine, "--real"]),
        ));
        let moved = ideal
            .iter()
            .zip(&real)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(moved > 1e-3, "{machine}: real IK {real:?} = ideal {ideal:?}");
    }
}

#[test]
fn json_keys_are_the_axis_names_in_axis_order() {
    let dir = folder("json");
    let cases = [
        ("scissor-2015", &["d1", "d2"][..], &["x", "y"][..]),
        ("linear-delta", &["a", "b", "c"], &["x", "y", "z"]),
        (
            "stewart",
            &["l1", "l2", "l3", "l4", "l5", "l6"],
            &["x", "y", "z", "a", "b", "c"],
        ),
    ];
    for (kind, command_axes, pose_axes) in cases {
        let machine = format!("{kind}.toml");
        let pose = text_of(&poses(&dir, &machine, 1, 11)[0]);
        let (keys, q) = keys_and_values(&ok(
            &dir,
            &args(&["ik"], &pose, &["--machine", &machine, "--json"]),
        ));
        assert_eq!(keys, command_axes, "{kind}");
        let (keys, _) = keys_and_values(&ok(
            &dir,
            &args(&["fk"], &text_of(&q), &["--machine", &machine, "--json"]),
        ));
        assert_eq!(keys, pose_axes, "{kind}");
    }
    // The scissor's JSON is today's, byte for byte (keys d1, d2 of the built-in machine).
    let text = ok(&dir, &["ik", "350", "300", "--json"]);
    assert_eq!(text, "{\"d1\":137.55342758651727,\"d2\":462.4465724134827}\n");
}

#[test]
fn a_wrong_count_is_a_usage_error_naming_the_kinds_axes() {
    let dir = folder("count");
    let cases = [
        ("scissor-2015.toml", "ik", &["1", "2", "3"][..], "x y"),
        ("scissor-2015.toml", "fk", &["1"], "d1 d2"),
        ("linear-delta.toml", "ik", &["1", "2"], "x y z"),
        ("linear-delta.toml", "fk", &["1", "2", "3", "4"], "a b c"),
        ("stewart.toml", "ik", &["1", "2", "350"], "x y z a b c"),
        ("stewart.toml", "fk", &["30", "30", "30"], "l1 l2 l3 l4 l5 l6"),
    ];
    for (machine, command, values, axes) in cases {
        let mut a = vec![command];
        a.extend(values);
        a.extend(["--machine", machine]);
        let o = pkcal(&dir, &a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {err}");
        assert!(
            err.contains(axes) && err.contains(&format!("got {}", values.len())),
            "{err}"
        );
    }
}

#[test]
fn negative_numbers_are_coordinates_not_flags() {
    let dir = folder("negative");
    let legs = numbers(&ok(
        &dir,
        &[
            "ik",
            "1",
            "-2",
            "350",
            "0",
            "-5",
            "0",
            "--machine",
            "stewart.toml",
        ],
    ));
    assert_eq!(legs.len(), 6);
    let legs = text_of(&legs);
    let back = numbers(&ok(&dir, &args(&["fk"], &legs, &["--machine", "stewart.toml"])));
    for (a, b) in back.iter().zip([1.0, -2.0, 350.0, 0.0, -5.0, 0.0]) {
        assert!((a - b).abs() < 1e-9, "{back:?}");
    }
    let q = numbers(&ok(
        &dir,
        &["ik", "-10", "-20.5", "100", "--machine", "linear-delta.toml"],
    ));
    let back = numbers(&ok(
        &dir,
        &args(&["fk"], &text_of(&q), &["--machine", "linear-delta.toml"]),
    ));
    for (a, b) in back.iter().zip([-10.0, -20.5, 100.0]) {
        assert!((a - b).abs() < 1e-9, "{back:?}");
    }
}

#[test]
fn a_guess_starts_the_stewart_fk_and_is_refused_elsewhere() {
    let dir = folder("guess");
    let legs = text_of(&numbers(&ok(
        &dir,
        &[
            "ik",
            "5",
            "-3",
            "330",
            "2",
            "-4",
            "6",
            "--machine",
            "stewart.toml",
        ],
    )));
    let guess = ["--machine", "stewart.toml", "--guess", "4,-2,331,1,-3,5"];
    let back = numbers(&ok(&dir, &args(&["fk"], &legs, &guess)));
    for (a, b) in back.iter().zip([5.0, -3.0, 330.0, 2.0, -4.0, 6.0]) {
        assert!((a - b).abs() < 1e-9, "{back:?}");
    }
    for (machine, q) in [
        ("linear-delta.toml", &["100", "100", "100"][..]),
        ("scissor-2015.toml", &["200", "400"]),
    ] {
        let mut a = vec!["fk"];
        a.extend(q);
        a.extend(["--machine", machine, "--guess", "0,0,0"]);
        let o = pkcal(&dir, &a);
        assert_eq!(o.status.code(), Some(2), "{a:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("--guess"));
    }
    let o = pkcal(
        &dir,
        &args(
            &["fk"],
            &legs,
            &["--machine", "stewart.toml", "--guess", "0,0,330"],
        ),
    );
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn the_genhexkins_example_loads_and_its_home_legs_are_29_7466() {
    let dir = folder("genhexkins");
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/stewart-genhexkins.toml");
    let example = example.to_str().expect("UTF-8 path");
    let (keys, legs) = keys_and_values(&ok(
        &dir,
        &[
            "ik",
            "0",
            "0",
            "20",
            "0",
            "0",
            "0",
            "--machine",
            example,
            "--json",
        ],
    ));
    assert_eq!(keys, ["l1", "l2", "l3", "l4", "l5", "l6"]);
    for l in &legs {
        assert!((l - 29.7466).abs() < 5e-4, "{legs:?}");
    }
    let back = numbers(&ok(
        &dir,
        &args(&["fk"], &text_of(&legs), &["--machine", example]),
    ));
    for (a, b) in back.iter().zip([0.0, 0.0, 20.0, 0.0, 0.0, 0.0]) {
        assert!((a - b).abs() < 1e-9, "{back:?}");
    }
}

#[test]
fn workspace_limits_are_named_and_bounds_labelled() {
    let dir = folder("limits");
    refused(
        &dir,
        &["ik", "0", "0", "1000", "--machine", "linear-delta.toml"],
        &["(x, y, z) = (0, 0, 1000)", "max_z"],
    );
    refused(
        &dir,
        &["fk", "-5", "100", "100", "--machine", "linear-delta.toml"],
        &["(a, b, c) = (-5, 100, 100)"],
    );
    let text = ok(&dir, &["workspace", "--machine", "stewart.toml"]);
    assert!(
        text.starts_with("pose box of the nominal stewart workspace"),
        "{text}"
    );
    assert_eq!(
        text.lines().filter(|l| l.contains(" range: ")).count(),
        6,
        "{text}"
    );
    assert!(
        text.contains("reachable positions at a = 0, b = 0, c = 0: "),
        "{text}"
    );
    assert!(
        text.contains("reachable orientations at x = 0, y = 0, z = 350: "),
        "{text}"
    );
    refused(
        &dir,
        &[
            "workspace",
            "--orientation",
            "1,2,3",
            "--machine",
            "linear-delta.toml",
        ],
        &["--orientation", "linear-delta has none"],
    );
    refused(
        &dir,
        &["workspace", "--orientation", "1,2", "--machine", "stewart.toml"],
        &["--orientation", "3 values expected (a,b,c), got 2"],
    );
    refused(
        &dir,
        &["workspace", "--cells", "1", "--machine", "stewart.toml"],
        &["--cells 1", "between 2 and 200"],
    );
}

/// The reachable region's figures from `workspace --json`: (box, extent) per varied axis.
fn region(value: &serde_json::Value, of: &str) -> Vec<([f64; 2], [f64; 2])> {
    let regions = value["regions"].as_array().expect("regions");
    let r = regions.iter().find(|r| r["of"] == of).expect("the region");
    let pair = |v: &serde_json::Value| [v[0].as_f64().expect("min"), v[1].as_f64().expect("max")];
    r["ranges"]
        .as_array()
        .expect("ranges")
        .iter()
        .zip(r["extent"].as_array().expect("extent"))
        .map(|(b, e)| (pair(b), pair(e)))
        .collect()
}

#[test]
fn the_reachable_region_is_estimated_beyond_the_pose_box_and_its_grid_is_admissible() {
    let dir = folder("reach");
    let text = ok(&dir, &["workspace", "--machine", "stewart.toml", "--json"]);
    let value: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let x_box = value["bounding_box"][0]["max"].as_f64().expect("x max");
    let positions = region(&value, "positions");
    let (cells, [_, x_reach]) = positions[0];
    assert!(
        x_reach > x_box,
        "the platform reaches x = {x_reach} beyond the pose box's {x_box}"
    );
    assert!(x_reach < cells[1], "the region lies inside its cells' box");
    // A finer grid's admissible points reach as far, within a cell, and the farthest one
    // is an admissible pose beyond the pose box.
    let step = (cells[1] - cells[0]) / 40.0;
    let fine = ok(&dir, &["workspace", "--machine", "stewart.toml", "--grid", "60"]);
    let farthest = fine
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|v| v.parse::<f64>().expect("number"))
                .collect::<Vec<f64>>()
        })
        .max_by(|a, b| a[0].total_cmp(&b[0]))
        .expect("admissible points");
    assert!(
        (farthest[0] - x_reach).abs() <= 2.0 * step,
        "{farthest:?} vs {x_reach}"
    );
    assert!(farthest[0] > x_box);
    let pose: Vec<String> = farthest
        .iter()
        .map(|v| format!("{v}"))
        .chain(["0", "0", "0"].map(String::from))
        .collect();
    let mut args = vec!["ik"];
    args.extend(pose.iter().map(String::as_str));
    args.extend(["--machine", "stewart.toml"]);
    ok(&dir, &args);
    // The grid's points are admissible poses, checked one by one with `ik`.
    let grid = ok(
        &dir,
        &["workspace", "--machine", "linear-delta.toml", "--grid", "6"],
    );
    let mut lines = grid.lines();
    assert_eq!(lines.next(), Some("x,y,z"));
    let rows: Vec<&str> = lines.collect();
    assert!(rows.len() > 20 && rows.len() < 216, "{}", rows.len());
    for row in rows.iter().step_by(7) {
        let mut args = vec!["ik"];
        args.extend(row.split(','));
        args.extend(["--machine", "linear-delta.toml"]);
        ok(&dir, &args);
    }
    let grid = ok(
        &dir,
        &[
            "workspace",
            "--machine",
            "stewart.toml",
            "--position",
            "0,0,330",
            "--grid",
            "5",
        ],
    );
    assert!(grid.starts_with("a,b,c\n"), "{grid}");
}
