//! Hostile inputs found by the hostile pass of issues 12 and 14, each refused with a short
//! message that names the file, line, key and limit: endless devices, 10 MB fields,
//! misspelt kinds, numbers of hundreds of digits, meaningless forward-kinematics guesses.
//!
//! `PKCAL_BIN=/path/to/old/pkcal cargo test --test hostile_inputs` runs these against
//! another build.

mod common;

use std::path::PathBuf;

use common::{ok, pkcal, refused};

fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pkcal-hostile-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn an_endless_device_as_input_is_refused_at_the_size_cap() {
    // Was: memory grew until the kernel killed pkcal (exit 137, no message).
    let dir = folder("devzero");
    for args in [
        &["ik", "300", "300", "--machine", "/dev/zero"][..],
        &[
            "compensate",
            "--map",
            "/dev/zero",
            "--targets",
            "/dev/zero",
            "-o",
            "c.csv",
        ][..],
    ] {
        refused(
            &dir,
            args,
            &["cannot read /dev/zero", "more than 512 MiB", "an input may hold"],
        );
    }
}

#[test]
fn a_folder_as_input_is_named_as_a_folder() {
    let dir = folder("folder-in");
    refused(
        &dir,
        &["ik", "300", "300", "--machine", "."],
        &["cannot read .", "a folder"],
    );
}

#[test]
fn a_ten_megabyte_field_is_quoted_by_its_start_and_length() {
    // Was: the whole 10 MB field was echoed on one error line.
    let dir = folder("long-field");
    std::fs::write(dir.join("real.toml"), ok(&dir, &["machine"])).expect("write");
    let field = "1".repeat(10_000_000);
    std::fs::write(dir.join("poses.csv"), format!("x,y\n300,300\n{field},2\n")).expect("write");
    std::fs::write(dir.join("wide.csv"), format!("x,{field}\n300,300\n")).expect("write");
    for (file, at) in [("poses.csv", "poses.csv:3:1:"), ("wide.csv", "wide.csv:1:2:")] {
        let args = [
            "measure",
            "--machine",
            "real.toml",
            "--poses",
            file,
            "-o",
            "m.csv",
        ];
        refused(&dir, &args, &[at, "(10000000 characters)"]);
        let o = pkcal(&dir, &args);
        assert!(stderr(&o).len() < 300, "{} bytes of message", stderr(&o).len());
    }
}

#[test]
fn a_misspelt_kind_is_named_before_the_missing_geometry() {
    // Was: "`kind`: missing field `geometry`" for `kind = "stewrt"`.
    let dir = folder("kind");
    std::fs::write(dir.join("typo.toml"), "kind = \"stewrt\"\n").expect("write");
    std::fs::write(dir.join("bare.toml"), "kind = \"stewart\"\n").expect("write");
    let ik = |file| ["ik", "0", "0", "350", "0", "0", "0", "--machine", file];
    refused(
        &dir,
        &ik("typo.toml"),
        &["typo.toml:1:8: `kind` = \"stewrt\"", "unknown kind", "stewart"],
    );
    refused(
        &dir,
        &ik("bare.toml"),
        &[
            "bare.toml:1:1: `geometry` = (missing)",
            "[geometry]",
            "pkcal machine --kind stewart",
        ],
    );
}

#[test]
fn a_number_of_hundreds_of_digits_is_shown_with_an_exponent() {
    // Was: `geometry.min_gap` = 1000…000 (309 digits).
    let dir = folder("huge");
    let text = ok(&dir, &["machine"]).replace("min_gap = 40.0", "min_gap = 1e308");
    std::fs::write(dir.join("m.toml"), text).expect("write");
    let args = ["ik", "300", "300", "--machine", "m.toml"];
    refused(
        &dir,
        &args,
        &["`geometry.min_gap` = 1e308: must be smaller than 2 l = 400 mm"],
    );
}

#[test]
fn a_meaningless_guess_is_refused_not_solved_into_another_pose() {
    // Was: `--guess 0,0,350,1e300,0,0` returned z = 193 mm, a = 85° with exit code 0.
    let dir = folder("guess");
    std::fs::write(dir.join("st.toml"), ok(&dir, &["machine", "--kind", "stewart"])).expect("write");
    let fk = |guess| {
        [
            "fk",
            "350",
            "350",
            "350",
            "350",
            "350",
            "350",
            "--machine",
            "st.toml",
            "--guess",
            guess,
        ]
    };
    refused(&dir, &fk("0,0,350,1e300,0,0"), &["the guess's a (within ±180°)"]);
    refused(&dir, &fk("0,0,NaN,0,0,0"), &["the guess's z"]);
    let found = ok(&dir, &fk("0,0,350,0,0,0"));
    assert_eq!(found.split_whitespace().count(), 6, "{found}");
}

#[test]
fn a_scenario_sigma_beyond_the_noise_limit_is_refused_at_its_line() {
    // Was: σ = 1e308 mm was taken, every reading came out infinite, the map failed and
    // `simulate` printed an "after" column of zeros with exit code 0.
    let dir = folder("sigma");
    let text = ok(&dir, &["scenario", "--kind", "linear-delta"]);
    let line = text
        .lines()
        .position(|l| l.starts_with("sigma = ["))
        .expect("sigma line")
        + 1;
    let bad = text.replacen("sigma = [0.01,", "sigma = [1e308,", 1);
    assert_ne!(bad, text, "the default scenario's sigma line moved");
    std::fs::write(dir.join("s.toml"), bad).expect("write");
    refused(
        &dir,
        &["simulate", "--scenario", "s.toml"],
        &[&format!("s.toml:{line}:"), "`instrument.sigma`", "x ≤ 10 mm"],
    );
    let scissor = ok(&dir, &["scenario"]).replacen("noise_um = 0.0", "noise_um = 1e308", 1);
    std::fs::write(dir.join("p.toml"), scissor).expect("write");
    refused(
        &dir,
        &["simulate", "--scenario", "p.toml"],
        &["`instrument.noise_um` = 1e308: must be a finite number from 0 to 10000 µm"],
    );
}

/// Every number in `value` (a TOML array of numbers) times `s`.
fn scale_numbers(value: &str, s: f64) -> String {
    let mut out = String::new();
    let mut number = String::new();
    for c in value.chars().chain(std::iter::once(' ')) {
        if c.is_ascii_digit() || "-+.eE".contains(c) {
            number.push(c);
            continue;
        }
        if !number.is_empty() {
            out.push_str(&format!("{:?}", number.parse::<f64>().expect("a number") * s));
            number.clear();
        }
        out.push(c);
    }
    out.trim_end().to_owned()
}

#[test]
fn a_hexapod_of_kilometres_solves_its_poses() {
    // Was: every `pkcal ik` on the default hexapod scaled by 10^5 failed with "Newton did
    // not converge … residual 7.451e-9 mm, tolerance 1.0e-11 mm": legs of 40 km do not
    // resolve to 1e-11 mm in f64.
    let dir = folder("huge-hexapod");
    let s = 1e5;
    let text: String = ok(&dir, &["machine", "--kind", "stewart"])
        .lines()
        .map(|l| match l.split_once(" = ") {
            Some((k @ ("base_joints" | "platform_joints" | "leg_range"), v)) => {
                format!("{k} = {}\n", scale_numbers(v, s))
            }
            Some(("home", _)) => format!("home = [0.0, 0.0, {:?}, 0.0, 0.0, 0.0]\n", 350.0 * s),
            _ => format!("{l}\n"),
        })
        .collect();
    std::fs::write(dir.join("huge.toml"), text).expect("write");
    let z = format!("{:?}", 350.0 * s);
    let legs = ok(
        &dir,
        &["ik", "0", "0", &z, "1", "2", "3", "--machine", "huge.toml"],
    );
    let mut args = vec!["fk"];
    args.extend(legs.split_whitespace());
    args.extend(["--machine", "huge.toml"]);
    let pose: Vec<f64> = ok(&dir, &args)
        .split_whitespace()
        .map(|v| v.parse().expect("a number"))
        .collect();
    let want = [0.0, 0.0, 350.0 * s, 1.0, 2.0, 3.0];
    for (got, want) in pose.iter().zip(want) {
        assert!((got - want).abs() < 1e-6, "{pose:?}");
    }
}

#[test]
fn an_edited_coefficient_of_a_delta_map_is_refused() {
    // Was: a version-2 map with one coefficient changed (1.0 → 2.0) compensated as if
    // nothing had happened; the README promises an edited map is refused.
    let dir = folder("edited-map");
    std::fs::write(
        dir.join("delta.toml"),
        ok(&dir, &["machine", "--kind", "linear-delta"]),
    )
    .expect("write");
    ok(
        &dir,
        &[
            "plan",
            "--machine",
            "delta.toml",
            "--grid",
            "5x5x4",
            "--region",
            "-60,60,-60,60,20,200",
            "-o",
            "p.csv",
        ],
    );
    ok(
        &dir,
        &[
            "measure",
            "--machine",
            "delta.toml",
            "--poses",
            "p.csv",
            "-o",
            "m.csv",
        ],
    );
    ok(
        &dir,
        &[
            "calibrate",
            "--machine",
            "delta.toml",
            "--measurements",
            "m.csv",
            "-o",
            "map.json",
        ],
    );
    ok(
        &dir,
        &[
            "plan",
            "--machine",
            "delta.toml",
            "--random",
            "20",
            "--seed",
            "7",
            "--region",
            "-50,50,-50,50,30,190",
            "-o",
            "t.csv",
        ],
    );
    let text = std::fs::read_to_string(dir.join("map.json")).expect("map");
    let at = text.find("\"coefficients\"").expect("coefficients");
    // The first digit of a number (after a space or a sign), not of a name like `r3`.
    let k = at
        + 1
        + text.as_bytes()[at..]
            .windows(2)
            .position(|w| b" -".contains(&w[0]) && w[1].is_ascii_digit())
            .expect("a number");
    let mut edited = text.clone();
    edited.replace_range(k..=k, if &text[k..=k] == "9" { "8" } else { "9" });
    std::fs::write(dir.join("edited.json"), edited).expect("write");
    let field_line = text[..text.find("\"field\"").expect("a field")]
        .matches('\n')
        .count()
        + 1;
    let args = [
        "compensate",
        "--machine",
        "delta.toml",
        "--map",
        "edited.json",
        "--targets",
        "t.csv",
        "-o",
        "c.csv",
    ];
    refused(
        &dir,
        &args,
        &[
            &format!("edited.json:{field_line}:1:"),
            "edited or damaged",
            "pkcal calibrate",
        ],
    );
    ok(
        &dir,
        &[
            "compensate",
            "--machine",
            "delta.toml",
            "--map",
            "map.json",
            "--targets",
            "t.csv",
            "-o",
            "c.csv",
        ],
    );
}

#[test]
fn a_held_orientation_beyond_180_degrees_is_refused() {
    // Was: `workspace --orientation 1e308,0,0` printed a section of 0 mm³ (every cell out
    // of the angle range) with exit code 0.
    let dir = folder("orientation");
    std::fs::write(dir.join("st.toml"), ok(&dir, &["machine", "--kind", "stewart"])).expect("write");
    refused(
        &dir,
        &["workspace", "--machine", "st.toml", "--orientation", "1e308,0,0"],
        &["--orientation: a = 1e308 is outside ±180 (degrees)"],
    );
    refused(
        &dir,
        &["workspace", "--machine", "st.toml", "--orientation", "0,0,-180.5"],
        &["c = -180.5 is outside ±180"],
    );
}

#[test]
fn a_path_tolerance_below_a_picometre_is_a_usage_error() {
    // Was: `--tolerance-um 1e-300` ran 30 halvings, then failed naming the tolerance in
    // 300 digits and a deviation of "0.0000 µm".
    let dir = folder("tolerance");
    std::fs::write(dir.join("path.csv"), "x,y\n250,300\n350,300\n").expect("write");
    let o = pkcal(
        &dir,
        &[
            "compensate",
            "--path",
            "path.csv",
            "--map",
            "none.json",
            "--tolerance-um",
            "1e-300",
            "-o",
            "c.csv",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("'1e-300' for '--tolerance-um <T>': must be at least 1e-6 µm (1 pm)"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.join("c.csv").exists());
}

#[test]
fn a_margin_of_hundreds_of_digits_is_a_usage_error() {
    // Was: "no pose of the plan lies inside the workspace (margin 1000…000 mm)", 309 digits.
    let dir = folder("margin");
    let o = pkcal(
        &dir,
        &["plan", "--grid", "5x5", "--margin", "1e308", "-o", "p.csv"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("'1e308' for '--margin <MM>': must be within ±1e6 mm"),
        "{}",
        stderr(&o)
    );
    assert!(stderr(&o).len() < 300, "{}", stderr(&o));
    assert!(!dir.join("p.csv").exists());
}
