//! `pkcal import klipper` on hostile configs and outputs: `-o DIR` (the issue's form), a
//! subnormal rotation distance, stored positions the printer cannot be at. Each was a
//! fault; the expected files are the ones the plain form writes.

mod common;

use common::delta_printer::*;
use common::{ok, refused, write};

/// The file names of `-o DIR` (issue 13) and those of `-o M.toml` beside it.
const NAMES: [(&str, &str); 4] = [
    ("machine.toml", "delta.toml"),
    ("probes.csv", "delta.probes.csv"),
    ("manual-probes.csv", "delta.manual-probes.csv"),
    ("distances.csv", "delta.distances.csv"),
];

fn read(dir: &std::path::Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// `-o DIR` was refused ("DIR exists: give --force"; with --force "is a folder"): the
/// issue names the command `pkcal import klipper printer.cfg -o DIR`. A folder (existing,
/// a link to one, or a new path ending in `/`) now receives machine.toml, probes.csv,
/// manual-probes.csv and distances.csv, the same texts as `-o delta.toml` writes.
#[test]
fn import_into_a_folder_writes_the_issues_file_names() {
    let dir = folder("hostile-import-dir");
    ok(&dir, &["import", "klipper", "printer.cfg", "-o", "delta.toml"]);
    std::fs::create_dir(dir.join("existing")).expect("mkdir");
    #[cfg(unix)]
    std::os::unix::fs::symlink("existing", dir.join("link")).expect("link");
    for target in ["new/sub/", "existing"] {
        ok(&dir, &["import", "klipper", "printer.cfg", "-o", target]);
        for (name, plain) in NAMES {
            let got = read(&dir.join(target), name);
            assert_eq!(got, read(&dir, plain), "{target}{name}");
        }
        // Written once: a second import without --force changes nothing.
        refused(
            &dir,
            &["import", "klipper", "printer.cfg", "-o", target],
            &["machine.toml exists", "--force"],
        );
    }
    #[cfg(unix)]
    {
        ok(
            &dir,
            &["import", "klipper", "printer.cfg", "-o", "link", "--force"],
        );
        assert!(dir.join("link").is_symlink(), "the link is kept");
    }
    // A file named as a folder is refused; nothing is created.
    refused(
        &dir,
        &["import", "klipper", "printer.cfg", "-o", "delta.toml/"],
        &["delta.toml/ is not a folder"],
    );
}

/// `rotation_distance: 1e-320` (subnormal, positive) divided to a step distance of 0:
/// every stored position became 0 mm, silently. Now refused with the line and value.
#[test]
fn a_step_distance_that_underflows_is_refused() {
    let dir = folder("hostile-import-subnormal");
    let cfg = CFG.replacen("rotation_distance: 32", "rotation_distance: 1e-320", 1);
    write(&dir, "tiny.cfg", &cfg);
    let line = cfg.lines().position(|l| l.contains("1e-320")).expect("there") + 1;
    refused(
        &dir,
        &["import", "klipper", "tiny.cfg", "-o", "m.toml"],
        &[
            "tiny.cfg",
            &format!("line {line}"),
            "[stepper_a] rotation_distance",
            "1e-320",
            "smallest normal number",
        ],
    );
}

/// `height0_pos = 1e308,1e308,1e308` was imported as probes 10^306 mm below the switches.
/// A stored position where the config's own delta cannot be (the arms do not meet) is now
/// refused with the option, its line and the carriage positions.
#[test]
fn stored_positions_the_printer_cannot_be_at_are_refused() {
    let dir = folder("hostile-import-positions");
    for (from, to) in [
        (
            "height0_pos = 30120.5,30080.25,30055",
            "height0_pos = 1e308,1e308,1e308",
        ),
        ("height0_pos = 30120.5,30080.25,30055", "height0_pos = 0,0,90000"),
        (
            "distance0_pos2 = 28000,32000,31000",
            "distance0_pos2 = -90000,0,0",
        ),
    ] {
        let cfg = CFG.replacen(from, to, 1);
        assert_ne!(cfg, CFG, "{from}");
        write(&dir, "far.cfg", &cfg);
        let line = cfg.lines().position(|l| l.ends_with(to)).expect("there") + 1;
        let key = to.split(' ').next().expect("key");
        refused(
            &dir,
            &["import", "klipper", "far.cfg", "-o", "m.toml"],
            &[
                "far.cfg",
                &format!("line {line}"),
                &format!("[delta_calibrate] {key}"),
                "cannot be",
            ],
        );
    }
}

/// `delta_radius = 1e-320` (positive, subnormal) put the three towers on the axis: every
/// pose is singular, yet `export rrf` fitted and printed a geometry. Now refused by key.
#[test]
fn a_delta_radius_that_puts_the_towers_together_is_refused() {
    let dir = folder("hostile-export-radius");
    ok(&dir, &["import", "klipper", "printer.cfg", "-o", "delta.toml"]);
    let nominal = read(&dir, "delta.toml");
    let tiny: String = real_toml(&nominal)
        .lines()
        .map(|l| {
            if l.starts_with("delta_radius = ") {
                "delta_radius = 1e-320"
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    write(&dir, "tiny.toml", &tiny);
    for firmware in ["klipper", "marlin", "rrf"] {
        refused(
            &dir,
            &["export", firmware, "--machine", "tiny.toml"],
            &["tiny.toml", "delta_radius", "the towers coincide"],
        );
    }
}

/// With --force, an output beside the machine file that is a folder (`m.probes.csv/`) was
/// refused only after `m.toml` had been written: a partial set. Every output is now
/// checked before anything is written.
#[test]
fn an_output_that_is_not_a_file_is_refused_before_anything_is_written() {
    let dir = folder("hostile-import-partial");
    std::fs::create_dir(dir.join("m.probes.csv")).expect("mkdir");
    refused(
        &dir,
        &["import", "klipper", "printer.cfg", "-o", "m.toml", "--force"],
        &[
            "m.probes.csv exists and is not a regular file",
            "nothing was written",
        ],
    );
    assert!(!dir.join("m.toml").exists(), "m.toml was written");
}

/// An option after the SAVE_CONFIG block was merged into the config (here overriding the
/// block's arm length); Klipper ignores the whole block then ("autosave state
/// corrupted"). Now refused with the line; blank and comment lines after it are fine.
#[test]
fn an_option_after_the_save_config_block_is_refused() {
    let dir = folder("hostile-import-after-block");
    let mut cfg = CFG.to_string();
    cfg.push_str("\n# a comment after the block is fine\n");
    write(&dir, "fine.cfg", &cfg);
    ok(&dir, &["import", "klipper", "fine.cfg", "-o", "fine.toml"]);
    cfg.push_str("[stepper_a]\narm_length: 250\n");
    write(&dir, "after.cfg", &cfg);
    let line = cfg.lines().count() - 1;
    refused(
        &dir,
        &["import", "klipper", "after.cfg", "-o", "m.toml"],
        &[
            "after.cfg",
            &format!("line {line}"),
            "[stepper_a]",
            "follows the SAVE_CONFIG block",
        ],
    );
}

/// `step_distance: 0.02` beside `rotation_distance: 32` (0.01 mm per step at 16
/// microsteps) took step_distance silently, doubling every stored position. Now refused;
/// the two agreeing are accepted.
#[test]
fn a_step_distance_that_contradicts_the_rotation_distance_is_refused() {
    let dir = folder("hostile-import-both");
    let agree = CFG.replacen(
        "rotation_distance: 32",
        "rotation_distance: 32\nstep_distance: 0.01",
        1,
    );
    write(&dir, "agree.cfg", &agree);
    ok(&dir, &["import", "klipper", "agree.cfg", "-o", "agree.toml"]);
    let cfg = CFG.replacen(
        "rotation_distance: 32",
        "rotation_distance: 32\nstep_distance: 0.02",
        1,
    );
    write(&dir, "both.cfg", &cfg);
    let line = cfg
        .lines()
        .position(|l| l == "step_distance: 0.02")
        .expect("there")
        + 1;
    refused(
        &dir,
        &["import", "klipper", "both.cfg", "-o", "m.toml"],
        &[
            &format!("line {line}"),
            "[stepper_a] step_distance",
            "`0.02`",
            "contradicts rotation_distance, which gives 0.01 mm per step",
        ],
    );
}
