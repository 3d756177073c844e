//! `pkcal gcode` on hostile input: comments inside a move, host-protocol line numbers and
//! checksums, several codes on one line, a letter given twice, endless input, an
//! unattainable tolerance. Each was a fault (a move passed through unrewritten, a false
//! reason, a hang); the expected output is the same program written plainly.

mod common;

use common::delta_printer::*;
use common::{ok, pkcal, refused, write};

/// A folder with the test printer's machine file with errors (`real.toml`).
fn printer(name: &str) -> std::path::PathBuf {
    let dir = folder(name);
    ok(&dir, &["import", "klipper", "printer.cfg", "-o", "delta.toml"]);
    let nominal = std::fs::read_to_string(dir.join("delta.toml")).expect("written");
    write(&dir, "real.toml", &real_toml(&nominal));
    dir
}

/// The rewrite of `program` (written as `name`).
fn rewrite(dir: &std::path::Path, name: &str, program: &str) -> String {
    write(dir, name, program);
    let out = format!("{name}.out");
    ok(
        dir,
        &["gcode", name, "--machine", "real.toml", "-o", &out, "--force"],
    );
    std::fs::read_to_string(dir.join(out)).expect("written")
}

const START: &str = "G28\nG1 Z5 F3000\n";

/// `G1 (c) X30` passed through unrewritten (the parser ended the move at the comment) and
/// `G1 X30 (c) Y10` was refused as "not alone on its line"; `(c) G1 X30` kept the move's
/// own text in its comment. Each now rewrites as the move written with its comment last.
#[test]
fn words_after_a_parenthesis_comment_belong_to_the_move() {
    let dir = printer("hostile-paren");
    for (hostile, plain) in [
        ("G1 (c) X30", "G1 X30 (c)"),
        ("G1 X30 (paren) Y10 E2", "G1 X30 Y10 E2 (paren)"),
        ("G1 (a) X30 (b) Y10", "G1 X30 Y10 (a) (b)"),
        ("(c) G1 X30", "G1 X30 (c)"),
    ] {
        let got = rewrite(&dir, "hostile.gcode", &format!("{START}{hostile}\n"));
        let want = rewrite(&dir, "plain.gcode", &format!("{START}{plain}\n"));
        assert_eq!(got, want, "`{hostile}`");
        assert!(got.lines().count() > 3, "`{hostile}` was split: {got}");
    }
}

/// `N10 G1 X5*45` (a host's line number and checksum) passed through unrewritten; a move
/// after another code (`G17 G2 ...`, `G91 G1 ...`, `T0 G1 ...`) too. Now refused with the
/// line; after an M code (`M117 G1 X5`: a message) the line is still passed through.
#[test]
fn moves_hidden_behind_numbers_checksums_and_other_codes_are_refused() {
    let dir = printer("hostile-compound");
    for line in [
        "N10 G1 X5*45",
        "N10 G1 X5",
        "G17 G2 X0 Y0 I5",
        "G91 G1 X5",
        "T0 G1 X5",
        "G1 X5 M3",
    ] {
        write(&dir, "in.gcode", &format!("{START}{line}\n"));
        refused(
            &dir,
            &["gcode", "in.gcode", "--machine", "real.toml", "-o", "out.gcode"],
            &["in.gcode", "line 3", line.split('*').next().unwrap_or(line)],
        );
    }
    let out = rewrite(&dir, "message.gcode", &format!("{START}M117 G1 X5\n"));
    assert_eq!(out.lines().last(), Some("M117 G1 X5"), "{out}");
}

/// `G1 X5 X6` took the last X silently (Klipper takes the last, other firmwares the first).
#[test]
fn a_letter_given_twice_in_a_move_is_refused() {
    let dir = printer("hostile-twice");
    for line in ["G1 X5 X6", "G1 X5 Y1 x7", "G2 X0 Y0 I5 I6"] {
        write(&dir, "in.gcode", &format!("{START}{line}\n"));
        refused(
            &dir,
            &["gcode", "in.gcode", "--machine", "real.toml", "-o", "out.gcode"],
            &["line 3", "given twice"],
        );
    }
}

/// `/dev/zero` as the program read forever (a NUL byte sent it to a whole-file read); an
/// input without line breaks filled memory. Both are now refused with the place.
#[test]
fn endless_input_is_refused_with_its_place() {
    let dir = printer("hostile-endless");
    let args = |input: &'static str| ["gcode", input, "--machine", "real.toml", "-o", "out.gcode"];
    if std::path::Path::new("/dev/zero").exists() {
        refused(
            &dir,
            &args("/dev/zero"),
            &["/dev/zero", "line 1, byte 1 is a NUL byte"],
        );
    }
    let mut long = START.to_string();
    long.push_str(&"; ".repeat(9 << 20));
    write(&dir, "long.gcode", &long);
    refused(
        &dir,
        &args("long.gcode"),
        &["long.gcode", "line 3 is longer than 16 MiB"],
    );
}

/// A tolerance no split can meet said "stays 0.000 µm off the tolerance"; it now gives
/// the deviation left and the tolerance.
#[test]
fn an_unattainable_tolerance_names_the_deviation_and_the_tolerance() {
    let dir = printer("hostile-tolerance");
    // The first move from a known point (line 3) is the first that cannot meet it (1 pm,
    // the smallest tolerance accepted; below it is a usage error).
    write(&dir, "in.gcode", "G90\nG1 X-80 Y-40 Z5 F3000\nG1 X80 Y40\n");
    let o = pkcal(
        &dir,
        &[
            "gcode",
            "in.gcode",
            "--machine",
            "real.toml",
            "--tolerance-um",
            "1e-6",
            "-o",
            "out.gcode",
        ],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("line 3") && err.contains("1.000e-6 µm"), "{err}");
    let deviation: f64 = err
        .split("deviates ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no deviation in {err}"));
    assert!(deviation > 1e-6 && deviation < 1.0, "{err}");
    assert!(!dir.join("out.gcode").exists());
}
