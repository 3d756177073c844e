//! Helpers shared by the command-line tests: run `pkcal` in a folder, check success or a
//! clean refusal, and lay out a folder with the paper's real and nominal machines.

#![allow(dead_code)] // each test binary uses its own subset

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary under test: this build's `pkcal`, or the one `PKCAL_BIN` names (to show
/// that a test fails on an older build).
pub fn binary() -> PathBuf {
    std::env::var_os("PKCAL_BIN").map_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_pkcal")), PathBuf::from)
}

/// Runs `pkcal` in `dir`.
pub fn pkcal(dir: &Path, args: &[&str]) -> Output {
    Command::new(binary())
        .current_dir(dir)
        .args(args)
        .output()
        .expect("the binary runs")
}

/// Runs `pkcal`, which must succeed; returns its standard output.
pub fn ok(dir: &Path, args: &[&str]) -> String {
    let o = pkcal(dir, args);
    assert!(
        o.status.success(),
        "pkcal {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Runs `pkcal`, which must print one JSON object.
pub fn json(dir: &Path, args: &[&str]) -> serde_json::Value {
    serde_json::from_str(&ok(dir, args)).expect("one JSON object")
}

/// Every file in the folder: name → content.
pub fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .expect("dir")
        .filter_map(Result::ok)
        .filter(|e| e.path().is_file())
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).expect("read"),
            )
        })
        .collect();
    v.sort();
    v
}

/// The command must fail with exit code 1 and an `error:` line naming every needle, and
/// leave the folder as it was.
pub fn refused(dir: &Path, args: &[&str], needles: &[&str]) {
    let before = snapshot(dir);
    let o = pkcal(dir, args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "pkcal {args:?}: {err}");
    assert!(err.lines().last().unwrap_or("").starts_with("error: "), "{err}");
    for n in needles {
        assert!(err.contains(n), "pkcal {args:?}: {err:?} does not name {n:?}");
    }
    assert_eq!(snapshot(dir), before, "pkcal {args:?} changed the folder");
}

/// A fresh folder with `real.toml` (the paper-2015 machine) and `nominal.toml` (its
/// geometry only).
pub fn setup(prefix: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pkcal-{prefix}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let real = ok(&dir, &["machine"]);
    std::fs::write(dir.join("real.toml"), &real).expect("write");
    std::fs::write(
        dir.join("nominal.toml"),
        real.split("[errors]").next().expect("geometry"),
    )
    .expect("write");
    dir
}

/// Writes a file into the folder.
pub fn write(dir: &Path, name: &str, text: &str) {
    std::fs::write(dir.join(name), text).expect("write");
}

/// The README's region planned as a `grid` grid (`poses.csv`) and measured on the real
/// machine at σ `noise_um` µm (`meas.csv`), in `dir`.
pub fn grid_measured(dir: &Path, grid: &str, noise_um: &str) {
    ok(
        dir,
        &[
            "plan",
            "--grid",
            grid,
            "--region",
            "150,550,200,400",
            "-o",
            "poses.csv",
        ],
    );
    let measure = ["measure", "--machine", "real.toml", "--poses", "poses.csv"];
    ok(
        dir,
        &[&measure[..], &["--noise-um", noise_um, "-o", "meas.csv"]].concat(),
    );
}
pub mod delta_printer;
pub mod kinds;

/// The refusal of `args`: its stderr holds every needle, `out` is not written.
pub fn refused_naming(dir: &Path, args: &[&str], out: &str, needles: &[&str]) {
    let o = pkcal(dir, args);
    assert!(
        !o.status.success(),
        "accepted: {}",
        String::from_utf8_lossy(&o.stdout)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    for n in needles {
        assert!(err.contains(n), "`{n}` missing from: {err}");
    }
    assert!(!dir.join(out).exists(), "{out} written");
}

/// Adds `by` to column `name` of data row `row` (from 0; line row + 2) of a CSV file.
pub fn offset(dir: &Path, file: &str, row: usize, name: &str, by: f64) {
    let text = std::fs::read_to_string(dir.join(file)).expect("file");
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let k = lines[0].split(',').position(|h| h == name).expect("column");
    let mut v: Vec<String> = lines[row + 1].split(',').map(str::to_owned).collect();
    v[k] = format!("{:?}", v[k].parse::<f64>().expect("number") + by);
    lines[row + 1] = v.join(",");
    write(dir, file, &(lines.join("\n") + "\n"));
}
