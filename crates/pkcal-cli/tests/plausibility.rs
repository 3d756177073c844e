//! Implausible measurements (issue 11): a stuck tracker, swapped columns, a rotated frame,
//! "no reading" codes and inches are refused by `calibrate` and `identify` with the
//! diagnosis and the file's lines, and nothing is written.

mod common;

use std::path::{Path, PathBuf};

use common::{ok, refused};

/// A folder with `meas.csv`: an 11×11 grid of the README's region measured on the real
/// machine at σ = 5 µm.
fn measured(name: &str) -> PathBuf {
    let dir = common::setup("plaus", name);
    common::grid_measured(&dir, "11x11", "5");
    dir
}

/// `meas.csv` with its measured (x, y) of data row k (0-based) changed by `f`, as `name`.
fn corrupt(dir: &Path, name: &str, f: impl Fn(usize, f64, f64) -> (f64, f64)) {
    let text = std::fs::read_to_string(dir.join("meas.csv")).expect("meas");
    let mut lines = text.lines();
    let header = lines.next().expect("header");
    assert!(header.starts_with("d1,d2,x,y"), "{header}");
    let mut out = format!("{header}\n");
    for (k, l) in lines.enumerate() {
        let mut f_: Vec<String> = l.split(',').map(str::to_string).collect();
        let (x, y) = (f_[2].parse().expect("x"), f_[3].parse().expect("y"));
        let (x, y) = f(k, x, y);
        f_[2] = format!("{x:?}");
        f_[3] = format!("{y:?}");
        out.push_str(&f_.join(","));
        out.push('\n');
    }
    common::write(dir, name, &out);
}

/// Both commands refuse `file`, naming it and every needle, and write nothing.
fn both_refuse(dir: &Path, file: &str, needles: &[&str]) {
    let mut all = vec![file];
    all.extend_from_slice(needles);
    refused(
        dir,
        &[
            "calibrate",
            "--machine",
            "nominal.toml",
            "--measurements",
            file,
            "-o",
            "map.json",
        ],
        &all,
    );
    refused(
        dir,
        &[
            "identify",
            "--machine",
            "nominal.toml",
            "--measurements",
            file,
            "-o",
            "id.toml",
        ],
        &all,
    );
}

#[test]
fn a_stuck_tracker_is_refused() {
    let dir = measured("stuck");
    corrupt(&dir, "stuck.csv", |_, _, _| (350.25, 300.5));
    both_refuse(
        &dir,
        "stuck.csv",
        &["looks stuck", "lines 2 to 122", "(350.250, 300.500)"],
    );
}

#[test]
fn swapped_columns_are_refused() {
    let dir = measured("swapped");
    corrupt(&dir, "swapped.csv", |_, x, y| (y, x));
    both_refuse(&dir, "swapped.csv", &["`x` and `y` look swapped"]);
}

#[test]
fn a_rotated_frame_is_refused_unless_identified() {
    let dir = measured("rotated");
    let (s, c) = 28f64.to_radians().sin_cos();
    corrupt(&dir, "rotated.csv", |_, x, y| {
        (c * x - s * y + 800.0, s * x + c * y - 150.0)
    });
    both_refuse(
        &dir,
        "rotated.csv",
        &[
            "frame is not the machine's",
            "rotated by 28.0",
            "shifted by (79",
            "identify --frame",
        ],
    );
    // Identified with the machine, the frame is no fault.
    let v = common::json(
        &dir,
        &[
            "identify",
            "--machine",
            "nominal.toml",
            "--measurements",
            "rotated.csv",
            "--frame",
            "-o",
            "idf.toml",
            "--json",
        ],
    );
    assert!(v["rms_after_um"].as_f64().expect("rms") < 50.0, "{v}");
    let frame = std::fs::read_to_string(dir.join("idf.frame.toml")).expect("frame written");
    assert!(frame.contains("rotation = 0.48"), "{frame}");
}

#[test]
fn no_reading_codes_are_refused_by_line() {
    let dir = measured("sentinel");
    // Data rows 6 and 40 are file lines 8 and 42.
    corrupt(&dir, "sentinel.csv", |k, x, y| match k {
        6 => (1.7e308, y),
        40 => (x, 1.7e308),
        _ => (x, y),
    });
    both_refuse(&dir, "sentinel.csv", &["lines 8 and 42", "no reading", "1.7e308"]);
}

#[test]
fn a_no_reading_code_among_repeated_readings_is_named_at_its_own_line() {
    let dir = common::setup("plaus", "repeats");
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
            "5",
            "--repeats",
            "3",
            "-o",
            "meas.csv",
        ],
    );
    // The second of the first pose's three readings: file line 3, not the group's line 2.
    corrupt(
        &dir,
        "second.csv",
        |k, x, y| if k == 1 { (x, 1.7e308) } else { (x, y) },
    );
    both_refuse(&dir, "second.csv", &["line 3 (1 in all)", "`y` = 1.7e308"]);
}

#[test]
fn inches_are_refused() {
    let dir = measured("inches");
    corrupt(&dir, "inches.csv", |_, x, y| (x / 25.4, y / 25.4));
    both_refuse(&dir, "inches.csv", &["another unit", "inches"]);
}

#[test]
fn a_frame_rotated_by_1e308_rad_is_refused_with_its_limit() {
    let dir = measured("frame-file");
    common::write(&dir, "f.toml", "[frame]\ntx = 0.0\nty = 0.0\nrotation = 1e308\n");
    refused(
        &dir,
        &[
            "calibrate",
            "--machine",
            "nominal.toml",
            "--measurements",
            "meas.csv",
            "--frame",
            "f.toml",
            "-o",
            "map.json",
        ],
        &["f.toml", "4", "frame.rotation", "1e308", "3.14159"],
    );
    // The good file, as a check that the refusals above are the data's.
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
}

/// A linear delta's measurements with `x` and `y` swapped, and with a "no reading" code,
/// are refused by the generic `calibrate` and `identify` as the scissor's are.
#[test]
fn a_delta_with_swapped_columns_or_no_reading_codes_is_refused() {
    let dir = common::setup("plaus", "delta");
    common::write(
        &dir,
        "delta.toml",
        &ok(&dir, &["machine", "--kind", "linear-delta"]),
    );
    let plan = ok(
        &dir,
        &[
            "plan",
            "--machine",
            "delta.toml",
            "--grid",
            "5x5x3",
            "--region",
            "-60,60,-60,60,20,200",
        ],
    );
    common::write(&dir, "plan.csv", &plan);
    ok(
        &dir,
        &[
            "measure",
            "--machine",
            "delta.toml",
            "--poses",
            "plan.csv",
            "-o",
            "meas.csv",
        ],
    );
    let text = std::fs::read_to_string(dir.join("meas.csv")).expect("meas");
    let header = text.lines().next().expect("header");
    assert!(header.starts_with("a,b,c,x,y,z"), "{header}");
    let edit = |f: &dyn Fn(usize, &mut Vec<String>)| {
        let mut out = format!("{header}\n");
        for (k, l) in text.lines().skip(1).enumerate() {
            let mut cells: Vec<String> = l.split(',').map(str::to_string).collect();
            f(k, &mut cells);
            out.push_str(&cells.join(","));
            out.push('\n');
        }
        out
    };
    common::write(&dir, "swapped.csv", &edit(&|_, c| c.swap(3, 4)));
    common::write(
        &dir,
        "sentinel.csv",
        &edit(&|k, c| {
            if k == 6 {
                c[5] = "1.7e308".into();
            }
        }),
    );
    for (file, needles) in [
        ("swapped.csv", vec!["`x` and `y` look swapped"]),
        ("sentinel.csv", vec!["1.7e308", "line 8"]),
    ] {
        let mut all = vec![file];
        all.extend(needles);
        for (command, out) in [("calibrate", "map.json"), ("identify", "id.toml")] {
            let args = ["--machine", "delta.toml", "--measurements", file, "-o", out];
            refused(&dir, &[&[command][..], &args[..]].concat(), &all);
        }
    }
}
