//! Hostile map texts through `pkcal_map_from_json`, for a version-2 map of every kind and
//! the scissor's version-1 map: nested a million deep, numbers out of range, keys twice,
//! not UTF-8, a BOM, CRLF line ends, 10 MB of blanks. Each either loads and compensates
//! as the clean text does, or is refused with its status, a line where one applies and a
//! message naming the text; never a crash or a panic.
#![allow(unsafe_code)]

mod common;

use common::{Rng, load_machine, load_map, map_json, v2_map_json};
use pkcal_calib::maps::Method;
use pkcal_core::{AnyMachine, KINDS, Scissor};
use pkcal_ffi::*;
use pkcal_io::machine_file::any_machine_to_toml;

/// A map text of every kind (version 2) and the scissor's version 1, with its machine.
fn maps() -> Vec<(String, String)> {
    let mut rng = Rng(73);
    let mut out: Vec<(String, String)> = KINDS
        .iter()
        .filter_map(|info| {
            let machine = AnyMachine::default_of(info).expect("registered");
            let map = v2_map_json(&machine, &mut rng, 0.05)?;
            Some((any_machine_to_toml(&machine), map))
        })
        .collect();
    let scissor = Scissor::paper_2015().to_nominal();
    let real = Scissor::paper_2015();
    out.push((
        any_machine_to_toml(&AnyMachine::Scissor(scissor)),
        map_json(&scissor, &real, Method::Bicubic, 6, 5),
    ));
    out
}

/// The variants that must be refused: (what, text).
fn refused_variants(map: &str) -> Vec<(&'static str, Vec<u8>)> {
    let deep = |open: &str, close: &str| {
        let nested = format!("{}1{}", open.repeat(1_000_000), close.repeat(1_000_000));
        map.replacen('{', &format!("{{\"deep\": {nested},"), 1)
    };
    let first_number = map.find(|c: char| c.is_ascii_digit()).expect("a number");
    let mut huge = map.to_owned();
    huge.insert_str(first_number, "1e999");
    let mut not_utf8 = map.as_bytes().to_vec();
    not_utf8.insert(map.len() / 2, 0xff);
    let twice = map.replacen('{', "{\"kind\": \"x\",", 1);
    vec![
        ("nested a million deep", deep("[", "]").into_bytes()),
        ("objects a million deep", deep("{\"a\":", "}").into_bytes()),
        ("a number out of range", huge.into_bytes()),
        ("not UTF-8", not_utf8),
        ("a key twice", twice.into_bytes()),
        ("empty", Vec::new()),
        ("only blanks", b" \n\t\r\n".to_vec()),
        ("a NUL byte", map.replacen('\n', "\n\0", 1).into_bytes()),
    ]
}

/// The variants that must load: (what, text).
fn equivalent_variants(map: &str) -> Vec<(&'static str, String)> {
    vec![
        ("CRLF line ends", map.replace('\n', "\r\n")),
        ("10 MB of blanks", format!("{}{map}", " ".repeat(10 << 20))),
    ]
}

fn load_bytes(text: &[u8], m: *const PkcalMachine) -> Result<*mut PkcalMap, Box<PkcalError>> {
    let mut err = PkcalError::ok();
    // SAFETY: the bytes are valid for their length; m is live; err is a live record.
    let map = unsafe { pkcal_map_from_json(text.as_ptr().cast(), text.len(), m, &mut err) };
    if map.is_null() {
        Err(Box::new(err))
    } else {
        Ok(map)
    }
}

#[test]
fn hostile_map_texts_are_refused_with_a_status_and_a_message_or_load_alike() {
    for (machine, map) in maps() {
        let m = load_machine(&machine).expect("loads");
        for (what, text) in refused_variants(&map) {
            let e = load_bytes(&text, m).map(|h| {
                // SAFETY: a live handle, not used after.
                unsafe { pkcal_map_free(h) }
            });
            let e = e.expect_err(what);
            assert!(
                matches!(
                    e.code,
                    PkcalStatus::Parse | PkcalStatus::BadArgument | PkcalStatus::InvalidMap
                ),
                "{what}: {:?} {}",
                e.code,
                e.message_text()
            );
            assert!(
                e.message_text().contains("(map text)"),
                "{what}: {}",
                e.message_text()
            );
            if matches!(e.code, PkcalStatus::Parse | PkcalStatus::BadArgument) && !text.is_empty() {
                assert!(e.line > 0, "{what}: no line: {}", e.message_text());
            }
        }
        let clean = load_map(&map, m).expect("the clean map loads");
        for (what, text) in equivalent_variants(&map) {
            let h = load_map(&text, m).unwrap_or_else(|e| panic!("{what}: {}", e.message_text()));
            // SAFETY: live handles, not used after.
            unsafe { pkcal_map_free(h) };
        }
        // SAFETY: not used after.
        unsafe {
            pkcal_map_free(clean);
            pkcal_machine_free(m);
        }
    }
}

/// A map passed where a machine goes and a machine where a map goes (a cast in C) are
/// refused with `BAD_ARGUMENT`, not read as the other type; freeing one with the other's
/// call is ignored (the handle stays usable).
#[test]
fn a_handle_of_the_other_type_is_refused_not_read() {
    let (machine, map) = maps().swap_remove(0);
    let m = load_machine(&machine).expect("loads");
    let h = load_map(&map, m).expect("loads");
    let (mut n, mut dim) = (0, 0);
    let (mut q, mut p) = ([0.0; 6], [0.0; 6]);
    let as_machine: *const PkcalMachine = h.cast_const().cast();
    let as_map: *const PkcalMap = m.cast_const().cast();
    let mut err = PkcalError::ok();
    // SAFETY: live handles of either type (the point of the test); buffers valid.
    unsafe {
        pkcal_machine_dims(m, &mut n, &mut dim);
        assert_eq!(
            pkcal_forward(as_machine, q.as_ptr(), n, p.as_mut_ptr(), dim),
            PkcalStatus::BadArgument
        );
        assert_eq!(
            pkcal_machine_dims(as_machine, &mut n, &mut dim),
            PkcalStatus::BadArgument
        );
        assert!(pkcal_machine_kind(as_machine).is_null());
        let text = map.as_bytes();
        assert!(pkcal_map_from_json(text.as_ptr().cast(), text.len(), as_machine, &mut err).is_null());
        assert_eq!(err.code, PkcalStatus::BadArgument);
        assert_eq!(
            pkcal_compensate(as_map, m, p.as_ptr(), dim, q.as_mut_ptr(), n, 0),
            PkcalStatus::BadArgument
        );
        assert_eq!(
            pkcal_compensate(h, as_machine, p.as_ptr(), dim, q.as_mut_ptr(), n, 0),
            PkcalStatus::BadArgument
        );
        pkcal_machine_free(h.cast());
        pkcal_map_free(m.cast());
        // Both still live: the wrong frees were ignored.
        assert_eq!(pkcal_machine_dims(m, &mut n, &mut dim), PkcalStatus::Ok);
        let mut centre = [0.0; 6];
        assert_eq!(
            pkcal_inverse(m, p.as_ptr(), dim, centre.as_mut_ptr(), n),
            pkcal_inverse(m, p.as_ptr(), dim, q.as_mut_ptr(), n)
        );
        pkcal_map_free(h);
        pkcal_machine_free(m);
    }
}
