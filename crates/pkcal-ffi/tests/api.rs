//! The C ABI called from Rust: results bit for bit equal to pkcal-core's on random
//! machines, batches equal to single calls, and every bad input an error code.
#![allow(unsafe_code)]

mod common;

use common::{Rng, load_machine, load_map, machine_text, map_json, random_machine, workspace_poses};
use pkcal_calib::maps::Method;
use pkcal_core::compensation::{Outside, compensate};
use pkcal_core::{AnyMachine, Command, KINDS, Mechanism, Pose, Scissor};
use pkcal_ffi::*;
use pkcal_io::machine_file::any_machine_to_toml;
use std::ffi::CStr;

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn c_str(p: *const core::ffi::c_char) -> String {
    assert!(!p.is_null());
    // SAFETY: the library returns static NUL-terminated strings.
    unsafe { CStr::from_ptr(p) }.to_str().expect("utf-8").to_owned()
}

/// Single calls through the ABI on `machine`, as (status, output).
fn ideal_inverse(m: *const PkcalMachine, p: &[f64]) -> (PkcalStatus, [f64; 2]) {
    let mut q = [f64::NAN; 2];
    // SAFETY: live handle, buffers valid for their lengths.
    let s = unsafe { pkcal_ideal_inverse(m, p.as_ptr(), p.len(), q.as_mut_ptr(), 2) };
    (s, q)
}

fn forward(m: *const PkcalMachine, q: &[f64]) -> (PkcalStatus, [f64; 2]) {
    let mut p = [f64::NAN; 2];
    // SAFETY: as above.
    let s = unsafe { pkcal_forward(m, q.as_ptr(), q.len(), p.as_mut_ptr(), 2) };
    (s, p)
}

fn inverse(m: *const PkcalMachine, p: &[f64]) -> (PkcalStatus, [f64; 2]) {
    let mut q = [f64::NAN; 2];
    // SAFETY: as above.
    let s = unsafe { pkcal_inverse(m, p.as_ptr(), p.len(), q.as_mut_ptr(), 2) };
    (s, q)
}

#[test]
fn random_machines_give_the_rust_results_bit_for_bit() {
    let mut rng = Rng(11);
    for _ in 0..20 {
        let machine = random_machine(&mut rng);
        let handle = load_machine(&machine_text(&machine)).expect("loads");
        let mut dims = (0usize, 0usize);
        // SAFETY: live handle, two writable size_t.
        assert_eq!(
            unsafe { pkcal_machine_dims(handle, &mut dims.0, &mut dims.1) },
            PkcalStatus::Ok
        );
        assert_eq!(dims, (2, 2));
        for p in workspace_poses(&machine, &mut rng, 50) {
            let want = machine.ideal_inverse(&p).expect("inside");
            let (s, q) = ideal_inverse(handle, p.as_slice());
            assert_eq!((s, bits(&q)), (PkcalStatus::Ok, bits(want.as_slice())));
            let (s, f) = forward(handle, &q);
            match machine.forward(&Command::<2>::from_column_slice(&q)) {
                Ok(want) => assert_eq!((s, bits(&f)), (PkcalStatus::Ok, bits(want.as_slice()))),
                Err(_) => assert_ne!(s, PkcalStatus::Ok),
            }
            let (s, r) = inverse(handle, p.as_slice());
            match machine.inverse(&p) {
                Ok(want) => assert_eq!((s, bits(&r)), (PkcalStatus::Ok, bits(want.as_slice()))),
                Err(_) => assert_ne!(s, PkcalStatus::Ok),
            }
        }
        // SAFETY: the handle is live and not used after.
        unsafe { pkcal_machine_free(handle) };
    }
}

#[test]
fn batches_equal_single_calls_and_report_the_first_failure() {
    let mut rng = Rng(5);
    let machine = random_machine(&mut rng);
    let handle = load_machine(&machine_text(&machine)).expect("loads");
    let n = 300;
    let mut poses: Vec<f64> = workspace_poses(&machine, &mut rng, n)
        .iter()
        .flat_map(|p| [p.x, p.y])
        .collect();
    let mut commands = vec![0.0; 2 * n];
    let mut done = usize::MAX;
    // SAFETY: live handle; buffers valid for the lengths passed; done writable.
    let s = unsafe {
        pkcal_ideal_inverse_batch(
            handle,
            n,
            poses.as_ptr(),
            poses.len(),
            commands.as_mut_ptr(),
            commands.len(),
            &mut done,
        )
    };
    assert_eq!((s, done), (PkcalStatus::Ok, n));
    let mut back = vec![0.0; 2 * n];
    // SAFETY: as above.
    let s = unsafe {
        pkcal_forward_batch(
            handle,
            n,
            commands.as_ptr(),
            commands.len(),
            back.as_mut_ptr(),
            back.len(),
            &mut done,
        )
    };
    assert_eq!((s, done), (PkcalStatus::Ok, n));
    let mut real = vec![0.0; 2 * n];
    // SAFETY: as above; done may be NULL.
    let s = unsafe {
        pkcal_inverse_batch(
            handle,
            n,
            poses.as_ptr(),
            poses.len(),
            real.as_mut_ptr(),
            real.len(),
            core::ptr::null_mut(),
        )
    };
    assert_eq!(s, PkcalStatus::Ok);
    for k in 0..n {
        let row = &poses[2 * k..2 * k + 2];
        assert_eq!(
            bits(&commands[2 * k..2 * k + 2]),
            bits(&ideal_inverse(handle, row).1)
        );
        assert_eq!(
            bits(&back[2 * k..2 * k + 2]),
            bits(&forward(handle, &commands[2 * k..2 * k + 2]).1)
        );
        assert_eq!(bits(&real[2 * k..2 * k + 2]), bits(&inverse(handle, row).1));
    }
    // A NaN at row 123: rows before it written, it and the rest untouched.
    poses[2 * 123 + 1] = f64::NAN;
    let mut out = vec![-1.0; 2 * n];
    // SAFETY: as above.
    let s = unsafe {
        pkcal_ideal_inverse_batch(
            handle,
            n,
            poses.as_ptr(),
            poses.len(),
            out.as_mut_ptr(),
            out.len(),
            &mut done,
        )
    };
    assert_eq!((s, done), (PkcalStatus::NotFinite, 123));
    assert_eq!(bits(&out[..246]), bits(&commands[..246]));
    assert!(out[246..].iter().all(|v| *v == -1.0));
    // n larger than either buffer.
    for (pl, cl) in [(2 * n - 1, 2 * n), (2 * n, 2 * n - 1)] {
        // SAFETY: the lengths passed are within the buffers.
        let s = unsafe {
            pkcal_ideal_inverse_batch(handle, n, poses.as_ptr(), pl, out.as_mut_ptr(), cl, &mut done)
        };
        assert_eq!((s, done), (PkcalStatus::BadLength, 0));
    }
    // n · N overflowing size_t.
    // SAFETY: as above; the library refuses before reading.
    let s = unsafe {
        pkcal_forward_batch(
            handle,
            usize::MAX / 2 + 1,
            poses.as_ptr(),
            poses.len(),
            out.as_mut_ptr(),
            out.len(),
            &mut done,
        )
    };
    assert_eq!(s, PkcalStatus::BadLength);
    // n = 0 does nothing and succeeds.
    // SAFETY: as above.
    let s = unsafe { pkcal_forward_batch(handle, 0, poses.as_ptr(), 0, out.as_mut_ptr(), 0, &mut done) };
    assert_eq!((s, done), (PkcalStatus::Ok, 0));
    // SAFETY: not used after.
    unsafe { pkcal_machine_free(handle) };
}

#[test]
fn bad_pointers_lengths_and_values_are_error_codes() {
    let handle = load_machine(&machine_text(&Scissor::paper_2015())).expect("loads");
    let p = [350.0, 300.0];
    let mut q = [0.0; 2];
    let null = core::ptr::null::<f64>();
    // SAFETY (every call below): buffers valid for the lengths passed or NULL, which the
    // library must refuse before reading.
    unsafe {
        assert_eq!(
            pkcal_ideal_inverse(core::ptr::null(), p.as_ptr(), 2, q.as_mut_ptr(), 2),
            PkcalStatus::NullPointer
        );
        assert_eq!(
            pkcal_ideal_inverse(handle, null, 2, q.as_mut_ptr(), 2),
            PkcalStatus::NullPointer
        );
        assert_eq!(
            pkcal_ideal_inverse(handle, p.as_ptr(), 2, core::ptr::null_mut(), 2),
            PkcalStatus::NullPointer
        );
        assert_eq!(
            pkcal_ideal_inverse(handle, p.as_ptr(), 1, q.as_mut_ptr(), 2),
            PkcalStatus::BadLength
        );
        assert_eq!(
            pkcal_ideal_inverse(handle, p.as_ptr(), 2, q.as_mut_ptr(), 3),
            PkcalStatus::BadLength
        );
        assert_eq!(
            pkcal_forward(handle, p.as_ptr(), 2, q.as_mut_ptr(), 1),
            PkcalStatus::BadLength
        );
        // Misaligned and overlapping buffers.
        let raw = [0u8; 40];
        let odd = raw.as_ptr().wrapping_add(1).cast::<f64>();
        assert_eq!(
            pkcal_forward(handle, odd, 2, q.as_mut_ptr(), 2),
            PkcalStatus::BadArgument
        );
        let mut inplace = [100.0, 300.0, 0.0];
        let ptr = inplace.as_mut_ptr();
        assert_eq!(
            pkcal_forward(handle, ptr, 2, ptr.add(1), 2),
            PkcalStatus::BadArgument
        );
        assert_eq!(
            pkcal_machine_dims(handle, core::ptr::null_mut(), &mut 0),
            PkcalStatus::NullPointer
        );
        assert!(pkcal_machine_kind(core::ptr::null()).is_null());
        assert!(pkcal_machine_pose_axis(handle, 2).is_null());
        assert_eq!(pkcal_check_pose(handle, null, 2), PkcalStatus::NullPointer);
    }
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let before = q;
        assert_eq!(ideal_inverse(handle, &[bad, 300.0]).0, PkcalStatus::NotFinite);
        assert_eq!(forward(handle, &[100.0, bad]).0, PkcalStatus::NotFinite);
        assert_eq!(inverse(handle, &[350.0, bad]).0, PkcalStatus::NotFinite);
        assert_eq!(q, before);
    }
    // Outside the formula's domain, and outside the workspace.
    assert_eq!(ideal_inverse(handle, &[700.0, 300.0]).0, PkcalStatus::Domain);
    // SAFETY: buffers valid for their lengths.
    unsafe {
        assert_eq!(
            pkcal_check_pose(handle, [700.0, 300.0].as_ptr(), 2),
            PkcalStatus::OutsideWorkspace
        );
        assert_eq!(pkcal_check_pose(handle, p.as_ptr(), 2), PkcalStatus::Ok);
        assert_eq!(
            pkcal_check_command(handle, [300.0, 250.0].as_ptr(), 2),
            PkcalStatus::OutsideWorkspace
        );
        assert_eq!(
            pkcal_check_command(handle, [100.0, 300.0].as_ptr(), 2),
            PkcalStatus::Ok
        );
    }
    // SAFETY: not used after.
    unsafe { pkcal_machine_free(handle) };
}

#[test]
fn names_and_status_strings_are_static_c_strings() {
    let handle = load_machine(&machine_text(&Scissor::paper_2015())).expect("loads");
    // SAFETY: live handle.
    unsafe {
        assert_eq!(c_str(pkcal_machine_kind(handle)), "scissor-2015");
        assert_eq!(c_str(pkcal_machine_command_axis(handle, 0)), "d1");
        assert_eq!(c_str(pkcal_machine_command_axis(handle, 1)), "d2");
        assert_eq!(c_str(pkcal_machine_pose_axis(handle, 0)), "x");
        assert_eq!(c_str(pkcal_machine_pose_axis(handle, 1)), "y");
        pkcal_machine_free(handle);
    }
    assert_eq!(c_str(pkcal_status_str(0)), "ok");
    assert_eq!(
        c_str(pkcal_status_str(PkcalStatus::MapMismatch as i32)),
        "the map belongs to another machine"
    );
    assert_eq!(c_str(pkcal_status_str(999)), "unknown status code");
    // SAFETY: NULL is ignored.
    unsafe {
        pkcal_machine_free(core::ptr::null_mut());
        pkcal_map_free(core::ptr::null_mut());
    }
}

#[test]
fn machine_files_are_refused_with_line_column_and_key() {
    let text = machine_text(&Scissor::paper_2015()).replace("link_length = 200.0", "link_length = -3.0");
    let e = load_machine(&text).expect_err("negative link");
    assert_eq!(e.code, PkcalStatus::Parse);
    let line = text
        .lines()
        .position(|l| l.starts_with("link_length"))
        .expect("key")
        + 1;
    assert_eq!(e.line, line, "{}", e.message_text());
    assert_eq!(e.column, 15, "{}", e.message_text());
    let msg = e.message_text();
    assert!(
        msg.contains("(machine text)") && msg.contains("geometry.link_length") && msg.contains("-3"),
        "{msg}"
    );
    let e = load_machine("[geometry\nlink_length = 1").expect_err("syntax");
    assert_eq!((e.code, e.line), (PkcalStatus::Parse, 1), "{}", e.message_text());
    let e = load_machine("kind = \"octopod\"\n[geometry]\n").expect_err("kind");
    assert!(e.message_text().contains("scissor-2015"), "{}", e.message_text());
    // Not UTF-8, and NULL text.
    let bytes = b"[geometry]\nlink_length = \xff\n";
    let mut err = PkcalError::ok();
    // SAFETY: valid for its length; err live.
    let m = unsafe { pkcal_machine_from_toml(bytes.as_ptr().cast(), bytes.len(), &mut err) };
    assert!(m.is_null());
    assert_eq!(err.code, PkcalStatus::BadArgument);
    assert!(err.message_text().contains("byte 25"), "{}", err.message_text());
    // SAFETY: NULL text with err NULL: refused, nothing written.
    assert!(unsafe { pkcal_machine_from_toml(core::ptr::null(), 4, core::ptr::null_mut()) }.is_null());
}

fn compensate_ffi(
    map: *const PkcalMap,
    m: *const PkcalMachine,
    p: &[f64],
    policy: i32,
) -> (PkcalStatus, [f64; 2]) {
    let mut q = [f64::NAN; 2];
    // SAFETY: live handles, buffers valid for their lengths.
    let s = unsafe { pkcal_compensate(map, m, p.as_ptr(), p.len(), q.as_mut_ptr(), 2, policy) };
    (s, q)
}

/// What `pkcal compensate` does for one target (crates/pkcal-cli, compensate_cmd).
fn compensate_rust(
    model: &Scissor,
    field: &dyn pkcal_core::ErrorField<2>,
    p: &Pose<2>,
    outside: Outside,
) -> Option<Command<2>> {
    model.check_pose(p).ok()?;
    let q = compensate(model, field, p, outside).ok()?;
    model.check_command(&q).ok()?;
    Some(q)
}

#[test]
fn compensation_equals_the_rust_call_for_both_methods_and_hybrid_models() {
    let mut rng = Rng(3);
    let nominal = Scissor::paper_2015().to_nominal();
    let real = nominal.with_params(&common::random_errors(&mut rng, 2.0));
    let hybrid = nominal.with_params(&common::random_errors(&mut rng, 1.0));
    for (model, method) in [
        (nominal, Method::Bicubic),
        (nominal, Method::Scattered),
        (hybrid, Method::Bicubic),
    ] {
        let text = map_json(&model, &real, method, 9, 7);
        let machine = load_machine(&machine_text(&model)).expect("loads");
        let map = load_map(&text, machine).expect("map loads");
        let loaded = pkcal_io::map::load_map("m", &text, &model).expect("loads in Rust");
        for (policy, outside) in [
            (0, Outside::Refuse),
            (1, Outside::Clamp),
            (2, Outside::Extrapolate),
        ] {
            let mut compensated = 0;
            for p in workspace_poses(&model, &mut rng, 200) {
                let (s, q) = compensate_ffi(map, machine, p.as_slice(), policy);
                match compensate_rust(&loaded.machine, &loaded.field, &p, outside) {
                    Some(want) => {
                        assert_eq!((s, bits(&q)), (PkcalStatus::Ok, bits(want.as_slice())), "{p}");
                        compensated += 1;
                    }
                    None => assert_ne!(s, PkcalStatus::Ok, "{p}"),
                }
            }
            // Poses are drawn over the whole workspace; the map covers part of it.
            eprintln!("{method:?} policy {policy}: {compensated} of 200 compensated");
            assert!(compensated >= 40, "{compensated}");
        }
        // A batch equals the single calls.
        let targets: Vec<f64> = (0..50)
            .flat_map(|k| [200.0 + 6.0 * f64::from(k), 300.0])
            .collect();
        let mut out = vec![0.0; 100];
        let mut done = 0;
        // SAFETY: live handles, buffers valid for their lengths.
        let s = unsafe {
            pkcal_compensate_batch(
                map,
                machine,
                50,
                targets.as_ptr(),
                targets.len(),
                out.as_mut_ptr(),
                out.len(),
                0,
                &mut done,
            )
        };
        assert_eq!((s, done), (PkcalStatus::Ok, 50));
        for k in 0..50 {
            let (_, q) = compensate_ffi(map, machine, &targets[2 * k..2 * k + 2], 0);
            assert_eq!(bits(&out[2 * k..2 * k + 2]), bits(&q));
        }
        // SAFETY: not used after.
        unsafe {
            pkcal_map_free(map);
            pkcal_machine_free(machine);
        }
    }
}

#[test]
fn bad_maps_and_bad_targets_are_error_codes() {
    let nominal = Scissor::paper_2015().to_nominal();
    let text = map_json(&nominal, &Scissor::paper_2015(), Method::Bicubic, 9, 7);
    let machine = load_machine(&machine_text(&nominal)).expect("loads");
    // Truncated JSON: a parse error with the line and column of the end.
    let cut = &text[..text.len() / 2];
    let e = load_map(cut, machine).expect_err("truncated");
    assert_eq!(e.code, PkcalStatus::Parse);
    assert_eq!(e.line, cut.lines().count(), "{}", e.message_text());
    assert!(
        e.message_text().contains("(map text)") && e.message_text().contains("EOF"),
        "{}",
        e.message_text()
    );
    // An edited file, another machine, no machine.
    let edited = text.replacen("\"readings\": 1", "\"readings\": 2", 1);
    assert_eq!(
        load_map(&edited, machine).expect_err("digest").code,
        PkcalStatus::InvalidMap
    );
    let other = load_machine(&machine_text(&Scissor::paper_2015())).expect("loads");
    let e = load_map(&text, other).expect_err("other machine");
    assert_eq!(e.code, PkcalStatus::MapMismatch);
    assert!(
        e.message_text().contains("another machine"),
        "{}",
        e.message_text()
    );
    assert_eq!(
        load_map(&text, core::ptr::null()).expect_err("null").code,
        PkcalStatus::NullPointer
    );
    let map = load_map(&text, machine).expect("loads");
    let p = [350.0, 300.0];
    assert_eq!(compensate_ffi(map, machine, &p, 0).0, PkcalStatus::Ok);
    // The map with another machine than its own, and with another handle of its own.
    assert_eq!(compensate_ffi(map, other, &p, 0).0, PkcalStatus::MapMismatch);
    let twin = load_machine(&machine_text(&nominal)).expect("loads");
    let (a, b) = (
        compensate_ffi(map, twin, &p, 0),
        compensate_ffi(map, machine, &p, 0),
    );
    assert_eq!((a.0, bits(&a.1)), (b.0, bits(&b.1)));
    // SAFETY: not used after.
    unsafe { pkcal_machine_free(twin) };
    assert_eq!(compensate_ffi(map, machine, &p, 3).0, PkcalStatus::BadArgument);
    assert_eq!(
        compensate_ffi(map, machine, &[f64::NAN, 300.0], 0).0,
        PkcalStatus::NotFinite
    );
    assert_eq!(
        compensate_ffi(map, machine, &[350.0], 0).0,
        PkcalStatus::BadLength
    );
    assert_eq!(
        compensate_ffi(core::ptr::null(), machine, &p, 0).0,
        PkcalStatus::NullPointer
    );
    assert_eq!(
        compensate_ffi(map, core::ptr::null(), &p, 0).0,
        PkcalStatus::NullPointer
    );
    // Outside the workspace, and inside it but outside the map's region.
    assert_eq!(
        compensate_ffi(map, machine, &[700.0, 300.0], 0).0,
        PkcalStatus::OutsideWorkspace
    );
    let edge = [120.0, 300.0];
    assert!(nominal.check_pose(&Pose::<2>::from_column_slice(&edge)).is_ok());
    assert_eq!(compensate_ffi(map, machine, &edge, 0).0, PkcalStatus::OutsideMap);
    assert_eq!(compensate_ffi(map, machine, &edge, 1).0, PkcalStatus::Ok);
    let mut q = [0.0; 2];
    // SAFETY: the NULL target is refused before anything is read.
    let s = unsafe { pkcal_compensate(map, machine, core::ptr::null(), 2, q.as_mut_ptr(), 2, 0) };
    assert_eq!(s, PkcalStatus::NullPointer);
    // SAFETY: not used after.
    unsafe {
        pkcal_map_free(map);
        pkcal_machine_free(other);
        pkcal_machine_free(machine);
    }
}

#[test]
fn handles_are_shared_between_threads_with_equal_results() {
    let nominal = Scissor::paper_2015().to_nominal();
    let text = map_json(&nominal, &Scissor::paper_2015(), Method::Bicubic, 9, 7);
    let machine = load_machine(&machine_text(&nominal)).expect("loads");
    let map = load_map(&text, machine).expect("loads");
    let targets: Vec<[f64; 2]> = (0..400)
        .map(|k| [200.0 + f64::from(k), 250.0 + 0.1 * f64::from(k)])
        .collect();
    let one = |t: &[f64; 2]| bits(&compensate_ffi(map, machine, t, 1).1);
    let want: Vec<Vec<u64>> = targets.iter().map(one).collect();
    // Raw pointers are not Send: pass the addresses (the handles are Sync).
    let (map_addr, machine_addr) = (map as usize, machine as usize);
    std::thread::scope(|s| {
        for _ in 0..4 {
            s.spawn(|| {
                let (map, machine) = (map_addr as *const PkcalMap, machine_addr as *const PkcalMachine);
                let got: Vec<Vec<u64>> = targets
                    .iter()
                    .map(|t| bits(&compensate_ffi(map, machine, t, 1).1))
                    .collect();
                assert_eq!(got, want);
            });
        }
    });
    // SAFETY: the threads are done; not used after.
    unsafe {
        pkcal_map_free(map);
        pkcal_machine_free(machine);
    }
}

#[test]
fn version_2_maps_refuse_bad_files_with_status_and_message() {
    let mut rng = Rng(61);
    let model = Scissor::paper_2015().to_nominal();
    let any = AnyMachine::Scissor(model);
    let text = common::v2_map_json(&any, &mut rng, 0.05).expect("a scissor map");
    let machine = load_machine(&machine_text(&model)).expect("loads");
    let map = load_map(&text, machine).expect("loads");
    assert_eq!(
        compensate_ffi(map, machine, &[350.0, 300.0], 0).0,
        PkcalStatus::Ok
    );
    // Truncated: a parse error at the line and column of the end of the text.
    let mut cut = &text[..text.len() / 2];
    cut = cut.trim_end_matches('\n');
    let e = load_map(cut, machine).expect_err("truncated");
    assert_eq!(e.code, PkcalStatus::Parse, "{}", e.message_text());
    assert_eq!(e.line, cut.lines().count(), "{}", e.message_text());
    assert_eq!(
        e.column,
        cut.lines().last().expect("a line").len(),
        "{}",
        e.message_text()
    );
    assert!(
        e.message_text().contains("(map text)") && e.message_text().contains("EOF"),
        "{}",
        e.message_text()
    );
    let refused = |t: &str, m: *const PkcalMachine| load_map(t, m).expect_err("refused");
    // Another machine of the same kind, and a machine of another kind.
    let other = load_machine(&machine_text(&Scissor::paper_2015())).expect("loads");
    let e = refused(&text, other);
    assert_eq!(e.code, PkcalStatus::MapMismatch);
    assert!(
        e.message_text().contains("another machine"),
        "{}",
        e.message_text()
    );
    let delta = AnyMachine::default_of(KINDS[1]).expect("registered");
    let delta = load_machine(&any_machine_to_toml(&delta)).expect("loads");
    let e = refused(&text, delta);
    assert_eq!(e.code, PkcalStatus::MapMismatch);
    assert!(
        e.message_text().contains("for a scissor-2015 machine"),
        "{}",
        e.message_text()
    );
    // Another version, axes in another order, knots out of order: invalid maps, saying what.
    for (edited, says) in [
        (
            text.replacen("\"version\": 2", "\"version\": 3", 1),
            "`version` is 3",
        ),
        (
            text.replacen("\"x\",\n    \"y\"", "\"y\",\n    \"x\"", 1),
            "`pose_axes` is [y, x]",
        ),
        (text.replacen("\"y\"\n", "\"x\"\n", 1), "names \"x\" twice"),
    ] {
        assert_ne!(edited, text, "{says}: the edit applies");
        let e = refused(&edited, machine);
        assert_eq!(e.code, PkcalStatus::InvalidMap, "{}", e.message_text());
        assert!(e.message_text().contains(says), "{}", e.message_text());
    }
    let mut value: serde_json::Value = serde_json::from_str(&text).expect("json");
    value["field"]["knots"][0][5] = 1e4.into();
    let e = refused(&value.to_string(), machine);
    assert_eq!(e.code, PkcalStatus::InvalidMap);
    assert!(
        e.message_text().contains("knots of axis 0"),
        "{}",
        e.message_text()
    );
    // SAFETY: not used after.
    unsafe {
        pkcal_map_free(map);
        pkcal_machine_free(delta);
        pkcal_machine_free(other);
        pkcal_machine_free(machine);
    }
}
