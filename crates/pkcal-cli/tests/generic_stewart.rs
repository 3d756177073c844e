//! The Stewart platform through the `pkcal` binary: plan, measure, identify, and the
//! identified model's inverse kinematics bring the real platform onto its targets.

mod common;

use common::kinds::*;
use common::{json, ok, refused, write};

#[test]
fn the_stewart_platform_is_calibrated_parametrically_and_reaches_its_targets() {
    let dir = folder("stewart");
    with_errors(&dir, "stewart", "real.toml", STEWART_ERRORS);
    let plan = ok(
        &dir,
        &[
            "plan",
            "--machine",
            "stewart.toml",
            "--random",
            "60",
            "--seed",
            "3",
        ],
    );
    assert!(plan.starts_with("x,y,z,a,b,c\n"), "{plan}");
    write(&dir, "plan.csv", &plan);
    ok(
        &dir,
        &[
            "measure",
            "--machine",
            "real.toml",
            "--poses",
            "plan.csv",
            "-o",
            "measured.csv",
        ],
    );
    // A 6-D pose has no map: refused, pointing at the parametric route.
    refused(
        &dir,
        &[
            "calibrate",
            "--machine",
            "stewart.toml",
            "--measurements",
            "measured.csv",
            "-o",
            "map.json",
        ],
        &["6 coordinates", "pkcal identify", "ik --real"],
    );
    let report = json(
        &dir,
        &[
            "identify",
            "--machine",
            "stewart.toml",
            "--measurements",
            "measured.csv",
            "-o",
            "identified.toml",
            "--json",
        ],
    );
    assert_eq!(report["rank"].as_u64(), Some(48), "{report}");
    for (name, value, _) in parameters(&report) {
        assert!(
            (value - truth(STEWART_ERRORS, &name)).abs() < 1e-9,
            "{name}: {value}"
        );
    }
    // One reflector at the platform's origin: positions only (x,y,z of the 6-D pose).
    let text = std::fs::read_to_string(dir.join("measured.csv")).expect("read");
    let positions: Vec<String> = text
        .lines()
        .map(|l| l.split(',').take(9).collect::<Vec<_>>().join(","))
        .collect();
    write(&dir, "positions.csv", &(positions.join("\n") + "\n"));
    let partial = json(
        &dir,
        &[
            "identify",
            "--machine",
            "stewart.toml",
            "--measurements",
            "positions.csv",
            "-o",
            "positioned.toml",
            "--json",
        ],
    );
    assert_eq!(partial["measured_axes"], serde_json::json!(["x", "y", "z"]));
    // A rotation of the platform joints about the platform's origin moves no measured
    // position: three combinations unseen, three parameters not determined.
    assert_eq!(partial["rank"].as_u64(), Some(45), "{partial}");
    let undetermined = parameters(&partial).iter().filter(|p| p.2.is_none()).count();
    assert_eq!(undetermined, 3, "{partial}");
    // The identified machine's real inverse kinematics as the compensated command.
    ok(
        &dir,
        &[
            "plan",
            "--machine",
            "stewart.toml",
            "--random",
            "8",
            "--seed",
            "11",
            "-o",
            "targets.csv",
        ],
    );
    for target in rows(&dir, "targets.csv") {
        let args: Vec<String> = ["ik", "--real", "--machine", "identified.toml"]
            .iter()
            .map(|s| (*s).to_owned())
            .chain(target.iter().map(|v| format!("{v:?}")))
            .collect();
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let q: Vec<f64> = ok(&dir, &refs)
            .split_whitespace()
            .map(|t| t.parse().expect("number"))
            .collect();
        let reached = fk(&dir, "real.toml", &q, Some(&target));
        // Parameters to 1e-9 mm and the leg lengths' Newton tolerance: 1e-6 mm and deg.
        assert!(
            distance(&reached[..3], &target[..3]) < 1e-6,
            "{reached:?} against {target:?}"
        );
        assert!(
            distance(&reached[3..], &target[3..]) < 1e-6,
            "{reached:?} against {target:?}"
        );
        // The position-only model places the platform's origin as the real machine does
        // (the unseen rotation is an exact symmetry of positions, not only to first order).
        let placed = fk(&dir, "positioned.toml", &q, Some(&target));
        assert!(
            distance(&placed[..3], &reached[..3]) < 1e-6,
            "{placed:?} against {reached:?}"
        );
    }
}
