//! Outputs and standard output under hostile conditions (issue 11): only regular files are
//! replaced, links are handled on purpose, new names are created without replacing, long
//! names work, and a closed or full standard output never makes `pkcal` panic.
//!
//! `PKCAL_BIN=/path/to/old/pkcal cargo test --test outputs` runs these against another
//! build.

mod common;

use std::io::{BufRead, BufReader};
use std::os::unix::fs::FileTypeExt;
use std::path::Path;
use std::process::{Command, Stdio};

use common::{binary, ok, pkcal, refused};

fn folder(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("pkcal-outputs-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn workspace_to(dir: &Path, out: &str, force: bool) -> std::process::Output {
    let mut args = vec!["workspace", "--grid", "5", "-o", out];
    if force {
        args.push("--force");
    }
    pkcal(dir, &args)
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn a_fifo_a_device_or_a_folder_is_never_replaced() {
    let dir = folder("special");
    let made = Command::new("mkfifo").arg(dir.join("fifo")).status();
    assert!(made.expect("mkfifo runs").success());
    std::fs::create_dir(dir.join("sub")).expect("mkdir");
    // A null device of our own (root can make one); elsewhere the FIFO and folder remain.
    let device = Command::new("mknod")
        .args([dir.join("dev").to_str().expect("utf8"), "c", "1", "3"])
        .status()
        .is_ok_and(|s| s.success());
    let mut names = vec![("fifo", "a FIFO"), ("sub", "a folder")];
    if device {
        names.push(("dev", "a device"));
    }
    for (name, kind) in names {
        let o = workspace_to(&dir, name, true);
        assert_eq!(o.status.code(), Some(1), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains(kind), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains("not a regular file"), "{}", stderr(&o));
        let t = std::fs::symlink_metadata(dir.join(name))
            .expect("still there")
            .file_type();
        assert!(
            t.is_fifo() || t.is_dir() || t.is_char_device(),
            "{name} was replaced"
        );
    }
    assert!(
        !std::fs::read_dir(&dir).expect("dir").any(|e| {
            let n = e.expect("entry").file_name();
            n.to_string_lossy().contains("tmp")
        }),
        "a temporary file was left"
    );
}

#[test]
fn a_dash_writes_to_standard_output() {
    let dir = folder("dash");
    let to_file = workspace_to(&dir, "grid.csv", false);
    assert!(to_file.status.success(), "{}", stderr(&to_file));
    let shown = ok(&dir, &["workspace", "--grid", "5", "-o", "-"]);
    assert_eq!(
        shown.as_bytes(),
        std::fs::read(dir.join("grid.csv")).expect("read")
    );
    assert!(!dir.join("-").exists(), "a file named - was written");
}

#[test]
fn a_hard_link_to_an_input_is_recognised() {
    let dir = common::setup("outputs", "hardlink");
    ok(
        &dir,
        &[
            "plan",
            "--grid",
            "5x5",
            "--region",
            "150,550,200,400",
            "-o",
            "poses.csv",
        ],
    );
    let measure = [
        "measure",
        "--machine",
        "real.toml",
        "--poses",
        "poses.csv",
        "-o",
        "meas.csv",
    ];
    ok(&dir, &measure);
    std::fs::hard_link(dir.join("meas.csv"), dir.join("alias.csv")).expect("ln");
    refused(
        &dir,
        &[
            "calibrate",
            "--machine",
            "nominal.toml",
            "--measurements",
            "meas.csv",
            "-o",
            "alias.csv",
            "--force",
        ],
        &["alias.csv", "is also an input", "meas.csv"],
    );
}

#[test]
fn symbolic_links_are_followed_only_on_purpose() {
    let dir = folder("symlink");
    std::os::unix::fs::symlink("missing.csv", dir.join("dangling.csv")).expect("ln -s");
    let o = workspace_to(&dir, "dangling.csv", false);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert!(
        !dir.join("missing.csv").exists(),
        "written through a dangling link"
    );
    assert!(
        std::fs::symlink_metadata(dir.join("dangling.csv"))
            .expect("link")
            .is_symlink()
    );
    // With --force the link is kept and its target written.
    let o = workspace_to(&dir, "dangling.csv", true);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::symlink_metadata(dir.join("dangling.csv"))
            .expect("link")
            .is_symlink()
    );
    let first = std::fs::read(dir.join("missing.csv")).expect("the target was written");
    assert!(first.starts_with(b"x,y\n"), "{}", String::from_utf8_lossy(&first));
    // A link to an existing file: its target is replaced, the link stays a link.
    std::fs::write(dir.join("target.csv"), "old\n").expect("write");
    std::os::unix::fs::symlink("target.csv", dir.join("link.csv")).expect("ln -s");
    let o = workspace_to(&dir, "link.csv", false);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(std::fs::read(dir.join("target.csv")).expect("read"), b"old\n");
    let o = workspace_to(&dir, "link.csv", true);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::symlink_metadata(dir.join("link.csv"))
            .expect("link")
            .is_symlink()
    );
    assert_eq!(std::fs::read(dir.join("target.csv")).expect("read"), first);
}

#[test]
fn of_two_runs_creating_the_same_new_output_one_fails() {
    let dir = folder("race");
    for round in 0..4 {
        let out = format!("poses{round}.csv");
        let args = [
            "plan",
            "--random",
            "300000",
            "--seed",
            "2",
            "-o",
            out.as_str(),
            "--quiet",
        ];
        let children: Vec<_> = (0..3)
            .map(|_| {
                Command::new(binary())
                    .current_dir(&dir)
                    .args(args)
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped())
                    .spawn()
                    .expect("spawn")
            })
            .collect();
        let outputs: Vec<_> = children
            .into_iter()
            .map(|c| c.wait_with_output().expect("wait"))
            .collect();
        let won = outputs.iter().filter(|o| o.status.success()).count();
        assert_eq!(won, 1, "round {round}: {won} of 3 runs created {out}");
        for o in outputs.iter().filter(|o| !o.status.success()) {
            assert!(stderr(o).contains("--force"), "{}", stderr(o));
        }
        let text = std::fs::read_to_string(dir.join(&out)).expect("read");
        assert_eq!(
            text.lines().count(),
            300_001,
            "round {round}: an incomplete {out}"
        );
    }
}

#[test]
fn a_long_valid_name_works() {
    let dir = folder("long");
    // 249 bytes: within NAME_MAX (255), so only a long temporary name could refuse it.
    let name = format!("{}.csv", "n".repeat(245));
    assert_eq!(name.len(), 249);
    let o = workspace_to(&dir, &name, false);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::read(dir.join(&name))
            .expect("written")
            .starts_with(b"x,y\n")
    );
}

#[test]
fn a_closed_pipe_ends_quietly() {
    let dir = folder("pipe");
    // Commands printing through both paths: the writer of `workspace`, the guard of `plan`.
    let runs: [&[&str]; 2] = [&["workspace", "--grid", "300"], &["plan", "--grid", "300x300"]];
    for args in runs {
        let mut child = Command::new(binary())
            .current_dir(&dir)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn");
        let mut first = String::new();
        let stdout = child.stdout.take().expect("stdout");
        BufReader::new(stdout).read_line(&mut first).expect("one line");
        // The reader has its line and goes away, as `head -1` does.
        let o = child.wait_with_output().expect("wait");
        assert_eq!(first, "x,y\n");
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{args:?}: {}", stderr(&o));
    }
}

#[test]
fn a_full_device_is_an_error_not_a_panic() {
    let dir = folder("full");
    let runs: [&[&str]; 3] = [
        &["workspace", "--grid", "300"],
        &["machine"],
        &["plan", "--grid", "300x300"],
    ];
    for args in runs {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .expect("/dev/full");
        let o = Command::new(binary())
            .current_dir(&dir)
            .args(args)
            .stdout(full)
            .output()
            .expect("run");
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(
            err.starts_with("error: cannot write standard output"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn report_and_plot_take_names_that_are_not_utf8() {
    use std::ffi::OsStr;
    use std::os::unix::ffi::OsStrExt;
    let dir = folder("nonutf8");
    for (args, name) in [
        (&["report", "-o"][..], &b"r\xff.html"[..]),
        (&["plot", "workspace", "-o"], b"p\xfe.svg"),
        (&["plot", "workspace", "-o"], b"p\xfd.png"),
    ] {
        let o = Command::new(binary())
            .current_dir(&dir)
            .args(args)
            .arg(OsStr::from_bytes(name))
            .output()
            .expect("run");
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        let written = std::fs::read(dir.join(OsStr::from_bytes(name))).expect("written under its own name");
        assert!(written.len() > 100, "{args:?}");
    }
}
