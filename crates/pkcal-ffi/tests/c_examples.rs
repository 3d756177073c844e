//! The C examples, compiled with `gcc -Wall -Wextra -Werror -std=c11` against the static
//! library and run: `examples/c/compensate.c` (and its C++ twin `examples/cpp/`, built with
//! `g++ -std=c++17 -Werror`) prints, for maps written by `pkcal calibrate`, the very doubles
//! that `pkcal compensate` writes (compared bit for bit after parsing both), and
//! `examples/c/bad_input.c` passes its checks of bad input. `examples/c/bench.c` is
//! compiled (not timed: speed is measured by examples/c/bench.sh and criterion).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use common::cc::{self, cargo_build, fresh_dir, repo_root};
use common::{Rng, random_errors};
use pkcal_core::{Geometry, Mechanism, Scissor};

/// The `pkcal` binary of this profile.
fn pkcal_binary() -> PathBuf {
    cargo_build(&["-p", "pkcal-cli", "--bin", "pkcal"], "pkcal")
}

/// Compiles an example (`examples/<source>`) with `compiler` against the static library of
/// this profile.
fn compile(compiler: &str, standard: &str, source: &str, out: &Path) {
    let source = repo_root().join("examples").join(source);
    cc::compile(compiler, &[standard, "-O2"], &[source], out);
}

fn run(program: &Path, dir: &Path, args: &[&str], stdin: Option<&Path>) -> String {
    let mut c = Command::new(program);
    c.current_dir(dir).args(args);
    if let Some(path) = stdin {
        c.stdin(Stdio::from(
            std::fs::File::open(dir.join(path)).expect("stdin file"),
        ));
    }
    let o = c.output().expect("runs");
    assert!(
        o.status.success(),
        "{} {args:?}: {}",
        program.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).expect("utf-8")
}

/// A CSV table: its header and rows of doubles.
fn table(text: &str) -> (String, Vec<Vec<f64>>) {
    let mut lines = text.lines();
    let header = lines.next().expect("a header").to_owned();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse::<f64>().expect("a number"))
                .collect()
        })
        .collect();
    (header, rows)
}

struct Case {
    name: &'static str,
    real: Scissor,
    method: &'static str,
    outside: &'static str,
    targets_region: &'static str,
}

/// plan → measure → calibrate → compensate with the CLI, then each example program on the
/// same files; every output compared with the CLI's double by double.
fn compare(pkcal: &Path, programs: &[&Path], case: &Case) -> usize {
    let dir = fresh_dir(case.name);
    let nominal = case.real.to_nominal();
    std::fs::write(dir.join("real.toml"), pkcal_io::machine_to_toml(&case.real)).expect("write");
    std::fs::write(dir.join("nominal.toml"), pkcal_io::machine_to_toml(&nominal)).expect("write");
    let cli = |args: &[&str]| run(pkcal, &dir, args, None);
    cli(&[
        "plan",
        "--grid",
        "11x11",
        "--region",
        "150,550,200,400",
        "-o",
        "poses.csv",
    ]);
    cli(&[
        "measure",
        "--machine",
        "real.toml",
        "--poses",
        "poses.csv",
        "-o",
        "meas.csv",
    ]);
    // --drop-outliers: today's gross-error test flags noise-free nodes of machines far from
    // the paper's (reported to the lead); the comparison needs a map, whatever it holds.
    cli(&[
        "calibrate",
        "--machine",
        "nominal.toml",
        "--measurements",
        "meas.csv",
        "--method",
        case.method,
        "--drop-outliers",
        "-o",
        "map.json",
    ]);
    cli(&[
        "plan",
        "--random",
        "300",
        "--seed",
        "9",
        "--region",
        case.targets_region,
        "-o",
        "targets.csv",
    ]);
    cli(&[
        "compensate",
        "--machine",
        "nominal.toml",
        "--map",
        "map.json",
        "--targets",
        "targets.csv",
        "--outside",
        case.outside,
        "-o",
        "cmds.csv",
    ]);
    let from_cli = std::fs::read_to_string(dir.join("cmds.csv")).expect("written");
    let (cli_header, cli_rows) = table(&from_cli);
    for program in programs {
        let args = ["nominal.toml", "map.json", case.outside];
        let out = run(program, &dir, &args, Some(Path::new("targets.csv")));
        let (header, rows) = table(&out);
        let name = format!("{} with {}", case.name, program.display());
        assert_eq!(header, cli_header, "{name}");
        assert_eq!(rows.len(), cli_rows.len(), "{name}");
        for (k, (a, b)) in rows.iter().zip(&cli_rows).enumerate() {
            let bits = |r: &[f64]| r.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(a), bits(b), "{name}: row {k}: example {a:?}, CLI {b:?}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    cli_rows.len()
}

#[test]
fn c_examples_build_and_agree_with_the_cli_bit_for_bit() {
    let pkcal = pkcal_binary();
    let build = fresh_dir("build");
    let compensate = build.join("compensate");
    let compensate_cpp = build.join("compensate_cpp");
    let bad_input = build.join("bad_input");
    compile("gcc", "-std=c11", "c/compensate.c", &compensate);
    compile("g++", "-std=c++17", "cpp/compensate.cpp", &compensate_cpp);
    compile("gcc", "-std=c11", "c/bad_input.c", &bad_input);
    compile("gcc", "-std=c11", "c/bench.c", &build.join("bench"));

    let mut rng = Rng(29);
    let paper = Scissor::paper_2015();
    let random = paper.to_nominal().with_params(&random_errors(&mut rng, 1.0));
    let wide = Scissor::new(
        Geometry::new(260.0, [-120.0, 800.0], 30.0, 8f64.to_radians()).expect("geometry"),
        pkcal_core::ErrorParams::from_array(random_errors(&mut rng, 1.0).try_into().expect("13")),
    )
    .expect("machine");
    let cases = [
        Case {
            name: "paper-bicubic",
            real: paper,
            method: "bicubic",
            outside: "refuse",
            targets_region: "160,540,210,390",
        },
        Case {
            name: "paper-scattered",
            real: paper,
            method: "scattered",
            outside: "refuse",
            targets_region: "160,540,210,390",
        },
        Case {
            name: "random-clamp",
            real: random,
            method: "bicubic",
            outside: "clamp",
            targets_region: "130,570,190,410",
        },
        Case {
            name: "wide-extrapolate",
            real: wide,
            method: "scattered",
            outside: "extrapolate",
            targets_region: "140,560,195,405",
        },
    ];
    for case in &cases {
        assert_eq!(
            compare(&pkcal, &[&compensate, &compensate_cpp], case),
            300,
            "{}",
            case.name
        );
    }

    // Bad input, checked from C: the map for `nominal`, `other` another machine.
    let dir = fresh_dir("bad");
    std::fs::write(dir.join("real.toml"), pkcal_io::machine_to_toml(&paper)).expect("write");
    std::fs::write(
        dir.join("nominal.toml"),
        pkcal_io::machine_to_toml(&paper.to_nominal()),
    )
    .expect("write");
    let cli = |args: &[&str]| run(&pkcal, &dir, args, None);
    cli(&[
        "plan",
        "--grid",
        "9x7",
        "--region",
        "150,550,200,400",
        "-o",
        "poses.csv",
    ]);
    cli(&[
        "measure",
        "--machine",
        "real.toml",
        "--poses",
        "poses.csv",
        "-o",
        "meas.csv",
    ]);
    cli(&[
        "calibrate",
        "--machine",
        "nominal.toml",
        "--measurements",
        "meas.csv",
        "-o",
        "map.json",
    ]);
    let out = run(&bad_input, &dir, &["nominal.toml", "map.json", "real.toml"], None);
    assert!(
        out.starts_with("bad_input: ") && out.contains("checks passed"),
        "{out}"
    );
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&build);
}

/// A linear delta's version-2 map written by `pkcal calibrate` compensates in C exactly as
/// `pkcal compensate` does.
#[test]
fn a_delta_map_from_pkcal_calibrate_compensates_in_c_as_in_the_cli() {
    let pkcal = pkcal_binary();
    let build = fresh_dir("build-delta");
    let compensate = build.join("compensate");
    compile("gcc", "-std=c11", "c/compensate.c", &compensate);
    let dir = fresh_dir("delta");
    let cli = |args: &[&str]| run(&pkcal, &dir, args, None);
    let nominal = cli(&["machine", "--kind", "linear-delta"]);
    std::fs::write(dir.join("delta.toml"), &nominal).expect("write");
    let real = nominal
        .replace("\nradius_a = 0.0 ", "\nradius_a = 0.3 ")
        .replace("\nendstop_b = 0.0 ", "\nendstop_b = 0.8 ")
        .replace("\ntilt_radial_c = 0.0 ", "\ntilt_radial_c = 0.001 ");
    assert_ne!(real, nominal, "the errors were set");
    std::fs::write(dir.join("real.toml"), real).expect("write");
    let region = "-80,80,-80,80,10,250";
    cli(&[
        "plan",
        "--machine",
        "delta.toml",
        "--grid",
        "6x6x4",
        "--region",
        region,
        "-o",
        "poses.csv",
    ]);
    cli(&[
        "measure",
        "--machine",
        "real.toml",
        "--poses",
        "poses.csv",
        "-o",
        "meas.csv",
    ]);
    cli(&[
        "calibrate",
        "--machine",
        "delta.toml",
        "--measurements",
        "meas.csv",
        "-o",
        "map.json",
    ]);
    let targets = "-70,70,-70,70,20,240";
    cli(&[
        "plan",
        "--machine",
        "delta.toml",
        "--random",
        "200",
        "--seed",
        "5",
        "--region",
        targets,
        "-o",
        "targets.csv",
    ]);
    cli(&[
        "compensate",
        "--machine",
        "delta.toml",
        "--map",
        "map.json",
        "--targets",
        "targets.csv",
        "-o",
        "cmds.csv",
    ]);
    let (cli_header, cli_rows) = table(&std::fs::read_to_string(dir.join("cmds.csv")).expect("written"));
    let out = run(
        &compensate,
        &dir,
        &["delta.toml", "map.json", "refuse"],
        Some(Path::new("targets.csv")),
    );
    let (header, rows) = table(&out);
    assert_eq!(header, cli_header);
    assert_eq!(rows.len(), 200);
    assert_eq!(rows.len(), cli_rows.len());
    for (k, (a, b)) in rows.iter().zip(&cli_rows).enumerate() {
        let bits = |r: &[f64]| r.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(a), bits(b), "row {k}: C {a:?}, CLI {b:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&build);
}
