//! Exported firmware settings, read back by each firmware's conventions (re-derived here)
//! and compared with the geometry they came from.

use pkcal_core::delta::{Geometry, GeometrySpec};
use pkcal_firmware::export::{klipper_save_config, marlin, reprap_firmware};
use pkcal_firmware::{ExportError, parse_klipper_delta};

fn uneven() -> Geometry {
    Geometry::new(&GeometrySpec {
        delta_radius: 141.27,
        arm_length: [268.4, 269.35, 270.05],
        tower_angle_deg: [209.4, 330.8, 90.3],
        position_endstop: [296.6, 295.1, 297.25],
        ..GeometrySpec::kossel_plus_2017()
    })
    .expect("valid")
}

/// The value of `letter` in a G-code line such as `M665 L269 R134.4`.
fn word(line: &str, letter: char) -> Option<&str> {
    line.split_whitespace()
        .skip(1)
        .find_map(|w| w.strip_prefix(letter))
}

fn number(line: &str, letter: char) -> f64 {
    word(line, letter)
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no {letter} in {line}"))
}

fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    (0..3).all(|i| (a[i] - b[i]).abs() <= tol)
}

#[test]
fn klipper_save_config_reads_back_to_the_same_geometry() {
    let g = uneven();
    let block = klipper_save_config(&g);
    assert!(block.starts_with("#*# <---------------------- SAVE_CONFIG ---------------------->\n"));
    assert!(
        block.contains("#*# [stepper_b]\n#*# angle = 330.800000\n#*# arm_length = 269.350000\n"),
        "{block}"
    );
    let body = "[printer]\nkinematics: delta\nprint_radius: 115\n\
                [stepper_a]\nstep_distance: 0.0125\n[stepper_b]\nstep_distance: 0.0125\n\
                [stepper_c]\nstep_distance: 0.0125\n\n";
    let back = parse_klipper_delta(&format!("{body}{block}"))
        .expect("valid")
        .geometry;
    let s = g.spec();
    assert!((back.delta_radius - s.delta_radius).abs() < 1e-9);
    assert!(close(back.arm_length, s.arm_length, 1e-9));
    assert!(close(back.tower_angle_deg, s.tower_angle_deg, 1e-9));
    assert!(close(back.position_endstop, s.position_endstop, 1e-9));
}

#[test]
fn marlin_settings_give_the_same_switch_heights_and_towers() {
    let g = uneven();
    let text = marlin(&g, Some(200.0)).expect("exportable");
    let (m665, m666) = text.split_once('\n').expect("two lines");
    assert!(m665.starts_with("M665 ") && m666.starts_with("M666 "), "{text}");
    assert_eq!(number(m665, 'S'), 200.0);
    // Marlin: towers at 210°, 330°, 90° plus the X Y Z trims; rods L plus A B C trims;
    // carriage i backs off |adjᵢ| ≤ 0 below its switch and is then at height H.
    let trims = [number(m665, 'X'), number(m665, 'Y'), number(m665, 'Z')];
    let angles = [210.0 + trims[0], 330.0 + trims[1], 90.0 + trims[2]];
    let l = number(m665, 'L');
    let arms = [
        l + number(m665, 'A'),
        l + number(m665, 'B'),
        l + number(m665, 'C'),
    ];
    let adj = [number(m666, 'X'), number(m666, 'Y'), number(m666, 'Z')];
    assert!(
        adj.iter().all(|a| *a <= 0.0),
        "Marlin refuses positive M666 values: {m666}"
    );
    let endstops = adj.map(|a| number(m665, 'H') - a);
    let s = g.spec();
    assert!((number(m665, 'R') - s.delta_radius).abs() < 1e-6);
    assert!(close(angles, s.tower_angle_deg, 1e-6), "{angles:?}");
    assert!(close(arms, s.arm_length, 2e-6), "{arms:?}");
    assert!(close(endstops, s.position_endstop, 2e-6), "{endstops:?}");
}

#[test]
fn marlin_omits_rod_trims_when_the_arms_are_equal() {
    let text = marlin(&Geometry::kossel_plus_2017(), None).expect("exportable");
    let m665 = text.lines().next().expect("a line");
    assert!(word(m665, 'A').is_none() && word(m665, 'S').is_none(), "{m665}");
    let m666 = text.lines().nth(1).expect("a second line");
    assert_eq!(
        [number(m666, 'X'), number(m666, 'Y'), number(m666, 'Z')],
        [0.0; 3]
    );
    assert_eq!(number(m665, 'H'), 295.6);
}

#[test]
fn reprap_settings_give_the_same_switch_heights_and_towers() {
    let g = uneven();
    let text = reprap_firmware(&g).expect("exportable");
    let (m665, m666) = text.split_once('\n').expect("two lines");
    // RRF: towers at 210°, 330°, 90° plus X Y Z; homed carriage height
    // H + sqrt(L² − R²) + adj, adjustments of zero mean.
    let arms: Vec<f64> = word(m665, 'L')
        .expect("L")
        .split(':')
        .map(|v| v.parse().expect("number"))
        .collect();
    let adj = [number(m666, 'X'), number(m666, 'Y'), number(m666, 'Z')];
    assert!((adj.iter().sum::<f64>()).abs() < 1e-5, "{m666}");
    let endstops = adj.map(|a| number(m665, 'H') + a);
    let angles = [
        210.0 + number(m665, 'X'),
        330.0 + number(m665, 'Y'),
        90.0 + number(m665, 'Z'),
    ];
    let s = g.spec();
    assert!(close([arms[0], arms[1], arms[2]], s.arm_length, 1e-6));
    assert!(close(angles, s.tower_angle_deg, 1e-6));
    assert!(close(endstops, s.position_endstop, 2e-6), "{endstops:?}");
    assert_eq!((number(m665, 'R'), number(m665, 'B')), (141.27, 115.0));
    assert_eq!((number(m666, 'A'), number(m666, 'B')), (0.0, 0.0));
}

#[test]
fn towers_in_another_order_are_not_exported_as_trims() {
    let swapped = Geometry::new(&GeometrySpec {
        tower_angle_deg: [330.0, 210.0, 90.0],
        ..GeometrySpec::kossel_plus_2017()
    })
    .expect("valid");
    assert!(matches!(
        marlin(&swapped, None),
        Err(ExportError::TowerOrder { tower: "a", .. })
    ));
    assert!(matches!(
        reprap_firmware(&swapped),
        Err(ExportError::TowerOrder { tower: "a", .. })
    ));
}
