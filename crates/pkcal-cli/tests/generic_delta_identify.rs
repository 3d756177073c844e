//! Identification of the linear delta through the `pkcal` binary: exact recovery from full
//! poses, and from z probes what z sees, with what it does not see named.

mod common;

use common::kinds::*;
use common::{json, ok, write};

#[test]
fn the_delta_is_identified_from_full_poses_exactly() {
    let dir = folder("delta-ident");
    delta_measured(&dir);
    let report = json(
        &dir,
        &[
            "identify",
            "--machine",
            "linear-delta.toml",
            "--measurements",
            "measured.csv",
            "-o",
            "identified.toml",
            "--json",
        ],
    );
    assert_eq!(report["rank"].as_u64(), Some(21), "{report}");
    let params = parameters(&report);
    assert_eq!(params.len(), 21);
    for (name, value, std_error) in &params {
        // Noise-free and full rank: the fit's own floor (χ² ~ 1e-20, condition ~1e4)
        // is ~1e-12 in the parameters' units; 1e-9 leaves room for the solver's stop.
        assert!(
            (value - truth(DELTA_ERRORS, name)).abs() < 1e-9,
            "{name}: {value}"
        );
        assert!(std_error.is_some(), "{name} is determined");
    }
    let text = std::fs::read_to_string(dir.join("identified.toml")).expect("written");
    assert!(text.contains("kind = \"linear-delta\""), "{text}");
}

#[test]
fn delta_probes_identify_what_z_sees_and_name_what_it_does_not() {
    let dir = folder("delta-probes");
    delta_measured(&dir);
    // The bed probe: the z = 10 layer of the grid, carriages and z only.
    let measured = rows(&dir, "measured.csv");
    let mut probes = String::from("a,b,c,z\n");
    for r in measured.iter().filter(|r| r[8] == 10.0) {
        probes.push_str(&format!("{:?},{:?},{:?},{:?}\n", r[0], r[1], r[2], r[5]));
    }
    write(&dir, "probes.csv", &probes);
    let report = json(
        &dir,
        &[
            "identify",
            "--machine",
            "linear-delta.toml",
            "--measurements",
            "probes.csv",
            "-o",
            "probed.toml",
            "--json",
        ],
    );
    assert_eq!(report["measured_axes"], serde_json::json!(["z"]));
    let params = parameters(&report);
    let undetermined: Vec<&str> = params
        .iter()
        .filter(|p| p.2.is_none())
        .map(|p| p.0.as_str())
        .collect();
    let rank = report["rank"].as_u64().expect("rank") as usize;
    assert!(
        rank < 21 && undetermined.len() == 21 - rank,
        "{undetermined:?}, rank {rank}"
    );
    for (name, value, _) in params.iter().filter(|p| p.2.is_none()) {
        assert_eq!(*value, 0.0, "{name}: not determined, so left at its prior value");
    }
    assert!(!report["unseen"].as_array().expect("unseen").is_empty());
    let advice = report["advice"].to_string();
    assert!(
        advice.contains("second height") && advice.contains("distance"),
        "{advice}"
    );
    // From heights alone the rails' tilts, the carriages' scales and the arms are held
    // (issue 13: freeing them from z data extrapolates badly), and the output says so.
    let locked = report["locked"].to_string();
    for family in ["tilt_*", "scale_*", "arm_*"] {
        assert!(locked.contains(family), "{family} not held: {locked}");
    }
    // The held errors of the real machine (a tilt, a scale, an arm) leave a misfit at the
    // probes; between them the fit reproduces z as well as at them.
    let misfit_at_probes = measured
        .iter()
        .filter(|r| r[8] == 10.0)
        .map(|r| (fk(&dir, "probed.toml", &r[..3], None)[2] - r[5]).abs())
        .fold(0.0, f64::max);
    assert!(
        misfit_at_probes > 1e-4,
        "{misfit_at_probes} mm at the probes: the held errors should show"
    );
    ok(
        &dir,
        &[
            "plan",
            "--machine",
            "linear-delta.toml",
            "--random",
            "12",
            "--seed",
            "8",
            "--region",
            "-75,75,-75,75,9.999,10.001",
            "-o",
            "between.csv",
        ],
    );
    for p in rows(&dir, "between.csv") {
        let args: Vec<String> = ["ik", "--machine", "linear-delta.toml"]
            .iter()
            .map(|s| (*s).to_owned())
            .chain(p.iter().map(|v| format!("{v:?}")))
            .collect();
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let q: Vec<f64> = ok(&dir, &refs)
            .split_whitespace()
            .map(|t| t.parse().expect("number"))
            .collect();
        let (seen, real) = (fk(&dir, "probed.toml", &q, None), fk(&dir, "real.toml", &q, None));
        // Between the probes: within the misfit at them, plus the second order of the
        // unseen combinations, (0.5 mm)²/L ≈ 1e-3 mm over the arm length.
        assert!(
            (seen[2] - real[2]).abs() < misfit_at_probes + 1e-3,
            "z {} against {} at {q:?} (misfit at the probes {misfit_at_probes})",
            seen[2],
            real[2]
        );
    }
}
