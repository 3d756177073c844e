//! The measurement workflow end to end, as the README shows it:
//! plan → measure → calibrate → compensate → measure.

mod common;

use std::path::Path;

use common::ok;

fn refused(dir: &Path, args: &[&str], needles: &[&str]) {
    common::refused(dir, args, needles);
}

fn setup(name: &str) -> std::path::PathBuf {
    common::setup("wf", name)
}

fn verify(dir: &Path, commands: &str) -> serde_json::Value {
    serde_json::from_str(&ok(
        dir,
        &[
            "measure",
            "--machine",
            "real.toml",
            "--commands",
            commands,
            "--json",
        ],
    ))
    .expect("json")
}

#[test]
fn grid_workflow_reaches_the_issue_figures() {
    let dir = setup("grid");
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
    // Uncalibrated: the ideal commands of the targets.
    ok(
        &dir,
        &[
            "measure",
            "--machine",
            "real.toml",
            "--poses",
            "targets.csv",
            "-o",
            "ideal.csv",
        ],
    );
    let ideal_text = std::fs::read_to_string(dir.join("ideal.csv")).expect("written");
    let ideal_cmds: String = std::iter::once("d1,d2,x,y\n".to_owned())
        .chain(ideal_text.lines().skip(1).map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            format!("{},{},{},{}\n", f[0], f[1], f[4], f[5])
        }))
        .collect();
    std::fs::write(dir.join("ideal_cmds.csv"), ideal_cmds).expect("write");
    let before = verify(&dir, "ideal_cmds.csv");
    assert!(before["mean_um"].as_f64().expect("mean") > 1000.0, "{before}");

    // Noise-free 21 × 21.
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
            "compensate",
            "--machine",
            "nominal.toml",
            "--map",
            "map.json",
            "--targets",
            "targets.csv",
            "-o",
            "cmds.csv",
        ],
    );
    let after = verify(&dir, "cmds.csv");
    assert_eq!(after["points"], 200);
    assert!(
        after["mean_um"].as_f64().expect("mean") <= 0.01 && after["max_um"].as_f64().expect("max") <= 0.1,
        "{after}"
    );

    // σ = 5 µm, smoothing by GCV.
    ok(
        &dir,
        &[
            "measure",
            "--machine",
            "real.toml",
            "--poses",
            "poses.csv",
            "--noise-um",
            "5",
            "--seed",
            "3",
            "-o",
            "noisy.csv",
        ],
    );
    let fit: serde_json::Value = serde_json::from_str(&ok(
        &dir,
        &[
            "calibrate",
            "--machine",
            "nominal.toml",
            "--measurements",
            "noisy.csv",
            "-o",
            "noisy.json",
            "--json",
        ],
    ))
    .expect("json");
    let noise = fit["noise_um"].as_f64().expect("noise estimate");
    assert!(
        (noise - 5.0).abs() < 0.5,
        "the fit's noise estimate {noise} should be σ = 5"
    );
    ok(
        &dir,
        &[
            "compensate",
            "--machine",
            "nominal.toml",
            "--map",
            "noisy.json",
            "--targets",
            "targets.csv",
            "-o",
            "ncmds.csv",
        ],
    );
    let noisy = verify(&dir, "ncmds.csv");
    assert!(noisy["mean_um"].as_f64().expect("mean") <= 1.5, "{noisy}");

    // 11 × 11, noise-free.
    ok(
        &dir,
        &[
            "plan",
            "--grid",
            "11x11",
            "--region",
            "150,550,200,400",
            "-o",
            "p11.csv",
        ],
    );
    ok(
        &dir,
        &[
            "measure",
            "--machine",
            "real.toml",
            "--poses",
            "p11.csv",
            "-o",
            "m11.csv",
        ],
    );
    ok(
        &dir,
        &[
            "calibrate",
            "--machine",
            "nominal.toml",
            "--measurements",
            "m11.csv",
            "-o",
            "map11.json",
        ],
    );
    ok(
        &dir,
        &[
            "compensate",
            "--machine",
            "nominal.toml",
            "--map",
            "map11.json",
            "--targets",
            "targets.csv",
            "-o",
            "c11.csv",
        ],
    );
    assert!(verify(&dir, "c11.csv")["mean_um"].as_f64().expect("mean") <= 0.1);
}

#[test]
fn scattered_workflow_on_random_poses() {
    let dir = setup("scattered");
    ok(
        &dir,
        &[
            "plan",
            "--random",
            "441",
            "--seed",
            "3",
            "--region",
            "140,560,190,410",
            "-o",
            "poses.csv",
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
            "measure",
            "--machine",
            "real.toml",
            "--poses",
            "poses.csv",
            "-o",
            "meas.csv",
        ],
    );
    refused(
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
        &["not a full grid", "--method scattered"],
    );
    assert!(!dir.join("map.json").exists(), "no output on failure");
    ok(
        &dir,
        &[
            "calibrate",
            "--machine",
            "nominal.toml",
            "--measurements",
            "meas.csv",
            "--method",
            "scattered",
            "-o",
            "map.json",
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
            "cmds.csv",
        ],
    );
    let after = verify(&dir, "cmds.csv");
    assert!(after["mean_um"].as_f64().expect("mean") <= 0.1, "{after}");
}

#[test]
fn maps_are_refused_for_another_machine_edits_and_outside_targets() {
    let dir = setup("refuse");
    ok(
        &dir,
        &[
            "plan",
            "--grid",
            "8x8",
            "--region",
            "150,550,200,400",
            "-o",
            "poses.csv",
        ],
    );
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
    std::fs::write(dir.join("t.csv"), "x,y\n300,300\n").expect("write");
    std::fs::write(dir.join("far.csv"), "x,y\n100,300\n").expect("write");
    refused(
        &dir,
        &[
            "compensate",
            "--machine",
            "real.toml",
            "--map",
            "map.json",
            "--targets",
            "t.csv",
            "-o",
            "c.csv",
        ],
        &["another machine"],
    );
    refused(
        &dir,
        &[
            "compensate",
            "--machine",
            "nominal.toml",
            "--map",
            "map.json",
            "--targets",
            "far.csv",
            "-o",
            "c.csv",
        ],
        &["far.csv:2", "(100, 300)", "outside the map's region"],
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
            "far.csv",
            "-o",
            "c.csv",
            "--outside",
            "clamp",
        ],
    );
    let map = std::fs::read_to_string(dir.join("map.json")).expect("map");
    let edited = map.replacen("\"readings\": 1", "\"readings\": 2", 1);
    assert_ne!(edited, map);
    std::fs::write(dir.join("edited.json"), edited).expect("write");
    refused(
        &dir,
        &[
            "compensate",
            "--machine",
            "nominal.toml",
            "--map",
            "edited.json",
            "--targets",
            "t.csv",
            "-o",
            "c2.csv",
        ],
        &["edited.json", "content_sha256"],
    );
    std::fs::write(dir.join("cut.json"), &map[..map.len() / 2]).expect("write");
    refused(
        &dir,
        &[
            "compensate",
            "--machine",
            "nominal.toml",
            "--map",
            "cut.json",
            "--targets",
            "t.csv",
            "-o",
            "c3.csv",
        ],
        &["cut.json", "not a valid map file"],
    );
    refused(
        &dir,
        &[
            "compensate",
            "--machine",
            "nominal.toml",
            "--map",
            "map.json",
            "--targets",
            "t.csv",
            "-o",
            "t.csv",
            "--force",
        ],
        &["also an input"],
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("t.csv")).expect("kept"),
        "x,y\n300,300\n"
    );
}

#[test]
fn paths_are_split_to_the_tolerance() {
    let dir = setup("path");
    ok(
        &dir,
        &[
            "plan",
            "--grid",
            "15x15",
            "--region",
            "150,550,200,400",
            "-o",
            "poses.csv",
        ],
    );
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
    std::fs::write(dir.join("path.csv"), "x,y\n200,250\n500,350\n").expect("write");
    ok(
        &dir,
        &[
            "compensate",
            "--machine",
            "nominal.toml",
            "--map",
            "map.json",
            "--path",
            "path.csv",
            "--tolerance-um",
            "10",
            "-o",
            "coarse.csv",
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
            "--path",
            "path.csv",
            "--tolerance-um",
            "1",
            "-o",
            "fine.csv",
        ],
    );
    let count = |f: &str| {
        std::fs::read_to_string(dir.join(f))
            .expect("written")
            .lines()
            .count()
            - 1
    };
    let (coarse, fine) = (count("coarse.csv"), count("fine.csv"));
    assert!(coarse > 2 && fine > coarse, "{coarse} vs {fine}");
    // Check the tolerance independently: run the real machine along slider-space lines
    // between consecutive commands and measure the distance to the straight path.
    let text = std::fs::read_to_string(dir.join("fine.csv")).expect("written");
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().expect("num")).collect())
        .collect();
    let (a, b) = ((200.0, 250.0), (500.0, 350.0));
    let mut worst = 0.0f64;
    for w in rows.windows(2).take(40) {
        for k in 1..10 {
            let t = f64::from(k) / 10.0;
            let d1 = w[0][2] + (w[1][2] - w[0][2]) * t;
            let d2 = w[0][3] + (w[1][3] - w[0][3]) * t;
            let p: serde_json::Value = serde_json::from_str(&ok(
                &dir,
                &[
                    "fk",
                    &d1.to_string(),
                    &d2.to_string(),
                    "--machine",
                    "real.toml",
                    "--json",
                ],
            ))
            .expect("json");
            let (x, y) = (p["x"].as_f64().expect("x"), p["y"].as_f64().expect("y"));
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let dist = ((x - a.0) * dy - (y - a.1) * dx).abs() / (dx * dx + dy * dy).sqrt();
            worst = worst.max(dist * 1e3);
        }
        if worst > 1.0 {
            break;
        }
    }
    // The map's own error (< 0.1 µm here) adds to the split's tolerance.
    assert!(worst <= 1.1, "worst deviation {worst} µm");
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
fn a_blunder_in_the_second_of_three_readings_is_named_at_its_own_line() {
    let dir = setup("repeats");
    ok(
        &dir,
        &[
            "plan",
            "--grid",
            "11x11",
            "--region",
            "150,550,200,400",
            "-o",
            "poses.csv",
        ],
    );
    ok(
        &dir,
        &[
            "measure",
            "--machine",
            "real.toml",
            "--poses",
            "poses.csv",
            "--noise-um",
            "2",
            "--repeats",
            "3",
            "-o",
            "meas.csv",
        ],
    );
    // Pose 20 (from 0): its readings are on lines 2 + 3·20 … 2 + 3·20 + 2 = 62, 63, 64.
    spoil_line(&dir.join("meas.csv"), 63, 3.0);
    let args = [
        "calibrate",
        "--machine",
        "nominal.toml",
        "--measurements",
        "meas.csv",
        "-o",
        "map.json",
    ];
    refused(&dir, &args, &["meas.csv:63 ", "gross error"]);
    let o = common::pkcal(&dir, &args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("meas.csv:62 "), "{err}");
}

#[test]
fn two_measurements_at_one_map_pose_are_named_by_their_file_lines() {
    let dir = setup("duplicate");
    ok(
        &dir,
        &[
            "plan",
            "--grid",
            "7x7",
            "--region",
            "150,550,200,400",
            "-o",
            "poses.csv",
        ],
    );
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
    // Line 45 (pose 43 from 0) repeats the command of line 5 but for 1e-12 mm.
    let text = std::fs::read_to_string(dir.join("meas.csv")).expect("read");
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let mut f: Vec<String> = lines[4].split(',').map(str::to_owned).collect();
    let d1: f64 = f[0].parse().expect("d1");
    f[0] = format!("{:.17}", d1 + 1e-12);
    f.truncate(4);
    let header = lines[0].clone();
    lines = std::iter::once(header.split(',').take(4).collect::<Vec<_>>().join(","))
        .chain(
            lines[1..]
                .iter()
                .map(|l| l.split(',').take(4).collect::<Vec<_>>().join(",")),
        )
        .collect();
    lines[44] = f.join(",");
    std::fs::write(dir.join("meas.csv"), lines.join("\n") + "\n").expect("write");
    refused(
        &dir,
        &[
            "calibrate",
            "--machine",
            "nominal.toml",
            "--measurements",
            "meas.csv",
            "--method",
            "scattered",
            "-o",
            "map.json",
        ],
        &["meas.csv:45", "line 5"],
    );
}
