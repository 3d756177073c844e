//! Hostile outputs found by the hostile pass of issues 12 and 14: a full disk names the
//! file and leaves nothing, a standard error that cannot be written is no panic, a plot
//! output without an extension says so.
//!
//! `PKCAL_BIN=/path/to/old/pkcal cargo test --test hostile_outputs` runs these against
//! another build.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use common::{binary, ok, refused};

fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pkcal-hostile-out-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// Runs `pkcal` in `dir` with standard error on `/dev/full` (every write fails, ENOSPC).
fn with_full_stderr(dir: &Path, args: &[&str]) -> Output {
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full");
    Command::new(binary())
        .current_dir(dir)
        .args(args)
        .stderr(Stdio::from(full))
        .output()
        .expect("the binary runs")
}

#[test]
fn a_standard_error_that_cannot_be_written_is_no_panic() {
    // Was: exit code 101 (eprintln!'s panic) for runs that had done their work, and for
    // refusals.
    let dir = folder("stderr");
    std::fs::write(dir.join("real.toml"), ok(&dir, &["machine"])).expect("write");
    std::fs::write(dir.join("poses.csv"), "x,y\n300,300\n350,300\n").expect("write");
    for (args, code, made) in [
        (&["plot", "workspace", "-o", "w.svg"][..], 0, Some("w.svg")),
        (
            &[
                "measure",
                "--machine",
                "real.toml",
                "--poses",
                "poses.csv",
                "-o",
                "m.csv",
            ][..],
            0,
            Some("m.csv"),
        ),
        (&["ik", "1000", "1000"][..], 1, None),
    ] {
        let o = with_full_stderr(&dir, args);
        assert_eq!(o.status.code(), Some(code), "pkcal {args:?}");
        if let Some(file) = made {
            assert!(dir.join(file).is_file(), "{file} not written");
        }
    }
}

/// A 64 KiB tmpfs mounted at `path` for the test's life (root only: elsewhere `None`).
struct SmallDisk(PathBuf);

impl SmallDisk {
    fn mount(path: PathBuf) -> Option<Self> {
        std::fs::create_dir_all(&path).expect("mount point");
        let mounted = Command::new("mount")
            .args(["-t", "tmpfs", "-o", "size=64k", "tmpfs"])
            .arg(&path)
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        mounted.then_some(SmallDisk(path))
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_names_the_output_and_leaves_nothing() {
    // Was: `error: No space left on device (os error 28)`, naming no file.
    let dir = folder("enospc");
    let Some(disk) = SmallDisk::mount(dir.join("disk")) else {
        eprintln!("not root: no tmpfs to fill; the full-disk case is not run here");
        return;
    };
    std::fs::write(dir.join("real.toml"), ok(&dir, &["machine"])).expect("write");
    let rows: String = (0..20_000)
        .map(|k| format!("{},300\n", 200.0 + f64::from(k) * 0.01))
        .collect();
    std::fs::write(dir.join("poses.csv"), format!("x,y\n{rows}")).expect("write");
    for (args, out) in [
        (
            &[
                "measure",
                "--machine",
                "real.toml",
                "--poses",
                "poses.csv",
                "-o",
                "disk/m.csv",
            ][..],
            "disk/m.csv",
        ),
        (&["report", "-o", "disk/r.html"][..], "disk/r.html"),
    ] {
        refused(
            &dir,
            args,
            &[&format!("cannot write {out}"), "No space left on device"],
        );
        let left: Vec<_> = std::fs::read_dir(&disk.0).expect("disk").collect();
        assert!(left.is_empty(), "pkcal {args:?} left {left:?}");
    }
}

#[test]
fn a_plot_output_without_an_extension_says_so() {
    let dir = folder("plot-ext");
    std::fs::create_dir(dir.join("figures")).expect("mkdir");
    refused(
        &dir,
        &["plot", "workspace", "-o", "figures"],
        &["figures: the output must end in .svg or .png; it has no extension"],
    );
}
