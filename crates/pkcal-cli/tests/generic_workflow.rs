//! The measurement workflow for the linear delta and the Stewart platform, end to end
//! through the `pkcal` binary: plan → measure (a real machine with known errors,
//! noise-free) → calibrate → compensate → the real machine's forward kinematics of the
//! compensated commands (`pkcal fk`) reaches the targets; identification recovers the
//! true parameters; bad inputs are refused naming file and line.

mod common;

use std::path::{Path, PathBuf};

use common::{json, ok, refused, write};

/// A fresh folder holding `K.toml`, the default (nominal) machine of each kind.
fn folder(name: &str) -> PathBuf {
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
fn with_errors(dir: &Path, kind: &str, file: &str, errors: &[(&str, f64)]) {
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
const DELTA_ERRORS: &[(&str, f64)] = &[
    ("radius_a", 0.3),
    ("angle_b", 0.2),
    ("arm_c", -0.25),
    ("endstop_a", 0.8),
    ("tilt_radial_b", 1e-3),
    ("tilt_tangential_c", -8e-4),
    ("scale_a", 2e-3),
];

const STEWART_ERRORS: &[(&str, f64)] = &[
    ("base_1_x", 0.3),
    ("base_5_y", -0.15),
    ("platform_3_z", -0.2),
    ("leg_2", 0.5),
    ("scale_4", 1e-3),
];

/// The rows of a CSV file as numbers (header dropped).
fn rows(dir: &Path, file: &str) -> Vec<Vec<f64>> {
    std::fs::read_to_string(dir.join(file))
        .expect("read")
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().expect("a number")).collect())
        .collect()
}

/// `pkcal fk` of `machine` at `command` (the kind's forward kinematics, its own command).
fn fk(dir: &Path, machine: &str, command: &[f64], guess: Option<&[f64]>) -> Vec<f64> {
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

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
}

/// Plan a 7×7×5 grid inside the print radius, measure it on the real delta, fit a map.
fn delta_measured(dir: &Path) {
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

#[test]
fn a_delta_map_brings_the_real_machine_onto_its_targets() {
    let dir = folder("delta-map");
    delta_measured(&dir);
    // Targets 5 mm inside the measured box: their model poses (≤ 1.5 mm away) stay inside.
    ok(
        &dir,
        &[
            "plan",
            "--machine",
            "linear-delta.toml",
            "--random",
            "40",
            "--seed",
            "5",
            "--region",
            "-75,75,-75,75,15,245",
            "-o",
            "targets.csv",
        ],
    );
    let targets = rows(&dir, "targets.csv");
    for (method, map) in [("bicubic", "grid.json"), ("scattered", "rbf.json")] {
        let fit = json(
            &dir,
            &[
                "calibrate",
                "--machine",
                "linear-delta.toml",
                "--measurements",
                "measured.csv",
                "-o",
                map,
                "--method",
                method,
                "--json",
            ],
        );
        let before_um = fit["before_rms_um"].as_f64().expect("before");
        assert!(before_um > 300.0, "the real machine is visibly off: {fit}");
        let stored: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(map)).expect("map")).expect("JSON");
        assert_eq!(
            (stored["version"].as_u64(), stored["kind"].as_str()),
            (Some(2), Some("linear-delta"))
        );
        let commands = format!("{method}-commands.csv");
        ok(
            &dir,
            &[
                "compensate",
                "--machine",
                "linear-delta.toml",
                "--map",
                map,
                "--targets",
                "targets.csv",
                "-o",
                &commands,
            ],
        );
        let compensated = rows(&dir, &commands);
        assert_eq!(compensated.len(), targets.len());
        // The real machine's forward kinematics (`pkcal fk`, not the instrument) at the
        // commands, against the targets.
        let errors_um: Vec<f64> = compensated
            .iter()
            .zip(&targets)
            .map(|(row, target)| {
                assert_eq!(&row[..3], &target[..], "the command file repeats its target");
                distance(&fk(&dir, "real.toml", &row[3..], None), target) * 1e3
            })
            .collect();
        let max = errors_um.iter().fold(0.0f64, |a, b| a.max(*b));
        let rms = (errors_um.iter().map(|e| e * e).sum::<f64>() / errors_um.len() as f64).sqrt();
        if method == "bicubic" {
            // Noise-free, so only the spline's interpolation error is left: for a smooth
            // field of size E over the arm length L, (5/384)·(h/L)⁴·E per axis with the
            // widest node spacing h = 60 mm (z), L = 269 mm, E ≤ 1.5 mm: 0.05 µm. Bound:
            // 1 µm (measured: 0.08 µm max).
            assert!(max < 1.0, "{method}: {max} µm max");
        } else {
            // The RBF has no grid: its error between the samples is what its leave-out
            // check (every fifth pose held out of a refit) estimates. The held-out poses
            // are grid nodes, spread like the samples; the targets reach to 5 mm of the
            // box's faces, where an RBF does worse than inside: bound 2× the leave-out
            // rms (measured: 2.03 µm against 1.37 µm, 1.5×), and the largest error under
            // 2 % of the error without a map (measured 5.1 µm against 584 µm rms).
            let leave_out = fit["leave_out_rms_um"].as_f64().expect("a leave-out estimate");
            assert!(
                rms < leave_out.max(1e-3) * 2.0 && max < 0.02 * before_um,
                "{method}: {rms} µm rms, {max} µm max, leave-out {leave_out} µm"
            );
        }
        // The verification step of the workflow agrees with the forward kinematics.
        let check = json(
            &dir,
            &[
                "measure",
                "--machine",
                "real.toml",
                "--commands",
                &commands,
                "--json",
            ],
        );
        assert!(
            (check["max_um"].as_f64().expect("max") - max).abs() < 1e-6 * (1.0 + max),
            "{check}"
        );
    }
}

/// The identified machine file's parameters from `identify --json`: (value, std error).
fn parameters(report: &serde_json::Value) -> Vec<(String, f64, Option<f64>)> {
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

fn truth(errors: &[(&str, f64)], name: &str) -> f64 {
    errors.iter().find(|(n, _)| *n == name).map_or(0.0, |(_, v)| *v)
}

#[test]
fn the_delta_is_identified_from_full_poses_exactly() {
    let dir = folder("delta-ident");
    delta_measured(&dir);
    let report = json(
        &dir,
        &[
            "identify",
            "--machine",
            "linear-delta.toml",
            "--measurements",
            "measured.csv",
            "-o",
            "identified.toml",
            "--json",
        ],
    );
    assert_eq!(report["rank"].as_u64(), Some(21), "{report}");
    let params = parameters(&report);
    assert_eq!(params.len(), 21);
    for (name, value, std_error) in &params {
        // Noise-free and full rank: the fit's own floor (χ² ~ 1e-20, condition ~1e4)
        // is ~1e-12 in the parameters' units; 1e-9 leaves room for the solver's stop.
        assert!(
            (value - truth(DELTA_ERRORS, name)).abs() < 1e-9,
            "{name}: {value}"
        );
        assert!(std_error.is_some(), "{name} is determined");
    }
    let text = std::fs::read_to_string(dir.join("identified.toml")).expect("written");
    assert!(text.contains("kind = \"linear-delta\""), "{text}");
}

#[test]
fn delta_probes_identify_what_z_sees_and_name_what_it_does_not() {
    let dir = folder("delta-probes");
    delta_measured(&dir);
    // The bed probe: the z = 10 layer of the grid, carriages and z only.
    let measured = rows(&dir, "measured.csv");
    let mut probes = String::from("a,b,c,z\n");
    for r in measured.iter().filter(|r| r[8] == 10.0) {
        probes.push_str(&format!("{:?},{:?},{:?},{:?}\n", r[0], r[1], r[2], r[5]));
    }
    write(&dir, "probes.csv", &probes);
    let report = json(
        &dir,
        &[
            "identify",
            "--machine",
            "linear-delta.toml",
            "--measurements",
            "probes.csv",
            "-o",
            "probed.toml",
            "--json",
        ],
    );
    assert_eq!(report["measured_axes"], serde_json::json!(["z"]));
    let params = parameters(&report);
    let undetermined: Vec<&str> = params
        .iter()
        .filter(|p| p.2.is_none())
        .map(|p| p.0.as_str())
        .collect();
    let rank = report["rank"].as_u64().expect("rank") as usize;
    assert!(
        rank < 21 && undetermined.len() == 21 - rank,
        "{undetermined:?}, rank {rank}"
    );
    for (name, value, _) in params.iter().filter(|p| p.2.is_none()) {
        assert_eq!(*value, 0.0, "{name}: not determined, so left at its prior value");
    }
    assert!(!report["unseen"].as_array().expect("unseen").is_empty());
    let advice = report["advice"].to_string();
    assert!(
        advice.contains("second height") && advice.contains("distance"),
        "{advice}"
    );
    // What the probes do see: z on the probed plane, between the probed points.
    ok(
        &dir,
        &[
            "plan",
            "--machine",
            "linear-delta.toml",
            "--random",
            "12",
            "--seed",
            "8",
            "--region",
            "-75,75,-75,75,9.999,10.001",
            "-o",
            "between.csv",
        ],
    );
    for p in rows(&dir, "between.csv") {
        let args: Vec<String> = ["ik", "--machine", "linear-delta.toml"]
            .iter()
            .map(|s| (*s).to_owned())
            .chain(p.iter().map(|v| format!("{v:?}")))
            .collect();
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let q: Vec<f64> = ok(&dir, &refs)
            .split_whitespace()
            .map(|t| t.parse().expect("number"))
            .collect();
        let (seen, real) = (fk(&dir, "probed.toml", &q, None), fk(&dir, "real.toml", &q, None));
        // The unseen combinations leave z unchanged only to first order: their second
        // order, (0.5 mm)²/L ≈ 1e-3 mm over the arm length, bounds what is left; 1 µm.
        assert!(
            (seen[2] - real[2]).abs() < 1e-3,
            "z {} against {} at {q:?}",
            seen[2],
            real[2]
        );
    }
}

#[test]
fn the_stewart_platform_is_calibrated_parametrically_and_reaches_its_targets() {
    let dir = folder("stewart");
    with_errors(&dir, "stewart", "real.toml", STEWART_ERRORS);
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
    assert!(plan.starts_with("x,y,z,a,b,c\n"), "{plan}");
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
    // A 6-D pose has no map: refused, pointing at the parametric route.
    refused(
        &dir,
        &[
            "calibrate",
            "--machine",
            "stewart.toml",
            "--measurements",
            "measured.csv",
            "-o",
            "map.json",
        ],
        &["6 coordinates", "pkcal identify", "ik --real"],
    );
    let report = json(
        &dir,
        &[
            "identify",
            "--machine",
            "stewart.toml",
            "--measurements",
            "measured.csv",
            "-o",
            "identified.toml",
            "--json",
        ],
    );
    assert_eq!(report["rank"].as_u64(), Some(48), "{report}");
    for (name, value, _) in parameters(&report) {
        assert!(
            (value - truth(STEWART_ERRORS, &name)).abs() < 1e-9,
            "{name}: {value}"
        );
    }
    // One reflector at the platform's origin: positions only (x,y,z of the 6-D pose).
    let text = std::fs::read_to_string(dir.join("measured.csv")).expect("read");
    let positions: Vec<String> = text
        .lines()
        .map(|l| l.split(',').take(9).collect::<Vec<_>>().join(","))
        .collect();
    write(&dir, "positions.csv", &(positions.join("\n") + "\n"));
    let partial = json(
        &dir,
        &[
            "identify",
            "--machine",
            "stewart.toml",
            "--measurements",
            "positions.csv",
            "-o",
            "positioned.toml",
            "--json",
        ],
    );
    assert_eq!(partial["measured_axes"], serde_json::json!(["x", "y", "z"]));
    // A rotation of the platform joints about the platform's origin moves no measured
    // position: three combinations unseen, three parameters not determined.
    assert_eq!(partial["rank"].as_u64(), Some(45), "{partial}");
    let undetermined = parameters(&partial).iter().filter(|p| p.2.is_none()).count();
    assert_eq!(undetermined, 3, "{partial}");
    // The identified machine's real inverse kinematics as the compensated command.
    ok(
        &dir,
        &[
            "plan",
            "--machine",
            "stewart.toml",
            "--random",
            "8",
            "--seed",
            "11",
            "-o",
            "targets.csv",
        ],
    );
    for target in rows(&dir, "targets.csv") {
        let args: Vec<String> = ["ik", "--real", "--machine", "identified.toml"]
            .iter()
            .map(|s| (*s).to_owned())
            .chain(target.iter().map(|v| format!("{v:?}")))
            .collect();
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let q: Vec<f64> = ok(&dir, &refs)
            .split_whitespace()
            .map(|t| t.parse().expect("number"))
            .collect();
        let reached = fk(&dir, "real.toml", &q, Some(&target));
        // Parameters to 1e-9 mm and the leg lengths' Newton tolerance: 1e-6 mm and deg.
        assert!(
            distance(&reached[..3], &target[..3]) < 1e-6,
            "{reached:?} against {target:?}"
        );
        assert!(
            distance(&reached[3..], &target[3..]) < 1e-6,
            "{reached:?} against {target:?}"
        );
        // The position-only model places the platform's origin as the real machine does
        // (the unseen rotation is an exact symmetry of positions, not only to first order).
        let placed = fk(&dir, "positioned.toml", &q, Some(&target));
        assert!(
            distance(&placed[..3], &reached[..3]) < 1e-6,
            "{placed:?} against {reached:?}"
        );
    }
}

#[test]
fn bad_inputs_are_refused_naming_file_and_line() {
    let dir = folder("refusals");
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
    // A 3-D grid is a usage error for the scissor (two pose axes), as before.
    let o = common::pkcal(&dir, &["plan", "--grid", "3x3x3"]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    // A CSV with another kind's header.
    write(&dir, "scissor-poses.csv", "x,y\n300,300\n");
    refused(
        &dir,
        &[
            "measure",
            "--machine",
            "real.toml",
            "--poses",
            "scissor-poses.csv",
            "-o",
            "m.csv",
        ],
        &["scissor-poses.csv:1", "missing column `z`"],
    );
    with_errors(&dir, "stewart", "stewart-real.toml", STEWART_ERRORS);
    ok(
        &dir,
        &[
            "plan",
            "--machine",
            "stewart.toml",
            "--random",
            "5",
            "-o",
            "stewart-plan.csv",
        ],
    );
    ok(
        &dir,
        &[
            "measure",
            "--machine",
            "stewart-real.toml",
            "--poses",
            "stewart-plan.csv",
            "-o",
            "stewart-measured.csv",
        ],
    );
    for command in ["calibrate", "identify"] {
        refused(
            &dir,
            &[
                command,
                "--machine",
                "linear-delta.toml",
                "--measurements",
                "stewart-measured.csv",
                "-o",
                "out.json",
            ],
            &[
                "stewart-measured.csv:1",
                "that of a stewart file",
                "the machine is linear-delta",
            ],
        );
    }
    // Probe data (z alone) cannot make a map.
    write(&dir, "probes.csv", "a,b,c,z\n250,250,250,10\n");
    refused(
        &dir,
        &[
            "calibrate",
            "--machine",
            "linear-delta.toml",
            "--measurements",
            "probes.csv",
            "-o",
            "p.json",
        ],
        &["probes.csv:1", "does not measure x", "pkcal identify"],
    );
    // A map of another kind, of another machine, and a scissor's (version 1) map.
    ok(
        &dir,
        &[
            "plan",
            "--machine",
            "linear-delta.toml",
            "--grid",
            "2x2x2",
            "--region",
            "-10,10,-10,10,100,110",
            "-o",
            "t.csv",
        ],
    );
    let map_text = std::fs::read_to_string(dir.join("map.json")).expect("map");
    let kind_line = map_text
        .lines()
        .position(|l| l.contains("\"kind\""))
        .expect("kind")
        + 1;
    refused(
        &dir,
        &[
            "compensate",
            "--machine",
            "scissor-2015.toml",
            "--map",
            "map.json",
            "--targets",
            "t.csv",
            "-o",
            "c.csv",
        ],
        &[
            &format!("map.json:{kind_line}:"),
            "\"linear-delta\" machine",
            "scissor-2015",
        ],
    );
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
        &["map.json:", "belongs to another machine"],
    );
    write(&dir, "paper.toml", &ok(&dir, &["machine"]));
    ok(
        &dir,
        &[
            "plan",
            "--grid",
            "5x5",
            "--region",
            "200,500,220,380",
            "-o",
            "scissor-plan.csv",
        ],
    );
    ok(
        &dir,
        &[
            "measure",
            "--machine",
            "paper.toml",
            "--poses",
            "scissor-plan.csv",
            "-o",
            "scissor-measured.csv",
        ],
    );
    ok(
        &dir,
        &[
            "calibrate",
            "--measurements",
            "scissor-measured.csv",
            "-o",
            "scissor-map.json",
        ],
    );
    refused(
        &dir,
        &[
            "compensate",
            "--machine",
            "linear-delta.toml",
            "--map",
            "scissor-map.json",
            "--targets",
            "t.csv",
            "-o",
            "c.csv",
        ],
        &["scissor-map.json:", "version-1 map", "linear-delta"],
    );
}
