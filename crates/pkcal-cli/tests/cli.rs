//! The `pkcal` binary as a user runs it: outputs, round trips through files, exit codes
//! and error messages.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// This build's `pkcal`, or the one `PKCAL_BIN` names (to show a test fails on another).
fn pkcal(args: &[&str]) -> Output {
    Command::new(std::env::var_os("PKCAL_BIN").unwrap_or_else(|| env!("CARGO_BIN_EXE_pkcal").into()))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn ok(args: &[&str]) -> String {
    let o = pkcal(args);
    assert!(o.status.success(), "pkcal {args:?} failed: {}", stderr(&o));
    stdout(&o)
}

/// Runs a command that must fail with exit code 1 and one `error:` line naming each of
/// `needles`; returns the message.
fn refused(args: &[&str], needles: &[&str]) -> String {
    let o = pkcal(args);
    assert_eq!(o.status.code(), Some(1), "pkcal {args:?}: {}", stderr(&o));
    let err = stderr(&o);
    assert!(err.starts_with("error: "), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    for n in needles {
        assert!(err.contains(n), "{err:?} does not name {n:?}");
    }
    assert!(o.stdout.is_empty(), "no output on error");
    err
}

fn json(args: &[&str]) -> serde_json::Value {
    serde_json::from_str(&ok(args)).expect("one JSON object")
}

/// A fresh temporary folder for one test.
fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pkcal-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write");
    path.display().to_string()
}

fn num(v: &serde_json::Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} in {v}"))
}

#[test]
fn machine_prints_a_file_that_machine_reads_back() {
    let dir = temp_dir("machine");
    let text = ok(&["machine"]);
    let file = write(&dir, "paper.toml", &text);
    // The real machine of the file moves the end effector away from the ideal position.
    let ideal = json(&["fk", "137.55342758651727", "462.4465724134827", "--json"]);
    let real = json(&[
        "fk",
        "137.55342758651727",
        "462.4465724134827",
        "--json",
        "--machine",
        &file,
    ]);
    assert!(
        (num(&ideal, "x") - 350.0).abs() < 1e-9 && (num(&ideal, "y") - 300.0).abs() < 1e-9,
        "{ideal}"
    );
    let dy = num(&real, "y") - 300.0;
    assert!((dy - 3.77).abs() < 0.05, "{real}");
    // The file read back and printed again is the same file, byte for byte, and holds the
    // paper's errors.
    let back = pkcal_io::parse_machine("paper.toml", &text).expect("reads back");
    assert_eq!(pkcal_io::machine_to_toml(&back), text);
    assert!(
        text.contains("e1 = 3.73") && text.contains("dl_qe = 0.09"),
        "{text}"
    );
}

#[test]
fn ik_and_fk_round_trip_and_print_round_trippable_numbers() {
    let q = json(&["ik", "350", "300", "--json"]);
    let (d1, d2) = (num(&q, "d1"), num(&q, "d2"));
    let half = (200f64 * 200.0 - (350.0f64 / 3.0).powi(2)).sqrt();
    assert!((d1 - (300.0 - half)).abs() < 1e-12 && (d2 - (300.0 + half)).abs() < 1e-12);
    let text = ok(&["ik", "350", "300"]);
    let parts: Vec<f64> = text
        .split_whitespace()
        .map(|s| s.parse().expect("number"))
        .collect();
    assert_eq!(parts, vec![d1, d2], "text and JSON print the same f64");
    let p = json(&["fk", &d1.to_string(), &d2.to_string(), "--json"]);
    assert!((num(&p, "x") - 350.0).abs() < 1e-9 && (num(&p, "y") - 300.0).abs() < 1e-9);
}

#[test]
fn ik_real_puts_the_real_machine_on_the_target() {
    let dir = temp_dir("ikreal");
    let file = write(&dir, "paper.toml", &ok(&["machine"]));
    let q = json(&["ik", "420.5", "310.25", "--real", "--machine", &file, "--json"]);
    let p = json(&[
        "fk",
        &num(&q, "d1").to_string(),
        &num(&q, "d2").to_string(),
        "--machine",
        &file,
        "--json",
    ]);
    assert!(
        (num(&p, "x") - 420.5).abs() < 1e-10 && (num(&p, "y") - 310.25).abs() < 1e-10,
        "{p}"
    );
    let ideal = json(&["ik", "420.5", "310.25", "--json"]);
    assert!(
        (num(&ideal, "d1") - num(&q, "d1")).abs() > 1.0,
        "the real command differs from the ideal one"
    );
}

#[test]
fn ik_real_reaches_what_the_real_machine_reaches_and_says_which_branch() {
    let dir = temp_dir("ikreal-limits");
    let file = write(&dir, "paper.toml", &ok(&["machine"]));
    // Commands near the top of the stroke: their targets lie above the nominal workspace.
    for (d1, d2) in [
        (543.7556341268163, 597.8850681748145),
        (323.099763482774, 598.9965428583015),
    ] {
        let p = json(&[
            "fk",
            &d1.to_string(),
            &d2.to_string(),
            "--machine",
            &file,
            "--json",
        ]);
        let (x, y) = (num(&p, "x").to_string(), num(&p, "y").to_string());
        let q = json(&["ik", &x, &y, "--real", "--machine", &file, "--json"]);
        assert!(
            (num(&q, "d1") - d1).abs() < 1e-6 && (num(&q, "d2") - d2).abs() < 1e-6,
            "{q}"
        );
        assert_eq!(q["branch"], "nearest the ideal command", "{q}");
        assert_eq!(q["solutions"], 1, "{q}");
    }
}

#[test]
fn targets_and_commands_outside_are_refused_by_limit() {
    refused(&["ik", "700", "300"], &["(700, 300)", "reach", "600"]);
    refused(&["ik", "30", "300"], &["(30, 300)", "min_link_angle"]);
    refused(&["ik", "598", "300"], &["min_gap"]);
    refused(&["ik", "350", "-5"], &["(350, -5)", "stroke_min", "y = -5"]);
    refused(&["ik", "350", "590"], &["stroke_max"]);
    refused(
        &["fk", "-5", "300"],
        &["(-5, 300)", "d1 = -5", "stroke_min", "by 5"],
    );
    refused(&["fk", "300", "320"], &["min_gap", "d2 - d1 = 20"]);
    refused(&["fk", "0", "420"], &["min_link_angle"]);
    refused(&["fk", "300", "601"], &["stroke_max"]);
}

#[test]
fn usage_errors_exit_with_2() {
    for args in [
        &["ik"][..],
        &["ik", "1", "x"],
        &["frobnicate"],
        &["simulate", "--iterations", "-1"],
        &["workspace", "--grid", "-3"],
        &["workspace", "--grid", "1"],
        &["plan", "--grid", "0x5"],
        &["plan", "--grid", "21"],
        &["plan", "--random", "1e9"],
        &[
            "montecarlo",
            "--tolerances",
            "t.toml",
            "--machines",
            "2",
            "--grid",
            "3x3",
        ],
    ] {
        let o = pkcal(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(o.stdout.is_empty(), "{args:?}");
    }
}

#[test]
fn huge_counts_are_refused_up_front_naming_flag_value_and_limit() {
    for (args, limit) in [
        (&["workspace", "--grid", "100000"][..], "1000"),
        (&["plan", "--grid", "100000x100000"], "1000 per side"),
        (&["plan", "--grid", "1000x1001"], "1000 per side"),
        (&["plan", "--random", "1000000000"], "1000000"),
        (&["plan", "--optimal", "1000000000", "--from", "c.csv"], "1000000"),
        (
            &["montecarlo", "--tolerances", "t.toml", "--machines", "1000000000"],
            "100000",
        ),
        (
            &[
                "montecarlo",
                "--tolerances",
                "t.toml",
                "--machines",
                "5",
                "--threads",
                "100000",
            ],
            "1024",
        ),
        (
            &[
                "montecarlo",
                "--tolerances",
                "t.toml",
                "--machines",
                "5",
                "--targets",
                "10000000000",
            ],
            "1000000",
        ),
        (
            &[
                "montecarlo",
                "--tolerances",
                "t.toml",
                "--machines",
                "5",
                "--sweep-grid",
                "5,100000",
            ],
            "1000",
        ),
        (&["compare", "--grid", "5000x5000"], "1000 per side"),
        (&["simulate", "--iterations", "100000000"], "1000"),
        (
            &[
                "measure",
                "--machine",
                "m.toml",
                "--poses",
                "p.csv",
                "--repeats",
                "4000000000",
            ],
            "10000",
        ),
    ] {
        let started = std::time::Instant::now();
        let o = pkcal(args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        let value = args
            .iter()
            .rev()
            .find(|a| a.starts_with(|c: char| c.is_ascii_digit()))
            .expect("value");
        let flag = args
            .iter()
            .rposition(|a| a == value)
            .map(|i| args[i - 1])
            .expect("flag");
        for needle in [flag, value, limit] {
            assert!(err.contains(needle), "{args:?}: {err:?} does not name {needle:?}");
        }
        // Refused before any work: no file was needed, nothing was allocated.
        assert!(started.elapsed() < std::time::Duration::from_secs(20), "{args:?}");
    }
}

#[test]
fn flags_that_would_be_ignored_are_refused() {
    for args in [
        &["workspace", "--grid", "5", "--json"][..],
        &["workspace", "--force"],
        &["plan", "--grid", "5x5", "--seed", "3"],
        &["plan", "--grid", "5x5", "--force"],
        &["plan", "--grid", "5x5", "--from", "c.csv"],
        &["plan", "--optimal", "5", "--from", "c.csv", "--region", "0,1,0,1"],
        &[
            "compensate",
            "--map",
            "m.json",
            "--targets",
            "t.csv",
            "--tolerance-um",
            "3",
            "-o",
            "c.csv",
        ],
        &[
            "report",
            "--measurements",
            "m.csv",
            "--iterations",
            "3",
            "-o",
            "r.html",
        ],
        &["report", "--machine", "m.toml", "-o", "r.html"],
        &["identify", "--analyze", "p.csv", "--drop-outliers"],
        &["identify", "--analyze", "p.csv", "-o", "id.toml"],
        &[
            "montecarlo",
            "--tolerances",
            "t.toml",
            "--machines",
            "2",
            "--grid",
            "5x5",
            "--sweep-grid",
            "5,7",
        ],
        &["measure", "--machine", "m.toml", "--poses", "p.csv", "--force"],
    ] {
        let o = pkcal(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("cannot be used with") || stderr(&o).contains("required"),
            "{}",
            stderr(&o)
        );
    }
}

#[test]
fn bad_machine_files_name_the_key_and_value() {
    let dir = temp_dir("badmachine");
    let good = ok(&["machine"]);
    let e1_line = format!(
        ":{}:",
        good.lines().position(|l| l.starts_with("e1 =")).expect("e1") + 1
    );
    let cases: [(&str, &str, &[&str]); 7] = [
        ("e1 = 3.73", "e9 = 3.73", &["errors.e9", &e1_line]),
        (
            "link_length = 200.0",
            "link_length = -1.0",
            &["geometry.link_length", "-1", ":2:"],
        ),
        ("min_gap = 40.0", "min_gap = 500.0", &["geometry.min_gap", "500"]),
        (
            "min_link_angle_deg = 5.0",
            "min_link_angle_deg = 90.0",
            &["min_link_angle_deg", "90"],
        ),
        (
            "stroke = [0.0, 600.0]",
            "stroke = [10.0, 10.0]",
            &["geometry.stroke", "empty"],
        ),
        ("h1 = -0.05", "h1 = nan", &["errors.h1", "NaN"]),
        ("min_gap = 40.0", "", &["min_gap", "missing"]),
    ];
    for (k, (from, to, needles)) in cases.iter().enumerate() {
        let text = good.replacen(from, to, 1);
        assert_ne!(text, good, "{from}");
        let file = write(&dir, &format!("bad{k}.toml"), &text);
        let mut all = needles.to_vec();
        all.push(&file);
        refused(&["fk", "100", "300", "--machine", &file], &all);
    }
    refused(
        &["fk", "100", "300", "--machine", "/nonexistent/m.toml"],
        &["cannot read", "/nonexistent/m.toml"],
    );
}

#[test]
fn workspace_reports_the_closed_form_ranges() {
    let w = json(&["workspace", "--json"]);
    assert!((num(&w, "x_min") - 600.0 * 5f64.to_radians().sin()).abs() < 1e-9);
    assert!((num(&w, "x_max") - 3.0 * (200f64 * 200.0 - 400.0).sqrt()).abs() < 1e-9);
    assert_eq!((num(&w, "y_min"), num(&w, "y_max")), (20.0, 580.0));
    let area = num(&w, "area_mm2");
    assert!(area > 1.0e5 && area < 600.0 * 560.0);
}

#[test]
fn workspace_grid_writes_admissible_points_and_keeps_existing_files() {
    let dir = temp_dir("grid");
    let out = dir.join("grid.csv").display().to_string();
    ok(&["workspace", "--grid", "30", "-o", &out]);
    let text = std::fs::read_to_string(&out).expect("written");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("x,y"));
    let points: Vec<(f64, f64)> = lines
        .map(|l| {
            let (x, y) = l.split_once(',').expect("two columns");
            (x.parse().expect("x"), y.parse().expect("y"))
        })
        .collect();
    assert!(points.len() > 300 && points.len() < 900, "{}", points.len());
    // Every point is accepted by `ik`; the area fraction matches the closed form roughly.
    for (x, y) in points.iter().step_by(37) {
        ok(&["ik", &x.to_string(), &y.to_string()]);
    }
    refused(&["workspace", "--grid", "30", "-o", &out], &["exists", "--force"]);
    ok(&["workspace", "--grid", "10", "-o", &out, "--force"]);
    assert_ne!(std::fs::read_to_string(&out).expect("rewritten"), text);
    let stdout_grid = ok(&["workspace", "--grid", "10"]);
    assert_eq!(stdout_grid, std::fs::read_to_string(&out).expect("same"));
}

#[test]
fn simulate_json_has_the_documented_keys() {
    let v = json(&["simulate", "--json"]);
    assert_eq!(v["scenario"], "paper-2015");
    assert_eq!(v["iterations"], 1);
    let paths = v["paths"].as_array().expect("paths");
    assert_eq!(paths.len(), 2);
    for (p, axis) in paths.iter().zip(["x", "y"]) {
        assert_eq!(p["axis"], axis);
        assert_eq!(p["points"], 41);
        for when in ["before_um", "after_um"] {
            for comp in ["x", "y", "norm"] {
                for stat in ["max", "min", "mean", "rms"] {
                    assert!(p[when][comp][stat].is_f64(), "{when}.{comp}.{stat} in {p}");
                }
            }
        }
        assert!(p["after_um"]["norm"]["max"].as_f64() < p["before_um"]["norm"]["min"].as_f64());
    }
}

#[test]
fn the_printed_scenario_reproduces_the_built_in_run() {
    let dir = temp_dir("scenario");
    let file = write(&dir, "paper.toml", &ok(&["scenario"]));
    assert_eq!(
        json(&["simulate", "--scenario", &file, "--json"]),
        json(&["simulate", "--json"])
    );
    assert_eq!(
        json(&[
            "simulate",
            "--scenario",
            &file,
            "--json",
            "--noise-um",
            "3",
            "--seed",
            "4"
        ]),
        json(&["simulate", "--json", "--noise-um", "3", "--seed", "4"])
    );
}

#[test]
fn simulate_table_shows_ours_beside_the_papers() {
    let text = ok(&["simulate"]);
    assert!(text.contains("paper (Li 2015)"), "{text}");
    assert!(
        text.contains("472.00") && text.contains("3778.4") && text.contains("0.36068"),
        "{text}"
    );
    assert!(text.contains("Euclidean"), "{text}");
}

#[test]
fn simulate_refuses_a_path_outside_and_bad_options() {
    let dir = temp_dir("simbad");
    let text = ok(&["scenario"]).replacen("to = [350.0, 400.0]", "to = [350.0, 590.0]", 1);
    let file = write(&dir, "out.toml", &text);
    let err = refused(
        &["simulate", "--scenario", &file],
        &["path `y`", "point 25", "stroke_max"],
    );
    // The reason once, not again as the error's cause.
    assert_eq!(err.matches("stroke_max").count(), 1, "{err}");
    // Bad values of flags are usage errors (exit code 2) naming the flag and the limit.
    for (args, needle) in [
        (&["simulate", "--noise-um", "-1"][..], "from 0 to"),
        (&["simulate", "--noise-um", "NaN"], "finite"),
        (&["simulate", "--repeats", "0"], "from 1 to"),
    ] {
        let o = pkcal(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(args[1]) && stderr(&o).contains(needle),
            "{}",
            stderr(&o)
        );
    }
}
