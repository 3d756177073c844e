//! Every status code of the loading calls is reachable through the C interface, each with
//! its reproducer here, and every code is documented in the header and described by
//! `pkcal_status_str`. (The per-move codes are reached, every kind at once, by
//! tests/no_alloc_kinds.rs.) `PKCAL_STATUS_PANIC` is reached only by a bug, and
//! `PKCAL_STATUS_KINEMATICS` only by a kinematics error the core may add later: neither is
//! reachable today, and the header says so.
#![allow(unsafe_code)]

mod common;

use common::cc::repo_root;
use common::{load_machine, map_json};
use pkcal_calib::maps::Method;
use pkcal_core::{AnyMachine, KINDS, Scissor};
use pkcal_ffi::*;
use pkcal_io::machine_file::any_machine_to_toml;

/// Loads `text` as a machine: the error record of the refusal.
fn machine_refusal(text: &[u8]) -> PkcalError {
    let mut err = PkcalError::ok();
    // SAFETY: the bytes are valid for their length; err is a live record.
    let m = unsafe { pkcal_machine_from_toml(text.as_ptr().cast(), text.len(), &mut err) };
    assert!(m.is_null(), "refused");
    err
}

#[test]
fn every_loading_status_is_reachable_with_a_message() {
    let scissor = Scissor::paper_2015().to_nominal();
    let delta = any_machine_to_toml(&AnyMachine::default_of(KINDS[1]).expect("registered"));
    let delta = load_machine(&delta).expect("loads");
    let v1 = map_json(&scissor, &scissor, Method::Bicubic, 5, 4);
    let mut err = PkcalError::ok();
    // SAFETY: NULL text with a length; a text of a huge length, refused before it is read.
    let (null, huge) = unsafe {
        (
            pkcal_machine_from_toml(core::ptr::null(), 4, &mut err)
                .is_null()
                .then_some(err),
            pkcal_machine_from_toml(c"x".as_ptr(), usize::MAX, &mut err)
                .is_null()
                .then_some(err),
        )
    };
    let e = common::load_map(&v1, delta).expect_err("a version-1 map for a delta");
    let cases = [
        (null.expect("refused"), PkcalStatus::NullPointer, "NULL"),
        (
            huge.expect("refused"),
            PkcalStatus::BadLength,
            "exceeds the largest object",
        ),
        (
            machine_refusal(b"kind = 1\n"),
            PkcalStatus::Parse,
            "(machine text)",
        ),
        (
            machine_refusal(b"\xc3("),
            PkcalStatus::BadArgument,
            ":1:1: not UTF-8",
        ),
        (
            *e,
            PkcalStatus::Unsupported,
            "exist for the scissor only, not for a linear-delta",
        ),
    ];
    for (err, code, says) in cases {
        assert_eq!(err.code, code, "{}", err.message_text());
        assert!(
            err.message_text().contains(says),
            "{code:?}: {}",
            err.message_text()
        );
    }
    // SAFETY: not used after.
    unsafe { pkcal_machine_free(delta) };
}

#[test]
fn every_status_is_documented_in_the_header_and_described() {
    let header = std::fs::read_to_string(repo_root().join("include/pkcal.h")).expect("header");
    let lines: Vec<&str> = header.lines().collect();
    let mut code = 0;
    while let Some(status) = PkcalStatus::from_code(code) {
        let at = lines
            .iter()
            .position(|l| l.trim().ends_with(&format!(" = {code},")) && l.contains("PKCAL_STATUS_"))
            .unwrap_or_else(|| panic!("{status:?} is not in the header"));
        assert!(
            lines[at - 1].trim().starts_with("//"),
            "{status:?}: no comment above it"
        );
        // SAFETY: pkcal_status_str returns a static NUL-terminated string.
        let text = unsafe { core::ffi::CStr::from_ptr(pkcal_status_str(code)) };
        assert_ne!(text.to_bytes(), b"unknown status code", "{status:?}");
        code += 1;
    }
    assert_eq!(code, 17);
    for unreachable in ["PKCAL_STATUS_PANIC", "PKCAL_STATUS_KINEMATICS"] {
        let declared = format!("{unreachable} = ");
        let at = lines
            .iter()
            .position(|l| l.contains(&declared))
            .expect("declared");
        assert!(
            lines[at - 2..at].iter().any(|l| l.contains("not reachable")),
            "{unreachable}: the header says it is not reachable"
        );
    }
}
