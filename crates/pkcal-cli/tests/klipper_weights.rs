//! `pkcal identify --weights klipper` (issue 13's parity, on the command line): on Klipper's
//! stored data (`kossel_analyzed.cfg`, imported by `pkcal import klipper`), the objective
//! printed equals the parity computation's (`pkcal_firmware::parity` on the parsed
//! config, fitted in-process) to 1e-6 relative, and the fitted Klipper values agree;
//! other kinds and options that would change Klipper's fit are refused by name.

mod common;

use common::kinds::folder;
use common::{json, refused, write};
use pkcal_calib::ident::identify;
use pkcal_core::LinearDelta;
use pkcal_core::delta::{Geometry, GeometrySpec};
use pkcal_firmware::{
    KlipperDelta, klipper_fit_options, klipper_geometry, klipper_observations, parse_klipper_delta,
};

const ANALYZED: &str = include_str!("../../pkcal-firmware/tests/fixtures/kossel_analyzed.cfg");

/// The parity fit in-process: Klipper's objective and geometry.
fn parity(printer: &KlipperDelta) -> (f64, GeometrySpec) {
    let nominal = LinearDelta::nominal(Geometry::new(&printer.geometry).expect("geometry"));
    let fit = identify(
        &nominal,
        &klipper_observations(printer),
        &klipper_fit_options(!printer.distances.is_empty()),
    )
    .expect("the parity fit");
    let g = klipper_geometry(&fit.machine).expect("Klipper's model");
    (fit.chi_square, *g.spec())
}

fn values(v: &serde_json::Value) -> Vec<f64> {
    match v {
        serde_json::Value::Array(a) => a.iter().flat_map(values).collect(),
        other => vec![other.as_f64().expect("a number")],
    }
}

/// The CLI's objective and fitted values against the parity fit's.
fn compare(cli: &serde_json::Value, printer: &KlipperDelta, probes: usize, distances: usize) {
    let (objective, g) = parity(printer);
    assert_eq!(cli["probes"], probes);
    assert_eq!(cli["distances"], distances);
    let got = cli["objective"].as_f64().expect("objective");
    assert!(
        (got - objective).abs() <= 1e-6 * objective,
        "objective {got:.12e} against the parity fit's {objective:.12e}"
    );
    let k = &cli["klipper"];
    let want = [
        vec![g.delta_radius],
        g.tower_angle_deg.to_vec(),
        g.arm_length.to_vec(),
        g.position_endstop.to_vec(),
    ];
    for (key, want) in ["delta_radius", "angle", "arm_length", "position_endstop"]
        .iter()
        .zip(want)
    {
        for (a, b) in values(&k[*key]).iter().zip(&want) {
            assert!((a - b).abs() <= 1e-6, "{key}: {a} against the parity fit's {b}");
        }
    }
}

#[test]
fn identify_weights_klipper_reaches_the_parity_objective() {
    let dir = folder("klipper-weights");
    write(&dir, "printer.cfg", ANALYZED);
    common::ok(&dir, &["import", "klipper", "printer.cfg", "-o", "m.toml"]);
    let printer = parse_klipper_delta(ANALYZED).expect("fixture");
    assert_eq!((printer.probes.len(), printer.distances.len()), (7, 12));
    let base = [
        "identify",
        "--weights",
        "klipper",
        "--machine",
        "m.toml",
        "--measurements",
        "m.probes.csv",
        "--json",
    ];
    let with = |extra: &[&'static str]| -> Vec<&'static str> { [&base[..], extra].concat() };
    let analyze = json(
        &dir,
        &with(&["--distances", "m.distances.csv", "-o", "fit9.toml"]),
    );
    compare(&analyze, &printer, 7, 12);
    assert!(dir.join("fit9.toml").is_file());
    let mut heights = printer.clone();
    heights.distances.clear();
    let calibrate = json(&dir, &with(&["-o", "fit6.toml"]));
    compare(&calibrate, &heights, 7, 0);
    assert_eq!(calibrate["z_weight"], 1.0);
    let mut plain = base[..base.len() - 1].to_vec();
    plain.extend(["--distances", "m.distances.csv", "-o", "fit9b.toml"]);
    let text = common::ok(&dir, &plain);
    assert!(text.contains("Klipper's objective (DELTA_ANALYZE"), "{text}");
}

#[test]
fn weights_klipper_is_refused_for_other_kinds_and_changed_fits() {
    let dir = folder("klipper-weights-refused");
    write(&dir, "printer.cfg", ANALYZED);
    common::ok(&dir, &["import", "klipper", "printer.cfg", "-o", "m.toml"]);
    let fit = |machine: &'static str, extra: &[&'static str]| {
        let mut a = vec!["identify", "--weights", "klipper", "--machine", machine];
        a.extend(["--measurements", "m.probes.csv", "-o", "out.toml"]);
        a.extend(extra);
        a
    };
    refused(
        &dir,
        &fit("stewart.toml", &[]),
        &["--weights klipper", "linear-delta", "stewart"],
    );
    refused(
        &dir,
        &fit("scissor-2015.toml", &[]),
        &["--weights klipper", "scissor-2015"],
    );
    refused(
        &dir,
        &fit("m.toml", &["--fix", "arm_a"]),
        &["--weights klipper", "--fix"],
    );
    refused(&dir, &fit("m.toml", &["--params", "endstop_a"]), &["--params"]);
    let o = common::pkcal(&dir, &["identify", "--weights", "equal", "--machine", "m.toml"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("equal"));
}
