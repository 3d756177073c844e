//! `report` and `plot` for the linear delta and the Stewart platform, through the `pkcal`
//! binary: known-truth reports (`--real`) whose numbers have a closed form, measured-data
//! reports before and after a map or an identified machine, figures as SVG and PNG, and
//! bad inputs refused with nothing written.

mod common;

use std::path::{Path, PathBuf};

use common::{ok, refused, write};

fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pkcal-greport-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    for kind in ["linear-delta", "stewart"] {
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

fn read(dir: &Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(file)).expect("read")
}

/// Whether every tag is closed in order (comments and declarations skipped, `void`
/// elements never closed); the number of tags.
fn balanced(text: &str, void: &[&str]) -> Result<usize, String> {
    let mut stack: Vec<String> = Vec::new();
    let mut count = 0;
    let mut rest = text;
    while let Some(open) = rest.find('<') {
        rest = &rest[open + 1..];
        let close = rest.find('>').ok_or("a tag is not closed")?;
        let tag = &rest[..close];
        rest = &rest[close + 1..];
        if tag.starts_with('!') || tag.starts_with('?') {
            continue;
        }
        let name: String = tag
            .trim_start_matches('/')
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '-')
            .collect();
        if tag.starts_with('/') {
            let top = stack.pop().ok_or(format!("</{name}> closes nothing"))?;
            if top != name {
                return Err(format!("<{top}> closed by </{name}>"));
            }
        } else if !tag.ends_with('/') && !void.contains(&name.as_str()) {
            stack.push(name);
        }
        count += 1;
    }
    stack
        .is_empty()
        .then_some(count)
        .ok_or(format!("unclosed: {stack:?}"))
}

/// The cells of the table row that starts with `label`.
fn row(html: &str, label: &str) -> Vec<String> {
    let start = html
        .find(&format!("<tr><td>{label}</td>"))
        .unwrap_or_else(|| panic!("no row {label:?}"));
    let end = start + html[start..].find("</tr>").expect("row end");
    html[start..end]
        .split("<td>")
        .skip(1)
        .map(|c| c.trim_end_matches("</td>").to_owned())
        .collect()
}

/// The width and height of a PNG file, from its IHDR chunk.
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).expect("read");
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    let be = |k: usize| u32::from_be_bytes([b[k], b[k + 1], b[k + 2], b[k + 3]]);
    (be(16), be(20))
}

#[test]
fn a_delta_with_a_common_endstop_error_has_a_flat_bed_error_of_that_size() {
    let dir = folder("endstop");
    // Every switch 0.3 mm high: each carriage stops 0.3 mm higher, and the effector with
    // it, everywhere (the arm spheres move together): bed error +300 µm, no XY error.
    with_errors(
        &dir,
        "linear-delta",
        "real.toml",
        &[("endstop_a", 0.3), ("endstop_b", 0.3), ("endstop_c", 0.3)],
    );
    let base = [
        "--machine",
        "linear-delta.toml",
        "--real",
        "real.toml",
        "--heights",
        "0,100",
    ];
    let mut args = vec!["report"];
    args.extend(base);
    args.extend(["--identified", "real.toml", "-o", "report.html"]);
    ok(&dir, &args);
    let html = read(&dir, "report.html");
    balanced(&html, &["meta"]).expect("well-formed HTML");
    for title in [
        "Bed error before calibration, z = 0 mm",
        "XY error before calibration, z = 100 mm",
        "z error before calibration, z = 100 mm",
        "Bed error after identification, z = 0 mm",
    ] {
        assert!(html.contains(title), "{title} missing");
    }
    assert!(!html.contains("Orientation error"), "a delta has no orientation");
    let bed = row(&html, "before calibration, z = 0 mm (bed)");
    // points, max |e|, rms |e|, max |z|, rms z: all 300 µm.
    assert_eq!(
        &bed[2..6],
        ["300.0000", "300.0000", "300.0000", "300.0000"],
        "{bed:?}"
    );
    let high = row(&html, "before calibration, z = 100 mm");
    assert_eq!(&high[4..6], ["300.0000", "300.0000"], "{high:?}");
    // The identified model is the real machine itself: nothing is left.
    let after = row(&html, "after identification, z = 0 mm (bed)");
    let left: f64 = after[2].parse().expect("a number");
    assert!(left < 1e-6, "{after:?}");
    // The figures alone.
    let mut plot = vec!["plot", "bed-error"];
    plot.extend(base);
    plot.extend(["-o", "bed.png"]);
    ok(&dir, &plot);
    assert_eq!(png_size(&dir.join("bed.png")), (1000, 620));
    let mut plot = vec!["plot", "bed-error"];
    plot.extend(base);
    plot.extend(["-o", "bed.svg"]);
    ok(&dir, &plot);
    let svg = read(&dir, "bed.svg");
    balanced(&svg, &[]).expect("well-formed SVG");
    assert!(svg.contains("z error (µm)") && svg.contains("x (mm)"));
}

#[test]
fn a_tilted_delta_shows_xy_vectors_with_their_scale_and_a_map_removes_them() {
    let dir = folder("map");
    with_errors(
        &dir,
        "linear-delta",
        "real.toml",
        &[("radius_a", 0.3), ("endstop_b", 0.5), ("tilt_radial_c", 1e-3)],
    );
    write(
        &dir,
        "plan.csv",
        &ok(
            &dir,
            &[
                "plan",
                "--machine",
                "linear-delta.toml",
                "--grid",
                "7x7x4",
                "--region",
                "-80,80,-80,80,0,90",
            ],
        ),
    );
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
    // Measured data: the map interpolates its measurements, so its residual there is ~0.
    ok(
        &dir,
        &[
            "report",
            "--machine",
            "linear-delta.toml",
            "--measurements",
            "measured.csv",
            "--map",
            "map.json",
            "-o",
            "measured.html",
        ],
    );
    let html = read(&dir, "measured.html");
    balanced(&html, &["meta"]).expect("well-formed HTML");
    let before = row(&html, "before: measured − nominal model");
    let after = row(&html, "the map: measured − predicted");
    assert_eq!((before[1].as_str(), after[1].as_str()), ("196", "196"));
    let (b, a): (f64, f64) = (
        before[4].parse().expect("z rms"),
        after[4].parse().expect("z rms"),
    );
    assert!(b > 100.0 && a < 1e-3 * b, "z rms {b} → {a} µm");
    // The measured levels are the default heights: 0, 30, 60, 90 mm, 49 poses each.
    for z in [0, 30, 60, 90] {
        assert!(html.contains(&format!("XY error before, z = {z} mm")), "z = {z}");
        let bed = if z == 0 { " (bed)" } else { "" };
        assert_eq!(row(&html, &format!("before, z = {z} mm{bed}"))[1], "49");
    }
    // Bed probes (a,b,c,z: the bed's row of the grid, z alone): a bed error, the same as
    // the full poses' at the bed, and no XY vectors.
    let bed_rms = row(&html, "before, z = 0 mm (bed)")[5].clone();
    let measured = read(&dir, "measured.csv");
    let probes: String = std::iter::once("a,b,c,z".to_string())
        .chain(measured.lines().skip(1).filter(|l| l.ends_with(",0")).map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            format!("{},{},{},{}", v[0], v[1], v[2], v[5])
        }))
        .collect::<Vec<_>>()
        .join("\n");
    write(&dir, "probes.csv", &format!("{probes}\n"));
    ok(
        &dir,
        &[
            "report",
            "--machine",
            "linear-delta.toml",
            "--measurements",
            "probes.csv",
            "-o",
            "probes.html",
        ],
    );
    let html = read(&dir, "probes.html");
    assert_eq!(
        row(&html, "before: measured − nominal model")[..3],
        ["before: measured − nominal model", "49", bed_rms.as_str()]
    );
    assert!(html.contains("Bed error before, z = 0 mm") && !html.contains("XY error"));
    refused(
        &dir,
        &[
            "plot",
            "xy-error",
            "--machine",
            "linear-delta.toml",
            "--measurements",
            "probes.csv",
            "-o",
            "xy.png",
        ],
        &["no xy-error figure"],
    );
    // Known truth: the map's commands put the real machine on its targets inside the map.
    ok(
        &dir,
        &[
            "plot",
            "xy-error",
            "--machine",
            "linear-delta.toml",
            "--real",
            "real.toml",
            "--heights",
            "50",
            "-o",
            "xy.svg",
        ],
    );
    let svg = read(&dir, "xy.svg");
    balanced(&svg, &[]).expect("well-formed SVG");
    assert!(
        svg.contains("key: ") && svg.contains("µm of error"),
        "the quiver's key"
    );
    ok(
        &dir,
        &[
            "report",
            "--machine",
            "linear-delta.toml",
            "--real",
            "real.toml",
            "--map",
            "map.json",
            "--heights",
            "50",
            "-o",
            "truth.html",
        ],
    );
    let html = read(&dir, "truth.html");
    let before: f64 = row(&html, "before calibration, z = 50 mm")[2]
        .parse()
        .expect("max");
    let after = row(&html, "after the map, z = 50 mm");
    let max_after: f64 = after[2].parse().expect("max");
    assert!(before > 300.0 && max_after < 5.0, "{before} → {max_after} µm");
    ok(
        &dir,
        &[
            "plot",
            "xy-error-after",
            "--machine",
            "linear-delta.toml",
            "--real",
            "real.toml",
            "--map",
            "map.json",
            "--heights",
            "50",
            "-o",
            "xy-after.png",
        ],
    );
    assert_eq!(png_size(&dir.join("xy-after.png")), (1000, 620));
}

#[test]
fn a_stewart_report_shows_position_and_orientation_errors() {
    let dir = folder("stewart");
    with_errors(
        &dir,
        "stewart",
        "real.toml",
        &[("base_1_x", 0.3), ("platform_3_z", -0.2), ("leg_2", 0.5)],
    );
    ok(
        &dir,
        &[
            "report",
            "--machine",
            "stewart.toml",
            "--real",
            "real.toml",
            "--identified",
            "real.toml",
            "-o",
            "r.html",
        ],
    );
    let html = read(&dir, "r.html");
    balanced(&html, &["meta"]).expect("well-formed HTML");
    assert!(
        html.contains("Orientation error before calibration") && html.contains("|orientation error| (°)")
    );
    assert!(html.contains("XY error before calibration"));
    let row_at = html.find("<tr><td>before calibration, z = ").expect("a row");
    let cells = row(&html, html[row_at + 8..].split("</td>").next().expect("label"));
    let angle: f64 = cells[6].parse().expect("degrees");
    assert!(angle > 1e-3 && angle < 1.0, "{cells:?}");
    ok(
        &dir,
        &[
            "plot",
            "orientation-error",
            "--machine",
            "stewart.toml",
            "--real",
            "real.toml",
            "-o",
            "o.png",
        ],
    );
    assert_eq!(png_size(&dir.join("o.png")), (1000, 620));
    // A map file that is not one (here a machine file) is refused by file, line and column.
    refused(
        &dir,
        &[
            "report",
            "--machine",
            "stewart.toml",
            "--real",
            "real.toml",
            "--map",
            "stewart.toml",
            "-o",
            "x.html",
        ],
        &["--map", "nothing was written", "stewart.toml:1:1"],
    );
}

#[test]
fn bad_inputs_are_refused_and_nothing_is_written() {
    let dir = folder("bad");
    with_errors(&dir, "linear-delta", "real.toml", &[("endstop_a", 0.3)]);
    let truth = ["report", "--machine", "linear-delta.toml", "--real", "real.toml"];
    let with = |extra: &[&'static str]| -> Vec<&'static str> {
        truth.iter().copied().chain(extra.iter().copied()).collect()
    };
    refused(
        &dir,
        &with(&["--heights", "0,500", "-o", "r.html"]),
        &["--heights 500", "outside", "[0, 295.6] mm"],
    );
    refused(
        &dir,
        &with(&["--heights", "-3", "-o", "r.html"]),
        &["--heights -3", "outside"],
    );
    refused(
        &dir,
        &[
            "report",
            "--machine",
            "linear-delta.toml",
            "--real",
            "stewart.toml",
            "-o",
            "r.html",
        ],
        &["--real stewart.toml", "a stewart machine", "linear-delta"],
    );
    // A map of another delta (its arms 1 mm longer): the map names the machine it belongs to.
    let other = read(&dir, "linear-delta.toml").replace("arm_length = 269.0", "arm_length = 270.0");
    assert_ne!(
        other,
        read(&dir, "linear-delta.toml"),
        "the arm length is in the file"
    );
    write(&dir, "other.toml", &other);
    write(
        &dir,
        "plan.csv",
        &ok(
            &dir,
            &[
                "plan",
                "--machine",
                "other.toml",
                "--grid",
                "4x4x4",
                "--region",
                "-60,60,-60,60,0,60",
            ],
        ),
    );
    ok(
        &dir,
        &[
            "measure",
            "--machine",
            "other.toml",
            "--poses",
            "plan.csv",
            "-o",
            "m.csv",
        ],
    );
    ok(
        &dir,
        &[
            "calibrate",
            "--machine",
            "other.toml",
            "--measurements",
            "m.csv",
            "-o",
            "other-map.json",
        ],
    );
    refused(
        &dir,
        &with(&["--map", "other-map.json", "-o", "r.html"]),
        &["other-map.json", "another machine"],
    );
    refused(
        &dir,
        &[
            "plot",
            "orientation-error",
            "--machine",
            "linear-delta.toml",
            "--real",
            "real.toml",
            "-o",
            "o.svg",
        ],
        &["no orientation-error figure", "angles"],
    );
    refused(
        &dir,
        &[
            "plot",
            "bed-error",
            "--machine",
            "linear-delta.toml",
            "--real",
            "real.toml",
            "-o",
            "o.pdf",
        ],
        &["o.pdf", ".svg or .png"],
    );
}
