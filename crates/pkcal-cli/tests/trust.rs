//! Trust (issue 7): bad input is refused with a message that says where, nothing is
//! written or changed, gross errors are caught, a worse calibration is refused, and a run
//! killed while it writes leaves no broken file.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use common::{ok, pkcal, refused, write};

/// Every name in the folder, dot-files included.
fn names(dir: &Path) -> std::collections::BTreeSet<String> {
    std::fs::read_dir(dir)
        .expect("dir")
        .filter_map(Result::ok)
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect()
}

fn setup(name: &str) -> PathBuf {
    let dir = common::setup("trust", name);
    common::grid_measured(&dir, "21x21", "5");
    dir
}

#[test]
fn bad_csv_files_are_refused_with_their_place() {
    let dir = setup("csv");
    let cal = |f: &str| {
        vec![
            "calibrate",
            "--machine",
            "nominal.toml",
            "--measurements",
            f,
            "-o",
            "map.json",
        ]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>()
    };
    let meas = std::fs::read_to_string(dir.join("meas.csv")).expect("meas");
    let lines: Vec<&str> = meas.lines().collect();
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        ("empty.csv", String::new(), vec!["empty.csv:1:1", "empty"]),
        (
            "header.csv",
            format!("{}\n", lines[0]),
            vec!["header.csv:2", "no data rows"],
        ),
        (
            "noheader.csv",
            lines[1..].join("\n"),
            vec!["noheader.csv:1", "unknown column"],
        ),
        (
            "missing.csv",
            "d1,d2,x\n1,2,3\n".into(),
            vec!["missing.csv:1", "missing column `y`"],
        ),
        (
            "extra.csv",
            "d1,d2,x,y,z\n1,2,3,4,5\n".into(),
            vec!["extra.csv:1:5", "unknown column `z`"],
        ),
        (
            "nan.csv",
            meas.replacen(
                &format!("\n{}", lines[5]),
                &format!(
                    "\n{}",
                    lines[5]
                        .split_once(",")
                        .map(|(_, rest)| format!("NaN,{rest}"))
                        .unwrap_or_default()
                ),
                1,
            ),
            vec!["nan.csv:6:1", "NaN is not a finite number"],
        ),
        (
            "word.csv",
            meas.replacen(
                &format!("\n{}\n", lines[9]),
                &format!("\n{}\n", "1.0,abc,3.0,4.0,5.0,6.0"),
                1,
            ),
            vec!["word.csv:10:2", "`d2` = `abc`"],
        ),
        (
            "inf.csv",
            meas.replacen(&format!("\n{}\n", lines[3]), "\n1.0,2.0,inf,4.0,5.0,6.0\n", 1),
            vec!["inf.csv:4:3", "not a finite number"],
        ),
        (
            "short.csv",
            meas.replacen(&format!("\n{}\n", lines[7]), "\n1.0,2.0\n", 1),
            vec!["short.csv:8", "2 fields"],
        ),
        (
            "dup.csv",
            format!("{}\n{}\n{}\n", lines[0], lines[1], {
                let f: Vec<&str> = lines[2].split(',').collect();
                let g: Vec<&str> = lines[1].split(',').collect();
                format!("{},{},{},{},{},{}", f[0], f[1], f[2], f[3], g[4], g[5])
            }),
            vec!["dup.csv:3", "another command on line 2"],
        ),
    ];
    for (name, text, needles) in &cases {
        write(&dir, name, text);
        let args = cal(name);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        refused(&dir, &args, needles);
    }
    // A byte-order mark and CRLF line ends are accepted.
    write(
        &dir,
        "bom.csv",
        &format!("\u{feff}{}", meas.replace('\n', "\r\n")),
    );
    ok(
        &dir,
        &[
            "calibrate",
            "--machine",
            "nominal.toml",
            "--measurements",
            "bom.csv",
            "-o",
            "map.json",
        ],
    );
}

#[test]
fn bad_toml_and_map_files_and_command_lines_are_refused() {
    let dir = setup("toml");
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
    write(&dir, "t.csv", "x,y\n300,300\n");
    let nominal = std::fs::read_to_string(dir.join("nominal.toml")).expect("nominal");
    write(
        &dir,
        "syntax.toml",
        &nominal.replacen("[geometry]", "[geometry", 1),
    );
    refused(
        &dir,
        &["fk", "100", "300", "--machine", "syntax.toml"],
        &["syntax.toml:1"],
    );
    write(
        &dir,
        "type.toml",
        &nominal.replacen("min_gap = 40.0", "min_gap = \"forty\"", 1),
    );
    refused(
        &dir,
        &["fk", "100", "300", "--machine", "type.toml"],
        &["type.toml:4", "min_gap"],
    );
    let scenario = ok(&dir, &["scenario"]);
    write(
        &dir,
        "s.toml",
        &scenario.replacen("points = 41", "points = -3", 1),
    );
    refused(
        &dir,
        &["simulate", "--scenario", "s.toml"],
        &["s.toml:", "path[0].points", "-3"],
    );
    write(
        &dir,
        "s2.toml",
        &scenario.replacen("repeats = 1", "repeats = 1\ncolour = 2", 1),
    );
    refused(
        &dir,
        &["simulate", "--scenario", "s2.toml"],
        &["s2.toml:", "colour"],
    );
    let map = std::fs::read_to_string(dir.join("map.json")).expect("map");
    write(
        &dir,
        "v2.json",
        &map.replacen("\"format_version\": 1", "\"format_version\": 2", 1),
    );
    refused(
        &dir,
        &[
            "compensate",
            "--machine",
            "nominal.toml",
            "--map",
            "v2.json",
            "--targets",
            "t.csv",
            "-o",
            "c.csv",
        ],
        &["v2.json", "format_version", "version 1"],
    );
    write(&dir, "cut.json", &map[..map.len() * 2 / 3]);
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
            "c.csv",
        ],
        &["cut.json:", "not a valid map file"],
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
        &["another machine"],
    );
    // Command lines.
    refused(
        &dir,
        &["plan", "--grid", "5x5", "--region", "700,800,0,10", "-o", "p.csv"],
        &["--region", "no pose"],
    );
    refused(
        &dir,
        &["plan", "--random", "5", "--region", "1,0,0,1", "-o", "p.csv"],
        &["--region", "X0 < X1"],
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
            "meas.csv",
            "--force",
        ],
        &["also an input"],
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
        &["exists", "--force"],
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
            "x.json",
            "--smoothing=-2",
        ],
        &["--smoothing"],
    );
    for args in [
        &["plan", "--grid", "5x5", "--margin"][..],
        &["montecarlo", "--tolerances", "t", "--machines", "-1"],
        &["plan", "--random", "-4"],
        &["plan", "--grid", "0x5", "-o", "p.csv"],
    ] {
        assert_eq!(
            pkcal(&dir, args).status.code(),
            Some(2),
            "{args:?} is a usage error"
        );
    }
}

#[test]
fn gross_errors_fail_calibrate_and_identify_unless_dropped() {
    let dir = setup("outliers");
    let meas = std::fs::read_to_string(dir.join("meas.csv")).expect("meas");
    let mut lines: Vec<String> = meas.lines().map(String::from).collect();
    for k in [12usize, 200, 377] {
        let mut f: Vec<f64> = lines[k].split(',').map(|v| v.parse().expect("num")).collect();
        f[2] += 1.0; // a tracker reading off by 1 mm
        lines[k] = f.iter().map(f64::to_string).collect::<Vec<_>>().join(",");
    }
    write(&dir, "bad.csv", &(lines.join("\n") + "\n"));
    refused(
        &dir,
        &[
            "calibrate",
            "--machine",
            "nominal.toml",
            "--measurements",
            "bad.csv",
            "-o",
            "map.json",
        ],
        &[
            "3 gross error(s)",
            "bad.csv:13",
            "bad.csv:201",
            "bad.csv:378",
            "--drop-outliers",
        ],
    );
    refused(
        &dir,
        &[
            "identify",
            "--machine",
            "nominal.toml",
            "--measurements",
            "bad.csv",
            "-o",
            "id.toml",
        ],
        &["3 gross error(s)", "bad.csv:13"],
    );
    ok(
        &dir,
        &[
            "calibrate",
            "--machine",
            "nominal.toml",
            "--measurements",
            "bad.csv",
            "-o",
            "map.json",
            "--drop-outliers",
        ],
    );
    ok(
        &dir,
        &[
            "identify",
            "--machine",
            "nominal.toml",
            "--measurements",
            "bad.csv",
            "-o",
            "id.toml",
            "--drop-outliers",
        ],
    );
    let map = std::fs::read_to_string(dir.join("map.json")).expect("map");
    assert!(
        map.contains("\"dropped_outliers\": ["),
        "the map records what it left out"
    );
    // The map still works, as well as one from clean data.
    ok(
        &dir,
        &[
            "plan",
            "--random",
            "100",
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
            "c.csv",
        ],
    );
    let v: serde_json::Value = serde_json::from_str(&ok(
        &dir,
        &[
            "measure",
            "--machine",
            "real.toml",
            "--commands",
            "c.csv",
            "--json",
        ],
    ))
    .expect("json");
    assert!(v["mean_um"].as_f64().expect("mean") < 2.0, "{v}");
}

#[test]
fn a_calibration_that_makes_the_machine_worse_is_refused() {
    // A perfect machine measured with a 5 µm instrument: an interpolating map can only add
    // the instrument's noise. Refused, nothing written.
    let dir = setup("worse");
    ok(
        &dir,
        &[
            "measure",
            "--machine",
            "nominal.toml",
            "--poses",
            "poses.csv",
            "--noise-um",
            "5",
            "--seed",
            "4",
            "-o",
            "perfect.csv",
        ],
    );
    refused(
        &dir,
        &[
            "calibrate",
            "--machine",
            "nominal.toml",
            "--measurements",
            "perfect.csv",
            "-o",
            "map.json",
            "--smoothing",
            "off",
        ],
        &["refused", "worse", "nothing was written"],
    );
}

#[test]
fn killed_while_writing_leaves_no_broken_file() {
    let dir = setup("kill");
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
            "plan",
            "--random",
            "200000",
            "--seed",
            "3",
            "--region",
            "160,540,210,390",
            "-o",
            "big.csv",
        ],
    );
    let valid_map = |d: &Path| {
        let o = pkcal(
            d,
            &[
                "compensate",
                "--machine",
                "nominal.toml",
                "--map",
                "out.json",
                "--targets",
                "few.csv",
                "-o",
                "probe.csv",
                "--force",
            ],
        );
        o.status.success()
    };
    write(&dir, "few.csv", "x,y\n300,300\n");
    // Seeded delays over the run's length, so the kills land at many moments.
    let mut state = 12345u64;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) % 400
    };
    for round in 0..16 {
        let (args, out): (Vec<&str>, &str) = if round % 2 == 0 {
            (
                vec![
                    "calibrate",
                    "--machine",
                    "nominal.toml",
                    "--measurements",
                    "meas.csv",
                    "--method",
                    "scattered",
                    "-o",
                    "out.json",
                    "--force",
                    "--quiet",
                ],
                "out.json",
            )
        } else {
            (
                vec![
                    "compensate",
                    "--machine",
                    "nominal.toml",
                    "--map",
                    "map.json",
                    "--targets",
                    "big.csv",
                    "-o",
                    "out.csv",
                    "--force",
                    "--quiet",
                ],
                "out.csv",
            )
        };
        let old = std::fs::read(dir.join(out)).ok();
        let mut expected = names(&dir);
        expected.insert(out.to_owned());
        expected.insert("probe.csv".to_owned());
        let mut child = Command::new(common::binary())
            .current_dir(&dir)
            .args(&args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn");
        std::thread::sleep(std::time::Duration::from_millis(next()));
        // SIGKILL and SIGTERM in turn: neither may leave anything behind.
        if round % 4 < 2 {
            let _ = child.kill();
        } else {
            let pid = child.id().to_string();
            let sent = Command::new("kill").args(["-TERM", pid.as_str()]).status();
            assert!(sent.expect("kill runs").success() || child.try_wait().is_ok_and(|s| s.is_some()));
        }
        let _ = child.wait();
        match std::fs::read(dir.join(out)) {
            Err(_) => assert!(old.is_none(), "round {round}: {out} vanished"),
            Ok(now) => {
                if Some(&now) != old.as_ref() {
                    // A new file: it must be complete.
                    if out.ends_with(".json") {
                        assert!(valid_map(&dir), "round {round}: a broken map was left");
                    } else {
                        let text = String::from_utf8(now).expect("utf8");
                        assert_eq!(
                            text.lines().count(),
                            200_001,
                            "round {round}: a partial command file"
                        );
                    }
                }
            }
        }
        // No temporary file is left, hidden or not: the folder holds what it held and the output.
        let left = names(&dir);
        assert!(
            left.is_subset(&expected),
            "round {round}: left behind {:?}",
            left.difference(&expected).collect::<Vec<_>>()
        );
    }
}

#[test]
fn killed_the_moment_a_file_appears_leaves_no_temporary() {
    let dir = setup("appear");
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
    let region = ["--region", "160,540,210,390", "-o", "big.csv"];
    ok(
        &dir,
        &[&["plan", "--random", "200000", "--seed", "3"][..], &region[..]].concat(),
    );
    let before = names(&dir);
    // Rounds until three kills landed while the run was still going (under load the run
    // often ends before the watch sees the file): at most 40.
    let (mut landed, mut rounds) = (0, 0);
    for round in 0..40 {
        if landed == 3 {
            break;
        }
        rounds += 1;
        let _ = std::fs::remove_file(dir.join("out.csv"));
        let mut child = Command::new(common::binary())
            .current_dir(&dir)
            .args(["compensate", "--machine", "nominal.toml", "--map", "map.json"])
            .args(["--targets", "big.csv", "-o", "out.csv", "--quiet"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn");
        // Watch the folder; the moment any new name shows, kill (SIGTERM, then SIGKILL).
        while child.try_wait().expect("wait").is_none() {
            if names(&dir).len() > before.len() {
                if round % 2 == 0 {
                    let pid = child.id().to_string();
                    let _ = Command::new("kill").args(["-TERM", pid.as_str()]).status();
                } else {
                    let _ = child.kill();
                }
                landed += 1;
                break;
            }
        }
        let _ = child.wait();
        let mut expected = before.clone();
        expected.insert("out.csv".to_owned());
        let left = names(&dir);
        assert!(
            left.is_subset(&expected),
            "round {round}: left behind {:?}",
            left.difference(&expected).collect::<Vec<_>>()
        );
        if let Ok(text) = std::fs::read_to_string(dir.join("out.csv")) {
            assert_eq!(
                text.lines().count(),
                200_001,
                "round {round}: a partial command file"
            );
        }
    }
    // The watch saw the output appear while the run went on (else the kills tested nothing).
    assert!(landed >= 3, "only {landed} of {rounds} kills landed");
}

#[test]
fn echoed_values_cannot_drive_the_terminal_and_utf16_is_read() {
    let dir = setup("messages");
    let calibrate = |file: &str, out: &str| {
        pkcal(
            &dir,
            &[
                "calibrate",
                "--machine",
                "nominal.toml",
                "--measurements",
                file,
                "-o",
                out,
            ],
        )
    };
    let meas = std::fs::read_to_string(dir.join("meas.csv")).expect("meas");
    // An ANSI escape in a header and in a value: echoed escaped, never raw.
    write(
        &dir,
        "ansi-head.csv",
        &meas.replacen("x_target", "\u{1b}[2J\u{1b}]0;owned\u{7}", 1),
    );
    let row = meas.lines().nth(3).expect("row").to_owned();
    let bad_row = row.replacen(',', ",\u{1b}[31m1", 1);
    write(&dir, "ansi-value.csv", &meas.replacen(&row, &bad_row, 1));
    for (file, line) in [("ansi-head.csv", ":1:"), ("ansi-value.csv", ":4:")] {
        let o = calibrate(file, "x.json");
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            !err.contains('\u{1b}') && !err.contains('\u{7}'),
            "raw escape echoed: {err:?}"
        );
        assert!(err.contains("\\u{1b}") && err.contains(line), "{err}");
    }
    // UTF-16 with a byte-order mark reads as the same file in UTF-8.
    let mut utf16 = vec![0xFF, 0xFE];
    utf16.extend(meas.encode_utf16().flat_map(u16::to_le_bytes));
    std::fs::write(dir.join("meas16.csv"), &utf16).expect("write");
    assert!(calibrate("meas.csv", "map8.json").status.success());
    let o = calibrate("meas16.csv", "map16.json");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let strip = |name: &str| {
        let text = std::fs::read_to_string(dir.join(name)).expect("map");
        text.replace("meas16.csv", "meas.csv")
    };
    assert_eq!(strip("map16.json"), strip("map8.json"));
    // Without the mark it is named, not called "not UTF-8".
    std::fs::write(dir.join("bare16.csv"), &utf16[2..]).expect("write");
    refused(
        &dir,
        &[
            "calibrate",
            "--machine",
            "nominal.toml",
            "--measurements",
            "bare16.csv",
            "-o",
            "y.json",
        ],
        &["bare16.csv", "UTF-16", "without a byte-order mark"],
    );
}

#[test]
fn a_blunder_among_repeated_readings_names_every_line_of_the_group() {
    let dir = setup("repeats");
    let args = [
        "--machine",
        "real.toml",
        "--poses",
        "poses.csv",
        "--repeats",
        "3",
        "-o",
        "rep.csv",
    ];
    ok(&dir, &[&["measure", "--noise-um", "2"][..], &args[..]].concat());
    let text = std::fs::read_to_string(dir.join("rep.csv")).expect("rep");
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    // The 2nd of the 3 readings of the 101st pose (file lines 302..=304) is 1 mm off in x.
    let mut fields: Vec<String> = lines[302].split(',').map(str::to_owned).collect();
    fields[2] = format!("{}", fields[2].parse::<f64>().expect("x") + 1.0);
    lines[302] = fields.join(",");
    write(&dir, "blunder.csv", &(lines.join("\n") + "\n"));
    refused(
        &dir,
        &[
            "calibrate",
            "--machine",
            "nominal.toml",
            "--measurements",
            "blunder.csv",
            "-o",
            "m.json",
        ],
        &["blunder.csv:303", "3 readings on lines 302 to 304"],
    );
}
