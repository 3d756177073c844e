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
