//! Building C and C++ programs against the library of this test's cargo profile: the
//! static library (`cargo test` builds the crate's rlib only), the shared one, and a
//! compiler run that must succeed without a warning.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The cargo profile folder of this test binary (target/debug or target/release).
pub fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test binary's path");
    exe.parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps/<test>")
        .to_owned()
}

/// The workspace's root folder.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs `cargo build --quiet ARGS` in this test's profile (cargo releases its lock while
/// tests run) and returns `file` in the profile's folder, which must then exist.
pub fn cargo_build(args: &[&str], file: &str) -> PathBuf {
    let dir = profile_dir();
    let mut cargo = Command::new(env!("CARGO"));
    cargo.args(["build", "--quiet"]).args(args);
    if dir.file_name().is_some_and(|n| n == "release") {
        cargo.arg("--release");
    }
    let status = cargo.current_dir(repo_root()).status().expect("cargo runs");
    assert!(status.success(), "cargo build {args:?} failed");
    let path = dir.join(file);
    assert!(
        path.exists(),
        "{} is missing after cargo build {args:?}",
        path.display()
    );
    path
}

/// The library's crate types of this profile (static `libpkcal_ffi.a`, shared
/// `libpkcal_ffi.so`), with `v1-maps` (the scissor's maps from `pkcal calibrate` are
/// version 1); returns the folder that holds them.
pub fn libraries() -> PathBuf {
    let a = cargo_build(
        &["-p", "pkcal-ffi", "--lib", "--features", "v1-maps"],
        "libpkcal_ffi.a",
    );
    a.parent().expect("the profile folder").to_owned()
}

/// The static library of this profile.
pub fn static_library() -> PathBuf {
    libraries().join("libpkcal_ffi.a")
}

/// Compiles `sources` with `compiler` and `flags` (`-Wall -Wextra -Werror` always added)
/// against `include/` and the static library into `out`; panics with the compiler's
/// output on failure.
pub fn compile(compiler: &str, flags: &[&str], sources: &[PathBuf], out: &Path) {
    let lib = static_library();
    let o = Command::new(compiler)
        .args(["-Wall", "-Wextra", "-Werror"])
        .args(flags)
        .arg("-I")
        .arg(repo_root().join("include"))
        .arg("-I")
        .arg(repo_root().join("examples/cpp"))
        .args(sources)
        // Files after this are linked, whatever `-x` said of the sources.
        .args(["-x", "none"])
        .arg(&lib)
        .args(["-lpthread", "-ldl", "-lm", "-o"])
        .arg(out)
        .output()
        .unwrap_or_else(|e| panic!("{compiler} runs: {e}"));
    assert!(
        o.status.success(),
        "{compiler} {sources:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A fresh, empty temporary folder for the test `name`.
pub fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pkcal-ffi-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}
