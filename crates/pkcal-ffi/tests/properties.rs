//! Properties of the C interface over whole classes of input: any bytes as a machine or a
//! map text, any value on any line of a machine file, any doubles of any length to every
//! per-move call. Never a panic; a refusal carries its status, a NUL-terminated message
//! naming the text and, for a bad line, that line; an accepted call writes finite values,
//! a refused one writes nothing.
#![allow(unsafe_code)]

mod common;

use common::load_machine;
use pkcal_core::{AnyMachine, KINDS};
use pkcal_ffi::*;
use pkcal_io::machine_file::any_machine_to_toml;
use proptest::prelude::*;

fn machine_texts() -> Vec<String> {
    KINDS
        .iter()
        .map(|k| any_machine_to_toml(&AnyMachine::default_of(k).expect("registered")))
        .collect()
}

/// Loads `bytes` as a machine text: the handle (freed) or the error record.
fn load(bytes: &[u8]) -> Result<(), Box<PkcalError>> {
    let mut err = PkcalError::ok();
    // SAFETY: the bytes are valid for their length; err is a live record.
    let m = unsafe { pkcal_machine_from_toml(bytes.as_ptr().cast(), bytes.len(), &mut err) };
    if m.is_null() {
        Err(Box::new(err))
    } else {
        // SAFETY: a live handle, not used after.
        unsafe { pkcal_machine_free(m) };
        assert_eq!(err.code, PkcalStatus::Ok);
        Ok(())
    }
}

/// The record's message ends inside it and names the text.
fn well_formed(err: &PkcalError, name: &str) -> bool {
    err.message.contains(&0) && err.message_text().contains(name)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn any_bytes_as_a_machine_text_are_loaded_or_refused_with_a_message(
        bytes in proptest::collection::vec(any::<u8>(), 0..400),
    ) {
        if let Err(e) = load(&bytes) {
            prop_assert!(
                matches!(e.code, PkcalStatus::Parse | PkcalStatus::BadArgument),
                "{:?}: {}", e.code, e.message_text()
            );
            prop_assert!(well_formed(&e, "(machine text)"), "{}", e.message_text());
            let lines = bytes.iter().filter(|b| **b == b'\n').count() + 1;
            prop_assert!(e.line <= lines, "line {} of {lines}", e.line);
        }
    }

    #[test]
    fn any_value_on_any_line_of_a_machine_file_is_refused_at_that_line(
        kind in 0..KINDS.len(),
        at in any::<prop::sample::Index>(),
        value in "[ -~]{0,24}",
    ) {
        let text = &machine_texts()[kind];
        let lines: Vec<&str> = text.lines().collect();
        let candidates: Vec<usize> = (0..lines.len())
            .filter(|i| lines[*i].contains(" = ") && !lines[*i].starts_with('#'))
            .collect();
        let line = candidates[at.index(candidates.len())];
        let key = lines[line].split(" = ").next().unwrap_or_default();
        let mut edited: Vec<String> = lines.iter().map(|l| (*l).to_owned()).collect();
        edited[line] = format!("{key} = {value}");
        let edited = edited.join("\n") + "\n";
        if let Err(e) = load(edited.as_bytes()) {
            prop_assert!(well_formed(&e, "(machine text)"), "{}", e.message_text());
            prop_assert_eq!(e.code, PkcalStatus::Parse, "{}", e.message_text());
            // Every refusal names a line. A value that is no number is reported at its line
            // or, when it is no TOML at all, where the parser gave up (a later line); a
            // number may break a rule that ties it to another key, reported at that key.
            let number = value.trim_start().starts_with(|c: char| c.is_ascii_digit() || "+-.in".contains(c));
            prop_assert!(e.line > 0, "no line: {}", e.message_text());
            prop_assert!(number || e.line > line, "line {} for line {}: {}", e.line, line + 1, e.message_text());
            if e.line == line + 1 {
                prop_assert!(e.message_text().contains(key.trim()), "{}", e.message_text());
            }
        }
    }

    #[test]
    fn any_bytes_as_a_map_text_are_refused_with_a_message(
        kind in 0..KINDS.len(),
        bytes in proptest::collection::vec(any::<u8>(), 0..400),
    ) {
        let m = load_machine(&machine_texts()[kind]).expect("loads");
        let mut err = PkcalError::ok();
        // SAFETY: the bytes are valid for their length; m is live; err is a live record.
        let map = unsafe { pkcal_map_from_json(bytes.as_ptr().cast(), bytes.len(), m, &mut err) };
        // SAFETY: live handles (or NULL), not used after.
        unsafe {
            pkcal_map_free(map);
            pkcal_machine_free(m);
        }
        prop_assert!(map.is_null());
        prop_assert!(
            matches!(err.code, PkcalStatus::Parse | PkcalStatus::BadArgument | PkcalStatus::InvalidMap),
            "{:?}: {}", err.code, err.message_text()
        );
        prop_assert!(well_formed(&err, "(map text)"), "{}", err.message_text());
    }

    #[test]
    fn any_doubles_of_any_length_give_a_status_and_finite_outputs_or_none(
        kind in 0..KINDS.len(),
        bits in proptest::collection::vec(any::<u64>(), 0..8),
        out_len in 0usize..8,
        call in 0usize..5,
    ) {
        let m = load_machine(&machine_texts()[kind]).expect("loads");
        let x: Vec<f64> = bits.iter().map(|b| f64::from_bits(*b)).collect();
        let mut out = vec![-7.0; out_len.max(1)];
        let (mut n, mut dim) = (0, 0);
        // SAFETY: live handle; buffers valid for the lengths passed.
        let status = unsafe {
            pkcal_machine_dims(m, &mut n, &mut dim);
            let o = out.as_mut_ptr();
            match call {
                0 => pkcal_ideal_inverse(m, x.as_ptr(), x.len(), o, out_len),
                1 => pkcal_forward(m, x.as_ptr(), x.len(), o, out_len),
                2 => pkcal_inverse(m, x.as_ptr(), x.len(), o, out_len),
                3 => pkcal_check_pose(m, x.as_ptr(), x.len()),
                _ => pkcal_check_command(m, x.as_ptr(), x.len()),
            }
        };
        // SAFETY: not used after.
        unsafe { pkcal_machine_free(m) };
        prop_assert_ne!(status, PkcalStatus::Panic);
        let (input_len, output_len) = match call {
            1 => (n, dim),
            4 => (n, out_len),
            3 => (dim, out_len),
            _ => (dim, n),
        };
        if x.len() != input_len || out_len != output_len {
            prop_assert_eq!(status, PkcalStatus::BadLength);
        } else if x.iter().any(|v| !v.is_finite()) {
            prop_assert_eq!(status, PkcalStatus::NotFinite);
        }
        let untouched = out.iter().all(|v| *v == -7.0);
        if status == PkcalStatus::Ok && call < 3 {
            prop_assert!(out.iter().all(|v| v.is_finite()), "{out:?}");
        } else {
            prop_assert!(untouched, "{status:?}: {out:?}");
        }
    }
}

/// A machine of kind `kind` with its geometry's lengths (the values in mm) scaled by
/// `size` and its errors drawn at `errors` × their typical size, if the kind accepts it.
fn drawn(kind: usize, size: f64, errors: f64, seed: u64) -> Option<AnyMachine> {
    let info = KINDS[kind];
    let nominal = AnyMachine::default_of(info)?;
    let mut rng = common::Rng(seed);
    let geometry: Vec<Vec<f64>> = nominal
        .geometry_values()
        .iter()
        .zip(info.geometry)
        .map(|(values, key)| {
            let length = key.unit == pkcal_core::kind::Unit::Millimetre;
            values
                .iter()
                .map(|v| if length { v * size } else { *v })
                .collect()
        })
        .collect();
    let params: Vec<f64> = info
        .params
        .iter()
        .map(|p| errors * p.typical * rng.range(-1.0, 1.0))
        .collect();
    AnyMachine::from_values(info, &geometry, &params).ok()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Machines far from the default (tiny, huge, errors up to 100 × typical): the machine
    /// file loads through C, and every pose in its bounds either round trips (inverse then
    /// forward, to 1e-9 of the machine's size) or is refused with a status (the pose outside
    /// the workspace, its command not admissible, a kinematics failure); never a panic,
    /// never a non-finite output.
    #[test]
    fn machines_far_from_the_default_round_trip_or_refuse(
        kind in 0..KINDS.len(),
        size in prop::sample::select(vec![1e-3, 0.1, 1.0, 10.0, 1e3]),
        errors in prop::sample::select(vec![0.0, 1.0, 10.0, 100.0]),
        seed in any::<u64>(),
    ) {
        let Some(machine) = drawn(kind, size, errors, seed) else {
            return Ok(()); // the kind refuses the draw: nothing to load
        };
        let m = load_machine(&any_machine_to_toml(&machine)).expect("a machine the kind accepts loads");
        let (mut n, mut dim) = (0, 0);
        let bounds = pkcal_core::with_machine!(&machine, k => pkcal_core::kind::Kind::pose_bounds(k).to_vec());
        let mut rng = common::Rng(seed ^ 0x5eed);
        let mut outcome = Ok(());
        let mut round_trips = 0;
        for _ in 0..20 {
            let p: Vec<f64> = bounds.iter().map(|[a, b]| rng.range(*a, *b)).collect();
            let (mut q, mut back) = ([0.0; 6], [0.0; 6]);
            // SAFETY: live handle; buffers of the lengths passed.
            let (si, sf) = unsafe {
                pkcal_machine_dims(m, &mut n, &mut dim);
                let mut si = pkcal_inverse(m, p.as_ptr(), dim, q.as_mut_ptr(), n);
                if si == PkcalStatus::Ok {
                    // Outside the workspace, the forward solution need not be the pose's.
                    si = pkcal_check_pose(m, p.as_ptr(), dim);
                }
                if si == PkcalStatus::Ok {
                    si = pkcal_check_command(m, q.as_ptr(), n);
                }
                let sf = if si == PkcalStatus::Ok {
                    pkcal_forward(m, q.as_ptr(), n, back.as_mut_ptr(), dim)
                } else {
                    si
                };
                (si, sf)
            };
            if si == PkcalStatus::Panic || sf == PkcalStatus::Panic {
                outcome = Err(format!("panic at {p:?}"));
                break;
            }
            if si == PkcalStatus::Ok && sf == PkcalStatus::Ok {
                let scale = bounds.iter().map(|[a, b]| (b - a).abs()).fold(1.0, f64::max);
                let gap = p.iter().zip(&back).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                round_trips += 1;
                if !(gap <= 1e-9 * scale) {
                    outcome = Err(format!("{}: {p:?} -> {:?} -> {:?}: off by {gap:e}", machine.info().name, &q[..n], &back[..dim]));
                    break;
                }
            }
        }
        // SAFETY: not used after.
        unsafe { pkcal_machine_free(m) };
        prop_assert!(outcome.is_ok(), "{:?}", outcome);
        if size == 1.0 && errors <= 1.0 {
            prop_assert!(round_trips > 0, "no pose of a near-default machine round trips");
        }
    }
}
