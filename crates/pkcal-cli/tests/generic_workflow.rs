//! The measurement workflow for the linear delta, end to end through the `pkcal` binary:
//! plan → measure (a real machine with known errors, noise-free) → calibrate → compensate →
//! the real machine's forward kinematics of the compensated commands (`pkcal fk`) reaches
//! the targets; bad inputs are refused naming file and line.

mod common;

use common::kinds::*;
use common::{json, ok, refused, write};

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
