//! The C interface as a hostile integrator uses it, from C: `tests/c/hostile.c` and
//! `tests/c/hostile_texts.c` (C99, `-pedantic -Werror`) on a machine of every registered
//! kind; and the header against the
//! library: every declared function exported and every exported one declared, the enum
//! values and constants equal to the Rust ones, the types laid out alike in C99 and C++11.

mod common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use common::cc::{self, fresh_dir, libraries, repo_root};
use pkcal_core::kind::Kind;
use pkcal_core::{AnyMachine, KINDS, with_machine};
use pkcal_ffi::{PKCAL_ERROR_MESSAGE_CAPACITY, PkcalError, PkcalOutside, PkcalStatus};
use pkcal_io::machine_file::any_machine_to_toml;

fn header() -> String {
    std::fs::read_to_string(repo_root().join("include/pkcal.h")).expect("include/pkcal.h")
}

fn c_source(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/c").join(name)
}

/// Runs `program` with `args`; its stdout, or a panic with its stderr.
fn run(program: &Path, args: &[String]) -> String {
    let o = Command::new(program).args(args).output().expect("runs");
    assert!(
        o.status.success(),
        "{} failed ({}):\n{}{}",
        program.display(),
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).expect("utf-8")
}

/// The centre of a kind's pose bounds, as "x,y,...".
fn centre<K: Kind<N, M>, const N: usize, const M: usize>(k: &K) -> String {
    let v: Vec<String> = k
        .pose_bounds()
        .iter()
        .map(|[a, b]| format!("{:?}", 0.5 * (a + b)))
        .collect();
    v.join(",")
}

#[test]
fn the_c_interface_refuses_hostile_calls_of_every_kind_from_c99() {
    let dir = fresh_dir("hostile");
    let program = dir.join("hostile");
    cc::compile(
        "cc",
        &["-std=c99", "-pedantic", "-O1", "-pthread"],
        &[c_source("hostile.c"), c_source("hostile_texts.c")],
        &program,
    );
    let mut args = Vec::new();
    for info in KINDS {
        let machine = AnyMachine::default_of(info).expect("registered");
        let path = dir.join(format!("{}.toml", info.name));
        std::fs::write(&path, any_machine_to_toml(&machine)).expect("write");
        args.push(path.display().to_string());
        args.push(with_machine!(&machine, k => centre(k)));
    }
    eprintln!("hostile {}", args.join(" "));
    let out = run(&program, &args);
    assert!(
        out.starts_with("hostile: ") && out.contains("checks passed"),
        "{out}"
    );
    eprintln!("{}", out.trim());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The names of the functions the header declares (a declaration starts at the line's
/// start, outside comments, with its return type; the name is the word before `(`).
fn declared_functions(header: &str) -> BTreeSet<String> {
    header
        .lines()
        .filter(|l| !l.starts_with(' ') && !l.starts_with("//") && !l.starts_with('#'))
        .filter_map(|l| {
            let open = l.find('(')?;
            let name = l[..open]
                .rsplit(|c: char| !(c.is_alphanumeric() || c == '_'))
                .next()?;
            name.starts_with("pkcal_").then(|| name.to_owned())
        })
        .collect()
}

/// The `pkcal_` functions the shared library exports (`nm -D --defined-only`).
fn exported_functions(library: &Path) -> BTreeSet<String> {
    let o = Command::new("nm")
        .args(["-D", "--defined-only"])
        .arg(library)
        .output()
        .expect("nm runs");
    assert!(o.status.success(), "nm: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter_map(|l| {
            let mut f = l.split_whitespace().rev();
            let (name, kind) = (f.next()?, f.next()?);
            (name.starts_with("pkcal_") && kind == "T").then(|| name.to_owned())
        })
        .collect()
}

#[test]
fn the_header_declares_exactly_the_exported_functions() {
    let declared = declared_functions(&header());
    let exported = exported_functions(&libraries().join("libpkcal_ffi.so"));
    assert_eq!(declared.len(), 19, "{declared:?}");
    assert_eq!(declared, exported, "header (left) and library (right)");
}

/// `PascalCase` as `SCREAMING_SNAKE_CASE`.
fn screaming(name: &str) -> String {
    let mut out = String::new();
    for (i, c) in name.chars().enumerate() {
        if c.is_uppercase() && i > 0 {
            out.push('_');
        }
        out.push(c.to_ascii_uppercase());
    }
    out
}

/// The `PREFIX_NAME = value,` lines of the header.
fn enumerators(header: &str, prefix: &str) -> Vec<(String, i64)> {
    header
        .lines()
        .filter_map(|l| {
            let (name, value) = l.trim().strip_prefix(prefix)?.split_once(" = ")?;
            Some((name.to_owned(), value.trim_end_matches(',').parse().ok()?))
        })
        .collect()
}

#[test]
fn the_header_enums_and_constants_are_the_librarys() {
    let h = header();
    let statuses = enumerators(&h, "PKCAL_STATUS_");
    let want: Vec<(String, i64)> = (0..)
        .map_while(PkcalStatus::from_code)
        .map(|s| (screaming(&format!("{s:?}")), s as i64))
        .collect();
    assert_eq!(want.len(), 17);
    assert_eq!(statuses, want);
    let outside = [
        PkcalOutside::Refuse,
        PkcalOutside::Clamp,
        PkcalOutside::Extrapolate,
    ];
    let want: Vec<(String, i64)> = outside
        .iter()
        .map(|o| (screaming(&format!("{o:?}")), *o as i64))
        .collect();
    assert_eq!(enumerators(&h, "PKCAL_OUTSIDE_"), want);
    let capacity = format!("#define PKCAL_ERROR_MESSAGE_CAPACITY {PKCAL_ERROR_MESSAGE_CAPACITY}\n");
    assert!(h.contains(&capacity), "{capacity}");
}

/// What `tests/c/layout.c` prints, compiled with `compiler` and `flags`.
fn c_layout(compiler: &str, flags: &[&str], dir: &Path) -> Vec<(String, usize)> {
    let program = dir.join(format!("layout-{compiler}"));
    cc::compile(compiler, flags, &[c_source("layout.c")], &program);
    run(&program, &[])
        .lines()
        .map(|l| {
            let (name, value) = l.rsplit_once(' ').expect("name value");
            (name.to_owned(), value.parse().expect("a number"))
        })
        .collect()
}

#[test]
fn the_header_compiles_warning_free_as_c99_and_cpp11_with_the_rust_layout() {
    let dir = fresh_dir("layout");
    let want: Vec<(String, usize)> = [
        ("sizeof(pkcal_error)", size_of::<PkcalError>()),
        (
            "offsetof(pkcal_error, code)",
            core::mem::offset_of!(PkcalError, code),
        ),
        (
            "offsetof(pkcal_error, line)",
            core::mem::offset_of!(PkcalError, line),
        ),
        (
            "offsetof(pkcal_error, column)",
            core::mem::offset_of!(PkcalError, column),
        ),
        (
            "offsetof(pkcal_error, message)",
            core::mem::offset_of!(PkcalError, message),
        ),
        ("sizeof(pkcal_status)", size_of::<PkcalStatus>()),
        ("sizeof(pkcal_outside)", size_of::<PkcalOutside>()),
        ("PKCAL_ERROR_MESSAGE_CAPACITY", PKCAL_ERROR_MESSAGE_CAPACITY),
        ("PKCAL_STATUS_UNSUPPORTED", PkcalStatus::Unsupported as usize),
        ("PKCAL_OUTSIDE_EXTRAPOLATE", PkcalOutside::Extrapolate as usize),
    ]
    .into_iter()
    .map(|(n, v)| (n.to_owned(), v))
    .collect();
    let c = c_layout("cc", &["-std=c99", "-pedantic"], &dir);
    assert_eq!(c, want, "C99");
    let cpp = c_layout("c++", &["-std=c++11", "-pedantic", "-x", "c++"], &dir);
    assert_eq!(cpp, want, "C++11");
    let _ = std::fs::remove_dir_all(&dir);
}
