//! `pkcal montecarlo` as a user runs it.

use std::process::Command;

fn run(args: &[&str], dir: &std::path::Path) -> serde_json::Value {
    let o = Command::new(env!("CARGO_BIN_EXE_pkcal"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&String::from_utf8_lossy(&o.stdout)).expect("json")
}

#[test]
fn montecarlo_is_reproducible_across_threads_and_more_poses_help() {
    let dir = std::env::temp_dir().join(format!("pkcal-mc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    std::fs::write(
        dir.join("tol.toml"),
        "[tolerances]\nh1 = { normal = 0.05 }\nh2 = { normal = 0.05 }\ne1 = { uniform = 2.0 }\ne2 = { uniform = 2.0 }\ndl_ac = { normal = 0.05 }\ndl_pe = { normal = 0.05 }\n",
    )
    .expect("write");
    let base = [
        "montecarlo",
        "--tolerances",
        "tol.toml",
        "--machines",
        "40",
        "--targets",
        "50",
        "--noise-um",
        "2",
        "--seed",
        "9",
        "--spec-um",
        "3",
        "--json",
    ];
    let one = run(&[&base[..], &["--threads", "1"]].concat(), &dir);
    let two = run(&[&base[..], &["--threads", "2"]].concat(), &dir);
    assert_eq!(one, two);
    assert_eq!(one["machines"], 40);
    let after = one["after_um"]["p95"].as_f64().expect("p95");
    let before = one["before_um"]["p95"].as_f64().expect("p95");
    assert!(after < 5.0 && before > 100.0, "{one}");
    assert!(one["share_within_spec"].as_f64().expect("share") > 0.5);
    let sweep = run(
        &[
            "montecarlo",
            "--tolerances",
            "tol.toml",
            "--machines",
            "30",
            "--targets",
            "50",
            "--noise-um",
            "2",
            "--sweep-grid",
            "5,11,21",
            "--json",
        ],
        &dir,
    );
    let p95: Vec<f64> = sweep["sweep"]
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| r["after_um"]["p95"].as_f64().expect("p95"))
        .collect();
    assert_eq!(p95.len(), 3);
    assert!(p95[0] > p95[1] && p95[1] > p95[2], "{p95:?}");
    let o = Command::new(env!("CARGO_BIN_EXE_pkcal"))
        .current_dir(&dir)
        .args(["montecarlo", "--tolerances", "tol.toml", "--machines", "0"])
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(1));
}

fn folder(name: &str, tolerances: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("pkcal-mc-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    std::fs::write(dir.join("tol.toml"), tolerances).expect("write");
    dir
}

#[test]
fn every_target_drawn_is_counted_by_cause() {
    let dir = folder(
        "counts",
        "[tolerances]\nh1 = { normal = 0.05 }\ne1 = { uniform = 2.0 }\ne2 = { uniform = 2.0 }\ndl_ac = { normal = 0.05 }\n",
    );
    let args = [
        "montecarlo",
        "--tolerances",
        "tol.toml",
        "--machines",
        "30",
        "--targets",
        "100",
        "--spec-um",
        "1000",
    ];
    let r = run(&[&args[..], &["--json"]].concat(), &dir);
    assert_eq!(r["machines"], 30);
    assert_eq!(r["targets"], 3000);
    let failed = r["target_failures"]["total"].as_u64().expect("count");
    let parts: u64 = [
        "machine_not_calibrated",
        "outside_map",
        "no_convergence",
        "unreachable",
    ]
    .iter()
    .map(|k| r["target_failures"][k].as_u64().expect("count"))
    .sum();
    assert_eq!(parts, failed);
    assert_eq!(
        r["after_um"]["count"].as_u64().expect("count") + failed,
        3000,
        "{r}"
    );
    assert_eq!(r["before_um"]["count"], 3000, "{r}");
    // With ±2 mm slider offsets some solutions leave the map: counted, not redrawn, and
    // such a machine is not within any spec.
    let outside = r["target_failures"]["outside_map"].as_u64().expect("count");
    assert!(outside > 0, "{r}");
    assert!(r["share_within_spec"].as_f64().expect("share") < 1.0, "{r}");
    let o = Command::new(env!("CARGO_BIN_EXE_pkcal"))
        .current_dir(&dir)
        .args(args)
        .output()
        .expect("runs");
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains(&format!(
            "3000 targets drawn, {} compensated, {failed} not",
            3000 - failed
        )),
        "{text}"
    );
    assert!(text.contains(&format!("{outside} outside the map")), "{text}");
}

#[test]
fn no_machine_calibrated_is_an_error() {
    let dir = folder(
        "none",
        "[tolerances]\nh1 = { uniform = 5000.0 }\ne1 = { uniform = 5000.0 }\n",
    );
    let o = Command::new(env!("CARGO_BIN_EXE_pkcal"))
        .current_dir(&dir)
        .args([
            "montecarlo",
            "--tolerances",
            "tol.toml",
            "--machines",
            "5",
            "--json",
        ])
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(1),
        "stdout {}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(
        err.contains("none of the 5 machines could be calibrated"),
        "{err}"
    );
    assert!(o.stdout.is_empty());
}
