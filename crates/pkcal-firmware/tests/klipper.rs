//! Reading Klipper delta configs: the fixtures in tests/fixtures (Klipper's format, values
//! of their own), checked against the kinematics, and refusals with their line.

use pkcal_core::delta::{Geometry, klipper_min_arm_angle_deg};
use pkcal_core::{Command, LinearDelta, Mechanism};
use pkcal_firmware::{ConfigError, parse_klipper_delta};

const KOSSEL: &str = include_str!("fixtures/kossel_calibrated.cfg");
const LEGACY: &str = include_str!("fixtures/legacy_delta.cfg");
const CARTESIAN: &str = include_str!("fixtures/cartesian.cfg");

#[test]
fn a_calibrated_kossel_reads_its_save_config_block() {
    let p = parse_klipper_delta(KOSSEL).expect("valid");
    let g = &p.geometry;
    assert_eq!(g.delta_radius, 134.812345);
    assert_eq!(g.tower_angle_deg, [209.563212, 330.287615, 90.0]);
    assert_eq!(g.arm_length, [269.0; 3]);
    assert_eq!(g.position_endstop, [296.22193, 295.918004, 295.6]);
    assert_eq!((g.print_radius, g.minimum_z_position), (115.0, -5.0));
    assert_eq!(g.min_arm_angle_deg, klipper_min_arm_angle_deg());
    // rotation_distance 40 / (200 full steps × 16 microsteps).
    assert_eq!(p.step_distance, [0.0125; 3]);
    assert_eq!(p.probe_radius, Some(115.0));
    assert_eq!(
        (p.probes.len(), p.manual_heights.len(), p.distances.len()),
        (7, 0, 6)
    );
    assert_eq!(p.probes[0].steps, [23697.754, 23673.440, 23648.000]);
    assert_eq!(p.probes[0].line, 73);
    assert!((p.probes[0].command[0] - 23697.754 * 0.0125).abs() < 1e-12);
}

#[test]
fn stored_records_agree_with_the_stored_geometry() {
    // The fixture's stable positions were made from its own geometry at z = 0 and 65 mm
    // apart; Klipper's model with the parsed values must find them again, up to the
    // 0.001-step rounding of the file (12.5 nm per tower).
    let p = parse_klipper_delta(KOSSEL).expect("valid");
    let m = LinearDelta::nominal(Geometry::new(&p.geometry).expect("valid"));
    for probe in &p.probes {
        let at = m.ideal_forward(&Command::<3>::from(probe.command)).expect("fk");
        assert!(
            (at.z - probe.height).abs() < 1e-4,
            "probe {}: z = {}",
            probe.index,
            at.z
        );
        assert!(m.check_pose(&at).is_ok(), "probe {} at {at}", probe.index);
    }
    for d in &p.distances {
        let [a, b] = d
            .command
            .map(|c| m.ideal_forward(&Command::<3>::from(c)).expect("fk"));
        assert!(((a - b).norm() - d.distance).abs() < 1e-4, "distance {}", d.index);
    }
}

#[test]
fn an_old_style_config_reads_step_distance_and_delta_arm_length() {
    let p = parse_klipper_delta(LEGACY).expect("valid");
    assert_eq!(p.geometry.arm_length, [333.0; 3]);
    assert_eq!(p.geometry.position_endstop, [297.05, 297.55, 297.05]);
    assert_eq!(p.geometry.tower_angle_deg, [210.0, 330.0, 90.5]);
    assert_eq!(p.geometry.print_radius, 174.75);
    assert_eq!(p.step_distance, [0.01; 3]);
    assert!(p.probes.is_empty() && p.probe_radius.is_none());
}

#[test]
fn a_cartesian_printer_is_not_a_delta() {
    let err = parse_klipper_delta(CARTESIAN).expect_err("not a delta");
    assert_eq!(
        err,
        ConfigError::NotADelta {
            line: 10,
            value: "cartesian".into()
        }
    );
    assert!(err.to_string().starts_with("line 10:"), "{err}");
}

fn edited(from: &str, to: &str) -> String {
    assert!(KOSSEL.contains(from), "fixture lacks {from}");
    KOSSEL.replacen(from, to, 1)
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).expect("present") + 1
}

#[test]
fn malformed_values_are_refused_with_line_and_value() {
    let text = edited("height2_pos = ", "height2_pos = 1.0,abc,");
    match parse_klipper_delta(&text).expect_err("malformed") {
        ConfigError::Malformed { line, key, value, .. } => {
            assert_eq!(
                (line, key.as_str()),
                (line_of(&text, "height2_pos"), "height2_pos")
            );
            assert!(value.starts_with("1.0,abc,"), "{value}");
        }
        other => panic!("{other:?}"),
    }
    let text = edited("#*# delta_radius = 134.812345", "#*# delta_radius = 13x");
    assert!(matches!(
        parse_klipper_delta(&text),
        Err(ConfigError::Malformed { line: 54, .. })
    ));
    let text = edited(
        "microsteps: 16\nfull_steps_per_rotation: 200",
        "microsteps: 16\nfull_steps_per_rotation: 201",
    );
    let err = parse_klipper_delta(&text).expect_err("not a multiple of 4");
    assert!(err.to_string().contains("multiple of 4"), "{err}");
    let text = edited(
        "rotation_distance: 40\nendstop_pin: ^ar15",
        "rotation_distance: -40\nendstop_pin: ^ar15",
    );
    assert!(
        matches!(parse_klipper_delta(&text), Err(ConfigError::Malformed { ref key, .. }) if key == "rotation_distance")
    );
}

#[test]
fn a_missing_key_names_its_section() {
    let text = edited("#*# position_endstop = 296.221930\n", "");
    match parse_klipper_delta(&text).expect_err("missing") {
        ConfigError::Missing {
            section,
            key,
            section_line,
        } => {
            assert_eq!(
                (section.as_str(), key.as_str(), section_line),
                ("stepper_a", "position_endstop", Some(4))
            );
        }
        other => panic!("{other:?}"),
    }
    let text = edited(
        "microsteps: 16\nrotation_distance: 40\nendstop_pin: ^ar2",
        "rotation_distance: 40\nendstop_pin: ^ar2",
    );
    assert!(
        matches!(parse_klipper_delta(&text), Err(ConfigError::Missing { ref key, .. }) if key == "microsteps")
    );
}

#[test]
fn an_impossible_geometry_names_the_option_that_makes_it() {
    // Arms shorter than the radius: Klipper's `arm_length above=radius`.
    let text = edited(
        "#*# arm_length = 269.000000\n#*# position_endstop = 295.918004",
        "#*# arm_length = 130\n#*# position_endstop = 295.918004",
    );
    match parse_klipper_delta(&text).expect_err("invalid") {
        ConfigError::Invalid {
            line,
            section,
            key,
            source,
        } => {
            assert_eq!((section.as_str(), key.as_str()), ("stepper_a", "arm_length"));
            assert_eq!(line, line_of(&text, "#*# arm_length = 269"));
            assert_eq!(source.value, 130.0);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_distance_between_identical_positions_is_refused() {
    let pos1 = KOSSEL
        .lines()
        .find(|l| l.starts_with("#*# distance3_pos1"))
        .expect("present");
    let pos2 = KOSSEL
        .lines()
        .find(|l| l.starts_with("#*# distance3_pos2"))
        .expect("present");
    let same = pos1.replace("pos1", "pos2");
    let text = KOSSEL.replace(pos2, &same);
    match parse_klipper_delta(&text).expect_err("identical") {
        ConfigError::Malformed { line, key, .. } => {
            assert_eq!(
                (line, key.as_str()),
                (line_of(&text, "#*# distance3 ="), "distance3")
            );
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn manual_heights_are_read_and_a_gap_ends_the_records() {
    // As Klipper reads them: index 0, 1, ... up to the first missing one (2 here).
    let text = format!(
        "{KOSSEL}#*# manual_height0 = 0.125\n#*# manual_height0_pos = 100,200,300\n\
         #*# manual_height1 = -0.05\n#*# manual_height1_pos = 23000.5, 23001.5 ,23002.5\n\
         #*# manual_height3 = 9\n#*# manual_height3_pos = 1,2,3\n"
    );
    let p = parse_klipper_delta(&text).expect("valid");
    assert_eq!(p.manual_heights.len(), 2);
    assert_eq!(
        (p.manual_heights[0].height, p.manual_heights[0].command),
        (0.125, [1.25, 2.5, 3.75])
    );
    assert_eq!(p.manual_heights[1].steps, [23000.5, 23001.5, 23002.5]);
    let missing_pos = format!("{KOSSEL}#*# manual_height0 = 0.125\n");
    assert!(matches!(
        parse_klipper_delta(&missing_pos),
        Err(ConfigError::Missing { ref key, .. }) if key == "manual_height0_pos"
    ));
}
