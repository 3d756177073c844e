//! The files of the measurement workflow for any registered kind: command files (the
//! output of `compensate`, the input of a verification), version-2 map files checked
//! against the machine they belong to, and a hint naming the kind a CSV header belongs to.

use pkcal_core::field::Field;
use pkcal_core::field::file::{MapFile, MapFormatError};
use pkcal_core::nalgebra::SVector;
use pkcal_core::{AnyMachine, KINDS, KindInfo, find_kind};
use sha2::{Digest, Sha256};

use crate::FormatError;
use crate::machine_file::any_machine_to_toml;
use crate::table::{NonFinite, read_table, write_table};

fn syntax(file: &str, line: usize, column: usize, message: String) -> FormatError {
    FormatError::Syntax {
        file: file.to_owned(),
        line,
        column,
        message,
    }
}

/// SHA-256 (hex) of a machine's canonical machine file ([`any_machine_to_toml`]).
#[must_use]
pub fn machine_sha256(machine: &AnyMachine) -> String {
    Sha256::digest(any_machine_to_toml(machine).as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// One row of a command file: its line (from 1), the command, the target if given.
pub type CommandRow<const N: usize, const M: usize> = (usize, SVector<f64, N>, Option<SVector<f64, M>>);

/// Reads a command file of kind `info`: every command column and, optionally, every pose
/// column (the target the command is meant to reach).
///
/// # Errors
/// [`FormatError`] naming line and column (a missing or unknown column, a value that is
/// not a number, some pose columns without the others), with the kind the header belongs
/// to when it is another's.
pub fn parse_command_set<const N: usize, const M: usize>(
    info: &KindInfo,
    file: &str,
    text: &str,
) -> Result<Vec<CommandRow<N, M>>, FormatError> {
    let commands: Vec<&str> = info.command_names().collect();
    let poses: Vec<&str> = info.pose_names().collect();
    let rows = read_table(file, text, &commands, &poses).map_err(|e| with_kind_hint(e, info, text))?;
    let given = (0..M).filter(|k| rows[0].values[N + k].is_some()).count();
    if given != 0 && given != M {
        return Err(syntax(
            file,
            1,
            1,
            format!("the target columns must come together: {}", poses.join(",")),
        ));
    }
    Ok(rows
        .iter()
        .map(|r| {
            let target = (given == M).then(|| SVector::from_fn(|k, _| r.get(N + k)));
            (r.line, SVector::from_fn(|k, _| r.get(k)), target)
        })
        .collect())
}

/// Writes a command file of kind `info`: the target's pose columns, then the command's.
///
/// # Errors
/// [`NonFinite`] for a NaN or an infinity.
pub fn write_command_set<const N: usize, const M: usize>(
    info: &KindInfo,
    rows: &[(SVector<f64, M>, SVector<f64, N>)],
) -> Result<String, NonFinite> {
    let header: Vec<&str> = info.pose_names().chain(info.command_names()).collect();
    write_table(
        &header,
        rows.iter()
            .map(|(p, q)| p.iter().chain(q.iter()).copied().collect()),
    )
}

/// The first header line of a CSV text (comments and blank lines skipped), split.
fn header_names(text: &str) -> Vec<String> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    text.lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| l.split(',').map(|c| c.trim().to_owned()).collect())
        .unwrap_or_default()
}

/// The registered kind (other than `info`) whose command axes, or else whose pose axes,
/// are all columns of the CSV text's header.
#[must_use]
pub fn header_kind(info: &KindInfo, text: &str) -> Option<&'static KindInfo> {
    let header = header_names(text);
    let has = |names: &mut dyn Iterator<Item = &'static str>| {
        let names: Vec<&str> = names.collect();
        names.iter().all(|n| header.iter().any(|h| h == n))
    };
    let others = || KINDS.iter().copied().filter(|k| k.name != info.name);
    others()
        .find(|k| has(&mut k.command_names()))
        .or_else(|| others().find(|k| has(&mut k.pose_names())))
}

/// `err` with a note naming the kind the header belongs to, when it is another kind's.
#[must_use]
pub fn with_kind_hint(err: FormatError, info: &KindInfo, text: &str) -> FormatError {
    match (err, header_kind(info, text)) {
        (
            FormatError::Syntax {
                file,
                line,
                column,
                message,
            },
            Some(other),
        ) => FormatError::Syntax {
            file,
            line,
            column,
            message: format!(
                "{message} (this header is that of a {} file; the machine is {})",
                other.name, info.name
            ),
        },
        (e, _) => e,
    }
}

/// The 1-based line of the first occurrence of `"key"` in a JSON text (1 if absent).
fn line_of_key(text: &str, key: &str) -> usize {
    let needle = format!("\"{key}\"");
    text.find(&needle)
        .map_or(1, |at| text[..at].matches('\n').count() + 1)
}

/// Writes a version-2 map of `machine` (the controller's model it belongs to) holding
/// `field`, with `audit` (raw measurements, the fit report) kept for people.
#[must_use]
pub fn map_to_json<const M: usize>(
    machine: &AnyMachine,
    field: &Field<M>,
    audit: serde_json::Value,
) -> String {
    let info = machine.info();
    let commands: Vec<&str> = info.command_names().collect();
    let poses: Vec<&str> = info.pose_names().collect();
    let poses: [&str; M] = core::array::from_fn(|k| poses.get(k).copied().unwrap_or(""));
    let file = |audit| {
        MapFile::new(
            info.name,
            &commands,
            &poses,
            &machine_sha256(machine),
            field,
            audit,
        )
    };
    let unsealed = file(audit.clone()).to_json();
    match (field_digest(&unsealed), audit) {
        (Some(digest), serde_json::Value::Object(mut audit)) => {
            audit.insert(FIELD_SHA256.into(), digest.into());
            file(serde_json::Value::Object(audit)).to_json()
        }
        _ => unsealed,
    }
}

/// The key in a version-2 map's `audit` that holds the SHA-256 of its `field`, so that an
/// edited or damaged coefficient is refused (the core's reader, which needs no hash,
/// ignores it).
pub const FIELD_SHA256: &str = "field_sha256";

/// SHA-256 (hex) of the `field` of a map's JSON text, as parsed and written again
/// compactly (the same text gives the same digest); `None` for text that is not JSON.
fn field_digest(text: &str) -> Option<String> {
    let value: serde_json::Value = serde_json::from_str(text).ok()?;
    let field = serde_json::to_string(value.get("field")?).ok()?;
    Some(
        Sha256::digest(field.as_bytes())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect(),
    )
}

/// Refuses a map whose `field` no longer matches the digest its `audit` records (a map
/// written before the digest was kept has none, and loads as before).
fn check_field_digest(file: &str, text: &str) -> Result<(), FormatError> {
    let Ok(value) = serde_json::from_str::<serde_json::Value>(text) else {
        return Ok(());
    };
    let Some(recorded) = value.pointer(&format!("/audit/{FIELD_SHA256}")) else {
        return Ok(());
    };
    if recorded.as_str().is_some() && recorded.as_str() == field_digest(text).as_deref() {
        return Ok(());
    }
    Err(syntax(
        file,
        line_of_key(text, "field"),
        1,
        format!(
            "the map's field does not match its SHA-256 (`audit.{FIELD_SHA256}`): the file was edited or damaged; rebuild it with `pkcal calibrate`"
        ),
    ))
}

/// Reads a version-2 map for `machine`: its format, its kind (that of the machine), its
/// axes, the machine it belongs to (the SHA-256 of `machine`'s canonical file), and its
/// field in M dimensions.
///
/// # Errors
/// [`FormatError`] naming the file and the line: JSON syntax, a version-1 map (a
/// scissor-2015 map, with how to rebuild it), a map of another kind or another machine,
/// coefficients that do not make a field.
pub fn load_map<const M: usize>(
    file: &str,
    text: &str,
    machine: &AnyMachine,
) -> Result<Field<M>, FormatError> {
    let info = machine.info();
    // First: an edit can also make the field malformed, and that is what to say.
    check_field_digest(file, text)?;
    let map = MapFile::from_json(text).map_err(|e| match e {
        MapFormatError::Syntax {
            line,
            column,
            message,
        } => syntax(file, line, column, message),
        MapFormatError::Version1 => syntax(
            file,
            line_of_key(text, "format_version"),
            1,
            format!(
                "a version-1 map, which only scissor-2015 machines have; the machine is {}",
                info.name
            ),
        ),
        other => syntax(file, 1, 1, other.to_string()),
    })?;
    let at = |key: &str, message: String| syntax(file, line_of_key(text, key), 1, message);
    if !find_kind(&map.kind).is_ok_and(|k| k.name == info.name) {
        return Err(at(
            "kind",
            format!(
                "the map is for a {:?} machine; the machine given is {}: a map belongs to the machine it was measured on",
                map.kind, info.name
            ),
        ));
    }
    let expected: Vec<&str> = info.pose_names().chain(info.command_names()).collect();
    let found: Vec<&str> = map
        .pose_axes
        .iter()
        .chain(&map.command_axes)
        .map(String::as_str)
        .collect();
    if found != expected {
        return Err(at(
            "pose_axes",
            format!(
                "the map's axes are {}; a {} map has {}",
                found.join(","),
                info.name,
                expected.join(",")
            ),
        ));
    }
    let sha = machine_sha256(machine);
    if map.machine_sha256 != sha {
        return Err(at(
            "machine_sha256",
            format!(
                "the map belongs to another machine (SHA-256 {}); this machine's file is {sha}: pass the --machine the map was built with",
                map.machine_sha256
            ),
        ));
    }
    map.field::<M>().map_err(|e| at("field", e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use pkcal_core::field::{Polyharmonic, PolyharmonicData};
    use pkcal_core::{Kind, LinearDelta, Stewart};

    fn delta() -> AnyMachine {
        AnyMachine::LinearDelta(<LinearDelta as Kind<3, 3>>::default_machine())
    }

    fn field() -> Field<3> {
        // A field with a linear tail only (no centres' weights): e(u) = 1e-3·u_x in x.
        let data = PolyharmonicData {
            kernel: pkcal_core::field::Kernel::Cubic,
            centre: vec![0.0; 3],
            scale: 1.0,
            axis_scale: None,
            points: vec![
                vec![0.0, 0.0, 0.0],
                vec![1.0, 0.0, 0.0],
                vec![0.0, 1.0, 0.0],
                vec![0.0, 0.0, 1.0],
            ],
            weights: vec![vec![0.0; 3]; 4],
            tail: vec![vec![0.0, 1e-3, 0.0, 0.0], vec![0.0; 4], vec![0.0; 4]],
            region: pkcal_core::field::RegionData::Box {
                lower: vec![-1.0; 3],
                upper: vec![2.0; 3],
            },
        };
        Field::Polyharmonic(Polyharmonic::new(data).expect("valid"))
    }

    #[test]
    fn a_map_round_trips_bit_for_bit_and_belongs_to_its_machine() {
        let m = delta();
        let text = map_to_json(&m, &field(), serde_json::json!({"note": "test"}));
        let back: Field<3> = load_map("map.json", &text, &m).expect("loads");
        let u = SVector::<f64, 3>::new(0.5, 0.25, 0.125);
        assert_eq!(back.error(&u), field().error(&u));
        // Another machine of the kind: refused by its digest.
        let mut p = m.params();
        p[0] = 0.1;
        let other = m.try_with_params(&p).expect("valid");
        let e = load_map::<3>("map.json", &text, &other).expect_err("another machine");
        assert!(
            e.to_string().contains("map.json:") && e.to_string().contains("another machine"),
            "{e}"
        );
        // Another kind: refused by its kind, naming the line of `kind`.
        let s = AnyMachine::Stewart(<Stewart as Kind<6, 6>>::default_machine());
        let e = load_map::<3>("map.json", &text, &s).expect_err("another kind");
        assert_eq!(e.line(), line_of_key(&text, "kind"));
        assert!(e.to_string().contains("\"linear-delta\" machine"), "{e}");
        let e = load_map::<3>(
            "map.json",
            "{\"format\": \"pkcal-map\", \"format_version\": 1}",
            &m,
        )
        .expect_err("v1");
        assert!(e.to_string().contains("version-1 map"), "{e}");
    }

    #[test]
    fn an_edited_coefficient_is_refused_and_a_map_without_the_digest_still_loads() {
        let m = delta();
        let text = map_to_json(&m, &field(), serde_json::json!({"note": "test"}));
        assert!(text.contains(FIELD_SHA256), "{text}");
        let at = text.find("\"field\"").expect("field");
        // The first digit of a number (after a space or a sign), not of a name like `r3`.
        let k = at
            + 1
            + text.as_bytes()[at..]
                .windows(2)
                .position(|w| b" -".contains(&w[0]) && w[1].is_ascii_digit())
                .expect("a number");
        let mut edited = text.clone();
        let digit = if &text[k..=k] == "9" { "8" } else { "9" };
        edited.replace_range(k..=k, digit);
        let e = load_map::<3>("map.json", &edited, &m).expect_err("edited");
        assert_eq!(e.line(), line_of_key(&text, "field"), "{e}");
        assert!(e.to_string().contains("edited or damaged"), "{e}");
        let mut value: serde_json::Value = serde_json::from_str(&text).expect("json");
        value["audit"]
            .as_object_mut()
            .expect("object")
            .remove(FIELD_SHA256);
        let unsealed = serde_json::to_string_pretty(&value).expect("json");
        let back: Field<3> = load_map("map.json", &unsealed, &m).expect("loads");
        let u = SVector::<f64, 3>::new(0.5, 0.25, 0.125);
        assert_eq!(back.error(&u), field().error(&u));
    }

    #[test]
    fn command_files_round_trip_and_name_a_wrong_kinds_header() {
        let info = delta().info();
        let rows = [(
            SVector::<f64, 3>::new(1.0, 2.0, 3.0),
            SVector::<f64, 3>::new(4.0, 5.0, 6.5),
        )];
        let text = write_command_set(info, &rows).expect("finite");
        assert!(text.starts_with("x,y,z,a,b,c\n"), "{text}");
        let back: Vec<CommandRow<3, 3>> = parse_command_set(info, "c.csv", &text).expect("valid");
        assert_eq!(back, vec![(2, rows[0].1, Some(rows[0].0))]);
        let e = parse_command_set::<3, 3>(info, "c.csv", "x,y,d1,d2\n1,2,3,4\n").expect_err("scissor");
        assert!(
            e.to_string().contains("c.csv:1") && e.to_string().contains("scissor-2015 file"),
            "{e}"
        );
    }
}
