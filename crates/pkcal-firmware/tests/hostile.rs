//! Whole classes of hostile input: any text as a Klipper config or as G-code is parsed or
//! refused with a line inside the text, never a panic; a move written with its words in
//! any order, any case, with comments anywhere, rewrites as the plain move.

use pkcal_core::{LinearDelta, Mechanism, Pose};
use pkcal_firmware::{ConfigError, Home, Options, parse_klipper_delta, precompensate};
use proptest::prelude::*;

/// Lines of a config: headers, options, SAVE_CONFIG lines, continuations, junk.
fn config_line() -> impl Strategy<Value = String> {
    prop_oneof![
        "\\[[a-z_ ]{0,12}\\]?",
        "[A-Za-z_]{0,10}[:=] ?[-0-9.e,a-zNI]{0,14}( [#;].*)?",
        "#\\*# [a-z_0-9]{0,10}( = [-0-9.,]{0,20})?",
        "[ \t]+[A-Z0-9 ]{0,8}",
        "\\PC{0,20}",
    ]
}

fn line_of(err: &ConfigError) -> Option<usize> {
    match err {
        ConfigError::Syntax { line, .. }
        | ConfigError::Include { line, .. }
        | ConfigError::AfterSaveConfig { line, .. }
        | ConfigError::NotADelta { line, .. }
        | ConfigError::Malformed { line, .. }
        | ConfigError::Invalid { line, .. } => Some(*line),
        _ => None,
    }
}

/// A delta config that parses, for splicing hostile lines into.
const DELTA: &str = "[printer]\nkinematics: delta\ndelta_radius: 134.4\n\
[stepper_a]\narm_length: 269\nposition_endstop: 295.6\nstep_distance: 0.0125\n\
[stepper_b]\nstep_distance: 0.0125\n[stepper_c]\nstep_distance: 0.0125\n";

/// The nominal Kossel, its firmware told exactly what is intended, homed at the top.
fn rewrite(program: &str) -> Result<String, pkcal_firmware::GcodeError> {
    let real = LinearDelta::kossel_plus_2017();
    let top: [f64; 3] = real
        .forward(&pkcal_core::Command::<3>::zeros())
        .expect("homes")
        .into();
    let options = Options {
        home: Some(Home {
            intended: top,
            told: top,
        }),
        ..Options::default()
    };
    let map = |p: [f64; 3]| -> Result<[f64; 3], String> {
        let q = real.inverse(&Pose::<3>::from(p)).map_err(|e| e.to_string())?;
        Ok(real.ideal_forward(&q).map_err(|e| e.to_string())?.into())
    };
    precompensate(program, &options, map).map(|r| r.text)
}

/// G-code lines: moves of every form, modal codes, comments, junk.
fn gcode_line() -> impl Strategy<Value = String> {
    prop_oneof![
        "[GgMmNT][0-9]{1,3}( [XYZEFIJRxyzefijr]-?[0-9]{0,3}(\\.[0-9]{0,4})?){0,5}( ;.*)?",
        "G[0-3]( \\([^)]{0,5}\\))?( [XYZIJR]-?[0-9]{1,2}(\\.[0-9])?){0,4}(\\*[0-9]{1,3})?",
        "N[0-9]{1,4} G1 X[0-9]{1,2}\\*[0-9]{1,3}",
        "G9[0-2]( [XYZE]-?[0-9]{1,2})?|G2[018]|M8[23]|G1[789]",
        "\\PC{0,30}",
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// Any config text: parsed, or refused with a line of the text (or a missing key).
    #[test]
    fn any_config_is_parsed_or_refused_with_a_line_inside_it(
        lines in proptest::collection::vec(config_line(), 0..12),
        at in 0usize..12,
    ) {
        let mut all: Vec<String> = DELTA.lines().map(str::to_string).collect();
        let at = at.min(all.len());
        all.splice(at..at, lines);
        let text = all.join("\n");
        if let Err(e) = parse_klipper_delta(&text) {
            if let Some(line) = line_of(&e) {
                prop_assert!((1..=all.len()).contains(&line), "line {line} of {}: {e}", all.len());
            }
            prop_assert!(!e.to_string().is_empty());
        }
    }

    /// Any G-code after homing: rewritten, or refused with a line of the program.
    #[test]
    fn any_gcode_is_rewritten_or_refused_with_a_line_inside_it(
        lines in proptest::collection::vec(gcode_line(), 0..10),
    ) {
        let program = format!("G28\nG1 Z100\n{}\n", lines.join("\n"));
        let count = program.lines().count();
        match rewrite(&program) {
            Ok(text) => prop_assert!(text.lines().count() >= count, "{text}"),
            Err(e) => prop_assert!((1..=count).contains(&e.line), "line {} of {count}: {e}", e.line),
        }
    }

    /// A move with its words in any case, with a parenthesis comment before, between or
    /// after them, rewrites exactly as the plain upper-case move with the comment last.
    #[test]
    fn a_move_in_any_spelling_rewrites_as_the_plain_move(
        x in -50i32..50, y in -50i32..50, z in 0i32..100,
        lower in proptest::array::uniform3(any::<bool>()),
        comment_at in 0usize..4,
    ) {
        let words = [format!("X{x}"), format!("Y{y}"), format!("Z{z}")];
        let mut spelled: Vec<String> = words
            .iter()
            .zip(lower)
            .map(|(w, l)| if l { w.to_lowercase() } else { w.clone() })
            .collect();
        spelled.insert(comment_at.min(3), "(note)".into());
        let hostile = rewrite(&format!("G28\nG1 {}\n", spelled.join(" "))).expect("rewritten");
        let plain = rewrite(&format!("G28\nG1 {} (note)\n", words.join(" "))).expect("rewritten");
        prop_assert_eq!(hostile, plain);
    }
}
