//! The instrument's frame for the delta and the Stewart platform through the binary:
//! `identify --frame` recovers a known frame from poses measured in a tracker's frame
//! (turned here by an independent transform), `calibrate --frame F` brings such poses back
//! into the machine's frame (the map equals the one fitted in the machine's frame), and
//! data or files that cannot carry the frame are refused with the reason.

mod common;

use std::path::Path;

use common::kinds::*;
use common::{json, offset, ok, refused, write};

/// The tracker's frame: mm, then degrees about the fixed x, y, z axes (x first).
const T: [f64; 3] = [3.2, -1.7, 2.5];
const R_DEG: [f64; 3] = [0.8, -0.6, 1.1];

type M3 = [[f64; 3]; 3];

fn mul(a: &M3, b: &M3) -> M3 {
    let mut c = [[0.0; 3]; 3];
    for (i, row) in c.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

/// Rz(c)·Ry(b)·Rx(a), degrees, multiplied out from the three elementary rotations.
fn rpy(a: f64, b: f64, c: f64) -> M3 {
    let (sa, ca) = a.to_radians().sin_cos();
    let (sb, cb) = b.to_radians().sin_cos();
    let (sc, cc) = c.to_radians().sin_cos();
    let rx = [[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]];
    let ry = [[cb, 0.0, sb], [0.0, 1.0, 0.0], [-sb, 0.0, cb]];
    let rz = [[cc, -sc, 0.0], [sc, cc, 0.0], [0.0, 0.0, 1.0]];
    mul(&rz, &mul(&ry, &rx))
}

/// The angles (degrees) of a rotation away from gimbal lock.
fn angles(r: &M3) -> [f64; 3] {
    let b = (-r[2][0]).asin();
    [r[2][1].atan2(r[2][2]), b, r[1][0].atan2(r[0][0])].map(f64::to_degrees)
}

/// The measurement file `from` (machine frame: `commands` commands, then `pose` pose
/// coordinates x,y,z[,a,b,c]; the targets after them left out) as the tracker sees it,
/// written to `to`.
fn to_tracker(dir: &Path, from: &str, to: &str, commands: usize, pose: usize) {
    let text = std::fs::read_to_string(dir.join(from)).expect("read");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let mut out = format!("{}\n", header[..commands + pose].join(","));
    let rf = rpy(R_DEG[0], R_DEG[1], R_DEG[2]);
    for line in lines {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().expect("number")).collect();
        let p = &v[commands..commands + pose];
        let mut row: Vec<f64> = v[..commands].to_vec();
        row.extend((0..3).map(|i| (0..3).map(|k| rf[i][k] * p[k]).sum::<f64>() + T[i]));
        if p.len() == 6 {
            row.extend(angles(&mul(&rf, &rpy(p[3], p[4], p[5]))));
        }
        let cells: Vec<String> = row.iter().map(|x| format!("{x:?}")).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    write(dir, to, &out);
}

fn measured(dir: &Path, kind: &str, errors: &[(&str, f64)], count: &str) {
    with_errors(dir, kind, "real.toml", errors);
    let machine = format!("{kind}.toml");
    let plan = ok(
        dir,
        &["plan", "--machine", &machine, "--random", count, "--seed", "5"],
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
            "-o",
            "measured.csv",
        ],
    );
}

/// `identify --frame` (JSON) and the frame it found, against [`T`] and [`R_DEG`].
fn identify_frame(dir: &Path, kind: &str, tolerance: f64) -> serde_json::Value {
    let machine = format!("{kind}.toml");
    let args = [
        "identify",
        "--machine",
        &machine,
        "--measurements",
        "tracker.csv",
        "--frame",
        "-o",
        "id.toml",
        "--json",
    ];
    let v = json(dir, &args);
    let truth = [T[0], T[1], T[2], R_DEG[0], R_DEG[1], R_DEG[2]];
    for (key, want) in ["tx", "ty", "tz", "rx", "ry", "rz"].iter().zip(truth) {
        let got = v["frame"][key]["value"].as_f64().expect("a value");
        assert!((got - want).abs() < tolerance, "{kind} {key}: {got} vs {want}");
        assert!(
            v["frame"][key]["std_error"].is_number(),
            "{kind} {key}: a standard error"
        );
    }
    // The frame takes the gauge: six machine parameters held, none with a standard error.
    let held = v["gauge_held"].as_array().expect("held");
    assert_eq!(held.len(), 6, "{kind}: {held:?}");
    for h in held {
        let name = h.as_str().expect("a name");
        assert!(
            v["parameters"][name]["std_error"].is_null(),
            "{kind}: {name} has a standard error"
        );
    }
    assert!(
        v["advice"].to_string().contains("the frame takes it"),
        "{kind}: the overlap is explained: {}",
        v["advice"]
    );
    let frame = std::fs::read_to_string(dir.join("id.frame.toml")).expect("the frame file");
    assert!(frame.starts_with(&format!("kind = \"{kind}\"")), "{frame}");
    v
}

#[test]
fn a_deltas_tracker_frame_is_identified_and_applied() {
    let dir = folder("frame-delta");
    // Errors outside the frame's gauge: arms, a scale, a radial tilt.
    let errors = [("arm_c", -0.25), ("scale_a", 2e-3), ("tilt_radial_b", 1e-3)];
    measured(&dir, "linear-delta", &errors, "80");
    to_tracker(&dir, "measured.csv", "tracker.csv", 3, 3);
    identify_frame(&dir, "linear-delta", 1e-5);
    // The text report names the frame and what it holds.
    let text = ok(
        &dir,
        &[
            "identify",
            "--machine",
            "linear-delta.toml",
            "--measurements",
            "tracker.csv",
            "--frame",
            "-o",
            "id.toml",
            "--force",
        ],
    );
    assert!(
        text.contains("frame: tx 3.2") && text.contains("id.frame.toml"),
        "{text}"
    );
    assert!(
        text.contains("held:") && text.contains("not determined"),
        "{text}"
    );
    // calibrate --frame: the tracker's poses brought back give the machine-frame map.
    let map = |measurements: &str, out: &str, frame: &[&str]| {
        let mut args = vec![
            "calibrate",
            "--machine",
            "linear-delta.toml",
            "--measurements",
            measurements,
            "--method",
            "rbf",
            "-o",
            out,
            "--json",
        ];
        args.extend(frame);
        json(&dir, &args)
    };
    let own = map("measured.csv", "own.json", &[]);
    let back = map("tracker.csv", "back.json", &["--frame", "id.frame.toml"]);
    for key in ["before_rms_um", "residual_rms_um"] {
        let (a, b) = (own[key].as_f64().expect("a"), back[key].as_f64().expect("b"));
        assert!((a - b).abs() < 1e-3 * a.max(1.0), "{key}: {a} vs {b}");
    }
    // Without the frame the tracker's poses look millimetres off.
    let raw = map("tracker.csv", "raw.json", &[]);
    assert!(raw["before_rms_um"].as_f64().expect("raw") > 1000.0, "{raw}");
}

#[test]
fn a_stewart_platforms_tracker_frame_is_identified_with_its_orientation() {
    let dir = folder("frame-stewart");
    let errors = [("platform_3_z", -0.2), ("leg_2", 0.5), ("scale_4", 1e-3)];
    measured(&dir, "stewart", &errors, "60");
    to_tracker(&dir, "measured.csv", "tracker.csv", 6, 6);
    identify_frame(&dir, "stewart", 1e-5);
}

#[test]
fn data_and_files_that_cannot_carry_the_frame_are_refused() {
    let dir = folder("frame-refused");
    measured(&dir, "linear-delta", &[("arm_a", 0.1)], "30");
    // Probe heights: a,b,c,z only.
    let text = std::fs::read_to_string(dir.join("measured.csv")).expect("read");
    let probes: String = text
        .lines()
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            format!("{},{},{},{}\n", v[0], v[1], v[2], v[5])
        })
        .collect();
    write(&dir, "probes.csv", &probes);
    refused(
        &dir,
        &[
            "identify",
            "--machine",
            "linear-delta.toml",
            "--measurements",
            "probes.csv",
            "--frame",
            "-o",
            "id.toml",
        ],
        &["probes.csv:1", "full poses", "cannot see x or y"],
    );
    assert!(!dir.join("id.toml").exists() && !dir.join("id.frame.toml").exists());
    // A Stewart frame for a delta, and the scissor's planar frame.
    write(
        &dir,
        "stewart.frame.toml",
        "kind = \"stewart\"\n[frame]\ntx = 0.0\nty = 0.0\ntz = 0.0\nrx = 0.0\nry = 0.0\nrz = 0.0\n",
    );
    let calibrate = |frame: &str| {
        vec![
            "calibrate".to_owned(),
            "--machine".into(),
            "linear-delta.toml".into(),
            "--measurements".into(),
            "measured.csv".into(),
            "--method".into(),
            "rbf".into(),
            "-o".into(),
            "map.json".into(),
            "--frame".into(),
            frame.to_owned(),
        ]
    };
    let args = calibrate("stewart.frame.toml");
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    refused(&dir, &args, &["stewart.frame.toml:1", "`kind`", "linear-delta"]);
    write(
        &dir,
        "planar.toml",
        "kind = \"linear-delta\"\n[frame]\ntx = 1.0\nty = 2.0\nrotation = 0.3\n",
    );
    let args = calibrate("planar.toml");
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    refused(&dir, &args, &["planar.toml:5", "frame.rotation", "tz"]);
    assert!(!dir.join("map.json").exists());
}

/// `identify --frame` of the delta on `file` with `extra` flags, writing `out`.
fn frame_args<'a>(file: &'a str, out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "identify",
        "--machine",
        "linear-delta.toml",
        "--measurements",
        file,
        "--frame",
        "-o",
        out,
    ];
    args.extend_from_slice(extra);
    args
}

/// The frame's six values from an `identify --frame --json` report.
fn frame_values(v: &serde_json::Value) -> Vec<f64> {
    ["tx", "ty", "tz", "rx", "ry", "rz"]
        .iter()
        .map(|k| v["frame"][k]["value"].as_f64().expect("a value"))
        .collect()
}

#[test]
fn the_frame_fit_finds_a_gross_error_and_drops_or_down_weights_it() {
    let dir = folder("frame-gross");
    let errors = [("arm_c", -0.25), ("scale_a", 2e-3), ("tilt_radial_b", 1e-3)];
    measured(&dir, "linear-delta", &errors, "80");
    to_tracker(&dir, "measured.csv", "tracker.csv", 3, 3);
    // Data row 20 (line 22) 0.5 mm off in y.
    offset(&dir, "tracker.csv", 20, "y", 0.5);
    let o = common::pkcal(&dir, &frame_args("tracker.csv", "id.toml", &[]));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "accepted");
    for needle in [
        "tracker.csv:22",
        "y -0.49",
        "threshold",
        "--drop-outliers",
        "nothing was written",
    ] {
        assert!(err.contains(needle), "`{needle}` missing from: {err}");
    }
    assert!(!dir.join("id.toml").exists() && !dir.join("id.frame.toml").exists());
    let truth = [T[0], T[1], T[2], R_DEG[0], R_DEG[1], R_DEG[2]];
    let close = |v: &serde_json::Value, tol: f64| {
        for (got, want) in frame_values(v).iter().zip(truth) {
            assert!((got - want).abs() < tol, "{got} vs {want}: {v}");
        }
    };
    let dropped = json(
        &dir,
        &frame_args("tracker.csv", "drop.toml", &["--drop-outliers", "--json"]),
    );
    assert_eq!(dropped["dropped_lines"], serde_json::json!([22]), "{dropped}");
    assert_eq!(dropped["poses"], 79);
    close(&dropped, 1e-5);
    let huber = json(
        &dir,
        &frame_args("tracker.csv", "huber.toml", &["--loss", "huber", "--json"]),
    );
    assert_eq!(huber["outlier_lines"], serde_json::json!([22]), "{huber}");
    assert_eq!(huber["loss"], "huber");
    close(&huber, 1e-2);
    let both = ["--loss", "huber", "--drop-outliers", "--json"];
    let both = json(&dir, &frame_args("tracker.csv", "both.toml", &both));
    assert_eq!(
        (both["dropped_lines"].clone(), both["loss"].clone()),
        (serde_json::json!([22]), "huber".into())
    );
    // Dropped: the machine and the frame of the file without that line, bit for bit.
    let text = std::fs::read_to_string(dir.join("tracker.csv")).expect("tracker");
    let kept: Vec<&str> = text
        .lines()
        .enumerate()
        .filter(|(i, _)| *i != 21)
        .map(|(_, l)| l)
        .collect();
    write(&dir, "rest.csv", &(kept.join("\n") + "\n"));
    json(&dir, &frame_args("rest.csv", "rest.toml", &["--json"]));
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).expect("file");
    assert_eq!(read("drop.toml"), read("rest.toml"));
    assert_eq!(read("drop.frame.toml"), read("rest.frame.toml"));
    // The text report names the line left out.
    let text = ok(&dir, &frame_args("tracker.csv", "t.toml", &["--drop-outliers"]));
    assert!(text.contains("left out (--drop-outliers), lines: [22]"), "{text}");
}

#[test]
fn the_stewart_frame_fit_finds_a_pose_half_a_degree_off() {
    let dir = folder("frame-gross-stewart");
    let errors = [("platform_3_z", -0.2), ("leg_2", 0.5), ("scale_4", 1e-3)];
    measured(&dir, "stewart", &errors, "60");
    to_tracker(&dir, "measured.csv", "tracker.csv", 6, 6);
    // Data row 10 (line 12) 0.5° off in b.
    offset(&dir, "tracker.csv", 10, "b", 0.5);
    let args = |out: &'static str, extra: &[&'static str]| {
        let mut a = vec![
            "identify",
            "--machine",
            "stewart.toml",
            "--measurements",
            "tracker.csv",
            "--frame",
            "-o",
            out,
        ];
        a.extend_from_slice(extra);
        a
    };
    let o = common::pkcal(&dir, &args("id.toml", &[]));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "accepted");
    for needle in ["tracker.csv:12", "°", "threshold", "nothing was written"] {
        assert!(err.contains(needle), "`{needle}` missing from: {err}");
    }
    let dropped = json(&dir, &args("drop.toml", &["--drop-outliers", "--json"]));
    assert_eq!(dropped["dropped_lines"], serde_json::json!([12]), "{dropped}");
    let truth = [T[0], T[1], T[2], R_DEG[0], R_DEG[1], R_DEG[2]];
    for (got, want) in frame_values(&dropped).iter().zip(truth) {
        assert!((got - want).abs() < 1e-5, "{got} vs {want}");
    }
}
