//! `simulate`, `compare`, `scenario --kind` and `montecarlo --kind` for the linear delta
//! and the Stewart platform.

mod common;

use common::{json, ok, refused, write};

/// The table's number format, re-derived: 5 significant digits, scientific outside
/// [1e-4, 1e6), `0` for zero.
fn five(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let magnitude = v.abs().log10().floor() as i32;
    if !(-4..6).contains(&magnitude) {
        return format!("{v:.3e}");
    }
    let decimals = (4 - magnitude).max(0) as usize;
    format!("{v:.decimals$}")
}

#[test]
fn the_table_shows_the_figures_of_the_json() {
    let dir = common::setup("gen-sim", "table");
    for kind in ["linear-delta", "stewart"] {
        write(&dir, "s.toml", &ok(&dir, &["scenario", "--kind", kind]));
        let table = ok(&dir, &["simulate", "--scenario", "s.toml"]);
        let data = json(&dir, &["simulate", "--scenario", "s.toml", "--json"]);
        assert_eq!(data["kind"], kind);
        let sets = data["sets"].as_array().expect("sets");
        assert!(!sets.is_empty());
        let held = &sets[0];
        let axes = held["before"]["axes"].as_array().expect("axes").len();
        assert_eq!(axes, if kind == "stewart" { 6 } else { 3 });
        for k in 0..=axes {
            let pick = |when: &str| {
                let s = &held[when];
                if k < axes {
                    s["axes"][k].clone()
                } else {
                    s["position"].clone()
                }
            };
            let (b, a) = (pick("before"), pick("after"));
            let unit = if b["unit"] == "um" { "µm" } else { "°" };
            let label = format!("{} ({unit})", b["axis"].as_str().expect("axis"));
            let row = table
                .lines()
                .find(|l| l.starts_with(&label))
                .unwrap_or_else(|| panic!("{label}:\n{table}"));
            let cells: Vec<&str> = row[label.len()..]
                .split_whitespace()
                .filter(|c| *c != "|")
                .collect();
            let expected: Vec<String> = ["max", "mean", "rms"]
                .iter()
                .map(|f| five(b[f].as_f64().expect("number")))
                .chain(
                    ["max", "mean", "rms"]
                        .iter()
                        .map(|f| five(a[f].as_f64().expect("number"))),
                )
                .collect();
            assert_eq!(cells, expected, "{kind} {label}");
        }
        let after = held["after"]["position"]["rms"].as_f64().expect("rms");
        let before = held["before"]["position"]["rms"].as_f64().expect("rms");
        assert!(after < 0.05 * before, "{kind}: {before} → {after} µm");
    }
}

#[test]
fn the_same_seed_gives_the_same_output_and_another_seed_another() {
    let dir = common::setup("gen-sim", "seed");
    write(&dir, "s.toml", &ok(&dir, &["scenario", "--kind", "linear-delta"]));
    let one = ok(&dir, &["simulate", "--scenario", "s.toml", "--seed", "5"]);
    assert_eq!(
        one,
        ok(&dir, &["simulate", "--scenario", "s.toml", "--seed", "5"])
    );
    assert_ne!(
        one,
        ok(&dir, &["simulate", "--scenario", "s.toml", "--seed", "6"])
    );
    let tol =
        "kind = \"linear-delta\"\n[tolerances]\nradius_a = { normal = 0.3 }\nendstop_b = { uniform = 2.0 }\n";
    write(&dir, "tol.toml", tol);
    let mc = |seed: &str| {
        ok(
            &dir,
            &[
                "montecarlo",
                "--kind",
                "linear-delta",
                "--tolerances",
                "tol.toml",
                "--machines",
                "4",
                "--grid",
                "5x5x3",
                "--targets",
                "20",
                "--seed",
                seed,
            ],
        )
    };
    assert_eq!(mc("2"), mc("2"));
    assert_ne!(mc("2"), mc("3"));
}

#[test]
fn bad_scenario_files_are_refused_with_file_line_and_key() {
    let dir = common::setup("gen-sim", "bad");
    let text = ok(&dir, &["scenario", "--kind", "linear-delta"]);
    let line_of = |needle: &str| text.lines().position(|l| l.starts_with(needle)).expect("line") + 1;
    for (needle, replacement, key) in [
        ("count = ", "count = 0", "targets.count"),
        ("sigma = ", "sigma = [0.01, 0.01]", "instrument.sigma"),
        ("arm_length = ", "arm_length = -1.0", "geometry.arm_length"),
        ("method = ", "method = \"guess\"", "calibration.method"),
    ] {
        let n = line_of(needle);
        let bad: String = text
            .lines()
            .enumerate()
            .map(|(i, l)| {
                if i + 1 == n {
                    format!("{replacement}\n")
                } else {
                    format!("{l}\n")
                }
            })
            .collect();
        write(&dir, "bad.toml", &bad);
        refused(
            &dir,
            &["simulate", "--scenario", "bad.toml"],
            &[&format!("bad.toml:{n}:"), key],
        );
    }
    write(&dir, "s.toml", &text);
    refused(
        &dir,
        &["simulate", "--scenario", "s.toml", "--iterations", "2"],
        &["--iterations 2"],
    );
}

#[test]
fn compare_says_why_a_grid_map_does_not_apply_to_the_stewart_platform() {
    let dir = common::setup("gen-sim", "compare");
    write(&dir, "s.toml", &ok(&dir, &["scenario", "--kind", "stewart"]));
    let out = ok(&dir, &["compare", "--scenario", "s.toml", "--targets", "50"]);
    let row = |start: &str| {
        out.lines()
            .find(|l| l.starts_with(start))
            .unwrap_or_else(|| panic!("no {start} row: {out}"))
    };
    assert!(
        row("map (bicubic)")
            .contains("not applicable: a stewart pose has 6 coordinates and a bicubic grid has at most 3"),
        "{out}"
    );
    for runs in ["identify", "map (rbf)", "hybrid (identify + rbf map)"] {
        assert!(!row(runs).contains("not applicable"), "{}", row(runs));
    }
    write(&dir, "d.toml", &ok(&dir, &["scenario", "--kind", "linear-delta"]));
    let data = json(
        &dir,
        &["compare", "--scenario", "d.toml", "--targets", "50", "--json"],
    );
    let methods = data["methods"].as_array().expect("methods");
    assert_eq!(methods.len(), 5);
    assert!(methods.iter().all(|m| m["result"].is_object()), "{data}");
}

#[test]
fn montecarlo_counts_failed_machines_in_its_percentiles() {
    let dir = common::setup("gen-sim", "mc-fail");
    // Arms up to 120 mm off and 50 % scale errors: most machines cannot be compensated.
    let tol =
        "kind = \"linear-delta\"\n[tolerances]\narm_a = { uniform = 120.0 }\nscale_b = { uniform = 0.5 }\n";
    write(&dir, "tol.toml", tol);
    let args = [
        "montecarlo",
        "--kind",
        "linear-delta",
        "--tolerances",
        "tol.toml",
        "--machines",
        "12",
        "--grid",
        "5x5x3",
        "--targets",
        "30",
        "--json",
    ];
    let r = json(&dir, &args);
    let count = |k: &str| r[k].as_u64().expect(k);
    assert_eq!(count("machines"), 12);
    let failed = count("invalid") + count("not_calibrated") + count("target_failures");
    assert!(failed > 0, "{r}");
    assert_eq!(count("succeeded") + failed, 12, "{r}");
    // The largest after-calibration error is a failure, not the best of the survivors.
    assert!(r["after_max_um"]["max"].is_null(), "{r}");
    // Failed machines are out of spec: even a huge spec holds only the survivors.
    let mut with_spec = args.to_vec();
    with_spec.extend(["--spec-um", "1000000000"]);
    let s = json(&dir, &with_spec);
    let share = s["share_within_spec"].as_f64().expect("share");
    assert_eq!(share, count("succeeded") as f64 / 12.0, "{s}");
    write(&dir, "wrong.toml", "[tolerances]\nh1 = { normal = 0.1 }\n");
    refused(
        &dir,
        &[
            "montecarlo",
            "--kind",
            "linear-delta",
            "--tolerances",
            "wrong.toml",
            "--machines",
            "2",
        ],
        &["wrong.toml:2:", "tolerances.h1"],
    );
}
